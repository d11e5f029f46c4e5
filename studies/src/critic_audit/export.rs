//! `garla critic-audit --export-pool N`: the audit's data as plain little-endian f32 files, for
//! a TD3 written independently of garla's (docs/results/critic-values/torch_crosscheck.py) to
//! train on the same transitions and be evaluated on the same states.
//!
//! - `pool.f32`: N transitions sampled as the learner samples them (HER relabelling
//!   included), one record each: `s ++ g` (obs width), `a`, `r`, `s' ++ g`, `terminated`.
//! - `eval.f32`: every transition of the newest stored episodes with its own goal, one record
//!   each: `s ++ g`, `a`, steps to the end, the return it earned, garla's `Q1`, `Q2`.
//! - `export.json`: the widths and counts to read them with.

use std::path::Path;

use garla_learner::{Device, Policy, Td3, Td3Config};
use garla_replay::{Batch, ReplayBuffer, StoredEpisode};
use garla_types::GoalReward;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::lockstep::{LockstepRecorder, write_le};
use super::measure::observed_return;
use crate::error::{Context, Result};

/// What `export.json` says of the two files.
#[derive(Debug, Clone, Serialize)]
pub struct ExportInfo {
    /// Width of a policy input `s ++ g`.
    pub obs_width: usize,
    /// Width of an action.
    pub action_width: usize,
    /// Records in `pool.f32` (each `2 · obs_width + action_width + 2` floats).
    pub pool_rows: usize,
    /// Records in `eval.f32` (each `obs_width + action_width + 4` floats).
    pub eval_rows: usize,
    /// The discount the returns were computed with.
    pub gamma: f64,
}

/// Where and how much to export.
#[derive(Debug, Clone, Copy)]
pub struct ExportRequest<'a> {
    /// The folder.
    pub out: &'a Path,
    /// Transitions to sample into `pool.f32`.
    pub pool_rows: usize,
    /// Rows per sampled batch (the run's batch size).
    pub batch_size: usize,
    /// The discount of the returns.
    pub gamma: f64,
}

/// Writes `pool.f32`, `eval.f32` and `export.json` into `request.out`.
pub fn write_export(
    request: ExportRequest<'_>,
    buffer: &mut ReplayBuffer,
    reward_fn: &dyn GoalReward,
    episodes: &[StoredEpisode],
    policy: &Policy,
) -> Result<ExportInfo> {
    let ExportRequest {
        out,
        pool_rows,
        batch_size,
        gamma,
    } = request;
    let mut pool = Vec::new();
    let (mut widths, mut written) = ((0, 0), 0);
    while written < pool_rows {
        let batch = buffer.sample(batch_size.min(pool_rows - written), reward_fn)?;
        let (od, ad) = (batch.obs_width, batch.action_width);
        widths = (od, ad);
        for i in 0..batch.size {
            pool.extend_from_slice(&batch.obs[i * od..(i + 1) * od]);
            pool.extend_from_slice(&batch.action[i * ad..(i + 1) * ad]);
            pool.push(batch.reward[i]);
            pool.extend_from_slice(&batch.next_obs[i * od..(i + 1) * od]);
            pool.push(batch.terminated[i]);
        }
        written += batch.size;
    }
    let mut eval = Vec::new();
    let mut eval_rows = 0;
    for episode in episodes {
        let pairs = policy.q_values(&episode.inputs, &episode.actions)?;
        for (t, pair) in pairs.iter().enumerate() {
            eval.extend_from_slice(&episode.inputs[t]);
            eval.extend_from_slice(&episode.actions[t]);
            eval.push((episode.len() - t) as f32);
            eval.push(observed_return(episode, t, gamma) as f32);
            eval.extend_from_slice(&pair[..2]);
            eval_rows += 1;
        }
    }
    let info = ExportInfo {
        obs_width: widths.0,
        action_width: widths.1,
        pool_rows: written,
        eval_rows,
        gamma,
    };
    for (name, floats) in [("pool.f32", &pool), ("eval.f32", &eval)] {
        write_le(&out.join(name), floats)?;
    }
    let path = out.join("export.json");
    std::fs::write(&path, serde_json::to_string_pretty(&info)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(info)
}

/// Trains a fresh TD3 of `config` (garla's own, from its seed) on `updates` batches drawn
/// uniformly from `out/pool.f32`, as the PyTorch cross-check trains its own, and writes its
/// `Q1`, `Q2` on the states of `out/eval.f32` as `out/eval-offline.f32` (two floats a row):
/// the same offline regime for both implementations, so that a difference between them is
/// the code's and not the regime's. With `lockstep = Some(dense)`, every batch, smoothing
/// noise (drawn by the recorder, not the learner), loss and the parameter snapshots of
/// [`LockstepRecorder::is_snapshot`] are written to `out/lockstep/` ([`super::lockstep`]), for
/// another implementation to replay.
pub fn train_offline(
    out: &Path,
    config: &Td3Config,
    info: &ExportInfo,
    updates: u64,
    lockstep: Option<u64>,
) -> Result<()> {
    let (od, ad) = (info.obs_width, info.action_width);
    let pool = read_le(&out.join("pool.f32"))?;
    let width = 2 * od + ad + 2;
    let rows = pool.len() / width;
    let mut td3 = Td3::new(config.clone(), od, ad, &Device::flex())?;
    let mut recorder = lockstep
        .map(|dense| LockstepRecorder::create(out, &td3, updates, dense))
        .transpose()?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x00FF_11AE);
    let mut batch = Batch::with_capacity(config.batch_size, od, ad);
    let mut picked = Vec::with_capacity(config.batch_size);
    for _ in 0..updates {
        batch.clear();
        picked.clear();
        for _ in 0..config.batch_size {
            let row = rng.random_range(0..rows);
            picked.push(row as u32);
            push_pool_row(&mut batch, &pool[row * width..][..width]);
        }
        match recorder.as_mut() {
            Some(recorder) => recorder.update(&mut td3, &batch, &picked)?,
            None => td3.update(&batch)?,
        }
    }
    if let Some(recorder) = recorder {
        recorder.finish(&td3)?;
    }
    let eval = read_le(&out.join("eval.f32"))?;
    let eval_width = od + ad + 4;
    let states: Vec<Vec<f32>> = eval.chunks(eval_width).map(|r| r[..od].to_vec()).collect();
    let actions: Vec<Vec<f32>> = eval
        .chunks(eval_width)
        .map(|r| r[od..od + ad].to_vec())
        .collect();
    let q = td3.policy().q_values(&states, &actions)?;
    let q: Vec<f32> = q.iter().flat_map(|p| p[..2].to_vec()).collect();
    write_le(&out.join("eval-offline.f32"), &q)
}

/// Appends one `pool.f32` record (`s ++ g`, `a`, `r`, `s' ++ g`, `terminated`) to `batch`,
/// whose widths say where each part ends.
pub(super) fn push_pool_row(batch: &mut Batch, record: &[f32]) {
    let (od, ad) = (batch.obs_width, batch.action_width);
    batch.obs.extend_from_slice(&record[..od]);
    batch.action.extend_from_slice(&record[od..od + ad]);
    batch.reward.push(record[od + ad]);
    batch
        .next_obs
        .extend_from_slice(&record[od + ad + 1..2 * od + ad + 1]);
    batch.terminated.push(record[2 * od + ad + 1]);
    batch.size += 1;
}

/// Reads a file of little-endian f32.
fn read_le(path: &Path) -> Result<Vec<f32>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}
