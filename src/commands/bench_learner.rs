//! `garla bench learner`: full TD3 updates per second at the seed's network sizes for the
//! door task's policy input.

use garla_envs::{ACTION_DIM, EnvConfig, ManipulationEnv, TaskKind};
use garla_learner::{BenchReport, bench_updates};
use garla_types::{GoalEnv, GoalReward};

/// The door policy's input size: observation plus desired goal, read off the real env.
pub fn door_policy_input() -> anyhow::Result<usize> {
    let env = ManipulationEnv::new(EnvConfig::for_task(TaskKind::Door))?;
    Ok(env.obs_dim() + env.goal_dim())
}

/// Runs the benchmark and prints its report.
pub fn run(batch: usize, seconds: f64, json: bool) -> anyhow::Result<BenchReport> {
    if batch == 0 || !(seconds > 0.0 && seconds.is_finite()) {
        anyhow::bail!("--batch must be at least 1 and --seconds a positive number of seconds");
    }
    let report = bench_updates(batch, seconds, door_policy_input()?, ACTION_DIM);
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "bench learner: {:.1} TD3 updates/s (batch {}, input {}, hidden {:?}, backend {}, {} update threads)",
            report.updates_per_s,
            report.batch,
            report.obs_dim,
            report.hidden,
            report.backend,
            report.update_threads
        );
    }
    Ok(report)
}
