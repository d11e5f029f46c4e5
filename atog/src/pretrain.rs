//! Pre-training the stability branch on the stability dataset (seed §4.3.2: "trained with
//! over 25,000 labeled grasp poses and their simulated point clouds for 50 epochs", §3.3:
//! learning rate 1e-5, batch 16), with whole cylinders held out to measure how it carries to
//! unseen objects, and the branch's checkpoint file.

use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use garla_nets::scores::{accuracy, precision};
use garla_nets::{to_vec, weighted_cross_entropy};

use crate::pointconv::GroupingPlan;
use crate::{AtogError, BranchConfig, CropConfig, StabilityDataset, StabilityNet};

/// How the branch is pre-trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PretrainConfig {
    /// The network.
    pub branch: BranchConfig,
    /// Cylinders (indices into the dataset's) kept out of training and scored after each
    /// epoch.
    pub held_out: Vec<usize>,
    /// Passes over the training cylinders (the seed: 50).
    pub epochs: usize,
    /// Adam's learning rate (the seed: 1e-5).
    pub lr: f64,
    /// Minibatch size (the seed: 16).
    pub batch_size: usize,
    /// Seed of the shuffling.
    pub seed: u64,
}

impl Default for PretrainConfig {
    fn default() -> Self {
        PretrainConfig {
            branch: BranchConfig::default(),
            held_out: vec![1, 8],
            epochs: 50,
            lr: 1e-5,
            batch_size: 16,
            seed: 0,
        }
    }
}

impl PretrainConfig {
    /// Checks the values; the error names the key.
    pub fn validate(&self) -> Result<(), AtogError> {
        self.branch.validate()?;
        if self.epochs == 0 {
            return Err(AtogError::config("pretrain.epochs", "at least 1"));
        }
        if !(self.lr.is_finite() && self.lr > 0.0 && self.lr < 1.0) {
            return Err(AtogError::config("pretrain.lr", "between 0 and 1"));
        }
        if self.batch_size == 0 {
            return Err(AtogError::config("pretrain.batch_size", "at least 1"));
        }
        Ok(())
    }
}

/// The scores of one epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochScores {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Mean training loss of the epoch.
    pub loss: f32,
    /// Accuracy on the training cylinders after the epoch (at threshold 0.5).
    pub train_accuracy: f64,
    /// Accuracy on the held-out cylinders.
    pub held_out_accuracy: f64,
    /// Precision on the held-out cylinders (1 when nothing is predicted positive).
    pub held_out_precision: f64,
    /// Area under the ROC curve on the held-out cylinders: the chance that a lifted grasp
    /// gets a higher probability than a failed one (0.5 is chance, whatever the balance).
    /// What ATOG's tail uses is this ranking, the probability as a prior.
    pub held_out_auc: f64,
    /// Seconds the epoch's training took (not its scoring).
    pub seconds: f64,
}

/// What pre-training produced.
#[derive(Debug)]
pub struct Pretrained {
    /// The trained branch (plain device).
    pub net: StabilityNet,
    /// One row per epoch.
    pub epochs: Vec<EpochScores>,
    /// Training and held-out examples.
    pub train_examples: usize,
    /// Held-out examples.
    pub held_out_examples: usize,
    /// The held-out set's majority-class rate: what always guessing that class scores.
    pub held_out_chance: f64,
}

/// One example as the network reads it.
struct Encoded {
    plan: GroupingPlan,
    label: bool,
}

fn encode(
    dataset: &StabilityDataset,
    config: &PretrainConfig,
    held_out: bool,
) -> Result<Vec<Encoded>, AtogError> {
    dataset
        .examples()
        .filter(|e| config.held_out.contains(&usize::from(e.cylinder)) == held_out)
        .map(|e| {
            let plan = GroupingPlan::new(&e.crop, &config.branch.layers).map_err(|err| {
                AtogError::Invalid(format!(
                    "cylinder {} candidate {}: {err}",
                    e.cylinder, e.candidate
                ))
            })?;
            Ok(Encoded {
                plan,
                label: e.lifted,
            })
        })
        .collect()
}

/// The area under the ROC curve of `probabilities` for `labels` (the Mann–Whitney
/// statistic, ties counting one half); 0.5 when one class is absent.
pub fn auc(probabilities: &[f32], labels: &[bool]) -> f64 {
    let mut order: Vec<usize> = (0..probabilities.len()).collect();
    order.sort_by(|&a, &b| probabilities[a].total_cmp(&probabilities[b]));
    // Average ranks (1-based) over runs of equal probabilities.
    let mut ranks = vec![0.0; order.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && probabilities[order[end]] == probabilities[order[start]] {
            end += 1;
        }
        let rank = (start + end + 1) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = rank;
        }
        start = end;
    }
    let positives = labels.iter().filter(|&&l| l).count() as f64;
    let negatives = labels.len() as f64 - positives;
    if positives == 0.0 || negatives == 0.0 {
        return 0.5;
    }
    let positive_ranks: f64 = ranks
        .iter()
        .zip(labels)
        .filter(|(_, l)| **l)
        .map(|(r, _)| r)
        .sum();
    (positive_ranks - positives * (positives + 1.0) / 2.0) / (positives * negatives)
}

fn probabilities(net: &StabilityNet, examples: &[Encoded], device: &Device) -> Vec<f32> {
    let mut probabilities = Vec::with_capacity(examples.len());
    for chunk in examples.chunks(256) {
        let plans: Vec<&GroupingPlan> = chunk.iter().map(|e| &e.plan).collect();
        probabilities.extend(net.success_probability(&plans, device));
    }
    probabilities
}

fn scores(net: &StabilityNet, examples: &[Encoded], device: &Device) -> (f64, f64, f64) {
    let probabilities = probabilities(net, examples, device);
    let labels: Vec<bool> = examples.iter().map(|e| e.label).collect();
    let truth: Vec<f64> = labels.iter().map(|&l| f64::from(u8::from(l))).collect();
    (
        accuracy(&probabilities, &truth),
        precision(&probabilities, &truth).unwrap_or(1.0),
        auc(&probabilities, &labels),
    )
}

/// Pre-trains a fresh branch on the dataset's training cylinders, scoring the held-out ones
/// after every epoch; `progress` sees each epoch's row.
pub fn pretrain(
    dataset: &StabilityDataset,
    config: &PretrainConfig,
    progress: &dyn Fn(&EpochScores),
) -> Result<Pretrained, AtogError> {
    config.validate()?;
    if let Some(&bad) = config
        .held_out
        .iter()
        .find(|&&c| c >= dataset.cylinders.len())
    {
        return Err(AtogError::Config {
            key: "pretrain.held_out".into(),
            problem: format!(
                "cylinder {bad} does not exist: the dataset has {}",
                dataset.cylinders.len()
            ),
        });
    }
    let train = encode(dataset, config, false)?;
    let test = encode(dataset, config, true)?;
    if train.is_empty() || test.is_empty() {
        return Err(AtogError::Invalid(format!(
            "pre-training needs examples on both sides: {} training, {} held out",
            train.len(),
            test.len()
        )));
    }
    let device = Device::flex();
    let autodiff = device.clone().autodiff();
    let mut net = StabilityNet::new(&config.branch, &autodiff)?;
    let mut optimizer = AdamConfig::new().with_epsilon(1e-8).init();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut rows = Vec::with_capacity(config.epochs);
    for epoch in 1..=config.epochs {
        let started = Instant::now();
        order.shuffle(&mut rng);
        let mut total = 0.0f32;
        for chunk in order.chunks(config.batch_size) {
            let plans: Vec<&GroupingPlan> = chunk.iter().map(|&i| &train[i].plan).collect();
            let labels: Vec<bool> = chunk.iter().map(|&i| train[i].label).collect();
            let logits = net.forward(&plans, &autodiff);
            let loss = weighted_cross_entropy(logits, &labels, &vec![1.0; labels.len()]);
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optimizer.step(config.lr, net, grads);
            total += to_vec(loss)[0];
        }
        let seconds = started.elapsed().as_secs_f64();
        let valid = net.valid();
        let (train_accuracy, _, _) = scores(&valid, &train, &device);
        let (held_out_accuracy, held_out_precision, held_out_auc) = scores(&valid, &test, &device);
        let row = EpochScores {
            epoch,
            loss: total / order.len().div_ceil(config.batch_size) as f32,
            train_accuracy,
            held_out_accuracy,
            held_out_precision,
            held_out_auc,
            seconds,
        };
        if !row.loss.is_finite() {
            return Err(AtogError::Invalid(format!(
                "pre-training diverged at epoch {epoch} (loss {}); lower pretrain.lr",
                row.loss
            )));
        }
        progress(&row);
        rows.push(row);
    }
    let positives = test.iter().filter(|e| e.label).count() as f64 / test.len() as f64;
    Ok(Pretrained {
        net: net.valid(),
        epochs: rows,
        train_examples: train.len(),
        held_out_examples: test.len(),
        held_out_chance: positives.max(1.0 - positives),
    })
}

/// First bytes of a branch checkpoint.
const MAGIC: &[u8; 12] = b"garla-branch";
/// Version of the checkpoint layout.
const CHECKPOINT_FORMAT: u32 = 1;

#[derive(Serialize, Deserialize)]
struct CheckpointHeader {
    format: u32,
    branch: BranchConfig,
    crop: CropConfig,
}

/// Writes the branch with the architecture and crop it reads, so a loader can refuse a
/// mismatch by name; atomically ([`garla_support::fs::write_atomic`]).
pub fn save_branch(
    path: &Path,
    net: &StabilityNet,
    branch: &BranchConfig,
    crop: &CropConfig,
) -> Result<(), AtogError> {
    let fail = AtogError::file(path);
    let header = serde_json::to_vec(&CheckpointHeader {
        format: CHECKPOINT_FORMAT,
        branch: branch.clone(),
        crop: *crop,
    })
    .expect("configs serialise");
    let weights = net
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| fail(format!("cannot encode the weights: {e}")))?;
    // Whole or not at all: a comparison or a run may load it after a crash.
    garla_support::framed_file::write_framed(path, MAGIC, &header, &weights).map_err(fail)
}

/// Loads a branch checkpoint. With `expect`, its architecture and crop must be those (a
/// checkpoint of another network or crop is an error naming the file and the difference).
pub fn load_branch(
    path: &Path,
    expect: Option<(&BranchConfig, &CropConfig)>,
    device: &Device,
) -> Result<(StabilityNet, BranchConfig, CropConfig), AtogError> {
    let fail = AtogError::file(path);
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot be read: {e}")))?;
    let (header, weights) = garla_support::framed_file::split_framed(
        &bytes,
        MAGIC,
        "a garla branch checkpoint (no garla-branch header)",
    )
    .map_err(&fail)?;
    let header: CheckpointHeader = serde_json::from_slice(header)
        .map_err(|e| fail(format!("has an unreadable header: {e}")))?;
    if header.format != CHECKPOINT_FORMAT {
        return Err(fail(format!(
            "has layout {}, this build reads {CHECKPOINT_FORMAT}",
            header.format
        )));
    }
    if let Some((branch, crop)) = expect {
        if header.branch.layers != branch.layers || header.branch.head != branch.head {
            return Err(fail(format!(
                "holds another architecture: layers {:?}, head {:?}; the config asks for \
                 layers {:?}, head {:?} (pre-train again, or use that checkpoint's config)",
                header.branch.layers, header.branch.head, branch.layers, branch.head
            )));
        }
        if header.crop != *crop {
            return Err(fail(format!(
                "was trained on crops {:?}; the config asks for {:?}",
                header.crop, crop
            )));
        }
    }
    let net = StabilityNet::new(&header.branch, device)?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(weights.to_vec()))
        .map_err(|e| fail(format!("has unreadable weights: {e}")))?;
    let net = net
        .try_load_record(record)
        .map_err(|e| fail(format!("weights do not fit the architecture: {e}")))?;
    Ok((net, header.branch, header.crop))
}

/// [`load_branch`] onto the CPU device, for inference (the frozen branch ATOG reads).
pub fn load_frozen_branch(
    path: &Path,
    expect: Option<(&BranchConfig, &CropConfig)>,
) -> Result<(StabilityNet, BranchConfig, CropConfig), AtogError> {
    load_branch(path, expect, &Device::flex())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `cargo test --workspace --lib -- --ignored branch_inference_rate --nocapture`: how many
    /// candidates per second the default branch scores (grouping plan and forward pass), on
    /// 1,024 synthetic 256-point crops in batches of 256, median of 5 passes.
    #[test]
    #[ignore = "a benchmark: prints figures"]
    fn branch_inference_rate() {
        let device = Device::flex();
        let branch = BranchConfig::default();
        let net = StabilityNet::new(&branch, &device).unwrap();
        let crops: Vec<Vec<[f32; 3]>> = (0..1024)
            .map(|c| {
                (0..256)
                    .map(|i| {
                        let t = (i + c) as f32 / 256.0;
                        [t.sin(), (t * 7.0).cos() * 0.5, (t * 3.0).sin() * 0.3]
                    })
                    .collect()
            })
            .collect();
        let mut plan_rates = Vec::new();
        let mut rates = Vec::new();
        for _ in 0..5 {
            let started = Instant::now();
            let plans: Vec<GroupingPlan> = crops
                .iter()
                .map(|c| GroupingPlan::new(c, &branch.layers).unwrap())
                .collect();
            let planned = started.elapsed().as_secs_f64();
            for chunk in plans.chunks(256) {
                let refs: Vec<&GroupingPlan> = chunk.iter().collect();
                std::hint::black_box(net.success_probability(&refs, &device));
            }
            let total = started.elapsed().as_secs_f64();
            plan_rates.push(crops.len() as f64 / planned);
            rates.push(crops.len() as f64 / total);
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        println!(
            "branch inference: {:.0} candidates/s (grouping plans alone {:.0}/s), 256 points, \
             default branch, median of 5",
            median(rates),
            median(plan_rates)
        );
    }

    #[test]
    fn auc_by_hand() {
        // Positives 0.9 and 0.4, negatives 0.5 and 0.1: of the 4 pairs, 3 are ordered right.
        assert_eq!(
            auc(&[0.9, 0.4, 0.5, 0.1], &[true, true, false, false]),
            0.75
        );
        // A tie counts one half; a perfect ranking is 1; one class alone is 0.5.
        assert_eq!(auc(&[0.5, 0.5], &[true, false]), 0.5);
        assert_eq!(auc(&[0.2, 0.8, 0.9], &[false, true, true]), 1.0);
        assert_eq!(auc(&[0.2, 0.8], &[true, true]), 0.5);
    }

    #[test]
    fn a_checkpoint_round_trips_and_another_architecture_is_named() {
        let device = Device::flex();
        let branch = BranchConfig::default();
        let crop = CropConfig::default();
        let net = StabilityNet::new(&branch, &device).unwrap();
        let dir = std::env::temp_dir().join(format!("garla-branch-{}", std::process::id()));
        let path = dir.join("branch.bin");
        save_branch(&path, &net, &branch, &crop).unwrap();
        let (loaded, _, _) = load_branch(&path, Some((&branch, &crop)), &device).unwrap();
        let cloud: Vec<[f32; 3]> = (0..256)
            .map(|i| {
                let t = i as f32 / 256.0;
                [t - 0.5, (t * 9.0).sin() * 0.3, (t * 4.0).cos() * 0.2]
            })
            .collect();
        let plan = GroupingPlan::new(&cloud, &branch.layers).unwrap();
        assert_eq!(
            net.success_probability(&[&plan], &device),
            loaded.success_probability(&[&plan], &device)
        );
        let mut other = branch.clone();
        other.head = vec![32];
        let err = load_branch(&path, Some((&other, &crop)), &device)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("branch.bin") && err.contains("another architecture"),
            "{err}"
        );
        std::fs::write(&path, b"not a checkpoint").unwrap();
        let err = load_branch(&path, None, &device).unwrap_err().to_string();
        assert!(
            err.contains("branch.bin") && err.contains("not a garla branch"),
            "{err}"
        );
        std::fs::remove_dir_all(dir).ok();
    }
}
