//! `garla truth`: the ground truth of one policy. Loads a run's checkpoint, executes every
//! feasible candidate grasp R times with the policy's deterministic actions and R times with
//! its training noise (in parallel over the machine's cores), and writes each grasp's success
//! rates to a CSV: what a perfect grasp classifier for that policy would predict.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::{Context, Result, bail};
use garla_actors::RunFolder;
use garla_actors::run_folder::CheckpointFiles;
use garla_envs::CacheUse;
use garla_learner::Device;
use garla_learner::checkpoint::{Restored, restore_bytes};
use garla_run::GarlaConfig;
use garla_run::setup::{TaskSetup, task_setup_with};
use garla_support::parallel::threads_or_cores;
use serde::Serialize;

pub use measure::{GraspTruth, TruthConfig, measure_truth};

mod measure;

/// What `garla truth` is asked to do (its command-line options).
#[derive(Debug, Clone, clap::Args)]
pub struct TruthOptions {
    /// The run folder (its `config.toml` names the task and the candidates).
    #[arg(long)]
    pub run: PathBuf,
    /// A checkpoint folder of that run (default: its newest, `RUN/checkpoint`).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Episodes per grasp and per mode.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The CSV to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// What `garla truth` prints.
#[derive(Debug, Clone, Serialize)]
pub struct TruthReport {
    /// The checkpoint measured.
    pub checkpoint: String,
    /// Its policy version (actor updates).
    pub policy_version: u64,
    /// Episodes the run had stored when the checkpoint was written.
    pub episodes: u64,
    /// Candidates measured.
    pub grasps: usize,
    /// Episodes per grasp and per mode.
    pub repeats: usize,
    /// Mean over grasps of the deterministic success rate.
    pub mean_deterministic_rate: f64,
    /// Mean over grasps of the success rate with training noise.
    pub mean_noisy_rate: f64,
    /// Grasps with a deterministic success rate above 0.
    pub grasps_ever_successful: usize,
    /// Mean over grasps of the critics' value at `s_g` (`min(Q1, Q2)(s_g, π(s_g))`).
    pub mean_q_value: f64,
    /// Mean over grasps of the deterministic episodes' final distance to the goal.
    pub mean_final_goal_distance: f64,
    /// Wall seconds.
    pub seconds: f64,
    /// The CSV written.
    pub out: String,
}

/// The checkpoint folder to read: `checkpoint`, which must belong to a run of `config` (the
/// config of the run folder `run`), or by default the run's newest.
fn checkpoint_dir(run: &Path, checkpoint: Option<&Path>, config: &GarlaConfig) -> Result<PathBuf> {
    let Some(dir) = checkpoint else {
        return Ok(RunFolder::open(run)?
            .checkpoint_dir()
            .expect("RunFolder::open found one"));
    };
    // A checkpoint inside another run folder (RUN2/checkpoint, RUN2/checkpoints/…) must come
    // from a run of the same task and networks.
    if let Some(other) = dir
        .ancestors()
        .skip(1)
        .find(|d| d.join("config.toml").exists())
    {
        let theirs = GarlaConfig::load(&other.join("config.toml"))?;
        let differs = if theirs.env != config.env {
            Some("[env]")
        } else if theirs.learner.td3.hidden != config.learner.td3.hidden {
            Some("learner.td3.hidden")
        } else {
            None
        };
        if let Some(table) = differs {
            bail!(
                "checkpoint {} belongs to the run with config {} (task {}), whose {table} differs \
                 from {} (task {}): pass a checkpoint of this run",
                dir.display(),
                other.join("config.toml").display(),
                theirs.env.task.name(),
                run.join("config.toml").display(),
                config.env.task.name()
            );
        }
    }
    Ok(dir.to_path_buf())
}

/// A run's config and one of its checkpoints, read and restored: what `garla truth` and
/// `garla critic-audit` both start from.
pub(crate) struct OpenedCheckpoint {
    /// The run's `config.toml`.
    pub config_path: PathBuf,
    /// Its contents.
    pub config: GarlaConfig,
    /// The checkpoint folder read (see [`checkpoint_dir`]).
    pub dir: PathBuf,
    /// Its files.
    pub files: CheckpointFiles,
    /// The learner restored from `files.learner`.
    pub restored: Restored,
}

/// Reads the run folder `run`'s config and its checkpoint `checkpoint` (default: its newest)
/// and restores the learner, each failure naming the file.
pub(crate) fn open_checkpoint(run: &Path, checkpoint: Option<&Path>) -> Result<OpenedCheckpoint> {
    let config_path = run.join("config.toml");
    let config = GarlaConfig::load(&config_path)
        .with_context(|| format!("{} is not a garla run folder", run.display()))?;
    let dir = checkpoint_dir(run, checkpoint, &config)?;
    let files = RunFolder::read_checkpoint_dir(&dir)?;
    let restored = restore_bytes(&files.learner, &Device::flex())
        .with_context(|| format!("cannot read {}", dir.join("learner.ckpt").display()))?;
    Ok(OpenedCheckpoint {
        config_path,
        config,
        dir,
        files,
        restored,
    })
}

/// [`open_checkpoint`], then the run's task (its candidate cache must exist), failing unless
/// the checkpoint's policy takes that task's inputs and makes its actions: what `garla truth`
/// and `garla render`, which play the policy, both start from.
pub(crate) fn open_policy_checkpoint(
    run: &Path,
    checkpoint: Option<&Path>,
) -> Result<(OpenedCheckpoint, TaskSetup)> {
    let opened = open_checkpoint(run, checkpoint)?;
    let task = task_setup_with(&opened.config, CacheUse::MustExist)?;
    let expected = task.dims.policy_input_dim();
    let td3 = &opened.restored.td3;
    if td3.obs_dim() != expected || td3.action_dim() != task.dims.action_dim {
        bail!(
            "checkpoint {} holds a policy for inputs of {} and actions of {}, but {} (task {}) \
             needs {expected} and {}: pass a checkpoint of this run",
            opened.dir.display(),
            td3.obs_dim(),
            td3.action_dim(),
            opened.config_path.display(),
            opened.config.env.task.name(),
            task.dims.action_dim
        );
    }
    Ok((opened, task))
}

/// Runs `garla truth`.
pub fn run(options: &TruthOptions) -> Result<TruthReport> {
    if options.repeats == 0 {
        bail!("--repeats is 0: give at least 1 episode per grasp and mode");
    }
    let (
        OpenedCheckpoint {
            config,
            dir,
            files,
            restored,
            ..
        },
        task,
    ) = open_policy_checkpoint(&options.run, options.checkpoint.as_deref())?;
    let started = Instant::now();
    let rows = measure_truth(
        &truth_config(&config, options.repeats, options.threads, options.seed),
        &task.table,
        &restored.td3.export_policy()?,
    )?;
    write_rows(&options.out, &rows)?;
    let n = rows.len().max(1) as f64;
    Ok(TruthReport {
        checkpoint: dir.display().to_string(),
        policy_version: restored.td3.policy_version(),
        episodes: files.counters.episodes,
        grasps: rows.len(),
        repeats: options.repeats,
        mean_deterministic_rate: rows.iter().map(|r| r.deterministic_rate).sum::<f64>() / n,
        mean_noisy_rate: rows.iter().map(|r| r.noisy_rate).sum::<f64>() / n,
        grasps_ever_successful: rows
            .iter()
            .filter(|r| r.deterministic_successes > 0)
            .count(),
        mean_q_value: rows.iter().map(|r| r.q_value).sum::<f64>() / n,
        mean_final_goal_distance: rows.iter().map(|r| r.final_goal_distance).sum::<f64>() / n,
        seconds: started.elapsed().as_secs_f64(),
        out: options.out.display().to_string(),
    })
}

/// How to measure the ground truth of a policy of the run configured by `config`.
pub fn truth_config(
    config: &GarlaConfig,
    repeats: usize,
    threads: Option<usize>,
    seed: u64,
) -> TruthConfig {
    TruthConfig {
        env: config.env.clone(),
        controller: config.grasps.controller.clone(),
        repeats,
        threads: threads_or_cores(threads),
        seed,
    }
}

/// Writes the rows as CSV (one per grasp, header from [`GraspTruth`]'s fields).
pub fn write_rows(path: &Path, rows: &[GraspTruth]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    crate::write_csv(path, rows)
}

/// Reads a CSV written by [`write_rows`].
pub fn read_rows(path: &Path) -> Result<Vec<GraspTruth>> {
    let mut r = csv::Reader::from_path(path)
        .with_context(|| format!("cannot read the ground truth {}", path.display()))?;
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.with_context(|| format!("{} row {}", path.display(), i + 2)))
        .collect()
}
