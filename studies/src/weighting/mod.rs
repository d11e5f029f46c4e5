//! `garla weighting-study`: does WeightGrasp's flipping mass make the grasp classifier
//! predict the *current* policy's successes better? For each checkpoint a run kept
//! (`run.keep_checkpoint_every_episodes`), it takes the classifier dataset as it stood (grasps,
//! stored `s_g`, labels) and that moment's policy and critics, measures the policy's ground
//! truth from every candidate (`garla truth`, cached in `OUT/truth/`), and trains the TOGC
//! from the same initialisation under each weighting variant for several classifier seeds.
//! Each trained classifier is scored against the ground truth (accuracy, precision, PoMS,
//! expected success of the selector); the rows go to `OUT/study.csv`, the picture to
//! `OUT/study.svg` and the paired comparison to `OUT/summary.md`.

use std::path::{Path, PathBuf};

use crate::error::{Context, Result, bail};
use garla_actors::RunFolder;
use garla_envs::CacheUse;
use garla_learner::checkpoint::{restore_bytes, restore_classifier_bytes};
use garla_learner::weight_grasp::{QValues, Weighting};
use garla_learner::{Device, Togc, TogcConfig, TogcInput, WeightGraspConfig, weigh_grasps};
use garla_nets::scores::{PomsConfig, Scores, score};
use serde::{Deserialize, Serialize};

use garla_run::GarlaConfig;
use garla_run::setup::{TaskSetup, task_setup_with};
use garla_support::parallel::threads_or_cores;

use crate::truth::{
    measure_truth, read_rows as read_truth, truth_config, write_rows as write_truth,
};

pub mod report;

/// One way of weighting the classifier's labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Its name in the CSV: `unweighted`, or `fm-c<c>-<two|min>` (flipping mass with that `c`
    /// and `q_values`).
    pub name: String,
    /// The WeightGrasp settings.
    pub config: WeightGraspConfig,
}

impl std::str::FromStr for Variant {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "unknown weighting variant `{name}`: use `unweighted` or `fm-c<c>-<two|min>`, \
                 e.g. fm-c0.1-two (flipping mass, c = 0.1, q_values two_value)"
            )
        };
        if name == "unweighted" {
            return Ok(Variant {
                name: name.into(),
                config: WeightGraspConfig {
                    weighting: Weighting::Unweighted,
                    ..WeightGraspConfig::default()
                },
            });
        }
        let rest = name.strip_prefix("fm-c").ok_or_else(bad)?;
        let (c, q) = rest.rsplit_once('-').ok_or_else(bad)?;
        let q_values = match q {
            "two" => QValues::TwoValue,
            "min" => QValues::Min,
            _ => return Err(bad()),
        };
        let c: f32 = c.parse().map_err(|_| bad())?;
        let config = WeightGraspConfig {
            weighting: Weighting::FlippingMass,
            q_values,
            c,
        };
        config.validate().map_err(|e| format!("{name}: {e}"))?;
        Ok(Variant {
            name: name.into(),
            config,
        })
    }
}

/// The variants of the issue: garla's default, the ablation, c ∈ {0.01, 1}, and `min`.
pub const DEFAULT_VARIANTS: &str = "fm-c0.1-two,unweighted,fm-c0.01-two,fm-c1-two,fm-c0.1-min";

/// What `garla weighting-study` is asked to do (its command-line options).
#[derive(Debug, Clone, clap::Args)]
pub struct StudyOptions {
    /// The run folder (trained with run.keep_checkpoint_every_episodes > 0).
    #[arg(long)]
    pub run: PathBuf,
    /// The study folder (ground truths are cached in it, so a rerun is quicker).
    #[arg(long)]
    pub out: PathBuf,
    /// Classifier seeds per variant.
    #[arg(long, default_value_t = 20)]
    pub seeds: u64,
    /// Ground-truth episodes per grasp and mode.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Epochs of each classifier training.
    #[arg(long, default_value_t = 50)]
    pub epochs: usize,
    /// Comma-separated variants: unweighted, fm-c<c>-<two|min>; the first is compared
    /// against `unweighted`.
    #[arg(long, default_value = DEFAULT_VARIANTS, value_delimiter = ',')]
    pub variants: Vec<Variant>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Comma-separated episodes of the kept checkpoints to study (default: every kept one).
    #[arg(long, value_delimiter = ',')]
    pub checkpoints: Option<Vec<u64>>,
}

/// One trained classifier's scores (a row of `study.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
    /// Episodes the run had stored at the checkpoint.
    pub episode: u64,
    /// The checkpoint's policy version.
    pub policy_version: u64,
    /// Grasps in the classifier dataset.
    pub dataset: usize,
    /// Of those, labelled successful.
    pub positives: usize,
    /// The weighting variant.
    pub variant: String,
    /// The classifier seed (initial weights and shuffling; the same for every variant).
    pub classifier_seed: u64,
    /// Mean weight over the dataset.
    pub weight_mean: f32,
    /// Smallest weight.
    pub weight_min: f32,
    /// Largest weight.
    pub weight_max: f32,
    /// Mean predicted success over all candidates.
    pub mean_prediction: f64,
    /// Accuracy against the ground truth over all candidates.
    pub accuracy: f64,
    /// Precision (empty when nothing is predicted positive).
    pub precision: Option<f64>,
    /// PoMS (m = 3, ε = 1 cm, top grasps ≥ 4 cm apart).
    pub poms: f64,
    /// Expected success of the proportional selector.
    pub expected_success: f64,
}

/// One kept checkpoint as the study sees it.
struct Moment {
    episode: u64,
    policy_version: u64,
    policy_bytes: Vec<u8>,
    togc: Togc,
}

fn load_moment(dir: &Path) -> Result<Moment> {
    let files = RunFolder::read_checkpoint_dir(dir)?;
    let device = Device::flex();
    let restored = restore_bytes(&files.learner, &device)
        .with_context(|| format!("cannot read {}", dir.join("learner.ckpt").display()))?;
    let origin = dir.join("classifier.ckpt").display().to_string();
    let togc = restore_classifier_bytes(&files.classifier, &device, &origin)?;
    Ok(Moment {
        episode: files.counters.episodes,
        policy_version: restored.td3.policy_version(),
        policy_bytes: restored.td3.export_policy()?,
        togc,
    })
}

/// The policy's ground truth at `moment`: read from `OUT/truth/` if measured before.
fn truth_of(
    moment: &Moment,
    config: &GarlaConfig,
    task: &TaskSetup,
    options: &StudyOptions,
    threads: usize,
) -> Result<Vec<f64>> {
    let path = options
        .out
        .join("truth")
        .join(format!("episode-{:07}.csv", moment.episode));
    let rows = if path.exists() {
        read_truth(&path)?
    } else {
        eprintln!(
            "episode {}: measuring the policy's ground truth ({} grasps × {} × 2)",
            moment.episode,
            task.table.len(),
            options.repeats
        );
        let rows = measure_truth(
            &truth_config(config, options.repeats, Some(threads), moment.episode),
            &task.table,
            &moment.policy_bytes,
        )?;
        write_truth(&path, &rows)?;
        rows
    };
    let ids: Vec<u64> = rows.iter().map(|r| u64::from(r.grasp_id)).collect();
    if ids != task.table.ids() {
        bail!(
            "{} does not list this run's candidates in order: delete it to measure it again",
            path.display()
        );
    }
    // The selector's episodes run with the training noise: that is the success to predict.
    Ok(rows.iter().map(|r| r.noisy_rate).collect())
}

/// Trains one classifier on `moment`'s dataset with `weights` and scores it.
fn train_and_score(
    moment: &Moment,
    togc_config: &TogcConfig,
    seed: u64,
    epochs: usize,
    weights: &[f32],
    task: &TaskSetup,
    truth: &[f64],
) -> Result<Scores> {
    // The run's gate decided when its classifier trained; this one trains on the dataset as
    // it stood, whatever its class counts (the skipped checkpoints are the untrained ones).
    let config = TogcConfig {
        seed,
        min_per_class: 0,
        ..togc_config.clone()
    };
    let mut togc = Togc::new(config, &Device::flex())?;
    for (&id, example) in moment.togc.dataset() {
        let input = TogcInput {
            pose: example.pose,
            stability: example.stability,
        };
        togc.record(id, input, example.state.clone(), example.label)?;
    }
    togc.train_epochs(epochs, weights)?;
    let predictions = togc.predict_success(task.table.inputs())?;
    let positions: Vec<[f32; 3]> = task
        .table
        .inputs()
        .iter()
        .map(|i| [i.pose[0], i.pose[1], i.pose[2]])
        .collect();
    let poms = PomsConfig::default();
    Ok(score(&positions, &predictions, truth, &poms))
}

/// Runs `garla weighting-study`; the path of its summary.
pub fn run(options: &StudyOptions) -> Result<PathBuf> {
    if options.seeds == 0 || options.repeats == 0 || options.epochs == 0 {
        bail!("--seeds, --repeats and --epochs must each be ≥ 1");
    }
    if options.variants.len() < 2 {
        bail!(
            "--variants names {} variant(s): compare at least two",
            options.variants.len()
        );
    }
    let config_path = options.run.join("config.toml");
    let config = GarlaConfig::load(&config_path)
        .with_context(|| format!("{} is not a garla run folder", options.run.display()))?;
    let kept = RunFolder::open(&options.run)
        .and_then(|f| f.kept_checkpoints())
        .unwrap_or_default();
    if kept.is_empty() {
        bail!(
            "{} holds no kept checkpoints (checkpoints/episode-*/): train the run with \
             run.keep_checkpoint_every_episodes = K in its config (a checkpoint every K \
             episodes) first",
            options.run.display()
        );
    }
    let task = task_setup_with(&config, CacheUse::MustExist)?;
    let threads = threads_or_cores(options.threads);
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("cannot create {}", options.out.display()))?;
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    for dir in &kept {
        let moment = load_moment(dir)?;
        if let Some(wanted) = &options.checkpoints
            && !wanted.contains(&moment.episode)
        {
            continue;
        }
        if !moment.togc.trained_once() {
            let (p, n) = moment.togc.class_counts();
            skipped.push(format!(
                "episode {}: the dataset ({p} positives, {n} negatives) had not reached \
                 min_per_class = {}, the run's classifier had not trained yet",
                moment.episode, config.learner.togc.min_per_class
            ));
            continue;
        }
        let truth = truth_of(&moment, &config, &task, options, threads)?;
        rows.extend(study_moment(
            &moment, &config, &task, &truth, options, threads,
        )?);
    }
    if rows.is_empty() {
        bail!(
            "none of the {} kept checkpoints of {} had a trained classifier ({}): train the \
             run longer, or with a task it completes sometimes",
            kept.len(),
            options.run.display(),
            skipped.join("; ")
        );
    }
    crate::write_csv(&options.out.join("study.csv"), &rows)?;
    report::write(options, &rows, &skipped, task.table.len())
}

fn study_moment(
    moment: &Moment,
    config: &GarlaConfig,
    task: &TaskSetup,
    truth: &[f64],
    options: &StudyOptions,
    threads: usize,
) -> Result<Vec<StudyRow>> {
    let policy = garla_learner::Policy::from_bytes(&moment.policy_bytes, &Device::flex())?;
    let (states, labels) = moment.togc.states_and_labels();
    let positives = labels.iter().filter(|&&l| l).count();
    let weights: Vec<Vec<f32>> = options
        .variants
        .iter()
        .map(|v| Ok(weigh_grasps(&policy, &states, &labels, &v.config)?.weights))
        .collect::<Result<_>>()?;
    let jobs: Vec<(usize, u64)> = (0..options.variants.len())
        .flat_map(|v| (0..options.seeds).map(move |s| (v, s)))
        .collect();
    // Rows come back in job order: variant by variant, seed by seed.
    let rows = garla_support::parallel::try_map(
        &jobs,
        threads,
        || Ok::<_, crate::error::StudyError>(()),
        |_, &(v, seed)| {
            let w = &weights[v];
            let scores = train_and_score(
                moment,
                &config.learner.togc,
                seed,
                options.epochs,
                w,
                task,
                truth,
            )?;
            Ok::<_, crate::error::StudyError>(StudyRow {
                episode: moment.episode,
                policy_version: moment.policy_version,
                dataset: labels.len(),
                positives,
                variant: options.variants[v].name.clone(),
                classifier_seed: seed,
                weight_mean: w.iter().sum::<f32>() / w.len().max(1) as f32,
                weight_min: w.iter().copied().fold(f32::INFINITY, f32::min),
                weight_max: w.iter().copied().fold(f32::NEG_INFINITY, f32::max),
                mean_prediction: scores.mean_prediction,
                accuracy: scores.accuracy,
                precision: scores.precision,
                poms: scores.poms,
                expected_success: scores.expected_success,
            })
        },
    )?;
    eprintln!(
        "episode {}: {} classifiers trained and scored",
        moment.episode,
        rows.len()
    );
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_parse_by_name_and_a_bad_one_names_the_forms() {
        let v: Variant = "fm-c0.01-min".parse().unwrap();
        assert_eq!(v.config.weighting, Weighting::FlippingMass);
        assert_eq!(v.config.q_values, QValues::Min);
        assert_eq!(v.config.c, 0.01);
        let u: Variant = "unweighted".parse().unwrap();
        assert_eq!(u.config.weighting, Weighting::Unweighted);
        for bad in ["fm-c0.1", "fm-cx-two", "flipping", "fm-c0-two"] {
            let err = bad.parse::<Variant>().unwrap_err();
            assert!(err.contains(bad), "{err}");
        }
        let defaults: Vec<Variant> = DEFAULT_VARIANTS
            .split(',')
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(defaults.len(), 5);
    }
}
