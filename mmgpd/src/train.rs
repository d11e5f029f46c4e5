//! Training and scoring the detector (§3.3.1, §3.4; issue 25 items 5–6): each candidate's
//! crop of its view pair's fused cloud in the candidate's frame, the split (random 85/15, or
//! 15 % of the objects held out), a validation share of the training part for choosing the
//! epoch, Adam on eq. 3.3's summed cross-entropy, and after every epoch the accuracy,
//! precision, F1 and per-type accuracy on the validation and test parts.

use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Bytes, Device};
use garla_atog::pointconv::GroupingPlan;
use garla_atog::{BranchConfig, CropConfig, crop_for_grasp};
use garla_nets::to_vec;
use garla_support::cache_file::{read_cache, write_cache};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::dataset::Dataset;
use crate::decide::hand_frame;
use crate::detector::{Architecture, Detector, TYPES, summed_cross_entropy};
use crate::detector_file::TrainedDetector;

/// How the candidates are divided between training and test (§3.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// Candidates drawn at random.
    Random,
    /// Whole objects held out.
    Object,
}

impl std::str::FromStr for Split {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "random" => Ok(Split::Random),
            "object" => Ok(Split::Object),
            other => Err(format!("unknown split `{other}`: random or object")),
        }
    }
}

/// The training settings (the seed's: Adam, lr 1e-5, batch 16).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Combined (the seed's MMGPD) or separate.
    pub architecture: Architecture,
    /// How the test part is drawn.
    pub split: Split,
    /// The test part's share (the seed: 15 %).
    pub test_share: f64,
    /// The share of the training part kept for choosing the epoch.
    pub validation_share: f64,
    /// Passes over the training part.
    pub epochs: usize,
    /// Adam's learning rate (the seed: 1e-5).
    pub lr: f64,
    /// Minibatch size (the seed: 16).
    pub batch_size: usize,
    /// The network's shape (a CPU-sized PointConv branch by default).
    pub branch: BranchConfig,
    /// The crop in the candidate's frame (origin c, the hand's axes): from 3 cm behind c to
    /// 10 cm ahead along the approach (a power palm and the fingertips), the open hand's width
    /// across.
    pub crop: CropConfig,
    /// Seed of the split, the crops, the shuffling and (through `branch.seed`) the weights.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            architecture: Architecture::Combined,
            split: Split::Random,
            test_share: 0.15,
            validation_share: 0.1,
            epochs: 30,
            lr: 1e-5,
            batch_size: 16,
            branch: BranchConfig::default(),
            crop: CropConfig {
                centre: [0.0, 0.0, 0.035],
                half: [0.09, 0.07, 0.065],
                points: 256,
                min_points: 16,
            },
            seed: 0,
        }
    }
}

impl TrainConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        let bad =
            |key: &str, problem: &str| Err(MmgpdError::config(format!("train.{key}"), problem));
        if !(0.01..=0.9).contains(&self.test_share) {
            return bad("test_share", "must be between 0.01 and 0.9");
        }
        if !(0.0..=0.5).contains(&self.validation_share) {
            return bad("validation_share", "must be between 0 and 0.5");
        }
        if self.epochs == 0 || self.batch_size == 0 {
            return bad("epochs", "epochs and batch_size are at least 1");
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", "must be > 0");
        }
        self.branch
            .validate()
            .map_err(|e| MmgpdError::config("train.branch", e.to_string()))?;
        self.crop
            .validate()
            .map_err(|e| MmgpdError::config("train.crop", e.to_string()))
    }
}

/// One type's predictions at threshold 0.5 against its labels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    /// Predicted success, succeeded.
    pub true_positive: usize,
    /// Predicted success, failed.
    pub false_positive: usize,
    /// Predicted failure, succeeded.
    pub false_negative: usize,
    /// Predicted failure, failed.
    pub true_negative: usize,
}

impl Confusion {
    fn total(&self) -> usize {
        self.true_positive + self.false_positive + self.false_negative + self.true_negative
    }

    fn correct(&self) -> usize {
        self.true_positive + self.true_negative
    }
}

/// Accuracy, precision and F1 over every (candidate, type) prediction, and accuracy per type.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Share of correct predictions.
    pub accuracy: f64,
    /// Of the predicted successes, the share that succeeded (1 when none is predicted).
    pub precision: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// Accuracy of each type, in the seed's order.
    pub per_type_accuracy: [f64; TYPES],
    /// Each type's counts, from which the rest follows.
    pub per_type: [Confusion; TYPES],
}

impl Scores {
    /// The scores of five types' counts (each type's may come from another epoch: SEPARATE's
    /// networks are independent).
    pub fn from_confusions(per_type: [Confusion; TYPES]) -> Scores {
        let sum = |f: fn(&Confusion) -> usize| per_type.iter().map(f).sum::<usize>();
        let (tp, fp, fneg) = (
            sum(|c| c.true_positive),
            sum(|c| c.false_positive),
            sum(|c| c.false_negative),
        );
        let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
        let precision = ratio(tp, tp + fp);
        let recall = ratio(tp, tp + fneg);
        Scores {
            accuracy: ratio(sum(Confusion::correct), sum(Confusion::total)),
            precision,
            f1: if precision + recall > 0.0 {
                2.0 * precision * recall / (precision + recall)
            } else {
                0.0
            },
            per_type_accuracy: per_type.map(|c| ratio(c.correct(), c.total())),
            per_type,
        }
    }
}

/// `probabilities` against `labels` at threshold 0.5.
pub fn score(probabilities: &[[f32; TYPES]], labels: &[[bool; TYPES]]) -> Scores {
    let mut per_type = [Confusion::default(); TYPES];
    for (p, l) in probabilities.iter().zip(labels) {
        for (t, c) in per_type.iter_mut().enumerate() {
            match (p[t] >= 0.5, l[t]) {
                (true, true) => c.true_positive += 1,
                (true, false) => c.false_positive += 1,
                (false, true) => c.false_negative += 1,
                (false, false) => c.true_negative += 1,
            }
        }
    }
    Scores::from_confusions(per_type)
}

/// SEPARATE's five networks are independent, so each can be taken at its own epoch: the seed
/// reports SEPARATE so (each type at its best test epoch, §3.4); garla also chooses each type's
/// epoch on the validation part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerTypeEpochs {
    /// Each type's epoch of best test accuracy.
    pub best_test_epochs: [usize; TYPES],
    /// Each type's epoch of best validation accuracy.
    pub best_validation_epochs: [usize; TYPES],
    /// The test scores with each type at its best test epoch (the seed's figure).
    pub at_best_test_epochs: Scores,
    /// The test scores with each type at its best validation epoch.
    pub at_best_validation_epochs: Scores,
}

/// Each type at its own best epoch over `rows` (none for no rows).
pub fn per_type_epochs(rows: &[EpochRow]) -> Option<PerTypeEpochs> {
    let best = |t: usize, key: fn(&EpochRow) -> &Scores| {
        rows.iter()
            .max_by(|a, b| {
                let (x, y) = (key(a).per_type_accuracy[t], key(b).per_type_accuracy[t]);
                x.total_cmp(&y).then(b.epoch.cmp(&a.epoch))
            })
            .map(|r| r.epoch)
    };
    let test_epochs: [usize; TYPES] =
        std::array::from_fn(|t| best(t, |r| &r.test).unwrap_or_default());
    let validation_epochs: [usize; TYPES] =
        std::array::from_fn(|t| best(t, |r| &r.validation).unwrap_or_default());
    let at = |epochs: &[usize; TYPES]| {
        Scores::from_confusions(std::array::from_fn(|t| {
            rows[epochs[t] - 1].test.per_type[t]
        }))
    };
    (!rows.is_empty()).then(|| PerTypeEpochs {
        at_best_test_epochs: at(&test_epochs),
        at_best_validation_epochs: at(&validation_epochs),
        best_test_epochs: test_epochs,
        best_validation_epochs: validation_epochs,
    })
}

/// One epoch's row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRow {
    /// 1 for the first.
    pub epoch: usize,
    /// The mean of eq. 3.3's loss over the epoch's batches.
    pub loss: f64,
    /// On the validation part.
    pub validation: Scores,
    /// On the test part.
    pub test: Scores,
    /// Seconds the epoch took (training and scoring).
    pub seconds: f64,
}

/// What a training run found.
#[derive(Debug, Clone, Serialize)]
pub struct Trained {
    /// The architecture.
    pub architecture: Architecture,
    /// The split.
    pub split: Split,
    /// Learnable parameters.
    pub parameters: usize,
    /// Candidates in the training, validation and test parts.
    pub sizes: [usize; 3],
    /// Candidates whose crop held too few points (left out).
    pub too_few_points: usize,
    /// The test accuracy of predicting each type's more common label everywhere: the bar a
    /// detector must clear to have learned anything from the clouds.
    pub majority_test_accuracy: f64,
    /// Every epoch.
    pub epochs: Vec<EpochRow>,
    /// The epoch with the best test accuracy (what the seed reports).
    pub best_test_epoch: usize,
    /// The epoch with the best validation accuracy (an honest choice).
    pub best_validation_epoch: usize,
    /// SEPARATE only: each type at its own best epoch.
    pub per_type_epochs: Option<PerTypeEpochs>,
    /// The detector at the best validation epoch (the one a clutter run uses).
    #[serde(skip)]
    pub chosen: TrainedDetector,
}

struct Encoded {
    plan: GroupingPlan,
    labels: [bool; TYPES],
}

/// Splits the dataset's candidates into (training, validation, test) by `config`.
fn split(dataset: &Dataset, config: &TrainConfig) -> [Vec<(usize, usize)>; 3] {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x5_9117);
    let all: Vec<(usize, usize)> = dataset
        .objects
        .iter()
        .enumerate()
        .flat_map(|(o, data)| (0..data.examples.len()).map(move |i| (o, i)))
        .collect();
    let (mut train, test): (Vec<_>, Vec<_>) = match config.split {
        Split::Random => {
            let mut shuffled = all;
            shuffled.shuffle(&mut rng);
            let cut = (config.test_share * shuffled.len() as f64).round() as usize;
            let test = shuffled.split_off(shuffled.len() - cut);
            (shuffled, test)
        }
        Split::Object => {
            let mut objects: Vec<usize> = (0..dataset.objects.len()).collect();
            objects.shuffle(&mut rng);
            let held = ((config.test_share * objects.len() as f64).round() as usize).max(1);
            let held: Vec<usize> = objects[..held].to_vec();
            all.into_iter().partition(|(o, _)| !held.contains(o))
        }
    };
    train.shuffle(&mut rng);
    let cut = (config.validation_share * train.len() as f64).round() as usize;
    let validation = train.split_off(train.len() - cut);
    [train, validation, test]
}

fn encode(
    dataset: &Dataset,
    part: &[(usize, usize)],
    config: &TrainConfig,
    too_few: &mut usize,
) -> Result<Vec<Encoded>, MmgpdError> {
    let mut out = Vec::with_capacity(part.len());
    for &(o, i) in part {
        let object = &dataset.objects[o];
        let e = &object.examples[i];
        let cloud = &object.pairs[usize::from(e.pair)].fused.points;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ ((o as u64) << 32) ^ i as u64);
        let crop = match crop_for_grasp(
            cloud,
            i as u32,
            &hand_frame(&e.point(), &e.rotation()),
            &config.crop,
            &mut rng,
        ) {
            Ok(crop) => crop,
            Err(_) => {
                *too_few += 1;
                continue;
            }
        };
        let plan = GroupingPlan::new(&crop, &config.branch.layers).map_err(|err| {
            MmgpdError::object(&object.object.name, format!("candidate {i}: {err}"))
        })?;
        out.push(Encoded {
            plan,
            labels: e.labels(),
        });
    }
    Ok(out)
}

/// The accuracy of predicting each type's more common label in `part` everywhere.
fn majority_accuracy(part: &[Encoded]) -> f64 {
    let n = part.len().max(1) as f64;
    (0..TYPES)
        .map(|t| {
            let positive = part.iter().filter(|e| e.labels[t]).count() as f64 / n;
            positive.max(1.0 - positive)
        })
        .sum::<f64>()
        / TYPES as f64
}

/// A detector's probabilities on a part, row by row beside the part's labels.
pub struct Predictions {
    /// Each candidate's five success probabilities.
    pub probabilities: Vec<[f32; TYPES]>,
    /// Its five labels.
    pub labels: Vec<[bool; TYPES]>,
}

fn predict(net: &Detector, part: &[Encoded], device: &Device) -> Predictions {
    let mut probabilities = Vec::with_capacity(part.len());
    for chunk in part.chunks(64) {
        let plans: Vec<&GroupingPlan> = chunk.iter().map(|e| &e.plan).collect();
        probabilities.extend(net.probabilities(&plans, device));
    }
    Predictions {
        probabilities,
        labels: part.iter().map(|e| e.labels).collect(),
    }
}

fn evaluate(net: &Detector, part: &[Encoded], device: &Device) -> Scores {
    let p = predict(net, part, device);
    score(&p.probabilities, &p.labels)
}

/// `detector`'s (uncalibrated) probabilities on the validation part of the run `config`
/// describes (its split, shares and seed; the crops drawn as that run drew them), for fitting
/// a calibration on data the detector did not train on and the tables do not test on.
pub fn validation_predictions(
    detector: &TrainedDetector,
    dataset: &Dataset,
    config: &TrainConfig,
) -> Result<Predictions, MmgpdError> {
    let config = TrainConfig {
        branch: detector.branch.clone(),
        crop: detector.crop,
        ..config.clone()
    };
    let [_, validation, _] = split(dataset, &config);
    let mut too_few = 0;
    let encoded = encode(dataset, &validation, &config, &mut too_few)?;
    Ok(predict(&detector.net, &encoded, &Device::flex()))
}

/// A trained detector scored on every candidate of a dataset it did not train on (e.g.
/// held-out shapes), beside the majority baseline, with each type's mean predicted
/// probability set against its share of positive labels (how far it is calibrated).
#[derive(Debug, Clone, Serialize)]
pub struct DetectorCheck {
    /// Candidates scored (those whose crop held enough points).
    pub candidates: usize,
    /// The scores at threshold 0.5.
    pub scores: Scores,
    /// The accuracy of predicting each type's more common label everywhere.
    pub majority_accuracy: f64,
    /// Each type's mean predicted success probability, in the seed's order.
    pub mean_probability: [f64; TYPES],
    /// Each type's share of positive labels.
    pub positive_rate: [f64; TYPES],
}

/// Scores `detector` on every candidate of `dataset`, its crops drawn from `seed`.
pub fn check_detector(
    detector: &TrainedDetector,
    dataset: &Dataset,
    seed: u64,
) -> Result<DetectorCheck, MmgpdError> {
    let config = TrainConfig {
        branch: detector.branch.clone(),
        crop: detector.crop,
        seed,
        ..TrainConfig::default()
    };
    let all: Vec<(usize, usize)> = dataset
        .objects
        .iter()
        .enumerate()
        .flat_map(|(o, object)| (0..object.examples.len()).map(move |i| (o, i)))
        .collect();
    let mut too_few = 0;
    let encoded = encode(dataset, &all, &config, &mut too_few)?;
    let Predictions {
        probabilities,
        labels,
    } = predict(&detector.net, &encoded, &Device::flex());
    let n = encoded.len().max(1) as f64;
    Ok(DetectorCheck {
        candidates: encoded.len(),
        scores: score(&probabilities, &labels),
        majority_accuracy: majority_accuracy(&encoded),
        mean_probability: std::array::from_fn(|t| {
            probabilities.iter().map(|p| f64::from(p[t])).sum::<f64>() / n
        }),
        positive_rate: std::array::from_fn(|t| labels.iter().filter(|l| l[t]).count() as f64 / n),
    })
}

/// Trains a fresh detector on `dataset` by `config`, calling `progress` after each epoch with
/// every epoch so far.
pub fn train(
    dataset: &Dataset,
    config: &TrainConfig,
    progress: &dyn Fn(&[EpochRow]),
) -> Result<Trained, MmgpdError> {
    train_resumable(dataset, config, None, progress)
}

/// The layout of a training checkpoint; a change refuses older files.
const CHECKPOINT_FORMAT: u32 = 1;

/// What a training checkpoint holds after an epoch: the epochs so far, the network, Adam's
/// state and the validation's choice so far. The epoch order is drawn from the seed and the
/// epoch alone, so nothing else is needed for the continuation to equal the uninterrupted run.
#[derive(Serialize, Deserialize)]
struct TrainState {
    rows: Vec<EpochRow>,
    net: Vec<u8>,
    optimizer: Vec<u8>,
    chosen: Vec<u8>,
}

/// The checkpoint's key: the config but its epoch count (a run may be extended), and the
/// dataset's size per object.
fn checkpoint_key(dataset: &Dataset, config: &TrainConfig) -> String {
    let shaping = serde_json::to_vec(&(
        TrainConfig {
            epochs: 0,
            ..config.clone()
        },
        dataset
            .objects
            .iter()
            .map(|o| (o.object.name.as_str(), o.examples.len()))
            .collect::<Vec<_>>(),
    ))
    .expect("configs serialise");
    garla_grasps::CacheKey::of(&shaping).to_string()
}

fn net_bytes(net: &Detector, path: &std::path::Path) -> Result<Vec<u8>, MmgpdError> {
    net.record_bytes().map_err(|problem| MmgpdError::File {
        path: path.to_path_buf(),
        problem,
    })
}

fn load_net(net: Detector, bytes: &[u8], path: &std::path::Path) -> Result<Detector, MmgpdError> {
    net.with_record_bytes(bytes)
        .map_err(|problem| MmgpdError::File {
            path: path.to_path_buf(),
            problem: format!("{problem}; delete it to start again"),
        })
}

/// [`train`], writing `checkpoint` (if given) after every epoch and, where it already holds
/// epochs of this config and dataset, going on from the last of them: a killed run resumes
/// and ends as the uninterrupted one would. A checkpoint of another config is an error.
pub fn train_resumable(
    dataset: &Dataset,
    config: &TrainConfig,
    checkpoint: Option<&std::path::Path>,
    progress: &dyn Fn(&[EpochRow]),
) -> Result<Trained, MmgpdError> {
    config.validate()?;
    let parts = split(dataset, config);
    let mut too_few = 0;
    let [train, validation, test] =
        [0, 1, 2].map(|k| encode(dataset, &parts[k], config, &mut too_few));
    let (train, validation, test) = (train?, validation?, test?);
    if train.is_empty() || test.is_empty() {
        return Err(MmgpdError::config(
            "train",
            format!(
                "needs candidates on both sides: {} training, {} test; build more of the dataset",
                train.len(),
                test.len()
            ),
        ));
    }
    let device = Device::flex();
    let autodiff = device.clone().autodiff();
    let mut net = Detector::new(config.architecture, &config.branch, &autodiff)?;
    let parameters = net.num_params();
    let mut optimizer = AdamConfig::new().with_epsilon(1e-8).init();
    let mut rows: Vec<EpochRow> = Vec::with_capacity(config.epochs);
    let mut chosen = None;
    let key = checkpoint.map(|_| checkpoint_key(dataset, config));
    if let (Some(path), Some(key)) = (checkpoint, &key)
        && let Some(state) = read_cache::<TrainState>(path, CHECKPOINT_FORMAT, key, "the training")?
    {
        if state.rows.len() > config.epochs {
            return Err(MmgpdError::File {
                path: path.to_path_buf(),
                problem: format!(
                    "holds {} epochs, more than the {} asked for: ask for at least as many, or \
                     delete it to start again",
                    state.rows.len(),
                    config.epochs
                ),
            });
        }
        net = load_net(net, &state.net, path)?;
        let fresh = Detector::new(config.architecture, &config.branch, &device)?;
        chosen = Some(load_net(fresh, &state.chosen, path)?);
        optimizer = optimizer
            .from_bytes(Bytes::from_bytes_vec(state.optimizer))
            .map_err(|e| MmgpdError::File {
                path: path.to_path_buf(),
                problem: format!("has an unreadable optimizer state ({e}); delete it"),
            })?;
        rows = state.rows;
    }
    for epoch in rows.len() + 1..=config.epochs {
        let started = Instant::now();
        // Each epoch's order from the seed and the epoch alone (a resumed run draws the same).
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ ((epoch as u64) << 40));
        let mut order: Vec<usize> = (0..train.len()).collect();
        order.shuffle(&mut rng);
        let mut total = 0.0f64;
        for chunk in order.chunks(config.batch_size) {
            let plans: Vec<&GroupingPlan> = chunk.iter().map(|&i| &train[i].plan).collect();
            let labels: Vec<[bool; TYPES]> = chunk.iter().map(|&i| train[i].labels).collect();
            let loss = summed_cross_entropy(net.forward(&plans, &autodiff), &labels);
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optimizer.step(config.lr, net, grads);
            total += f64::from(to_vec(loss)[0]);
        }
        let loss = total / order.len().div_ceil(config.batch_size) as f64;
        if !loss.is_finite() {
            return Err(MmgpdError::config(
                "train.lr",
                format!("training diverged at epoch {epoch} (loss {loss}); lower it"),
            ));
        }
        let valid = net.valid();
        let row = EpochRow {
            epoch,
            loss,
            validation: evaluate(&valid, &validation, &device),
            test: evaluate(&valid, &test, &device),
            seconds: started.elapsed().as_secs_f64(),
        };
        let best_so_far = rows
            .iter()
            .all(|r| r.validation.accuracy < row.validation.accuracy);
        if best_so_far {
            chosen = Some(valid);
        }
        rows.push(row);
        progress(&rows);
        if let (Some(path), Some(key)) = (checkpoint, &key) {
            let state = TrainState {
                rows: rows.clone(),
                net: net_bytes(&net, path)?,
                optimizer: optimizer
                    .into_bytes()
                    .map_err(|e| MmgpdError::File {
                        path: path.to_path_buf(),
                        problem: format!("cannot encode the optimizer state: {e}"),
                    })?
                    .to_vec(),
                chosen: net_bytes(chosen.as_ref().expect("chosen at the first epoch"), path)?,
            };
            write_cache(path, CHECKPOINT_FORMAT, key, &state)?;
        }
    }
    let best = |key: fn(&EpochRow) -> f64| {
        rows.iter()
            .max_by(|a, b| key(a).total_cmp(&key(b)).then(b.epoch.cmp(&a.epoch)))
            .map_or(1, |r| r.epoch)
    };
    Ok(Trained {
        architecture: config.architecture,
        split: config.split,
        parameters,
        sizes: [train.len(), validation.len(), test.len()],
        too_few_points: too_few,
        majority_test_accuracy: majority_accuracy(&test),
        best_test_epoch: best(|r| r.test.accuracy),
        best_validation_epoch: best(|r| r.validation.accuracy),
        per_type_epochs: match config.architecture {
            Architecture::Separate => per_type_epochs(&rows),
            Architecture::Combined => None,
        },
        chosen: TrainedDetector {
            net: chosen.expect("at least one epoch"),
            branch: config.branch.clone(),
            crop: config.crop,
            calibration: None,
        },
        epochs: rows,
    })
}

#[cfg(test)]
#[path = "train_tests.rs"]
mod tests;
