//! TD3: Twin Delayed Deep Deterministic policy gradient (Fujimoto, van Hoof & Meger 2018,
//! "Addressing Function Approximation Error in Actor-Critic Methods", Algorithm 1).
//!
//! Names follow the paper and CleanRL's `td3_continuous_action.py`: `actor` (π_φ),
//! `actor_target` (π_φ'), `qf1`/`qf2` (Q_θ1, Q_θ2), `qf1_target`/`qf2_target` (Q_θ'1, Q_θ'2),
//! `policy_noise` (σ̃), `noise_clip` (c), `policy_delay` (d), `tau` (τ), `gamma` (γ).
//! The twin critics are one [`EnsembleMlp3`] `qf` whose member 0 is `qf1` and member 1 is
//! `qf2` (and `qf_target` holds `qf1_target`, `qf2_target`): the same maths, one batched
//! matmul instead of two. Actions live in `[-1, 1]` (tanh output; the environment scales).

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use garla_replay::Batch;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::LearnerError;
use crate::native::NativeTd3;
use crate::policy::Policy;
use crate::shard::{ShardCtx, check_batch_shape, run_shards, shard_rows};
use garla_nets::{EnsembleMlp3, Mlp3, NamedTensor, matrix, to_vec};

/// TD3 hyper-parameters (TOML table `[td3]`); defaults are the seed's door values (§5.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// Actor learning rate (seed: 3e-5 door, 3e-6 switch).
    pub actor_lr: f64,
    /// Critic learning rate (seed: 3e-5 door, 3e-6 switch).
    pub critic_lr: f64,
    /// Discount γ.
    pub gamma: f32,
    /// Polyak rate τ of the target networks.
    pub tau: f32,
    /// Transitions per update.
    pub batch_size: usize,
    /// Critic updates per actor-and-target update (d).
    pub policy_delay: u64,
    /// Std of the target policy smoothing noise (σ̃).
    pub policy_noise: f32,
    /// Clip of the target policy smoothing noise (c).
    pub noise_clip: f32,
    /// Std of the Gaussian exploration noise added to actions when exploring.
    pub exploration_noise: f32,
    /// Hidden layer widths of the actor and of each critic.
    pub hidden: [usize; 2],
    /// Seed of the initial weights and of the smoothing noise.
    pub seed: u64,
    /// Threads one update uses (data parallel over row shards of the batch; 1 = none).
    pub threads: usize,
    /// Clip the TD target `y` to `[low, high]` (off by default: the seed's TD3 does not).
    /// With rewards of 0 or 1 and termination on success every true value lies in `[0, 1]`,
    /// so `[0.0, 1.0]` keeps the critics' targets there; OpenAI baselines' HER clips its
    /// targets the same way (`clip_return`). docs/results/critic-values.md measures it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_clip: Option<[f32; 2]>,
    /// Which implementation computes the update: `"burn"` (the default: burn's autodiff) or
    /// `"native"` ([`crate::NativeTd3`]: the same maths on gemm directly, about twice as fast
    /// on two cores; docs/benchmarks-learner.md). Floats differ between the two at the 1e-7
    /// level, so a run's numbers depend on it.
    #[serde(skip_serializing_if = "Engine::is_burn")]
    pub engine: Engine,
}

/// The implementation of [`Td3::update`] (`[learner.td3] engine`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// burn's autodiff on the flex backend.
    #[default]
    Burn,
    /// [`crate::NativeTd3`], on `threads` row shards.
    Native,
}

impl Engine {
    fn is_burn(&self) -> bool {
        *self == Engine::Burn
    }
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            actor_lr: 3e-5,
            critic_lr: 3e-5,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 256,
            policy_delay: 2,
            policy_noise: 0.2,
            noise_clip: 0.5,
            exploration_noise: 0.1,
            hidden: [256, 256],
            seed: 0,
            threads: 1,
            target_clip: None,
            engine: Engine::Burn,
        }
    }
}

impl Td3Config {
    /// Checks value ranges; the error names the offending key.
    pub fn validate(&self) -> Result<(), LearnerError> {
        let bad = |key, problem: String| Err(LearnerError::InvalidConfig { key, problem });
        for (key, lr) in [
            ("td3.actor_lr", self.actor_lr),
            ("td3.critic_lr", self.critic_lr),
        ] {
            if !(lr.is_finite() && lr > 0.0) {
                return bad(key, format!("is {lr}; it must be > 0 (seed: 3e-5 door)"));
            }
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(
                "td3.gamma",
                format!("is {}; it must be in [0, 1]", self.gamma),
            );
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("td3.tau", format!("is {}; it must be in (0, 1]", self.tau));
        }
        if self.batch_size == 0 {
            return bad("td3.batch_size", "is 0; it must be ≥ 1".into());
        }
        if self.policy_delay == 0 {
            return bad("td3.policy_delay", "is 0; it must be ≥ 1 (TD3: 2)".into());
        }
        for (key, v) in [
            ("td3.policy_noise", self.policy_noise),
            ("td3.noise_clip", self.noise_clip),
            ("td3.exploration_noise", self.exploration_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("is {v}; it must be ≥ 0"));
            }
        }
        if self.hidden.contains(&0) {
            return bad("td3.hidden", "has a 0 width; use e.g. [256, 256]".into());
        }
        if let Some(w) = self.hidden.iter().find(|&&w| w > crate::MAX_LAYER_WIDTH) {
            return bad(
                "td3.hidden",
                format!(
                    "has a width of {w}, above the {} that every receiver of the policy \
                     accepts",
                    crate::MAX_LAYER_WIDTH
                ),
            );
        }
        if let Some([low, high]) = self.target_clip
            && !(low.is_finite() && high.is_finite() && low < high)
        {
            return bad(
                "td3.target_clip",
                format!(
                    "is [{low}, {high}]; it must be two finite numbers [low, high] with low < high"
                ),
            );
        }
        if self.threads == 0 || self.threads > self.batch_size {
            return bad(
                "td3.threads",
                format!("is {}; it must be in 1..=batch_size", self.threads),
            );
        }
        Ok(())
    }
}

/// The clipped double-Q target of TD3 (paper eq. 10 with terminal masking):
/// `y = r + γ (1 − terminated) min(qf1_target, qf2_target)`.
///
/// `qf_next_target` is `[2, batch, 1]` (member 0 = `qf1_target(s', ã)`, member 1 =
/// `qf2_target(s', ã)`); `reward`, `terminated` are `[batch, 1]`. With `clip = Some([low,
/// high])` (the `target_clip` option, not the seed's) `y` is clamped to that range.
pub fn clipped_double_q_target(
    reward: Tensor<2>,
    terminated: Tensor<2>,
    qf_next_target: Tensor<3>,
    gamma: f32,
    clip: Option<[f32; 2]>,
) -> Tensor<2> {
    let [_, batch, _] = qf_next_target.dims();
    // CRUCIAL: the *minimum* of the twin targets (clipped double-Q) against over-estimation.
    let min_qf_next_target = qf_next_target.min_dim(0).reshape([batch, 1]);
    // CRUCIAL: no bootstrap where the episode *terminated* (goal reached). Time-limit
    // truncation is not in this mask, so truncated transitions bootstrap from s'.
    let not_done = terminated.neg().add_scalar(1.0);
    let y = reward + not_done.mul(min_qf_next_target).mul_scalar(gamma);
    match clip {
        Some([low, high]) => y.clamp(low, high),
        None => y,
    }
}

/// What the smoothing-noise stream's seed is XORed with (`seed ^ NOISE_STREAM`).
pub(crate) const NOISE_STREAM: u64 = 0x7d3_5eed;

/// `n` values of [`clipped_noise`] with `config`'s `policy_noise` and `noise_clip`: one
/// update's draw, the same for [`Td3`] and [`crate::NativeTd3`].
pub(crate) fn smoothing_noise(config: &Td3Config, n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    clipped_noise(n, config.policy_noise, config.noise_clip, rng)
}

/// Target policy smoothing noise: `clip(N(0, policy_noise), −noise_clip, noise_clip)`.
pub fn clipped_noise(
    n: usize,
    policy_noise: f32,
    noise_clip: f32,
    rng: &mut ChaCha8Rng,
) -> Vec<f32> {
    if policy_noise == 0.0 {
        return vec![0.0; n];
    }
    let normal = Normal::new(0.0, policy_noise).expect("std validated ≥ 0");
    // CRUCIAL: the smoothing noise is clipped *before* it is added to the target action.
    (0..n)
        .map(|_| normal.sample(rng).clamp(-noise_clip, noise_clip))
        .collect()
}

/// The actor `π_φ(s) = tanh(mlp(s))`, actions in `[-1, 1]`.
pub(crate) fn pi(actor: &Mlp3, observations: Tensor<2>) -> Tensor<2> {
    actor.forward(observations).tanh()
}

/// What one [`Td3::update`] reports (losses are read lazily by [`Td3::last_losses`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Losses {
    /// `qf1_loss + qf2_loss` (each the mean squared TD error) of the last critic update.
    pub qf_loss: f32,
    /// `−mean qf1(s, actor(s))` of the last actor update (NaN before the first one).
    pub actor_loss: f32,
}

/// The TD3 learner: online and target networks, their Adam optimizers and counters.
pub struct Td3 {
    pub(crate) config: Td3Config,
    pub(crate) obs_dim: usize,
    pub(crate) action_dim: usize,
    pub(crate) device: Device,
    pub(crate) actor: Mlp3,
    pub(crate) actor_target: Mlp3,
    pub(crate) qf: EnsembleMlp3,
    pub(crate) qf_target: EnsembleMlp3,
    pub(crate) actor_optimizer: ModuleOptimizer,
    pub(crate) q_optimizer: ModuleOptimizer,
    pub(crate) rng: ChaCha8Rng,
    /// Critic updates done (the paper's `t` counting gradient steps).
    pub(crate) updates: u64,
    /// Actor (and target) updates done; also the policy version.
    pub(crate) actor_updates: u64,
    last_qf_loss: Option<Tensor<1>>,
    last_actor_loss: Option<Tensor<1>>,
    /// With `engine = "native"`: the learner that makes the updates; the burn fields above
    /// then hold the starting weights and only lend their parameter ids to [`Td3::burn_module`].
    pub(crate) native: Option<NativeTd3>,
}

impl std::fmt::Debug for Td3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Td3")
            .field("config", &self.config)
            .field("obs_dim", &self.obs_dim)
            .field("action_dim", &self.action_dim)
            .field("updates", &self.updates)
            .field("actor_updates", &self.actor_updates)
            .finish_non_exhaustive()
    }
}

impl Td3 {
    /// A fresh learner for policy inputs of `obs_dim` (observation + goal) and actions of
    /// `action_dim`, training with autodiff on `device` (e.g. `Device::flex()`).
    pub fn new(
        config: Td3Config,
        obs_dim: usize,
        action_dim: usize,
        device: &Device,
    ) -> Result<Self, LearnerError> {
        config.validate()?;
        let device = device.clone().autodiff();
        let mut init = ChaCha8Rng::seed_from_u64(config.seed);
        let actor = Mlp3::new(obs_dim, config.hidden, action_dim, &mut init, &device);
        let qf = EnsembleMlp3::new(
            2,
            obs_dim + action_dim,
            config.hidden,
            1,
            &mut init,
            &device,
        );
        // Target networks start as copies (θ' ← θ, φ' ← φ) and never need gradients.
        let actor_target = actor.valid();
        let qf_target = qf.valid();
        let adam = AdamConfig::new().with_epsilon(1e-8);
        let mut td3 = Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ NOISE_STREAM),
            config,
            obs_dim,
            action_dim,
            device,
            actor,
            actor_target,
            qf,
            qf_target,
            actor_optimizer: adam.init(),
            q_optimizer: adam.init(),
            updates: 0,
            actor_updates: 0,
            last_qf_loss: None,
            last_actor_loss: None,
            native: None,
        };
        if td3.config.engine == Engine::Native {
            td3.native = Some(NativeTd3::from_fresh(&td3)?);
        }
        Ok(td3)
    }

    /// The configuration.
    pub fn config(&self) -> &Td3Config {
        &self.config
    }

    /// Policy input width (observation + goal).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Critic updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Version of the current policy: the number of actor updates done.
    pub fn policy_version(&self) -> u64 {
        self.actor_updates
    }

    /// The module a shard differentiates: itself for one shard; with several, a fork, whose
    /// parameters are fresh autodiff leaves (same ids) so that each shard builds its own
    /// autodiff graph (burn locks a graph during backward; shared leaves would share it).
    fn shard_copy<M: Module>(&self, module: &M, shards: usize) -> M {
        if shards > 1 {
            module.clone().fork(&self.device)
        } else {
            module.clone()
        }
    }

    /// One TD3 iteration on a sampled batch (Algorithm 1, inner loop): a critic update, and
    /// every `policy_delay` critic updates an actor update and the Polyak target updates.
    ///
    /// With `threads = 2` the batch is split in two row shards whose losses and gradients are
    /// computed on two threads and summed before the single Adam step (data parallelism: the
    /// same update up to floating-point summation order).
    pub fn update(&mut self, batch: &Batch) -> Result<(), LearnerError> {
        // Host-side noise for the whole batch, so that the result does not depend on sharding.
        let noise = smoothing_noise(&self.config, batch.size * self.action_dim, &mut self.rng);
        self.update_with_noise(batch, &noise)
    }

    /// [`Td3::update`] with the target smoothing noise given (`batch.size × action_dim`
    /// values, row-major, already clipped) instead of drawn from the learner's own stream:
    /// an implementation outside garla fed the same batches and noise must then compute the
    /// same update (docs/results/critic-values/torch_lockstep.py).
    pub fn update_with_noise(&mut self, batch: &Batch, noise: &[f32]) -> Result<(), LearnerError> {
        check_batch_shape(batch, self.obs_dim, self.action_dim, noise)?;
        if let Some(native) = &mut self.native {
            native.update_with_noise(batch, noise)?;
            (self.updates, self.actor_updates) = (native.updates(), native.actor_updates());
            return Ok(());
        }
        let b = batch.size;
        let ad = self.action_dim;
        let shards = shard_rows(b, self.config.threads);

        // ---- Critic update: both critics regress on the same clipped double-Q target y. ----
        let jobs: Vec<_> = shards
            .iter()
            .map(|&(start, rows)| {
                let ctx = self.shard_ctx(batch, start, rows);
                let noise = noise[start * ad..(start + rows) * ad].to_vec();
                let nets = (
                    self.actor_target.clone(),
                    self.qf_target.clone(),
                    self.shard_copy(&self.qf, shards.len()),
                );
                move || critic_shard(ctx, noise, nets)
            })
            .collect();
        let (grads, qf_loss) = run_shards(jobs);
        self.qf = self
            .q_optimizer
            .step_multi(self.config.critic_lr, self.qf.clone(), grads);
        self.last_qf_loss = Some(qf_loss);
        self.updates += 1;

        // CRUCIAL: delayed policy updates: the actor and the targets move every `policy_delay`.
        if self.updates.is_multiple_of(self.config.policy_delay) {
            let jobs: Vec<_> = shards
                .iter()
                .map(|&(start, rows)| {
                    let ctx = self.shard_ctx(batch, start, rows);
                    // The critic is frozen for the actor loss: gradients reach the action, not θ.
                    let nets = (
                        self.shard_copy(&self.actor, shards.len()),
                        self.shard_copy(&self.qf, shards.len()).no_grad(),
                    );
                    move || actor_shard(ctx, nets)
                })
                .collect();
            let (grads, actor_loss) = run_shards(jobs);
            self.actor =
                self.actor_optimizer
                    .step_multi(self.config.actor_lr, self.actor.clone(), grads);
            self.last_actor_loss = Some(actor_loss);
            self.actor_updates += 1;

            // Polyak averaging: θ' ← τθ + (1 − τ)θ', φ' ← τφ + (1 − τ)φ'.
            let tau = self.config.tau;
            self.qf_target = self.qf_target.clone().soft_update_from(&self.qf, tau);
            self.actor_target = self.actor_target.clone().soft_update_from(&self.actor, tau);
        }
        Ok(())
    }

    /// Every parameter of the actor, the critics and their targets, copied to the host in a
    /// fixed order (`actor.*`, `actor_target.*`, `qf.*`, `qf_target.*`; `qf` member 0 is
    /// `qf1`): for starting another implementation from the same weights and comparing.
    pub fn named_parameters(&self) -> Vec<NamedTensor> {
        match &self.native {
            Some(native) => native.named_parameters(),
            None => self.burn_named_parameters(),
        }
    }

    /// [`Td3::named_parameters`] of the burn fields.
    pub(crate) fn burn_named_parameters(&self) -> Vec<NamedTensor> {
        let mut all = self.actor.named_tensors("actor");
        all.extend(self.actor_target.named_tensors("actor_target"));
        all.extend(self.qf.named_tensors("qf"));
        all.extend(self.qf_target.named_tensors("qf_target"));
        all
    }

    /// Losses of the last update, copied to the host (one device read; call it sparingly).
    pub fn last_losses(&self) -> Option<Losses> {
        if let Some(native) = &self.native {
            return native.last_losses();
        }
        let qf_loss = to_vec(self.last_qf_loss.clone()?)[0];
        let actor_loss = self
            .last_actor_loss
            .clone()
            .map_or(f32::NAN, |t| to_vec(t)[0]);
        Some(Losses {
            qf_loss,
            actor_loss,
        })
    }

    /// A frozen copy of the current actor (and critics), for acting and for WeightGrasp.
    pub fn policy(&self) -> Policy {
        Policy {
            actor: self.burn_module(&self.actor, "actor").valid(),
            qf: self.burn_module(&self.qf, "qf").valid(),
            obs_dim: self.obs_dim,
            action_dim: self.action_dim,
            hidden: self.config.hidden,
            exploration_noise: self.config.exploration_noise,
            version: self.actor_updates,
        }
    }

    /// The target networks (`π_φ'`, `Q_θ'1`, `Q_θ'2`) as a frozen policy, for audits of the TD
    /// target (`garla critic-audit`).
    pub fn target_policy(&self) -> Policy {
        Policy {
            actor: self.burn_module(&self.actor_target, "actor_target"),
            qf: self.burn_module(&self.qf_target, "qf_target"),
            ..self.policy()
        }
    }

    /// `module` (one of the four networks, named `prefix` as in [`Td3::named_parameters`])
    /// as a burn module holding the current weights: itself, or with a native engine its
    /// parameters (same ids) carrying the native weights.
    pub(crate) fn burn_module<const D: usize>(
        &self,
        module: &garla_nets::ThreeLayers<D>,
        prefix: &str,
    ) -> garla_nets::ThreeLayers<D> {
        match &self.native {
            None => module.clone(),
            Some(native) => module
                .clone()
                .with_values(&native.network_parameters(prefix), prefix)
                .expect("native weights fit the networks they were copied from"),
        }
    }

    /// `π(s)` for one policy input, plus `N(0, exploration_noise)` clipped to `[-1, 1]` when
    /// `explore` is set.
    pub fn act(
        &self,
        obs_input: &[f32],
        explore: bool,
        rng: &mut impl Rng,
    ) -> Result<Vec<f32>, LearnerError> {
        self.policy().act(obs_input, explore, rng)
    }

    /// `[Q1(s, π(s)), Q2(s, π(s))]` for each state (WeightGrasp's `q_g`).
    pub fn q_values_of_policy(&self, states: &[Vec<f32>]) -> Result<Vec<Vec<f32>>, LearnerError> {
        self.policy().q_values_of_policy(states)
    }

    /// `[Q1(s, a), Q2(s, a)]` for each state-action pair.
    pub fn q_values(
        &self,
        states: &[Vec<f32>],
        actions: &[Vec<f32>],
    ) -> Result<Vec<Vec<f32>>, LearnerError> {
        self.policy().q_values(states, actions)
    }

    /// The actor's and critics' weights as bytes, for the rollout actors and the classifier
    /// ([`Policy::from_bytes`] reads them).
    pub fn export_policy(&self) -> Result<Vec<u8>, LearnerError> {
        self.policy_snapshot().export()
    }

    /// Errs if the last update's losses are not finite (called after each update by the
    /// learner actor, which reads the losses anyway).
    pub fn check_losses(&self, losses: &Losses) -> Result<(), LearnerError> {
        let actor_updated = self.updates.is_multiple_of(self.config.policy_delay);
        let what = if !losses.qf_loss.is_finite() {
            format!("critic loss {}", losses.qf_loss)
        } else if actor_updated && self.actor_updates > 0 && !losses.actor_loss.is_finite() {
            format!("actor loss {}", losses.actor_loss)
        } else {
            return Ok(());
        };
        Err(LearnerError::Diverged {
            update: self.updates,
            what,
        })
    }
}

/// A shard's share of the critic loss and its gradients: `(1/B) Σ_members Σ_rows (Q − y)²`
/// (summed over shards: `qf1_loss + qf2_loss`, each the mean squared TD error over the batch).
fn critic_shard(
    ctx: ShardCtx,
    noise: Vec<f32>,
    (actor_target, qf_target, qf): (Mlp3, EnsembleMlp3, EnsembleMlp3),
) -> (GradientsParams, Tensor<1>, Device) {
    let (n, od, ad) = (ctx.rows, ctx.obs_dim, ctx.action_dim);
    let plain = ctx.device.clone().inner();
    // ---- Critic target, without gradients (CleanRL: `with torch.no_grad()`). ----
    let next_observations = matrix(ctx.next_obs, n, od, &plain);
    let rewards = matrix(ctx.reward, n, 1, &plain);
    let terminations = matrix(ctx.terminated, n, 1, &plain);
    let clipped_noise = matrix(noise, n, ad, &plain);
    // CRUCIAL: target policy smoothing, ã = clip(π_φ'(s') + ε, −1, 1).
    let next_state_actions =
        (pi(&actor_target, next_observations.clone()) + clipped_noise).clamp(-1.0, 1.0);
    let qf_next_target =
        qf_target.forward(Tensor::cat(vec![next_observations, next_state_actions], 1));
    let next_q_value = clipped_double_q_target(
        rewards,
        terminations,
        qf_next_target,
        ctx.gamma,
        ctx.target_clip,
    );

    let observations = matrix(ctx.obs, n, od, &ctx.device);
    let actions = matrix(ctx.action, n, ad, &ctx.device);
    let qf_a_values = qf.forward(Tensor::cat(vec![observations, actions], 1));
    // `next_q_value` is a constant for the critic loss (no gradient flows into the targets).
    let y = next_q_value.autodiff().unsqueeze_dim::<3>(0);
    let qf_loss = (qf_a_values - y)
        .square()
        .sum()
        .div_scalar(ctx.batch as f32);
    let grads = GradientsParams::from_grads(qf_loss.backward(), &qf);
    (grads, qf_loss.inner(), ctx.device)
}

/// A shard's share of the actor loss `−(1/B) Σ_rows qf1(s, actor(s))` and its gradients.
fn actor_shard(
    ctx: ShardCtx,
    (actor, qf_frozen): (Mlp3, EnsembleMlp3),
) -> (GradientsParams, Tensor<1>, Device) {
    let observations = matrix(ctx.obs, ctx.rows, ctx.obs_dim, &ctx.device);
    let actions_pi = pi(&actor, observations.clone());
    // Deterministic policy gradient through qf1 only (paper: ∇_a Q_θ1(s, a)|a=π(s)).
    let actor_loss = qf_frozen
        .forward_member(0, Tensor::cat(vec![observations, actions_pi], 1))
        .sum()
        .div_scalar(ctx.batch as f32)
        .neg();
    let grads = GradientsParams::from_grads(actor_loss.backward(), &actor);
    (grads, actor_loss.inner(), ctx.device)
}

/// burn's gradients of one update's critic loss (w.r.t. `qf`) and actor loss (w.r.t. the
/// actor) on the whole batch, as named host tensors in [`Td3::named_parameters`]' names: the
/// reference that `native_tests.rs` compares the native TD3's gradients with.
#[cfg(test)]
pub(crate) fn burn_gradients(td3: &Td3, batch: &Batch, noise: &[f32]) -> Vec<NamedTensor> {
    fn read<const D: usize>(
        grads: &GradientsParams,
        net: &garla_nets::ThreeLayers<D>,
        prefix: &str,
    ) -> Vec<NamedTensor> {
        net.param_ids()
            .into_iter()
            .map(|(field, id)| {
                let g = grads.get::<D>(id).expect("every parameter has a gradient");
                NamedTensor {
                    name: format!("{prefix}.{field}"),
                    shape: g.dims().to_vec(),
                    values: to_vec(g),
                }
            })
            .collect()
    }
    let ctx = || td3.shard_ctx(batch, 0, batch.size);
    let nets = (
        td3.actor_target.clone(),
        td3.qf_target.clone(),
        td3.qf.clone(),
    );
    let (critic, _, _) = critic_shard(ctx(), noise.to_vec(), nets);
    let (actor, _, _) = actor_shard(ctx(), (td3.actor.clone(), td3.qf.clone().no_grad()));
    let mut all = read(&actor, &td3.actor, "actor");
    all.extend(read(&critic, &td3.qf, "qf"));
    all
}

#[cfg(test)]
#[path = "td3_tests.rs"]
mod tests;
