//! `garla critic-audit`: are a run's critics in the range of the values they estimate?
//!
//! With rewards of 0 or 1 and termination on success every true value lies in `[0, 1]`, and
//! a stored transition `T − t` steps from the end of a successful episode earned exactly
//! `γ^(T−1−t)`. The audit loads a checkpoint's critics and replay buffer and measures
//! ([`measure`]): the critics at the newest stored transitions against those returns, by
//! steps to the end (`steps_to_end.csv`), and the parts of TD3's target on batches sampled
//! as the learner samples them (HER relabelling included): the twin targets' minimum against
//! their mean, the share of targets below 0, and every row whose reward and termination
//! contradict each other. docs/results/critic-values.md is what it found.

use std::path::PathBuf;

use garla_envs::GoalRule;
use garla_replay::{ReplayBuffer, ReplayDims};
use garla_types::GoalReward;
use serde::Serialize;

use crate::error::{Context, Result, bail};
use crate::truth::{OpenedCheckpoint, open_checkpoint};

pub use measure::{
    StepsToEndRow, StoredValues, TargetParts, TargetSampling, stored_values, target_parts,
};

mod export;
mod lockstep;
mod measure;

/// What `garla critic-audit` is asked to do (its command-line options).
#[derive(Debug, Clone, clap::Args)]
pub struct AuditOptions {
    /// The run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// A checkpoint folder of that run (default: its newest, `RUN/checkpoint`).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// The newest stored episodes whose transitions are compared with their returns.
    #[arg(long, default_value_t = 200)]
    pub episodes: usize,
    /// Batches (of the run's batch size) sampled for the target's parts.
    #[arg(long, default_value_t = 40)]
    pub batches: usize,
    /// The target smoothing noise's σ for the target's parts (default: the run's
    /// `policy_noise`); 0 shows how much of the twins' disagreement that noise causes.
    #[arg(long)]
    pub policy_noise: Option<f32>,
    /// Seed of the target smoothing noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The folder to write `steps_to_end.csv` and `audit.json` to.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write N transitions sampled as the learner samples them (`pool.f32`) and the
    /// newest episodes' transitions with garla's critics (`eval.f32`), for a TD3 written
    /// independently of garla's (docs/results/critic-values/torch_crosscheck.py).
    #[arg(long, value_name = "N")]
    pub export_pool: Option<usize>,
    /// With --export-pool: also train a fresh TD3 of the run's config for N updates on
    /// batches drawn uniformly from that pool, as the cross-check trains its PyTorch TD3, and
    /// write its critics on the eval states (`eval-offline.f32`).
    #[arg(long, value_name = "N", requires = "export_pool")]
    pub offline_updates: Option<u64>,
    /// The seed of that offline TD3's networks and sampling (default: the run's
    /// `[learner.td3] seed`).
    #[arg(long, requires = "offline_updates")]
    pub offline_seed: Option<u64>,
    /// With --offline-updates: write that training's every batch, smoothing noise, loss and
    /// parameter snapshots to `OUT/lockstep/`, for another implementation to replay from the
    /// same weights (docs/results/critic-values/torch_lockstep.py).
    #[arg(long, requires = "offline_updates")]
    pub lockstep: bool,
    /// With --lockstep: write the parameters after every one of the first N updates (they
    /// are 1.8 MB each at 256-256; later ones are written every 1,000), to find the update
    /// where the implementations part (docs/results/critic-values/lockstep_divergence.py).
    #[arg(long, value_name = "N", default_value_t = 3, requires = "lockstep")]
    pub lockstep_dense: u64,
}

/// What `garla critic-audit` prints (and writes as `audit.json`).
#[derive(Debug, Clone, Serialize)]
pub struct AuditReport {
    /// The checkpoint audited.
    pub checkpoint: String,
    /// Its critic updates.
    pub updates: u64,
    /// Its policy version (actor updates).
    pub policy_version: u64,
    /// Episodes the run had stored when the checkpoint was written.
    pub run_episodes: u64,
    /// The target smoothing noise's σ used for the target's parts.
    pub policy_noise: f32,
    /// The run's `[learner.td3] target_clip` (absent: the seed's TD3).
    pub target_clip: Option<[f32; 2]>,
    /// The critics against the returns of the newest stored episodes.
    pub stored: StoredValues,
    /// The parts of TD3's target on sampled batches.
    pub targets: TargetParts,
    /// The folder written.
    pub out: String,
}

/// Runs `garla critic-audit`.
pub fn run(options: &AuditOptions) -> Result<AuditReport> {
    if options.episodes == 0 || options.batches == 0 {
        bail!("--episodes and --batches must both be at least 1");
    }
    if let Some(sigma) = options.policy_noise
        && !(sigma.is_finite() && sigma >= 0.0)
    {
        bail!("--policy-noise is {sigma}; it must be a finite σ of at least 0");
    }
    let OpenedCheckpoint {
        config,
        dir,
        files,
        restored,
        ..
    } = open_checkpoint(&options.run, options.checkpoint.as_deref())?;
    let td3 = &restored.td3;
    let rule = GoalRule::for_config(&config.env);
    let goal_dim = rule.goal_dim();
    let Some(obs_dim) = td3.obs_dim().checked_sub(goal_dim) else {
        bail!(
            "checkpoint {} holds a policy for inputs of {}, fewer than the goal of task {} \
             ({goal_dim}): pass a checkpoint of this run",
            dir.display(),
            td3.obs_dim(),
            config.env.task.name()
        );
    };
    let dims = ReplayDims {
        obs_dim,
        goal_dim,
        action_dim: td3.action_dim(),
    };
    let mut buffer =
        ReplayBuffer::read_snapshot_for(&mut files.replay.as_slice(), &config.learner.replay, dims)
            .with_context(|| format!("cannot read {}", dir.join("replay.bin").display()))?;
    let c = td3.config();
    let episodes = buffer.newest_episodes(options.episodes);
    let policy = td3.policy();
    let (stored, rows) = stored_values(&policy, &episodes, f64::from(c.gamma))?;
    let sampling = TargetSampling {
        batches: options.batches,
        batch_size: c.batch_size.min(buffer.len()),
        gamma: c.gamma,
        policy_noise: options.policy_noise.unwrap_or(c.policy_noise),
        noise_clip: c.noise_clip,
        seed: options.seed,
    };
    let targets = target_parts(&policy, &td3.target_policy(), &mut buffer, &rule, sampling)?;
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("cannot create {}", options.out.display()))?;
    crate::write_csv(&options.out.join("steps_to_end.csv"), &rows)?;
    if let Some(pool_rows) = options.export_pool {
        let request = export::ExportRequest {
            out: &options.out,
            pool_rows,
            batch_size: sampling.batch_size,
            gamma: f64::from(c.gamma),
        };
        let info = export::write_export(request, &mut buffer, &rule, &episodes, &policy)?;
        if let Some(updates) = options.offline_updates {
            let mut config = c.clone();
            config.seed = options.offline_seed.unwrap_or(c.seed);
            export::train_offline(
                &options.out,
                &config,
                &info,
                updates,
                options.lockstep.then_some(options.lockstep_dense),
            )?;
        }
    }
    let report = AuditReport {
        checkpoint: dir.display().to_string(),
        updates: td3.updates(),
        policy_version: td3.policy_version(),
        run_episodes: files.counters.episodes,
        policy_noise: sampling.policy_noise,
        target_clip: c.target_clip,
        stored,
        targets,
        out: options.out.display().to_string(),
    };
    let json = options.out.join("audit.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("cannot write {}", json.display()))?;
    Ok(report)
}

#[cfg(test)]
#[path = "measure_tests.rs"]
mod tests;
