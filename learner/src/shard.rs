//! Data parallelism for one TD3 update: the batch is split into row shards, each shard's
//! loss and gradients are computed on its own thread, and the optimizer sums the gradients
//! (burn's `MultiGradientsParams`) before a single Adam step.

use burn::optim::{GradientsParams, MultiGradientsParams};
use burn::tensor::{Device, Tensor};
use garla_replay::Batch;

use crate::{LearnerError, Td3};

/// The rows of one shard of a batch, on the host, with what the shard's loss needs.
pub(crate) struct ShardCtx {
    pub(crate) obs: Vec<f32>,
    pub(crate) action: Vec<f32>,
    pub(crate) reward: Vec<f32>,
    pub(crate) next_obs: Vec<f32>,
    pub(crate) terminated: Vec<f32>,
    pub(crate) rows: usize,
    pub(crate) batch: usize,
    pub(crate) obs_dim: usize,
    pub(crate) action_dim: usize,
    pub(crate) gamma: f32,
    pub(crate) target_clip: Option<[f32; 2]>,
    pub(crate) device: Device,
}

impl Td3 {
    pub(crate) fn shard_ctx(&self, batch: &Batch, start: usize, rows: usize) -> ShardCtx {
        let (od, ad) = (self.obs_dim, self.action_dim);
        ShardCtx {
            obs: batch.obs[start * od..(start + rows) * od].to_vec(),
            action: batch.action[start * ad..(start + rows) * ad].to_vec(),
            reward: batch.reward[start..start + rows].to_vec(),
            next_obs: batch.next_obs[start * od..(start + rows) * od].to_vec(),
            terminated: batch.terminated[start..start + rows].to_vec(),
            rows,
            batch: batch.size,
            obs_dim: od,
            action_dim: ad,
            gamma: self.config.gamma,
            target_clip: self.config.target_clip,
            device: self.device.clone(),
        }
    }
}

/// `(start, rows)` of `threads` near-equal shards of `batch` rows.
pub(crate) fn shard_rows(batch: usize, threads: usize) -> Vec<(usize, usize)> {
    let n = threads.clamp(1, batch.max(1));
    (0..n)
        .map(|i| (i * batch / n, (i + 1) * batch / n - i * batch / n))
        .collect()
}

/// Runs the shard jobs (the first on this thread, the others on scoped threads) and gathers
/// their gradients (summed by the optimizer) and the sum of their losses.
pub(crate) fn run_shards<F>(mut jobs: Vec<F>) -> (MultiGradientsParams, Tensor<1>)
where
    F: FnOnce() -> (GradientsParams, Tensor<1>, Device) + Send,
{
    let first = jobs.remove(0);
    let mut results = Vec::with_capacity(jobs.len() + 1);
    std::thread::scope(|scope| {
        let handles: Vec<_> = jobs.into_iter().map(|job| scope.spawn(job)).collect();
        results.push(first());
        for h in handles {
            results.push(h.join().expect("a TD3 shard thread panicked"));
        }
    });
    let mut grads = MultiGradientsParams::default();
    let mut losses = Vec::with_capacity(results.len());
    for (g, l, device) in results {
        grads.grads.push((g, device));
        losses.push(l);
    }
    let loss = losses.into_iter().reduce(|acc, l| acc + l);
    (grads, loss.expect("at least one shard"))
}

/// A batch's row widths and the smoothing noise's length, against the learner's sizes.
pub(crate) fn check_batch_shape(
    batch: &Batch,
    obs_dim: usize,
    action_dim: usize,
    noise: &[f32],
) -> Result<(), LearnerError> {
    for (what, expected, got) in [
        ("batch.obs row", obs_dim, batch.obs_width),
        ("batch.action row", action_dim, batch.action_width),
    ] {
        if got != expected {
            return Err(LearnerError::Dimension {
                what,
                expected,
                got,
                hint: "build the replay buffer with the same dimensions as the learner",
            });
        }
    }
    if noise.len() != batch.size * action_dim {
        return Err(LearnerError::Dimension {
            what: "target smoothing noise",
            expected: batch.size * action_dim,
            got: noise.len(),
            hint: "pass batch.size × action_dim noise values",
        });
    }
    Ok(())
}
