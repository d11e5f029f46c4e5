//! The seed's §4.4.2 procedure and §4.5 comparison: per seed, 20 % of a domain's labelled
//! candidates are held out as the test set; the rest is a pool from which examples are drawn at
//! random one at a time, up to 50; after each addition every method is trained again (20
//! epochs from its previous weights, a fresh Adam) and scored on the test set: PoMS (m = 3,
//! ε = 1 cm, top grasps at least 4ε apart, 3ε on the mug), accuracy and precision.
//!
//! The methods (§4.4.3): **ATOG**, the frozen branch's stability probability with the pose
//! into the tail; **Pose-Net**, the tail on the pose alone; **PointConv**, the pre-trained
//! branch fine-tuned on the task labels (lr 1e-3, batch 16, the training set repeated to
//! fill the last batch). Every method of a seed sees the same split and the same draws, so
//! they compare paired by seed. §4.6.1's **ATOG Retrained** is ATOG with a second frozen
//! branch, pre-trained on another stability dataset (capsules, or capsules and cylinders).

use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::Device;
use garla_envs::TaskKind;
use garla_nets::scores::{PomsConfig, score};
use garla_nets::{to_vec, weighted_cross_entropy};
use garla_support::parallel::{threads_or_cores, try_map};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::pointconv::{GroupingPlan, LayerShape};
use crate::{AtogError, BranchConfig, DomainData, StabilityNet, Tail, TailConfig, TailExample};

/// A method of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The frozen branch's stability probability and the pose into the tail.
    Atog,
    /// The tail on the pose alone.
    PoseNet,
    /// The pre-trained branch fine-tuned on the task.
    PointConv,
    /// ATOG with another frozen branch (§4.6.1: one pre-trained on capsules, or on capsules
    /// and cylinders); run when the comparison is given that branch.
    AtogRetrained,
}

impl Method {
    /// The §4.5 methods, in the seed's order.
    pub const ALL: [Method; 3] = [Method::Atog, Method::PoseNet, Method::PointConv];

    /// The name in tables and legends.
    pub fn label(self) -> &'static str {
        match self {
            Method::Atog => "ATOG",
            Method::PoseNet => "Pose-Net",
            Method::PointConv => "PointConv",
            Method::AtogRetrained => "ATOG Retrained",
        }
    }
}

/// The PointConv baseline's fine-tuning (§4.4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FinetuneConfig {
    /// Adam's learning rate (the seed: 1e-3).
    pub lr: f64,
    /// Minibatch size (the seed: 16); the training set is repeated to fill the last batch.
    pub batch_size: usize,
    /// Epochs per retraining (the seed: 20).
    pub epochs: usize,
}

impl Default for FinetuneConfig {
    fn default() -> Self {
        FinetuneConfig {
            lr: 1e-3,
            batch_size: 16,
            epochs: 20,
        }
    }
}

/// The comparison's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompareConfig {
    /// The domains compared.
    pub domains: Vec<TaskKind>,
    /// The methods compared.
    pub methods: Vec<Method>,
    /// One run of every method per seed (the split, the draws, the tails' initial weights).
    pub seeds: Vec<u64>,
    /// Training examples drawn, one at a time (the seed: 50).
    pub max_examples: usize,
    /// Fraction of a domain's candidates held out as the test set (the seed: 0.2).
    pub test_fraction: f64,
    /// ATOG's and Pose-Net's tail and its training (the seed: lr 1e-3, batch 32, 20 epochs).
    pub tail: TailConfig,
    /// The PointConv baseline's fine-tuning.
    pub finetune: FinetuneConfig,
    /// PoMS's top grasps (the seed: 3).
    pub poms_m: usize,
    /// PoMS's radius ε, metres (the seed: 0.01).
    pub poms_epsilon: f64,
    /// Least distance between top grasps, in ε (the seed: 4; 3 on the mug).
    pub poms_spacing: f64,
    /// The same on the mug, "when the feasible grasping region is closer together".
    pub poms_spacing_mug: f64,
    /// Threads running (domain, seed) jobs side by side (0: one per core); also the domains'
    /// labelling threads.
    pub workers: usize,
    /// Folder of the domains' label caches, relative to the working directory.
    pub cache_dir: String,
    /// The seed's §4.6.2: a door trial whose hand slipped further than this along the handle
    /// (metres; the seed: 0.1) is a failure though the door opened. Unset: §4.4's labels.
    pub door_slip_limit: Option<f64>,
}

impl Default for CompareConfig {
    fn default() -> Self {
        CompareConfig {
            domains: vec![
                TaskKind::Door,
                TaskKind::Switch,
                TaskKind::Mug,
                TaskKind::Pitcher,
            ],
            methods: Method::ALL.to_vec(),
            seeds: (0..5).collect(),
            max_examples: 50,
            test_fraction: 0.2,
            tail: TailConfig::default(),
            finetune: FinetuneConfig::default(),
            poms_m: 3,
            poms_epsilon: 0.01,
            poms_spacing: 4.0,
            poms_spacing_mug: 3.0,
            workers: 0,
            cache_dir: ".garla-cache/atog".to_string(),
            door_slip_limit: None,
        }
    }
}

impl CompareConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), AtogError> {
        if self.domains.is_empty() || self.domains.contains(&TaskKind::Cylinder) {
            return Err(AtogError::config(
                "compare.domains",
                "one or more of \"door\", \"switch\", \"mug\", \"pitcher\"",
            ));
        }
        if self.methods.is_empty() || self.seeds.is_empty() || self.max_examples == 0 {
            return Err(AtogError::config(
                "compare.methods",
                "at least one method, one seed and one example",
            ));
        }
        if !(self.test_fraction > 0.0 && self.test_fraction < 1.0) {
            return Err(AtogError::config(
                "compare.test_fraction",
                "between 0 and 1",
            ));
        }
        self.tail.validate()?;
        let f = &self.finetune;
        if !(f.lr.is_finite() && f.lr > 0.0) || f.batch_size == 0 || f.epochs == 0 {
            return Err(AtogError::config(
                "compare.finetune",
                "lr > 0, batch_size and epochs at least 1",
            ));
        }
        if self.poms_m == 0
            || !(self.poms_epsilon > 0.0
                && self.poms_spacing >= 0.0
                && self.poms_spacing_mug >= 0.0)
        {
            return Err(AtogError::config(
                "compare.poms_m",
                "m at least 1, epsilon > 0, spacings ≥ 0",
            ));
        }
        if self.cache_dir.is_empty() {
            return Err(AtogError::config("compare.cache_dir", "name a folder"));
        }
        if self
            .door_slip_limit
            .is_some_and(|l| !(l.is_finite() && l > 0.0))
        {
            return Err(AtogError::config(
                "compare.door_slip_limit",
                "a distance > 0 in metres (the seed's §4.6.2: 0.1), or leave the key out",
            ));
        }
        Ok(())
    }

    /// PoMS's settings on `task`.
    pub fn poms(&self, task: TaskKind) -> PomsConfig {
        let spacing = match task {
            TaskKind::Mug => self.poms_spacing_mug,
            _ => self.poms_spacing,
        };
        PomsConfig {
            m: self.poms_m,
            epsilon: self.poms_epsilon,
            spacing: spacing * self.poms_epsilon,
        }
    }
}

/// A domain ready for the comparison: its examples' grouping plans and the frozen branch's
/// stability probability of each, computed once.
#[derive(Debug)]
pub struct PreparedDomain {
    /// The labelled candidates.
    pub data: DomainData,
    /// Per example, the plan of its crop.
    pub plans: Vec<GroupingPlan>,
    /// The layers the plans are for (the first branch's).
    pub layers: Vec<LayerShape>,
    /// Per example, the frozen branch's success probability.
    pub stability: Vec<f32>,
    /// Per example, the second frozen branch's success probability (ATOG Retrained's input),
    /// when one was given ([`PreparedDomain::with_retrained`]).
    pub retrained: Option<Vec<f32>>,
}

impl PreparedDomain {
    /// Plans every crop for `branch` and scores it with the frozen `net`.
    pub fn new(
        data: DomainData,
        net: &StabilityNet,
        branch: &BranchConfig,
    ) -> Result<Self, AtogError> {
        if data.examples.len() < 2 {
            return Err(AtogError::Invalid(format!(
                "domain {}: {} labelled candidates; the comparison needs a training pool and a \
                 test set",
                data.task.name(),
                data.examples.len()
            )));
        }
        let plans = plans_for(&data, branch)?;
        let stability = probabilities(net, &plans.iter().collect::<Vec<_>>());
        Ok(PreparedDomain {
            data,
            plans,
            layers: branch.layers.clone(),
            stability,
            retrained: None,
        })
    }

    /// Scores every crop with a second frozen branch, ATOG Retrained's (its own grouping
    /// plans when its layers differ from the first's).
    pub fn with_retrained(
        mut self,
        net: &StabilityNet,
        branch: &BranchConfig,
    ) -> Result<Self, AtogError> {
        let own;
        let plans = if branch.layers == self.layers {
            &self.plans
        } else {
            own = plans_for(&self.data, branch)?;
            &own
        };
        self.retrained = Some(probabilities(net, &plans.iter().collect::<Vec<_>>()));
        Ok(self)
    }
}

/// The grouping plan of every example's crop for `branch`'s layers; a crop that cannot be
/// planned is an error naming its candidate.
fn plans_for(data: &DomainData, branch: &BranchConfig) -> Result<Vec<GroupingPlan>, AtogError> {
    data.examples
        .iter()
        .map(|e| {
            GroupingPlan::new(&e.crop, &branch.layers).map_err(|err| {
                AtogError::Invalid(format!(
                    "domain {} candidate {}: {err}",
                    data.task.name(),
                    e.candidate
                ))
            })
        })
        .collect()
}

fn probabilities(net: &StabilityNet, plans: &[&GroupingPlan]) -> Vec<f32> {
    net.success_probabilities(plans, &Device::flex())
}

/// One method's scores on the test set after `examples` training examples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// The domain.
    pub task: TaskKind,
    /// The method.
    pub method: Method,
    /// The seed.
    pub seed: u64,
    /// Training examples so far.
    pub examples: usize,
    /// Of them, positive.
    pub positives: usize,
    /// PoMS on the test set.
    pub poms: f64,
    /// Test-set accuracy.
    pub accuracy: f64,
    /// Test-set precision; `None` when no test grasp is predicted positive.
    pub precision: Option<f64>,
}

/// The test set and the draw order of one seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// Indices of the held-out examples.
    pub test: Vec<usize>,
    /// The pool's indices in the order they are drawn.
    pub draws: Vec<usize>,
}

/// Seed `seed`'s split of `n` examples: a shuffle; the first `test_fraction` of it (at least
/// one) is the test set, the rest the draw order.
pub fn split(n: usize, test_fraction: f64, seed: u64) -> Split {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let test = ((n as f64 * test_fraction).round() as usize).clamp(1, n.saturating_sub(1));
    let draws = order.split_off(test);
    Split { test: order, draws }
}

/// The object-frame positions and 0/1 task outcomes of the examples `indices`.
pub fn positions_and_truth(
    examples: &[crate::DomainExample],
    indices: &[usize],
) -> (Vec<[f32; 3]>, Vec<f64>) {
    indices
        .iter()
        .map(|&i| {
            let p = examples[i].pose;
            ([p[0], p[1], p[2]], f64::from(u8::from(examples[i].success)))
        })
        .unzip()
}

/// What one (domain, seed) job produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedRun {
    /// Every method's curve, method by method.
    pub points: Vec<CurvePoint>,
    /// Seconds each method took (training and scoring), in the config's order.
    pub seconds: Vec<(Method, f64)>,
}

/// Runs every configured method on one seed of a prepared domain. `checkpoint` is the
/// branch's file (the PointConv baseline starts each seed from its weights).
pub fn run_seed(
    domain: &PreparedDomain,
    seed: u64,
    config: &CompareConfig,
    checkpoint: &Path,
) -> Result<SeedRun, AtogError> {
    config.validate()?;
    let task = domain.data.task;
    let split = split(domain.data.examples.len(), config.test_fraction, seed);
    let examples = config.max_examples.min(split.draws.len());
    let poms = config.poms(task);
    let (positions, truth) = positions_and_truth(&domain.data.examples, &split.test);
    let mut points = Vec::new();
    let mut seconds = Vec::new();
    for &method in &config.methods {
        let started = Instant::now();
        let mut trainer = Trainer::new(method, domain, seed, config, checkpoint)?;
        let mut positives = 0;
        for n in 1..=examples {
            positives += usize::from(domain.data.examples[split.draws[n - 1]].success);
            trainer.retrain(&split.draws[..n])?;
            let predictions = trainer.predict(&split.test)?;
            let scores = score(&positions, &predictions, &truth, &poms);
            points.push(CurvePoint {
                task,
                method,
                seed,
                examples: n,
                positives,
                poms: scores.poms,
                accuracy: scores.accuracy,
                precision: scores.precision,
            });
        }
        seconds.push((method, started.elapsed().as_secs_f64()));
    }
    Ok(SeedRun { points, seconds })
}

/// One (domain, seed) job's identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Job {
    /// Index into the prepared domains.
    pub domain: usize,
    /// The seed.
    pub seed: u64,
}

/// Every (domain, seed) job of `domains` prepared domains, domain by domain.
pub fn jobs(domains: usize, config: &CompareConfig) -> Vec<Job> {
    (0..domains)
        .flat_map(|domain| config.seeds.iter().map(move |&seed| Job { domain, seed }))
        .collect()
}

/// Runs `jobs` on the prepared domains, `config.workers` side by side (0: one per core);
/// `progress` sees each finished job (the place to save it, so an interrupted comparison
/// resumes). Results come in the order of `jobs`.
pub fn run_comparison(
    domains: &[PreparedDomain],
    jobs: &[Job],
    config: &CompareConfig,
    checkpoint: &Path,
    progress: &(dyn Fn(Job, &SeedRun) + Sync),
) -> Result<Vec<SeedRun>, AtogError> {
    config.validate()?;
    if let Some(bad) = jobs.iter().find(|j| j.domain >= domains.len()) {
        return Err(AtogError::Invalid(format!(
            "job {bad:?} names a domain beyond the {} prepared",
            domains.len()
        )));
    }
    let threads = threads_or_cores(Some(config.workers).filter(|&w| w > 0));
    try_map(
        jobs,
        threads,
        || Ok(()),
        |_, &job| {
            let run = run_seed(&domains[job.domain], job.seed, config, checkpoint)?;
            progress(job, &run);
            Ok(run)
        },
    )
}

/// A method's network and how it trains.
// One per method run, never in a collection: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum Model {
    Tail(Tail),
    PointConv { net: StabilityNet, rng: ChaCha8Rng },
}

struct Trainer<'a> {
    domain: &'a PreparedDomain,
    config: &'a CompareConfig,
    /// The stability input of the tails: the frozen branch's, or ATOG Retrained's.
    stability: &'a [f32],
    model: Model,
}

impl<'a> Trainer<'a> {
    fn new(
        method: Method,
        domain: &'a PreparedDomain,
        seed: u64,
        config: &'a CompareConfig,
        checkpoint: &Path,
    ) -> Result<Self, AtogError> {
        let device = Device::flex();
        let tail = TailConfig {
            seed,
            ..config.tail.clone()
        };
        let stability = match method {
            Method::AtogRetrained => domain.retrained.as_deref().ok_or_else(|| {
                AtogError::Invalid(
                    "the method atog_retrained needs a second branch: give `garla atog compare` \
                     --retrained FILE"
                        .into(),
                )
            })?,
            _ => &domain.stability,
        };
        let model = match method {
            Method::Atog | Method::AtogRetrained => Model::Tail(Tail::new(tail, true, &device)?),
            Method::PoseNet => Model::Tail(Tail::new(tail, false, &device)?),
            Method::PointConv => {
                let (net, _, _) = crate::load_branch(checkpoint, None, &device.autodiff())?;
                Model::PointConv {
                    net,
                    rng: ChaCha8Rng::seed_from_u64(seed),
                }
            }
        };
        Ok(Trainer {
            domain,
            config,
            stability,
            model,
        })
    }

    fn tail_examples(&self, indices: &[usize]) -> Vec<TailExample> {
        indices
            .iter()
            .map(|&i| TailExample {
                pose: self.domain.data.examples[i].pose,
                stability: self.stability[i],
                label: self.domain.data.examples[i].success,
            })
            .collect()
    }

    fn retrain(&mut self, indices: &[usize]) -> Result<(), AtogError> {
        let examples = self.tail_examples(indices);
        match &mut self.model {
            Model::Tail(tail) => tail.retrain(&examples).map(|_| ()),
            Model::PointConv { net, rng } => {
                let f = &self.config.finetune;
                let autodiff = Device::flex().autodiff();
                // CRUCIAL: a fresh Adam for each retraining, the weights carried over.
                let mut optimizer = AdamConfig::new().with_epsilon(1e-8).init();
                let mut order: Vec<usize> = indices.to_vec();
                for epoch in 0..f.epochs {
                    order.shuffle(rng);
                    // The seed: "the training data is repeated to fill each batch".
                    let filled = order.len().div_ceil(f.batch_size) * f.batch_size;
                    let epoch_order: Vec<usize> =
                        order.iter().copied().cycle().take(filled).collect();
                    for chunk in epoch_order.chunks(f.batch_size) {
                        let plans: Vec<&GroupingPlan> =
                            chunk.iter().map(|&i| &self.domain.plans[i]).collect();
                        let labels: Vec<bool> = chunk
                            .iter()
                            .map(|&i| self.domain.data.examples[i].success)
                            .collect();
                        let logits = net.forward(&plans, &autodiff);
                        let ones = vec![1.0; labels.len()];
                        let loss = weighted_cross_entropy(logits, &labels, &ones);
                        let grads = GradientsParams::from_grads(loss.backward(), &*net);
                        *net = optimizer.step(f.lr, net.clone(), grads);
                        if epoch + 1 == f.epochs {
                            let value = to_vec(loss)[0];
                            if !value.is_finite() {
                                return Err(AtogError::Invalid(format!(
                                    "domain {}: the PointConv baseline's loss is {value}; lower \
                                     compare.finetune.lr",
                                    self.domain.data.task.name()
                                )));
                            }
                        }
                    }
                }
                Ok(())
            }
        }
    }

    fn predict(&self, indices: &[usize]) -> Result<Vec<f32>, AtogError> {
        match &self.model {
            Model::Tail(tail) => tail.predict(&self.tail_examples(indices)),
            Model::PointConv { net, .. } => {
                let plans: Vec<&GroupingPlan> =
                    indices.iter().map(|&i| &self.domain.plans[i]).collect();
                Ok(probabilities(&net.valid(), &plans))
            }
        }
    }
}

#[cfg(test)]
#[path = "compare_tests.rs"]
mod tests;
