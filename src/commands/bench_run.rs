//! `garla bench run`: a training run's TD3 updates/s beside `garla bench learner`'s for the
//! same update (engine, threads, batch, the task's input) on the same cores, measured in
//! turn, several times, with their ratio: whether the run keeps its learner busy. Each run is
//! a child `garla train --profile`, so its role profile comes with it.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::Context;
use garla_actors::logs::{LearnerRow, read_rows};
use garla_envs::{ACTION_DIM, ManipulationEnv};
use garla_run::GarlaConfig;
use garla_types::{GoalEnv, GoalReward};
use serde::Serialize;

/// `learner.csv` rows every this many updates in the measured runs (the steady-state rate
/// is read between the first and the last row).
const LOG_EVERY_UPDATES: u64 = 100;

/// Options of `garla bench run`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchRunOptions {
    /// The config of the measured runs (e.g. configs/switch.toml).
    #[arg(long)]
    pub config: PathBuf,
    /// Episodes per run.
    #[arg(long, default_value_t = 30)]
    pub episodes: u64,
    /// Embedded rollout actors (default: the config's run.actors).
    #[arg(long)]
    pub actors: Option<usize>,
    /// Run and bench pairs.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Seconds of each bench learner measurement.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Folder of the runs (each repeat's run-N, cleared first).
    #[arg(long)]
    pub out: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One run and the bench measured right after it.
#[derive(Debug, Clone, Serialize)]
pub struct RunVsBench {
    /// Updates/s of the run between its first and last `learner.csv` rows (after the
    /// replay's warm-up, `min_size_to_sample`).
    pub run_updates_per_s: f64,
    /// Updates over the run's whole training time, warm-up included.
    pub run_updates_per_s_overall: f64,
    /// The run's updates.
    pub updates: u64,
    /// Its env steps.
    pub env_steps: u64,
    /// Its env steps/s.
    pub env_steps_per_s: f64,
    /// `garla bench learner`'s rate for the same update.
    pub bench_updates_per_s: f64,
    /// `run_updates_per_s ÷ bench_updates_per_s`.
    pub ratio: f64,
    /// The run folder (with its profile.csv).
    pub run_dir: String,
}

/// What `garla bench run --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRunReport {
    /// The update measured: engine, threads, batch.
    pub engine: String,
    /// Shards of one update.
    pub threads: usize,
    /// Embedded rollout actors.
    pub actors: usize,
    /// One entry per repeat.
    pub pairs: Vec<RunVsBench>,
    /// The ratios' median, minimum and maximum.
    pub ratio_median: f64,
    /// Lowest ratio.
    pub ratio_min: f64,
    /// Highest ratio.
    pub ratio_max: f64,
}

/// Runs the pairs and prints them.
pub fn run(options: &BenchRunOptions) -> anyhow::Result<BenchRunReport> {
    anyhow::ensure!(
        options.repeats >= 1 && options.episodes >= 1,
        "--repeats and --episodes must be at least 1"
    );
    anyhow::ensure!(
        options.seconds > 0.0 && options.seconds.is_finite(),
        "--seconds must be a positive number of seconds"
    );
    let mut config = GarlaConfig::load(&options.config)?;
    config.run.episodes = options.episodes;
    config.run.learner_log_every_updates = LOG_EVERY_UPDATES;
    let actors = options.actors.unwrap_or(config.run.actors);
    let td3 = config.learner.td3.clone();
    let env = ManipulationEnv::new(config.env.clone())?;
    let obs_dim = env.obs_dim() + env.goal_dim();
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("cannot create --out {}", options.out.display()))?;
    let config_path = options.out.join("bench-run.toml");
    std::fs::write(&config_path, config.to_toml()?)
        .with_context(|| format!("cannot write {}", config_path.display()))?;
    let mut pairs = Vec::new();
    for repeat in 0..options.repeats {
        let run_dir = options.out.join(format!("run-{repeat}"));
        if run_dir.exists() {
            std::fs::remove_dir_all(&run_dir)
                .with_context(|| format!("cannot clear {}", run_dir.display()))?;
        }
        let summary = train(&config_path, &run_dir, actors)?;
        let (run_rate, updates) = steady_rate(&run_dir)?;
        let bench =
            garla_learner::bench_config_updates(&td3, obs_dim, ACTION_DIM, options.seconds)?;
        let wall = summary["wall_seconds"].as_f64().unwrap_or(f64::NAN);
        let pair = RunVsBench {
            run_updates_per_s: run_rate,
            run_updates_per_s_overall: summary["updates"].as_f64().unwrap_or(f64::NAN) / wall,
            updates,
            env_steps: summary["env_steps"].as_u64().unwrap_or(0),
            env_steps_per_s: summary["env_steps_per_second"].as_f64().unwrap_or(f64::NAN),
            bench_updates_per_s: bench,
            ratio: run_rate / bench,
            run_dir: run_dir.display().to_string(),
        };
        if !options.json {
            println!(
                "run {repeat}: {:.1} updates/s ({:.1} overall, {} updates, {:.0} env steps/s); \
                 bench learner {:.1} updates/s; ratio {:.3}",
                pair.run_updates_per_s,
                pair.run_updates_per_s_overall,
                pair.updates,
                pair.env_steps_per_s,
                pair.bench_updates_per_s,
                pair.ratio
            );
        }
        pairs.push(pair);
    }
    let mut ratios: Vec<f64> = pairs.iter().map(|p| p.ratio).collect();
    ratios.sort_by(f64::total_cmp);
    let report = BenchRunReport {
        engine: format!("{:?}", td3.engine).to_lowercase(),
        threads: td3.threads,
        actors,
        ratio_median: ratios[ratios.len() / 2],
        ratio_min: ratios[0],
        ratio_max: ratios[ratios.len() - 1],
        pairs,
    };
    if options.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "bench run ({} engine, {} threads, {} actors): run ÷ bench learner median {:.3} \
             (min {:.3}, max {:.3}); role profiles in each run's profile.csv",
            report.engine,
            report.threads,
            report.actors,
            report.ratio_median,
            report.ratio_min,
            report.ratio_max
        );
    }
    Ok(report)
}

/// One `garla train --profile` of `config` into `run_dir`: its JSON summary.
fn train(config: &Path, run_dir: &Path, actors: usize) -> anyhow::Result<serde_json::Value> {
    let exe = std::env::current_exe().context("cannot find the garla binary")?;
    let output = Command::new(exe)
        .arg("train")
        .arg("--config")
        .arg(config)
        .arg("--run-dir")
        .arg(run_dir)
        .args(["--actors", &actors.to_string()])
        .args(["--no-progress", "--profile", "--json"])
        .output()
        .context("cannot start garla train")?;
    anyhow::ensure!(
        output.status.success(),
        "garla train into {} failed ({}): {}",
        run_dir.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
            .lines()
            .rev()
            .take(5)
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line)
        .with_context(|| format!("garla train printed no JSON summary: {line:?}"))
}

/// Updates/s between the first and last `learner.csv` rows, and the last row's updates.
fn steady_rate(run_dir: &Path) -> anyhow::Result<(f64, u64)> {
    let rows: Vec<LearnerRow> = read_rows(&run_dir.join("learner.csv"))?;
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
        anyhow::bail!("{}/learner.csv has no rows", run_dir.display());
    };
    anyhow::ensure!(
        rows.len() >= 3 && last.wall_seconds > first.wall_seconds,
        "{}/learner.csv has {} rows: too short a run to time (more --episodes)",
        run_dir.display(),
        rows.len()
    );
    let rate = (last.updates - first.updates) as f64 / (last.wall_seconds - first.wall_seconds);
    Ok((rate, last.updates))
}
