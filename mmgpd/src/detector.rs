//! The detector (§3.3, issue 25 item 5): the PointConv branch of `garla_atog` on the
//! candidate-centred crop, read either by one head with a pair of logits per grasp type
//! (**COMBINED**, the seed's MMGPD) or by five single-type networks (**SEPARATE**, its
//! baseline), trained with the summed cross-entropy of eq. 3.3.

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::activation::softmax;
use burn::tensor::{Bytes, Device, Tensor};
use garla_atog::BranchConfig;
use garla_atog::branch::StabilityNet;
use garla_atog::pointconv::GroupingPlan;
use garla_nets::{to_vec, weighted_cross_entropy};
use serde::{Deserialize, Serialize};

use crate::MmgpdError;

/// The number of grasp types the detector scores.
pub const TYPES: usize = 5;

/// How the five types are scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Architecture {
    /// One encoder, one head, five logit pairs (the seed's MMGPD).
    Combined,
    /// Five networks of one logit pair each.
    Separate,
}

impl std::str::FromStr for Architecture {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "combined" => Ok(Architecture::Combined),
            "separate" => Ok(Architecture::Separate),
            other => Err(format!(
                "unknown architecture `{other}`: combined or separate"
            )),
        }
    }
}

/// The detector: one network (combined) or five (separate).
#[derive(Module, Debug)]
pub struct Detector {
    nets: Vec<StabilityNet>,
}

impl Detector {
    /// A freshly initialised detector of `architecture` with `branch`'s shape (the separate
    /// networks seeded `branch.seed + i`).
    pub fn new(
        architecture: Architecture,
        branch: &BranchConfig,
        device: &Device,
    ) -> Result<Self, MmgpdError> {
        let net = |pairs, seed| {
            let config = BranchConfig {
                seed,
                ..branch.clone()
            };
            StabilityNet::with_pairs(&config, pairs, device)
                .map_err(|e| MmgpdError::config("detector.branch", e.to_string()))
        };
        let nets = match architecture {
            Architecture::Combined => vec![net(TYPES, branch.seed)?],
            Architecture::Separate => (0..TYPES as u64)
                .map(|i| net(1, branch.seed + i))
                .collect::<Result<_, _>>()?,
        };
        Ok(Detector { nets })
    }

    /// Which architecture this is.
    pub fn architecture(&self) -> Architecture {
        if self.nets.len() == 1 {
            Architecture::Combined
        } else {
            Architecture::Separate
        }
    }

    /// The weights as burn's record bytes (what detector files and training checkpoints
    /// hold); `Err` says why they cannot be encoded.
    pub fn record_bytes(&self) -> Result<Vec<u8>, String> {
        self.clone()
            .into_record()
            .into_bytes()
            .map(|b| b.to_vec())
            .map_err(|e| format!("cannot encode the weights: {e}"))
    }

    /// This detector with the weights of `bytes` ([`Detector::record_bytes`]' output); `Err`
    /// says why they cannot be read or do not fit its shape.
    pub fn with_record_bytes(self, bytes: &[u8]) -> Result<Self, String> {
        let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
            .map_err(|e| format!("has unreadable weights ({e})"))?;
        self.try_load_record(record)
            .map_err(|e| format!("holds weights of another shape ({e})"))
    }

    /// `[clouds, 2 × 5]` logits, type by type (fails, succeeds).
    pub fn forward(&self, plans: &[&GroupingPlan], device: &Device) -> Tensor<2> {
        let logits: Vec<Tensor<2>> = self.nets.iter().map(|n| n.forward(plans, device)).collect();
        Tensor::cat(logits, 1)
    }

    /// Each cloud's success probability per type.
    pub fn probabilities(&self, plans: &[&GroupingPlan], device: &Device) -> Vec<[f32; TYPES]> {
        let logits = self.forward(plans, device);
        let [rows, _] = logits.dims();
        let mut out = vec![[0.0f32; TYPES]; rows];
        for t in 0..TYPES {
            let pair = logits.clone().narrow(1, 2 * t, 2);
            let p = to_vec(softmax(pair, 1));
            for (row, chunk) in out.iter_mut().zip(p.chunks(2)) {
                row[t] = chunk[1];
            }
        }
        out
    }
}

/// Eq. 3.3's loss: the cross-entropy of each type's logit pair against its label, each the
/// mean over the batch, summed over the types. `labels[b][t]` is example b's label of type t.
pub fn summed_cross_entropy(logits: Tensor<2>, labels: &[[bool; TYPES]]) -> Tensor<1> {
    let ones = vec![1.0; labels.len()];
    (0..TYPES)
        .map(|t| {
            let pair = logits.clone().narrow(1, 2 * t, 2);
            let column: Vec<bool> = labels.iter().map(|l| l[t]).collect();
            weighted_cross_entropy(pair, &column, &ones)
        })
        .reduce(|a, b| a + b)
        .expect("five types")
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    #[test]
    fn eq_3_3_by_hand_for_a_batch_of_two() {
        let device = Device::flex();
        // Example 0's pairs (fail, succeed) and labels, then example 1's.
        let logits = [
            [0.0, 0.0, 1.0, 0.0, 0.0, 2.0, -1.0, 1.0, 0.5, 0.5],
            [2.0, 0.0, 0.0, 1.0, 3.0, 0.0, 0.0, 0.0, -2.0, 2.0],
        ];
        let labels = [
            [true, false, true, true, false],
            [false, true, false, true, true],
        ];
        let tensor: Tensor<2> = Tensor::from_data(
            TensorData::new(
                logits.concat().into_iter().map(|v| v as f32).collect(),
                [2, 10],
            ),
            &device,
        );
        let loss = to_vec(summed_cross_entropy(tensor, &labels))[0];
        // CE of a pair (a, b) with label l: −log softmax = log(e^a + e^b) − (l ? b : a).
        let ce = |a: f64, b: f64, l: bool| (a.exp() + b.exp()).ln() - if l { b } else { a };
        let by_hand: f64 = (0..5)
            .map(|t| {
                (0..2)
                    .map(|b| ce(logits[b][2 * t], logits[b][2 * t + 1], labels[b][t]))
                    .sum::<f64>()
                    / 2.0
            })
            .sum();
        // Type 0 alone: (0, 0) labelled 1 costs ln 2, (2, 0) labelled 0 costs ln(1 + e^−2).
        let type0 = (2f64.ln() + (1.0 + (-2f64).exp()).ln()) / 2.0;
        assert!((ce(0.0, 0.0, true) + ce(2.0, 0.0, false) - 2.0 * type0).abs() < 1e-12);
        // The five types' means, worked out: 0.410038 + 0.313262 + 0.087758 + 0.410038 +
        // 0.355649.
        assert!((by_hand - 1.576743).abs() < 1e-6, "{by_hand}");
        assert!(
            (f64::from(loss) - by_hand).abs() < 1e-5,
            "{loss} vs {by_hand}"
        );
    }

    #[test]
    fn both_architectures_score_five_types_and_separate_has_about_five_times_the_parameters() {
        let device = Device::flex();
        let branch = BranchConfig::default();
        let combined = Detector::new(Architecture::Combined, &branch, &device).unwrap();
        let separate = Detector::new(Architecture::Separate, &branch, &device).unwrap();
        let ratio = separate.num_params() as f64 / combined.num_params() as f64;
        assert!((4.5..5.0).contains(&ratio), "{ratio}");
        let crop: Vec<[f32; 3]> = (0..256)
            .map(|i| {
                let t = i as f32 / 256.0;
                [t - 0.5, (t * 9.0).sin() * 0.3, (t * 4.0).cos() * 0.2]
            })
            .collect();
        let plan = GroupingPlan::new(&crop, &branch.layers).unwrap();
        for d in [&combined, &separate] {
            let p = d.probabilities(&[&plan, &plan], &device);
            assert_eq!(p.len(), 2);
            assert_eq!(p[0], p[1]);
            assert!(p[0].iter().all(|v| *v > 0.0 && *v < 1.0), "{p:?}");
        }
        assert_eq!(separate.architecture(), Architecture::Separate);
    }
}
