//! The task-oriented grasp classifier (TOGC, seed §5.3.3): a grasp pose (position + canonical
//! quaternion, 7 values) → three fully connected layers → 2 logits (fail, success), trained with
//! Adam on a weighted cross-entropy (eq. 5.11). Optionally (seed §6.2, off by default as in
//! chapter 5) an eighth input: the frozen ATOG stability branch's probability that the grasp
//! holds ([`TogcConfig::stability_branch`]).
//!
//! Weighted loss: [`weighted_cross_entropy`], `L = (1/N) Σ_i w_i · CE_i` over a minibatch of
//! `N` (eq. 5.11 scaled by the constant `1/N`).

use std::collections::BTreeMap;
use std::path::PathBuf;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::Device;
use burn::tensor::activation::softmax;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::LearnerError;
use garla_nets::{Mlp3, matrix, to_vec, weighted_cross_entropy};
use garla_types::POSE_DIM;

/// A grasp pose in the object frame with a canonical quaternion: normalised, and negated if
/// `w < 0` (`q` and `−q` are the same rotation; ties at `w = 0` take the first non-zero
/// component positive).
pub fn canonical_pose(position: [f32; 3], quaternion_wxyz: [f32; 4]) -> [f32; POSE_DIM] {
    let norm = quaternion_wxyz.iter().map(|v| v * v).sum::<f32>().sqrt();
    let mut q = quaternion_wxyz.map(|v| v / norm.max(f32::MIN_POSITIVE));
    let first = q.iter().copied().find(|v| *v != 0.0).unwrap_or(1.0);
    if first < 0.0 {
        q = q.map(|v| -v);
    }
    let ([px, py, pz], [w, x, y, z]) = (position, q);
    [px, py, pz, w, x, y, z]
}

/// What the TOGC reads of one grasp: its canonical pose and, for a classifier configured with
/// the stability prior ([`TogcConfig::stability_branch`]), the frozen branch's probability in
/// [0, 1] that the grasp holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TogcInput {
    /// Canonical pose (see [`canonical_pose`]).
    pub pose: [f32; POSE_DIM],
    /// The stability prior; `None` for a pose-only classifier.
    pub stability: Option<f32>,
}

impl From<[f32; POSE_DIM]> for TogcInput {
    /// A pose-only input.
    fn from(pose: [f32; POSE_DIM]) -> Self {
        Self {
            pose,
            stability: None,
        }
    }
}

/// Which trainings `min_per_class` gates. The seed says both: §5.4 "*Once* the training set
/// contains at least 10 positive and 10 negative examples, the classifier is trained for 10
/// epochs after each episode", §5.3.3 "if this training set contains at least 10 positive and
/// 10 negative examples, the system retrains". SPEC §1.6 takes §5.4's reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TrainingGate {
    /// Only the first training waits for `min_per_class` of each class; from then on the TOGC
    /// trains after every episode whatever the counts (§5.4, SPEC §1.6). Overwritten labels may
    /// leave one class small or empty: the weighted cross-entropy stays well defined (each
    /// example's term is `−log p(its label)`, finite for any class mix), and the classifier
    /// then learns that every stored grasp has the one label it holds.
    #[default]
    FirstTraining,
    /// Every training needs `min_per_class` of each class (§5.3.3's reading, garla's rule
    /// before 2026-12-16): while overwrites keep one class below it, the last weights stay.
    EveryTraining,
}

/// TOGC hyper-parameters (TOML table `[togc]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TogcConfig {
    /// Widths of the two hidden layers (the third layer outputs the 2 logits).
    pub hidden: [usize; 2],
    /// Adam learning rate.
    pub lr: f64,
    /// Minibatch size of an epoch's pass over the dataset.
    pub batch_size: usize,
    /// Epochs of retraining after each episode (seed: 10).
    pub epochs: usize,
    /// Positives and negatives each needed before training (seed: 10).
    pub min_per_class: usize,
    /// Which trainings `min_per_class` gates: the first only (default) or every one.
    pub gate: TrainingGate,
    /// Seed of the initial weights and of the minibatch shuffling.
    pub seed: u64,
    /// The seed's §6.2 extension, off (`None`) by default as in its chapter 5: a pre-trained
    /// ATOG stability branch (`garla atog pretrain`'s checkpoint; a relative path is taken from
    /// the working directory) whose probability that each candidate holds becomes an eighth
    /// input. The runtime scores every candidate with it once, when it builds the candidate
    /// table; the classifier only needs to know that the input is there.
    pub stability_branch: Option<PathBuf>,
    /// What the eighth input carries: each candidate's prior (default) or their mean.
    pub stability_input: StabilityInput,
}

impl Default for TogcConfig {
    fn default() -> Self {
        Self {
            hidden: [64, 64],
            lr: 1e-3,
            batch_size: 32,
            epochs: 10,
            min_per_class: 10,
            gate: TrainingGate::FirstTraining,
            seed: 0,
            stability_branch: None,
            stability_input: StabilityInput::PerGrasp,
        }
    }
}

impl TogcConfig {
    /// Checks value ranges; the error names the offending key.
    pub fn validate(&self) -> Result<(), LearnerError> {
        let bad = |key, problem: String| Err(LearnerError::InvalidConfig { key, problem });
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("togc.lr", format!("is {}; it must be > 0", self.lr));
        }
        if self.batch_size == 0 {
            return bad("togc.batch_size", "is 0; it must be ≥ 1".into());
        }
        if self.hidden.contains(&0) {
            return bad("togc.hidden", "has a 0 width; use e.g. [64, 64]".into());
        }
        if let Some(w) = self.hidden.iter().find(|&&w| w > crate::MAX_LAYER_WIDTH) {
            return bad(
                "togc.hidden",
                format!(
                    "has a width of {w}, above the {} that every receiver of the \
                     classifier accepts",
                    crate::MAX_LAYER_WIDTH
                ),
            );
        }
        if self
            .stability_branch
            .as_ref()
            .is_some_and(|p| p.as_os_str().is_empty())
        {
            return bad(
                "togc.stability_branch",
                "is empty: name a branch checkpoint (`garla atog pretrain --out FILE`) or \
                 leave the key out"
                    .into(),
            );
        }
        if self.stability_input == StabilityInput::Mean && self.stability_branch.is_none() {
            return bad(
                "togc.stability_input",
                "is \"mean\", the mean of a branch's prior, and `togc.stability_branch` is \
                 not set: name the branch or leave the key out"
                    .into(),
            );
        }
        Ok(())
    }

    /// Values per grasp the network reads: the pose, and the stability prior when configured.
    pub fn input_dim(&self) -> usize {
        POSE_DIM + usize::from(self.stability_branch.is_some())
    }
}

/// What the classifier's eighth input carries when it reads the stability prior.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StabilityInput {
    /// Each candidate's own probability from the branch (the seed's §6.2).
    #[default]
    PerGrasp,
    /// The branch's mean probability over the task's candidates, the same for every one: a
    /// control with the prior's scale and none of its content, to tell the cost of an eighth
    /// input that says nothing from the effect of what the prior says.
    Mean,
}

/// One grasp of the training set: its latest label and post-grasp RL state `s_g`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspExample {
    /// Canonical pose (see [`canonical_pose`]).
    pub pose: [f32; POSE_DIM],
    /// The stability prior, for a classifier configured with one.
    #[serde(default)]
    pub stability: Option<f32>,
    /// The policy input right after the grasp, before the RL policy acts (`s_g`).
    pub state: Vec<f32>,
    /// Latest label: the task succeeded from this grasp.
    pub label: bool,
}

/// The classifier with its dataset keyed by grasp id.
pub struct Togc {
    pub(crate) config: TogcConfig,
    pub(crate) device: Device,
    pub(crate) net: Mlp3,
    pub(crate) optimizer: ModuleOptimizer,
    pub(crate) dataset: BTreeMap<u64, GraspExample>,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) times_trained: u64,
}

impl std::fmt::Debug for Togc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Togc")
            .field("config", &self.config)
            .field("examples", &self.dataset.len())
            .field("times_trained", &self.times_trained)
            .finish_non_exhaustive()
    }
}

impl Togc {
    /// An untrained classifier with an empty dataset, training with autodiff on `device`.
    pub fn new(config: TogcConfig, device: &Device) -> Result<Self, LearnerError> {
        config.validate()?;
        let device = device.clone().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let net = Mlp3::new(config.input_dim(), config.hidden, 2, &mut rng, &device);
        Ok(Self {
            optimizer: AdamConfig::new().with_epsilon(1e-8).init(),
            config,
            device,
            net,
            dataset: BTreeMap::new(),
            rng,
            times_trained: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TogcConfig {
        &self.config
    }

    /// Stores the outcome of an episode begun from grasp `grasp_id`; a repeated grasp
    /// overwrites its old label and state. An input that lacks the configured stability prior,
    /// carries one the classifier is not configured for, or holds a value that is not finite
    /// (or a prior outside [0, 1]) is refused, naming the grasp.
    pub fn record(
        &mut self,
        grasp_id: u64,
        input: impl Into<TogcInput>,
        state: Vec<f32>,
        label: bool,
    ) -> Result<(), LearnerError> {
        let input = input.into();
        self.check_input(&input, &format!("grasp {grasp_id}"))?;
        self.dataset.insert(
            grasp_id,
            GraspExample {
                pose: input.pose,
                stability: input.stability,
                state,
                label,
            },
        );
        Ok(())
    }

    /// Refuses an input that does not fit the configured classifier (see [`Togc::record`]);
    /// `which` names it in the error.
    pub fn check_input(&self, input: &TogcInput, which: &str) -> Result<(), LearnerError> {
        let bad = |problem: String| {
            Err(LearnerError::ClassifierInput {
                which: which.to_string(),
                problem,
            })
        };
        if let Some(v) = input.pose.iter().find(|v| !v.is_finite()) {
            return bad(format!("its pose holds {v}"));
        }
        match (input.stability, &self.config.stability_branch) {
            (None, Some(branch)) => bad(format!(
                "has no stability prior, and the classifier reads one (`togc.stability_branch` \
                 = {}): build the candidate table with that branch",
                branch.display()
            )),
            (Some(_), None) => bad(
                "carries a stability prior, and the classifier is configured without one \
                 (`togc.stability_branch` is not set)"
                    .into(),
            ),
            (Some(p), Some(_)) if !(0.0..=1.0).contains(&p) => bad(format!(
                "has stability prior {p}; a probability in [0, 1] is needed"
            )),
            _ => Ok(()),
        }
    }

    /// The network's input rows for `examples`, flattened.
    fn features<'a>(
        &self,
        examples: impl Iterator<Item = (&'a [f32; POSE_DIM], Option<f32>)>,
    ) -> Vec<f32> {
        let with_stability = self.config.stability_branch.is_some();
        let mut out = Vec::new();
        for (pose, stability) in examples {
            out.extend_from_slice(pose);
            if with_stability {
                // CRUCIAL: `check_input` guaranteed a prior here for every stored or scored
                // input, so the 0.0 never stands in for a missing value.
                out.push(stability.unwrap_or(0.0));
            }
        }
        out
    }

    /// The training set in grasp-id order.
    pub fn dataset(&self) -> &BTreeMap<u64, GraspExample> {
        &self.dataset
    }

    /// `(positives, negatives)` held.
    pub fn class_counts(&self) -> (usize, usize) {
        let pos = self.dataset.values().filter(|e| e.label).count();
        (pos, self.dataset.len() - pos)
    }

    /// Whether the dataset holds at least `min_per_class` positives and negatives.
    pub fn meets_min_per_class(&self) -> bool {
        let (p, n) = self.class_counts();
        p >= self.config.min_per_class && n >= self.config.min_per_class
    }

    /// Whether a training may run now under the configured [`TrainingGate`]: after the first
    /// training, with [`TrainingGate::FirstTraining`], whenever the dataset is not empty;
    /// otherwise when it [meets `min_per_class`](Self::meets_min_per_class).
    pub fn ready(&self) -> bool {
        match self.config.gate {
            TrainingGate::FirstTraining if self.trained_once() => !self.dataset.is_empty(),
            _ => self.meets_min_per_class(),
        }
    }

    /// Whether it has been trained at least once (the selector then follows its predictions).
    pub fn trained_once(&self) -> bool {
        self.times_trained > 0
    }

    /// Post-grasp states `s_g` and labels `l_g` in grasp-id order (WeightGrasp's input).
    pub fn states_and_labels(&self) -> (Vec<Vec<f32>>, Vec<bool>) {
        self.dataset
            .values()
            .map(|e| (e.state.clone(), e.label))
            .unzip()
    }

    /// Trains `epochs` passes over the dataset with per-grasp `weights` in grasp-id order
    /// (all 1 for the unweighted ablation); returns the last epoch's mean loss.
    pub fn train_epochs(&mut self, epochs: usize, weights: &[f32]) -> Result<f32, LearnerError> {
        if !self.ready() {
            let (positives, negatives) = self.class_counts();
            return Err(LearnerError::NotReady {
                positives,
                negatives,
                min: self.config.min_per_class,
            });
        }
        if weights.len() != self.dataset.len() {
            return Err(LearnerError::Dimension {
                what: "weights (count)",
                expected: self.dataset.len(),
                got: weights.len(),
                hint: "pass one weight per dataset grasp, in grasp-id order",
            });
        }
        let examples: Vec<&GraspExample> = self.dataset.values().collect();
        let mut order: Vec<usize> = (0..examples.len()).collect();
        let mut last = f32::NAN;
        for _ in 0..epochs {
            order.shuffle(&mut self.rng);
            let mut losses = Vec::new();
            for chunk in order.chunks(self.config.batch_size) {
                let rows = self.features(
                    chunk
                        .iter()
                        .map(|&i| (&examples[i].pose, examples[i].stability)),
                );
                let labels: Vec<bool> = chunk.iter().map(|&i| examples[i].label).collect();
                let w: Vec<f32> = chunk.iter().map(|&i| weights[i]).collect();
                let x = matrix(rows, chunk.len(), self.config.input_dim(), &self.device);
                let loss = weighted_cross_entropy(self.net.forward(x), &labels, &w);
                let grads = GradientsParams::from_grads(loss.backward(), &self.net);
                self.net = self.optimizer.step(self.config.lr, self.net.clone(), grads);
                losses.push(loss.inner());
            }
            let total: f32 = losses.into_iter().map(|l| to_vec(l)[0]).sum();
            last = total / order.len().div_ceil(self.config.batch_size) as f32;
        }
        self.times_trained += 1;
        Ok(last)
    }

    /// The network's weights as bytes (for broadcasting the TOGC to rollout actors).
    pub fn weights_bytes(&self) -> Result<Vec<u8>, LearnerError> {
        crate::policy::record_bytes(self.net.clone())
    }

    /// Replaces the network's weights with bytes from [`Togc::weights_bytes`] and marks it as
    /// trained (a rollout actor's copy then selects by its predictions).
    pub fn load_weights(&mut self, bytes: &[u8]) -> Result<(), LearnerError> {
        let net = crate::policy::load_bytes(self.net.clone(), bytes).map_err(|e| match e {
            LearnerError::Record(problem) => LearnerError::Record(format!(
                "{problem}; this classifier reads {} inputs per grasp (the pose{}) through \
                 hidden layers {:?}: the sender's `togc.hidden` or `togc.stability_branch` \
                 differs",
                self.config.input_dim(),
                if self.config.stability_branch.is_some() {
                    " and the stability prior"
                } else {
                    ""
                },
                self.config.hidden,
            )),
            other => other,
        })?;
        // Checked before it replaces the classifier in use: a peer's NaN weights would make
        // every prediction NaN and the selector's choice arbitrary.
        if !crate::policy::all_finite(&net) {
            return Err(LearnerError::Record(
                "a classifier parameter is NaN or infinite (the sender's training diverged)".into(),
            ));
        }
        self.net = net;
        self.times_trained = self.times_trained.max(1);
        Ok(())
    }

    /// Predicted task-success probability (softmax of the success logit) for each input; an
    /// input that does not fit the classifier is refused as in [`Togc::record`], named by its
    /// index.
    pub fn predict_success(&self, inputs: &[TogcInput]) -> Result<Vec<f32>, LearnerError> {
        if inputs.is_empty() {
            return Ok(Vec::new());
        }
        for (k, input) in inputs.iter().enumerate() {
            self.check_input(input, &format!("input {k}"))?;
        }
        let net = self.net.valid();
        let flat = self.features(inputs.iter().map(|i| (&i.pose, i.stability)));
        let device = self.device.clone().inner();
        let x = matrix(flat, inputs.len(), self.config.input_dim(), &device);
        let p = to_vec(softmax(net.forward(x), 1));
        Ok(p.chunks(2).map(|c| c[1]).collect())
    }
}

#[cfg(test)]
#[path = "togc_tests.rs"]
mod tests;
