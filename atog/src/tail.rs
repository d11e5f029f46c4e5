//! ATOG's tail and the Pose-Net baseline (seed §4.3.1, §4.4.3): three dense layers (the
//! TOGC's network, `garla_nets::Mlp3`, which descends from it) reading a
//! grasp's position and quaternion in the object frame, with (ATOG) or without (Pose-Net) the
//! frozen branch's stability probability in front, to a pair of logits (task fails,
//! succeeds). §4.4.2's procedure: after each new labelled example the tail is trained again
//! for 20 epochs from its previous weights with a fresh Adam (lr 1e-3, batch 32).

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::Device;
use burn::tensor::activation::softmax;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use garla_nets::{Mlp3, matrix, to_vec, weighted_cross_entropy};
use garla_types::POSE_DIM;

use crate::AtogError;

/// One labelled task example, as the tail reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailExample {
    /// Position and quaternion in the object frame.
    pub pose: [f32; POSE_DIM],
    /// The frozen branch's stability probability (ignored by Pose-Net).
    pub stability: f32,
    /// Whether the task succeeded from this grasp.
    pub label: bool,
}

/// The tail's shape and §4.4.2's training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TailConfig {
    /// Widths of the two hidden layers (the third outputs the logits); the seed does not
    /// give them: GARLA's TOGC, the tail's descendant (§5.3.3), uses 64 and 64.
    pub hidden: [usize; 2],
    /// Adam's learning rate (seed: 1e-3).
    pub lr: f64,
    /// Minibatch size (seed: 32).
    pub batch_size: usize,
    /// Epochs per retraining (seed: 20).
    pub epochs: usize,
    /// Seed of the initial weights and the shuffling.
    pub seed: u64,
}

impl Default for TailConfig {
    fn default() -> Self {
        TailConfig {
            hidden: [64, 64],
            lr: 1e-3,
            batch_size: 32,
            epochs: 20,
            seed: 0,
        }
    }
}

impl TailConfig {
    /// Checks the values; the error names the key.
    pub fn validate(&self) -> Result<(), AtogError> {
        if self.hidden.contains(&0) {
            return Err(AtogError::config("tail.hidden", "widths are at least 1"));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(AtogError::config("tail.lr", "must be > 0"));
        }
        if self.batch_size == 0 || self.epochs == 0 {
            return Err(AtogError::config(
                "tail.batch_size",
                "batch size and epochs are at least 1",
            ));
        }
        Ok(())
    }
}

/// A task classifier on grasp poses: ATOG's tail (`with_stability`) or Pose-Net.
pub struct Tail {
    config: TailConfig,
    with_stability: bool,
    device: Device,
    net: Mlp3,
    rng: ChaCha8Rng,
}

impl std::fmt::Debug for Tail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tail")
            .field("config", &self.config)
            .field("with_stability", &self.with_stability)
            .finish_non_exhaustive()
    }
}

impl Tail {
    /// An untrained tail; `with_stability` makes it ATOG's (8 inputs), else Pose-Net (7).
    pub fn new(
        config: TailConfig,
        with_stability: bool,
        device: &Device,
    ) -> Result<Self, AtogError> {
        config.validate()?;
        let device = device.clone().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let input = POSE_DIM + usize::from(with_stability);
        let net = Mlp3::new(input, config.hidden, 2, &mut rng, &device);
        Ok(Tail {
            config,
            with_stability,
            device,
            net,
            rng,
        })
    }

    fn inputs(&self, examples: &[TailExample]) -> Vec<f32> {
        examples
            .iter()
            .flat_map(|e| {
                let prior = self.with_stability.then_some(e.stability);
                prior.into_iter().chain(e.pose)
            })
            .collect()
    }

    fn width(&self) -> usize {
        POSE_DIM + usize::from(self.with_stability)
    }

    fn check(examples: &[TailExample]) -> Result<(), AtogError> {
        if let Some(i) = examples
            .iter()
            .position(|e| !e.stability.is_finite() || e.pose.iter().any(|v| !v.is_finite()))
        {
            return Err(AtogError::Invalid(format!(
                "example {i} has a non-finite pose or stability: {:?}",
                examples[i]
            )));
        }
        Ok(())
    }

    /// §4.4.2's retraining on the whole training set: `epochs` shuffled passes in
    /// minibatches, from the current weights, with a fresh Adam. Returns the last epoch's
    /// mean loss.
    pub fn retrain(&mut self, examples: &[TailExample]) -> Result<f32, AtogError> {
        if examples.is_empty() {
            return Err(AtogError::Invalid("training a tail on no example".into()));
        }
        Self::check(examples)?;
        // CRUCIAL: a fresh optimiser each time (the seed resets Adam's moments), the weights
        // carried over.
        let mut optimizer = AdamConfig::new().with_epsilon(1e-8).init();
        let mut order: Vec<usize> = (0..examples.len()).collect();
        let mut last = f32::NAN;
        for _ in 0..self.config.epochs {
            order.shuffle(&mut self.rng);
            let mut total = 0.0;
            for chunk in order.chunks(self.config.batch_size) {
                let batch: Vec<TailExample> = chunk.iter().map(|&i| examples[i]).collect();
                let x = matrix(self.inputs(&batch), batch.len(), self.width(), &self.device);
                let labels: Vec<bool> = batch.iter().map(|e| e.label).collect();
                let loss =
                    weighted_cross_entropy(self.net.forward(x), &labels, &vec![1.0; batch.len()]);
                let grads = GradientsParams::from_grads(loss.backward(), &self.net);
                self.net = optimizer.step(self.config.lr, self.net.clone(), grads);
                total += to_vec(loss)[0];
            }
            last = total / order.len().div_ceil(self.config.batch_size) as f32;
        }
        Ok(last)
    }

    /// The predicted task-success probability of each example (labels ignored).
    pub fn predict(&self, examples: &[TailExample]) -> Result<Vec<f32>, AtogError> {
        if examples.is_empty() {
            return Ok(Vec::new());
        }
        Self::check(examples)?;
        let net = self.net.valid();
        let device = self.device.clone().inner();
        let x = matrix(self.inputs(examples), examples.len(), self.width(), &device);
        let p = to_vec(softmax(net.forward(x), 1));
        Ok(p.chunks(2).map(|c| c[1]).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// Grasps along a 20 cm bar (x in ±0.1 m), approaching from any side: a rotation about
    /// the bar's axis, as GEN proposes them around a cylinder; the task succeeds iff the
    /// grasp is on the bar's +x half. The stability input is noise.
    fn bar_examples(n: usize, seed: u64) -> Vec<TailExample> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let x: f32 = rng.random_range(-0.1..0.1);
                let half_angle: f32 = rng.random_range(0.0..std::f32::consts::PI);
                TailExample {
                    pose: [x, 0.0, 0.0, half_angle.cos(), half_angle.sin(), 0.0, 0.0],
                    stability: rng.random_range(0.0..1.0),
                    label: x > 0.0,
                }
            })
            .collect()
    }

    fn accuracy(tail: &Tail, test: &[TailExample]) -> f64 {
        let p = tail.predict(test).unwrap();
        let right = p
            .iter()
            .zip(test)
            .filter(|(p, e)| (**p > 0.5) == e.label)
            .count();
        right as f64 / test.len() as f64
    }

    #[test]
    fn the_tail_learns_which_half_of_the_bar_works_from_20_examples() {
        let device = Device::flex();
        let all = bar_examples(420, 7);
        let (train, test) = all.split_at(20);
        for with_stability in [true, false] {
            let mut tail = Tail::new(TailConfig::default(), with_stability, &device).unwrap();
            let before = accuracy(&tail, test);
            // §4.4.2: one example at a time, retrained after each.
            for n in 1..=train.len() {
                tail.retrain(&train[..n]).unwrap();
            }
            let after = accuracy(&tail, test);
            eprintln!("with_stability {with_stability}: accuracy {before:.3} → {after:.3}");
            // Untrained it is at chance (0.51, 0.48 here); trained, 0.82 with the noise input
            // and 0.81 without it on this seed: a tail that does not learn stays near 0.5.
            assert!(
                after >= 0.75,
                "accuracy {after} after 20 examples (before {before})"
            );
        }
    }

    #[test]
    fn a_nan_input_is_an_error_naming_the_example() {
        let mut tail = Tail::new(TailConfig::default(), true, &Device::flex()).unwrap();
        let mut examples = bar_examples(3, 1);
        examples[2].stability = f32::NAN;
        let err = tail.retrain(&examples).unwrap_err();
        assert!(err.to_string().contains("example 2"), "{err}");
    }
}
