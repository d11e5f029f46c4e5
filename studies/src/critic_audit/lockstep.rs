//! `garla critic-audit --lockstep`: the offline TD3 of `--offline-updates` with every random
//! draw written down, so that another implementation can replay the same computation from
//! the same weights and be compared with garla's update by update
//! (docs/results/critic-values/torch_lockstep.py).
//!
//! `OUT/lockstep/` holds:
//! - `params.json`: the tensors' names, shapes and offsets, the snapshot updates, the
//!   hyper-parameters;
//! - `params-K.f32`: every parameter ([`Td3::named_parameters`]) after K updates (K = 0 is
//!   the initialisation);
//! - `indices.u32`: each update's batch, as rows of `pool.f32`;
//! - `noise.f32`: each update's target smoothing noise (clipped), `batch × action` values;
//! - `losses.f32`: each update's critic loss and actor loss (NaN where the actor did not
//!   move).

use std::path::{Path, PathBuf};

use garla_learner::td3::clipped_noise;
use garla_learner::{Td3, Td3Config};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::{Context, Result};

/// One tensor's place in a `params-K.f32` file.
#[derive(Debug, Clone, Serialize)]
pub struct TensorEntry {
    /// `actor.w1`, …, `qf_target.b3`.
    pub name: String,
    /// Its dimensions (`w` is `[in, out]`; the critics' are behind the member axis).
    pub shape: Vec<usize>,
    /// Its first float's index in the file.
    pub offset: usize,
}

/// `params.json`.
#[derive(Debug, Clone, Serialize)]
pub struct LockstepInfo {
    /// The tensors, in file order.
    pub tensors: Vec<TensorEntry>,
    /// The updates after which the parameters were written.
    pub snapshots: Vec<u64>,
    /// Updates made.
    pub updates: u64,
    /// The TD3 settings (learning rates, γ, τ, delay, noise, hidden widths, seed).
    pub td3: Td3Config,
}

/// Writes the draws and snapshots of one offline training as it runs.
pub struct LockstepRecorder {
    dir: PathBuf,
    updates: u64,
    noise_rng: ChaCha8Rng,
    indices: Vec<u32>,
    noise: Vec<f32>,
    losses: Vec<f32>,
    snapshots: Vec<u64>,
    dense: u64,
}

impl LockstepRecorder {
    /// A recorder writing into `out/lockstep/` for a training of `updates` updates of `td3`,
    /// whose initial parameters it writes at once; its noise comes from its own stream of the
    /// learner's seed; it writes the parameters after each of the first `dense` updates and
    /// then sparsely ([`Self::is_snapshot`]).
    pub fn create(out: &Path, td3: &Td3, updates: u64, dense: u64) -> Result<Self> {
        let dir = out.join("lockstep");
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let mut recorder = Self {
            dir,
            updates,
            noise_rng: ChaCha8Rng::seed_from_u64(td3.config().seed ^ 0x010C_57E9),
            indices: Vec::new(),
            noise: Vec::new(),
            losses: Vec::new(),
            snapshots: Vec::new(),
            dense,
        };
        recorder.snapshot(td3)?;
        Ok(recorder)
    }

    /// Whether the parameters are written after `update` updates: every one of the first
    /// `dense` (at least 3), every power of ten, every thousandth and the last.
    pub fn is_snapshot(&self, update: u64) -> bool {
        update <= self.dense.max(3)
            || update == 10
            || update == 100
            || update.is_multiple_of(1000)
            || update == self.updates
    }

    /// Draws the next update's smoothing noise, makes the update and records it.
    pub fn update(
        &mut self,
        td3: &mut Td3,
        batch: &garla_replay::Batch,
        rows: &[u32],
    ) -> Result<()> {
        let c = td3.config();
        let noise = clipped_noise(
            batch.size * td3.action_dim(),
            c.policy_noise,
            c.noise_clip,
            &mut self.noise_rng,
        );
        td3.update_with_noise(batch, &noise)?;
        let losses = td3.last_losses().expect("an update was made");
        let actor_moved = td3.updates().is_multiple_of(td3.config().policy_delay);
        self.losses.push(losses.qf_loss);
        self.losses.push(if actor_moved {
            losses.actor_loss
        } else {
            f32::NAN
        });
        self.indices.extend_from_slice(rows);
        self.noise.extend(noise);
        if self.is_snapshot(td3.updates()) {
            self.snapshot(td3)?;
        }
        Ok(())
    }

    /// Writes `params-K.f32` for the learner's current K updates.
    pub fn snapshot(&mut self, td3: &Td3) -> Result<()> {
        let values: Vec<f32> = td3
            .named_parameters()
            .into_iter()
            .flat_map(|t| t.values)
            .collect();
        write_le(
            &self.dir.join(format!("params-{}.f32", td3.updates())),
            &values,
        )?;
        self.snapshots.push(td3.updates());
        Ok(())
    }

    /// Writes the draws, the losses and `params.json`.
    pub fn finish(self, td3: &Td3) -> Result<()> {
        let indices: Vec<u8> = self.indices.iter().flat_map(|v| v.to_le_bytes()).collect();
        let path = self.dir.join("indices.u32");
        std::fs::write(&path, indices)
            .with_context(|| format!("cannot write {}", path.display()))?;
        write_le(&self.dir.join("noise.f32"), &self.noise)?;
        write_le(&self.dir.join("losses.f32"), &self.losses)?;
        let mut offset = 0;
        let tensors = td3
            .named_parameters()
            .into_iter()
            .map(|t| {
                let entry = TensorEntry {
                    name: t.name,
                    shape: t.shape,
                    offset,
                };
                offset += t.values.len();
                entry
            })
            .collect();
        let info = LockstepInfo {
            tensors,
            snapshots: self.snapshots,
            updates: td3.updates(),
            td3: td3.config().clone(),
        };
        let path = self.dir.join("params.json");
        std::fs::write(&path, serde_json::to_string_pretty(&info)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(())
    }
}

/// Writes `values` as little-endian f32.
pub(crate) fn write_le(path: &Path, values: &[f32]) -> Result<()> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}
