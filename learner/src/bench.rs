//! The learner throughput benchmark behind `garla bench learner`.

use std::time::Instant;

use burn::tensor::Device;
use garla_replay::Batch;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use tracing::info;

use crate::flops::{gemm_gflops, td3_update_flops};
use crate::{NativeTd3, Td3, Td3Config};

/// Result of [`bench_updates`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// Full TD3 updates per second (critic update every call; actor and targets every
    /// `policy_delay` calls, amortised).
    pub updates_per_s: f64,
    /// Updates timed.
    pub updates: u64,
    /// Seconds timed.
    pub seconds: f64,
    /// Policy input width (observation + goal; 36 for the door).
    pub obs_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// Transitions per update.
    pub batch: usize,
    /// Hidden layer widths of actor and critics.
    pub hidden: [usize; 2],
    /// The burn backend used (see [`backend_from_env`]).
    pub backend: String,
    /// Worker threads of the backend's matmuls (`RAYON_NUM_THREADS`, or all cores when unset).
    pub threads: String,
    /// Data-parallel shards of one update (`Td3Config::threads`; `GARLA_LEARNER_THREADS`).
    pub update_threads: usize,
    /// Matmul FLOPs of one update ([`td3_update_flops`]).
    pub flops_per_update: f64,
    /// The update's matmul GFLOP/s at the measured rate.
    pub gflops_per_s: f64,
    /// burn's GEMM on the same device and threads at the update's largest layer,
    /// `[batch, hidden[0]] · [hidden[0], hidden[1]]`, in GFLOP/s (the best of five rounds).
    pub gemm_gflops_per_s: f64,
    /// `gflops_per_s ÷ gemm_gflops_per_s`: how close the update comes to its own largest
    /// matmul run alone.
    pub share_of_gemm: f64,
    /// The same update by [`NativeTd3`] (gemm called directly) on one thread, updates/s.
    pub native_one_thread_updates_per_s: f64,
    /// [`NativeTd3`] on `native_threads` row shards, updates/s.
    pub native_updates_per_s: f64,
    /// Row shards (threads) of `native_updates_per_s`: the machine's cores.
    pub native_threads: usize,
}

/// Times `update` over `batches` (in turn) for about `seconds` after four warm-up calls;
/// an even number of calls, so that actor updates are amortised. Returns updates/s.
fn time_updates(batches: &[Batch], seconds: f64, mut update: impl FnMut(&Batch)) -> (u64, f64) {
    for b in batches.iter().take(4) {
        update(b);
    }
    let start = Instant::now();
    let mut updates = 0u64;
    while start.elapsed().as_secs_f64() < seconds || !updates.is_multiple_of(2) {
        update(&batches[updates as usize % batches.len()]);
        updates += 1;
    }
    (updates, start.elapsed().as_secs_f64())
}

/// The burn device named by `GARLA_BURN_BACKEND`: `flex` (the default), or `ndarray` when
/// the crate's `ndarray` feature is on (kept only to measure it against flex).
pub fn backend_from_env() -> (Device, String) {
    #[cfg(feature = "ndarray")]
    if std::env::var("GARLA_BURN_BACKEND").as_deref() == Ok("ndarray") {
        #[allow(deprecated)] // measured side by side with flex, see docs/benchmarks
        let device = Device::ndarray();
        return (device, "ndarray".into());
    }
    (Device::flex(), "flex".into())
}

/// A random batch of the given sizes (uniform observations, actions in [-1, 1], ~10 %
/// rewards and terminations).
pub fn random_batch(batch: usize, obs_dim: usize, action_dim: usize, seed: u64) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut u = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let obs = u(batch * obs_dim);
    let next_obs = u(batch * obs_dim);
    let action = u(batch * action_dim);
    let reward: Vec<f32> = u(batch).iter().map(|v| f32::from(*v > 0.8)).collect();
    Batch {
        size: batch,
        obs_width: obs_dim,
        action_width: action_dim,
        obs,
        action,
        terminated: reward.clone(),
        reward,
        next_obs,
    }
}

/// Times full TD3 updates at the seed's network sizes (256-256, twin critics, policy delay 2)
/// for about `seconds` after a short warm-up.
pub fn bench_updates(batch: usize, seconds: f64, obs_dim: usize, action_dim: usize) -> BenchReport {
    let (device, backend) = backend_from_env();
    let threads = std::env::var("GARLA_LEARNER_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(Td3Config::default().threads);
    let config = Td3Config {
        batch_size: batch,
        threads,
        ..Td3Config::default()
    };
    let hidden = config.hidden;
    let policy_delay = config.policy_delay;
    let td3_of = |threads| {
        let config = Td3Config {
            threads,
            ..config.clone()
        };
        Td3::new(config, obs_dim, action_dim, &device).expect("default config is valid")
    };
    let batches: Vec<Batch> = (0..8)
        .map(|i| random_batch(batch, obs_dim, action_dim, i))
        .collect();
    let mut td3 = td3_of(threads);
    let (updates, elapsed) = time_updates(&batches, seconds, |b| {
        td3.update(b).expect("batch matches the learner");
    });
    // Make sure the work is done (flex is eager; a read also syncs lazy backends).
    let _ = td3.last_losses();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let native_rate = |threads| {
        let mut native = NativeTd3::from_fresh(&td3_of(threads)).expect("a fresh learner");
        let (updates, elapsed) = time_updates(&batches, seconds, |b| {
            native.update(b).expect("batch matches the learner");
        });
        updates as f64 / elapsed
    };
    let native_one_thread_updates_per_s = native_rate(1);
    let native_updates_per_s = native_rate(cores);
    let updates_per_s = updates as f64 / elapsed;
    let flops_per_update = td3_update_flops(batch, obs_dim, action_dim, hidden, policy_delay);
    let gflops_per_s = updates_per_s * flops_per_update / 1e9;
    let gemm_gflops_per_s = gemm_gflops(
        batch,
        hidden[0],
        hidden[1],
        (seconds / 4.0).min(1.0),
        &device,
    );
    let report = BenchReport {
        updates_per_s,
        updates,
        seconds: elapsed,
        obs_dim,
        action_dim,
        batch,
        hidden,
        backend,
        threads: std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all".into()),
        update_threads: threads,
        flops_per_update,
        gflops_per_s,
        gemm_gflops_per_s,
        share_of_gemm: gflops_per_s / gemm_gflops_per_s,
        native_one_thread_updates_per_s,
        native_updates_per_s,
        native_threads: cores,
    };
    info!(updates_per_s = report.updates_per_s, "learner bench");
    report
}

/// Times full TD3 updates of `config` (its engine, threads and batch) for policy inputs of
/// `obs_dim` for about `seconds`: the updates/s `garla bench run` sets beside a run's.
pub fn bench_config_updates(
    config: &Td3Config,
    obs_dim: usize,
    action_dim: usize,
    seconds: f64,
) -> Result<f64, crate::LearnerError> {
    let device = Device::flex();
    let mut td3 = Td3::new(config.clone(), obs_dim, action_dim, &device)?;
    let batches: Vec<Batch> = (0..8)
        .map(|i| random_batch(config.batch_size, obs_dim, action_dim, i))
        .collect();
    let mut failure = None;
    let (updates, elapsed) = time_updates(&batches, seconds, |b| {
        if let Err(e) = td3.update(b) {
            failure.get_or_insert(e);
        }
    });
    let _ = td3.last_losses();
    match failure {
        Some(e) => Err(e),
        None => Ok(updates as f64 / elapsed),
    }
}
