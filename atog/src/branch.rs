//! The grasp-stability branch (seed §4.3.1, after §3.3's MMGPD encoder): PointConv
//! set-abstraction layers on the grasp-centred cloud, then dense layers to a pair of logits
//! (fails to lift, lifts). Its softmax success probability is ATOG's stability prior.

use burn::module::Module;
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use garla_nets::{Dense, ReluMlp, to_vec};

use crate::AtogError;
use crate::pointconv::{GroupingPlan, LayerShape, PointConvLayer};

/// The branch's shape and initialisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BranchConfig {
    /// The set-abstraction layers, first to last (the last groups every point).
    pub layers: Vec<LayerShape>,
    /// Widths of the dense layers between the encoder and the logits.
    pub head: Vec<usize>,
    /// Seed of the initial weights.
    pub seed: u64,
}

impl Default for BranchConfig {
    /// A reduced MMGPD encoder for 256-point crops (the seed: four layers on 1,024 points,
    /// the first sampling 512; see docs/results/atog for what the reduction costs): 128 and
    /// 32 centroids of 16 neighbours, then one layer over the 32; bandwidths grow with the
    /// layers as in PointConv's classifier. Coordinates are in crop units (the box's longest
    /// half-extent is 1).
    fn default() -> Self {
        BranchConfig {
            layers: vec![
                LayerShape {
                    centroids: Some(128),
                    neighbours: 16,
                    bandwidth: 0.1,
                    mlp: vec![32, 32],
                    out: 64,
                },
                LayerShape {
                    centroids: Some(32),
                    neighbours: 16,
                    bandwidth: 0.2,
                    mlp: vec![64, 64],
                    out: 128,
                },
                LayerShape {
                    centroids: None,
                    neighbours: 0,
                    bandwidth: 0.4,
                    mlp: vec![128],
                    out: 256,
                },
            ],
            head: vec![128, 64],
            seed: 0,
        }
    }
}

impl BranchConfig {
    /// Checks the shape; the error names the key.
    pub fn validate(&self) -> Result<(), AtogError> {
        if self.layers.is_empty() {
            return Err(AtogError::config("branch.layers", "at least one layer"));
        }
        for (i, layer) in self.layers.iter().enumerate() {
            let last = i + 1 == self.layers.len();
            if last != layer.centroids.is_none() {
                return Err(AtogError::config(
                    "branch.layers",
                    "only the last layer groups every point (centroids absent); every other \
                     names its centroid count",
                ));
            }
            if layer.centroids == Some(0) || (!last && layer.neighbours == 0) {
                return Err(AtogError::config(
                    "branch.layers",
                    "centroids and neighbours are at least 1",
                ));
            }
            if !(layer.bandwidth.is_finite() && layer.bandwidth > 0.0) {
                return Err(AtogError::config("branch.layers.bandwidth", "must be > 0"));
            }
            if layer.mlp.contains(&0) || layer.out == 0 || layer.mlp.is_empty() {
                return Err(AtogError::config(
                    "branch.layers.mlp",
                    "at least one layer, every width at least 1",
                ));
            }
        }
        if self.head.contains(&0) {
            return Err(AtogError::config("branch.head", "widths are at least 1"));
        }
        Ok(())
    }
}

/// The stability network.
#[derive(Module, Debug)]
pub struct StabilityNet {
    encoder: Vec<PointConvLayer>,
    head: ReluMlp,
    logits: Dense,
}

impl StabilityNet {
    /// A freshly initialised network with one pair of logits.
    pub fn new(config: &BranchConfig, device: &Device) -> Result<Self, AtogError> {
        Self::with_pairs(config, 1, device)
    }

    /// A freshly initialised network with `pairs` pairs of logits (fails, succeeds) from the
    /// one encoding: MMGPD's combined detector reads one pair per grasp type (§3.3).
    pub fn with_pairs(
        config: &BranchConfig,
        pairs: usize,
        device: &Device,
    ) -> Result<Self, AtogError> {
        config.validate()?;
        if pairs == 0 {
            return Err(AtogError::config(
                "branch.pairs",
                "at least one pair of logits",
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let mut input = 0;
        let mut encoder = Vec::with_capacity(config.layers.len());
        for shape in &config.layers {
            encoder.push(PointConvLayer::new(input, shape, &mut rng, device));
            input = shape.out;
        }
        let head = ReluMlp::new(input, &config.head, &mut rng, device);
        let last = *config.head.last().unwrap_or(&input);
        Ok(StabilityNet {
            encoder,
            head,
            logits: Dense::new(last, 2 * pairs, &mut rng, device),
        })
    }

    /// `[clouds, 2 × pairs]` logits (fails, succeeds; pair by pair) for the plans of a batch
    /// of clouds.
    pub fn forward(&self, plans: &[&GroupingPlan], device: &Device) -> Tensor<2> {
        let mut features: Option<Tensor<2>> = None;
        for (l, layer) in self.encoder.iter().enumerate() {
            let level: Vec<_> = plans.iter().map(|p| &p.layers[l]).collect();
            features = Some(layer.forward(features, &level, device));
        }
        let encoded = features.expect("at least one layer");
        self.logits.forward(self.head.forward(encoded))
    }

    /// The predicted success probability (softmax of the success logit) of each cloud.
    pub fn success_probability(&self, plans: &[&GroupingPlan], device: &Device) -> Vec<f32> {
        let p = to_vec(softmax(self.forward(plans, device), 1));
        p.chunks(2).map(|c| c[1]).collect()
    }

    /// [`StabilityNet::success_probability`] of any number of clouds, scored
    /// [`INFERENCE_BATCH`] at a time.
    pub fn success_probabilities(&self, plans: &[&GroupingPlan], device: &Device) -> Vec<f32> {
        plans
            .chunks(INFERENCE_BATCH)
            .flat_map(|chunk| self.success_probability(chunk, device))
            .collect()
    }
}

/// Clouds per forward pass when the branch scores many in inference.
pub const INFERENCE_BATCH: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_branch_reads_a_batch_of_crops_into_one_probability_each() {
        let device = Device::flex();
        let config = BranchConfig::default();
        let net = StabilityNet::new(&config, &device).unwrap();
        let crops: Vec<Vec<[f32; 3]>> = (0..3)
            .map(|c| {
                (0..256)
                    .map(|i| {
                        let t = i as f32 / 256.0;
                        [
                            t - 0.5,
                            (t * 7.0 + c as f32).sin() * 0.3,
                            (t * 3.0).cos() * 0.2,
                        ]
                    })
                    .collect()
            })
            .collect();
        let plans: Vec<GroupingPlan> = crops
            .iter()
            .map(|c| GroupingPlan::new(c, &config.layers).unwrap())
            .collect();
        let refs: Vec<&GroupingPlan> = plans.iter().collect();
        let p = net.success_probability(&refs, &device);
        assert_eq!(p.len(), 3);
        assert!(
            p.iter().all(|v| v.is_finite() && *v > 0.0 && *v < 1.0),
            "{p:?}"
        );
        // One cloud alone gets the same probability as in the batch.
        let alone = net.success_probability(&refs[1..2], &device);
        assert!((alone[0] - p[1]).abs() < 1e-5, "{alone:?} vs {p:?}");
    }

    #[test]
    fn a_branch_whose_middle_layer_groups_everything_is_refused() {
        let mut config = BranchConfig::default();
        config.layers[0].centroids = None;
        let err = StabilityNet::new(&config, &Device::flex()).unwrap_err();
        assert!(err.to_string().contains("branch.layers"), "{err}");
    }
}
