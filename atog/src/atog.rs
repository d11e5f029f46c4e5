//! ATOG as a whole (seed §4.3): the pre-trained stability branch, frozen, in front of the
//! tail. The branch runs only in inference (no autodiff graph is ever built through it), so
//! training the tail cannot move its weights; the tail reads its success probability with
//! the grasp's pose.

use burn::tensor::Device;

use crate::pointconv::GroupingPlan;
use crate::{AtogError, StabilityNet, Tail, TailConfig, TailExample};

/// One labelled task example with its grasp-centred cloud (as a grouping plan).
#[derive(Debug, Clone)]
pub struct AtogExample {
    /// The geometry of the grasp-centred cloud for the branch's layers.
    pub plan: GroupingPlan,
    /// Position and quaternion in the object frame.
    pub pose: [f32; garla_types::POSE_DIM],
    /// Whether the task succeeded from this grasp.
    pub label: bool,
}

/// The frozen branch and the trainable tail.
#[derive(Debug)]
pub struct Atog {
    branch: StabilityNet,
    tail: Tail,
    device: Device,
}

impl Atog {
    /// ATOG from a pre-trained `branch` and a fresh tail.
    pub fn new(branch: StabilityNet, tail: TailConfig, device: &Device) -> Result<Self, AtogError> {
        Ok(Atog {
            branch,
            tail: Tail::new(tail, true, device)?,
            device: device.clone(),
        })
    }

    /// The branch's success probability of each plan's cloud.
    pub fn stability(&self, plans: &[&GroupingPlan]) -> Vec<f32> {
        self.branch.success_probabilities(plans, &self.device)
    }

    fn tail_examples(&self, examples: &[AtogExample]) -> Vec<TailExample> {
        let plans: Vec<&GroupingPlan> = examples.iter().map(|e| &e.plan).collect();
        self.stability(&plans)
            .into_iter()
            .zip(examples)
            .map(|(stability, e)| TailExample {
                pose: e.pose,
                stability,
                label: e.label,
            })
            .collect()
    }

    /// §4.4.2's retraining of the tail on the training set (the branch stays as it is).
    pub fn retrain(&mut self, examples: &[AtogExample]) -> Result<f32, AtogError> {
        self.tail.retrain(&self.tail_examples(examples))
    }

    /// The predicted task-success probability of each example.
    pub fn predict(&self, examples: &[AtogExample]) -> Result<Vec<f32>, AtogError> {
        self.tail.predict(&self.tail_examples(examples))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BranchConfig;

    fn example(i: usize, config: &BranchConfig) -> AtogExample {
        let cloud: Vec<[f32; 3]> = (0..256)
            .map(|k| {
                let t = k as f32 / 256.0;
                [
                    t - 0.5,
                    (t * 9.0 + i as f32).sin() * 0.3,
                    0.1 * i as f32 - 0.5,
                ]
            })
            .collect();
        let x = i as f32 / 20.0 * 0.2 - 0.1;
        AtogExample {
            plan: GroupingPlan::new(&cloud, &config.layers).unwrap(),
            pose: [x, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            label: x > 0.0,
        }
    }

    #[test]
    fn training_the_tail_leaves_the_frozen_branch_as_it_was() {
        let device = Device::flex();
        let config = BranchConfig::default();
        let branch = StabilityNet::new(&config, &device).unwrap();
        let examples: Vec<AtogExample> = (0..20).map(|i| example(i, &config)).collect();
        let plans: Vec<&GroupingPlan> = examples.iter().map(|e| &e.plan).collect();
        let mut atog = Atog::new(branch, TailConfig::default(), &device).unwrap();
        let before_branch = atog.stability(&plans);
        let before_tail = atog.predict(&examples).unwrap();
        for n in 1..=examples.len() {
            atog.retrain(&examples[..n]).unwrap();
        }
        // The branch's outputs are bit for bit those of before: its weights did not move.
        assert_eq!(atog.stability(&plans), before_branch);
        // The tail did learn: it scores the training positives above the negatives (0.49 vs
        // 0.40 here; the accuracy of such learning is the tail's own test).
        let after_tail = atog.predict(&examples).unwrap();
        assert_ne!(after_tail, before_tail);
        let mean = |label: bool| {
            let p: Vec<f32> = after_tail
                .iter()
                .zip(&examples)
                .filter(|(_, e)| e.label == label)
                .map(|(p, _)| *p)
                .collect();
            p.iter().sum::<f32>() / p.len() as f32
        };
        assert!(
            mean(true) > mean(false) + 0.05,
            "positives {} vs negatives {}",
            mean(true),
            mean(false)
        );
    }
}
