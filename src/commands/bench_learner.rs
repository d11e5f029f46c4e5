//! `garla bench learner`: full TD3 updates per second at the seed's network sizes for the
//! door task's policy input, beside PyTorch's on the same threads when torch is installed
//! ([`torch_reference`](super::torch_reference)).

use garla_envs::{ACTION_DIM, EnvConfig, ManipulationEnv, TaskKind};
use garla_learner::{BenchReport, bench_updates};
use garla_types::{GoalEnv, GoalReward};
use serde::Serialize;

use super::torch_reference::{self, Reference, ReferenceStatus};

/// What `garla bench learner --json` prints: garla's figures and the reference's.
#[derive(Debug, Clone, Serialize)]
pub struct LearnerBench {
    /// garla's TD3 update.
    #[serde(flatten)]
    pub garla: BenchReport,
    /// PyTorch's, measured right after on the same threads (or why not); its `ratio` is
    /// burn's update (the one training runs use) over PyTorch's.
    pub reference: Reference,
    /// The native update on all cores over PyTorch's (when PyTorch was measured).
    pub native_ratio: Option<f64>,
}

/// The door policy's input size: observation plus desired goal, read off the real env.
pub fn door_policy_input() -> anyhow::Result<usize> {
    let env = ManipulationEnv::new(EnvConfig::for_task(TaskKind::Door))?;
    Ok(env.obs_dim() + env.goal_dim())
}

/// Runs the benchmark (and the PyTorch reference unless `with_reference` is off) and prints
/// the report.
pub fn run(
    batch: usize,
    seconds: f64,
    json: bool,
    with_reference: bool,
) -> anyhow::Result<LearnerBench> {
    if batch == 0 || !(seconds > 0.0 && seconds.is_finite()) {
        anyhow::bail!("--batch must be at least 1 and --seconds a positive number of seconds");
    }
    let obs_dim = door_policy_input()?;
    let garla = bench_updates(batch, seconds, obs_dim, ACTION_DIM);
    // PyTorch gets the cores garla's update may use (flex's matmuls use all of them).
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let reference = if with_reference {
        torch_reference::measure(
            batch,
            seconds,
            obs_dim,
            ACTION_DIM,
            threads,
            garla.updates_per_s,
        )
    } else {
        Reference::without_figure(
            ReferenceStatus::Skipped,
            None,
            threads,
            "--no-reference".into(),
        )
    };
    let native_ratio = reference
        .updates_per_s
        .map(|torch| garla.native_updates_per_s / torch);
    let bench = LearnerBench {
        garla,
        reference,
        native_ratio,
    };
    if json {
        println!("{}", serde_json::to_string(&bench)?);
    } else {
        let report = &bench.garla;
        println!(
            "bench learner: {:.1} TD3 updates/s (batch {}, input {}, hidden {:?}, backend {}, {} update threads)",
            report.updates_per_s,
            report.batch,
            report.obs_dim,
            report.hidden,
            report.backend,
            report.update_threads
        );
        println!(
            "  {:.3} GFLOP of matmuls an update: {:.1} GFLOP/s, {:.0} % of burn's GEMM at \
             [{}, {}]·[{}, {}] alone ({:.1} GFLOP/s)",
            report.flops_per_update / 1e9,
            report.gflops_per_s,
            100.0 * report.share_of_gemm,
            report.batch,
            report.hidden[0],
            report.hidden[0],
            report.hidden[1],
            report.gemm_gflops_per_s
        );
        println!(
            "  native update ([learner.td3] engine = \"native\"): {:.1} updates/s on 1 \
             thread, {:.1} on {} ({:.2}x){}",
            report.native_one_thread_updates_per_s,
            report.native_updates_per_s,
            report.native_threads,
            report.native_updates_per_s / report.native_one_thread_updates_per_s,
            bench
                .native_ratio
                .map_or(String::new(), |r| format!(", {r:.2}x PyTorch"))
        );
        println!("{}", torch_reference::describe(&bench.reference));
    }
    Ok(bench)
}
