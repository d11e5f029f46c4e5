//! A hand-written TD3 update on host `f32` buffers and gemm's kernels, outside burn: the same
//! maths as [`crate::Td3::update`] (CleanRL's `td3_continuous_action.py`), split over row
//! shards of the batch on rayon's threads, each shard's gradients summed before one Adam step.
//!
//! Why it exists (issue 30, item 3): measured on one 2-core AMD EPYC (docs/benchmarks-learner.md),
//! burn's update reaches about 60–80 % of its own GEMM, and its data-parallel shards gave +8 %
//! on two cores (an autodiff graph is locked during backward). Here every pass is a plain
//! gemm call on buffers that the shards own, so two shards use two cores.
//!
//! It starts from a fresh [`crate::Td3`]'s weights and smoothing-noise stream
//! ([`NativeTd3::from_fresh`]), and `native_tests.rs` checks that its gradients equal burn's
//! within 1e-5 and its updates (Adam steps, Polyak targets) equal [`crate::Td3`]'s.
//! `garla bench learner` measures it beside burn's; a run uses it with `[learner.td3]
//! engine = "native"` (and `threads = 2` for two shards), through [`crate::Td3`].

mod adam;
mod mlp;

use garla_nets::NamedTensor;
use garla_replay::Batch;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::LearnerError;
use crate::td3::{Losses, Td3, Td3Config, smoothing_noise};
use adam::Adam;
use mlp::{Dense, Grads, Mlp, Trace};

/// TD3's networks, Adam states and counters as host buffers (see the module documentation).
#[derive(Debug)]
pub struct NativeTd3 {
    config: Td3Config,
    obs_dim: usize,
    action_dim: usize,
    actor: Mlp,
    actor_target: Mlp,
    /// `qf1`, `qf2`.
    qf: [Mlp; 2],
    /// `qf1_target`, `qf2_target`.
    qf_target: [Mlp; 2],
    actor_optimizer: Adam,
    q_optimizer: [Adam; 2],
    rng: ChaCha8Rng,
    updates: u64,
    actor_updates: u64,
    last_losses: Option<Losses>,
}

/// burn-optim records (burnpack bytes) of a native learner's Adam states, `None` for a network
/// not stepped yet ([`NativeTd3::optimizer_records`]).
pub(crate) struct OptimizerRecords {
    /// The actor's.
    pub(crate) actor: Option<Vec<u8>>,
    /// The twin critics' (one record, the members stacked).
    pub(crate) qf: Option<Vec<u8>>,
}

/// One shard's critic gradients (`qf1`, `qf2`) and its share of the critic loss.
struct CriticShard {
    grads: [Grads; 2],
    loss: f32,
}

/// One shard's actor gradients and its share of the actor loss.
struct ActorShard {
    grads: Grads,
    loss: f32,
}

impl NativeTd3 {
    /// The same starting point as `td3`: its weights, its config and its smoothing-noise
    /// stream. `td3` must not have been updated yet (its Adam moments are not copied).
    pub fn from_fresh(td3: &Td3) -> Result<Self, LearnerError> {
        if td3.updates() > 0 {
            return Err(LearnerError::NotFresh {
                updates: td3.updates(),
            });
        }
        Ok(Self::from_fresh_weights(td3))
    }

    /// `td3`'s burn weights, config and noise stream, fresh Adam states and counters.
    fn from_fresh_weights(td3: &Td3) -> Self {
        let tensors = td3.burn_named_parameters();
        let find = |name: String| -> &NamedTensor {
            tensors
                .iter()
                .find(|t| t.name == name)
                .expect("Td3::named_parameters names every layer")
        };
        let mlp = |prefix: &str, member: Option<usize>, tanh_output| -> Mlp {
            let layer = |i: usize| -> Dense {
                let (w, b) = (
                    find(format!("{prefix}.w{i}")),
                    find(format!("{prefix}.b{i}")),
                );
                let (inputs, outputs) = (w.shape[w.shape.len() - 2], w.shape[w.shape.len() - 1]);
                let m = member.unwrap_or(0);
                Dense {
                    w: w.values[m * inputs * outputs..(m + 1) * inputs * outputs].to_vec(),
                    b: b.values[m * outputs..(m + 1) * outputs].to_vec(),
                    inputs,
                    outputs,
                }
            };
            Mlp {
                layers: [layer(1), layer(2), layer(3)],
                tanh_output,
            }
        };
        let actor = mlp("actor", None, true);
        let qf = [mlp("qf", Some(0), false), mlp("qf", Some(1), false)];
        let config = td3.config().clone();
        Self {
            actor_target: mlp("actor_target", None, true),
            qf_target: [
                mlp("qf_target", Some(0), false),
                mlp("qf_target", Some(1), false),
            ],
            actor_optimizer: Adam::new(&actor),
            q_optimizer: [Adam::new(&qf[0]), Adam::new(&qf[1])],
            actor,
            qf,
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ crate::td3::NOISE_STREAM),
            obs_dim: td3.obs_dim(),
            action_dim: td3.action_dim(),
            config,
            updates: 0,
            actor_updates: 0,
            last_losses: None,
        }
    }

    /// `td3`'s networks and counters (as restored from a checkpoint into its burn fields),
    /// with the Adam states of burn-optim's records `actor_record` and `q_record` (written
    /// by [`NativeTd3::optimizer_records`], or by burn's optimizers).
    pub(crate) fn restore(
        td3: &Td3,
        actor_record: &[u8],
        q_record: &[u8],
    ) -> Result<Self, LearnerError> {
        let mut native = Self::from_fresh_weights(td3);
        let actor_ids = td3.actor.param_ids();
        let q_ids = td3.qf.param_ids();
        if td3.actor_updates > 0 {
            native.actor_optimizer =
                adam::from_burn_record(actor_record, &actor_ids, 0, &native.actor)?;
        }
        if td3.updates > 0 {
            native.q_optimizer = [
                adam::from_burn_record(q_record, &q_ids, 0, &native.qf[0])?,
                adam::from_burn_record(q_record, &q_ids, 1, &native.qf[1])?,
            ];
        }
        native.updates = td3.updates;
        native.actor_updates = td3.actor_updates;
        Ok(native)
    }

    /// The Adam states as burn-optim records of `td3`'s actor and critic parameters (their
    /// ids), for a checkpoint that [`NativeTd3::restore`] or burn's optimizers read back;
    /// `None` for a network not stepped yet (burn's empty record is the same state).
    pub(crate) fn optimizer_records(&self, td3: &Td3) -> Result<OptimizerRecords, LearnerError> {
        let of = |prefix: &str| -> Vec<Vec<usize>> {
            self.network_parameters(prefix)
                .into_iter()
                .map(|t| t.shape)
                .collect()
        };
        let actor = (self.actor_optimizer.time() > 0)
            .then(|| {
                adam::burn_record(
                    &[&self.actor_optimizer],
                    &td3.actor.param_ids(),
                    &of("actor"),
                )
            })
            .transpose()?;
        let [q1, q2] = &self.q_optimizer;
        let q = (q1.time() > 0)
            .then(|| adam::burn_record(&[q1, q2], &td3.qf.param_ids(), &of("qf")))
            .transpose()?;
        Ok(OptimizerRecords { actor, qf: q })
    }

    /// Critic updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Actor (and target) updates done so far: the policy version.
    pub fn actor_updates(&self) -> u64 {
        self.actor_updates
    }

    /// Losses of the last update.
    pub fn last_losses(&self) -> Option<Losses> {
        self.last_losses
    }

    /// [`Td3::update`]: the smoothing noise drawn from the same stream, in the same order.
    pub fn update(&mut self, batch: &Batch) -> Result<(), LearnerError> {
        let noise = smoothing_noise(&self.config, batch.size * self.action_dim, &mut self.rng);
        self.update_with_noise(batch, &noise)
    }

    /// [`Td3::update_with_noise`]: a critic update, and every `policy_delay` critic updates an
    /// actor update and the Polyak target updates, on `config.threads` row shards.
    pub fn update_with_noise(&mut self, batch: &Batch, noise: &[f32]) -> Result<(), LearnerError> {
        crate::shard::check_batch_shape(batch, self.obs_dim, self.action_dim, noise)?;
        let shards = crate::shard::shard_rows(batch.size, self.config.threads);

        // ---- Critic update: both critics regress on the same clipped double-Q target y. ----
        let mut parts = run_shards(&shards, |rows| self.critic_shard(batch, noise, rows));
        let mut total = parts.remove(0);
        for part in &parts {
            total.grads[0].add(&part.grads[0]);
            total.grads[1].add(&part.grads[1]);
            total.loss += part.loss;
        }
        let lr = self.config.critic_lr;
        let ([qf1, qf2], [opt1, opt2]) = (&mut self.qf, &mut self.q_optimizer);
        let [g1, g2] = &total.grads;
        rayon::join(|| opt1.step(qf1, g1, lr), || opt2.step(qf2, g2, lr));
        self.updates += 1;
        let mut losses = Losses {
            qf_loss: total.loss,
            actor_loss: self.last_losses.map_or(f32::NAN, |l| l.actor_loss),
        };

        // CRUCIAL: delayed policy updates: the actor and the targets move every `policy_delay`.
        if self.updates.is_multiple_of(self.config.policy_delay) {
            let mut parts = run_shards(&shards, |rows| self.actor_shard(batch, rows));
            let mut total = parts.remove(0);
            for part in &parts {
                total.grads.add(&part.grads);
                total.loss += part.loss;
            }
            self.actor_optimizer
                .step(&mut self.actor, &total.grads, self.config.actor_lr);
            losses.actor_loss = total.loss;
            self.actor_updates += 1;
            // Polyak averaging: θ' ← τθ + (1 − τ)θ', φ' ← τφ + (1 − τ)φ'.
            let tau = self.config.tau;
            self.actor_target.soft_update_from(&self.actor, tau);
            for (target, online) in self.qf_target.iter_mut().zip(&self.qf) {
                target.soft_update_from(online, tau);
            }
        }
        self.last_losses = Some(losses);
        Ok(())
    }

    /// Every parameter in [`Td3::named_parameters`]'s names, shapes and order.
    pub fn named_parameters(&self) -> Vec<NamedTensor> {
        ["actor", "actor_target", "qf", "qf_target"]
            .into_iter()
            .flat_map(|prefix| self.network_parameters(prefix))
            .collect()
    }

    /// The tensors of one network, `actor`, `actor_target`, `qf` or `qf_target`, in
    /// [`Td3::named_parameters`]' names and layout.
    pub(crate) fn network_parameters(&self, prefix: &str) -> Vec<NamedTensor> {
        match prefix {
            "actor" => named(&[&self.actor], prefix),
            "actor_target" => named(&[&self.actor_target], prefix),
            "qf" => named(&[&self.qf[0], &self.qf[1]], prefix),
            "qf_target" => named(&[&self.qf_target[0], &self.qf_target[1]], prefix),
            other => panic!("TD3 has no network named {other}"),
        }
    }

    /// `[obs | action]` rows of the critics' input for rows `start..end` of `obs`.
    fn critic_input(&self, obs: &[f32], actions: &[f32], rows: usize) -> Vec<f32> {
        let (od, ad) = (self.obs_dim, self.action_dim);
        let mut x = Vec::with_capacity(rows * (od + ad));
        for (o, a) in obs
            .chunks_exact(od)
            .zip(actions.chunks_exact(ad))
            .take(rows)
        {
            x.extend_from_slice(o);
            x.extend_from_slice(a);
        }
        x
    }

    /// Rows `start..start + n` of the batch: gradients of `(1/B) Σ_members Σ_rows (Q − y)²`.
    fn critic_shard(
        &self,
        batch: &Batch,
        noise: &[f32],
        (start, n): (usize, usize),
    ) -> CriticShard {
        let (od, ad) = (self.obs_dim, self.action_dim);
        let next_obs = &batch.next_obs[start * od..(start + n) * od];
        // ---- Critic target, without gradients (CleanRL: `with torch.no_grad()`). ----
        let mut trace = Trace::default();
        self.actor_target.forward(next_obs, n, &mut trace);
        // CRUCIAL: target policy smoothing, ã = clip(π_φ'(s') + ε, −1, 1).
        let next_actions: Vec<f32> = trace
            .output
            .iter()
            .zip(&noise[start * ad..(start + n) * ad])
            .map(|(a, e)| (a + e).clamp(-1.0, 1.0))
            .collect();
        let next_input = self.critic_input(next_obs, &next_actions, n);
        let mut q1_next = Trace::default();
        let mut q2_next = Trace::default();
        self.qf_target[0].forward(&next_input, n, &mut q1_next);
        self.qf_target[1].forward(&next_input, n, &mut q2_next);
        let gamma = self.config.gamma;
        let next_q_value: Vec<f32> = (0..n)
            .map(|i| {
                // CRUCIAL: the *minimum* of the twin targets; no bootstrap where terminated.
                let min_q = q1_next.output[i].min(q2_next.output[i]);
                let not_done = 1.0 - batch.terminated[start + i];
                let y = batch.reward[start + i] + not_done * min_q * gamma;
                match self.config.target_clip {
                    Some([low, high]) => y.clamp(low, high),
                    None => y,
                }
            })
            .collect();

        let input = self.critic_input(
            &batch.obs[start * od..(start + n) * od],
            &batch.action[start * ad..(start + n) * ad],
            n,
        );
        let scale = 1.0 / batch.size as f32;
        let mut loss = 0.0;
        let grads = [0, 1].map(|member| {
            let qf = &self.qf[member];
            let mut trace = Trace::default();
            qf.forward(&input, n, &mut trace);
            let d_q: Vec<f32> = trace
                .output
                .iter()
                .zip(&next_q_value)
                .map(|(q, y)| {
                    loss += (q - y) * (q - y) * scale;
                    2.0 * (q - y) * scale
                })
                .collect();
            let mut grads = qf.zero_grads();
            qf.backward(&trace, d_q, Some(&mut grads), None);
            grads
        });
        CriticShard { grads, loss }
    }

    /// Rows `start..start + n`: gradients of `−(1/B) Σ_rows qf1(s, actor(s))` w.r.t. the actor.
    fn actor_shard(&self, batch: &Batch, (start, n): (usize, usize)) -> ActorShard {
        let (od, ad) = (self.obs_dim, self.action_dim);
        let obs = &batch.obs[start * od..(start + n) * od];
        let mut actor_trace = Trace::default();
        self.actor.forward(obs, n, &mut actor_trace);
        let input = self.critic_input(obs, &actor_trace.output, n);
        let mut q_trace = Trace::default();
        self.qf[0].forward(&input, n, &mut q_trace);
        let scale = 1.0 / batch.size as f32;
        let loss = -q_trace.output.iter().sum::<f32>() * scale;
        // The critic is frozen: its gradient goes to the action only (∇_a Q_θ1(s, a)|a=π(s)).
        let mut d_input = Vec::new();
        self.qf[0].backward(&q_trace, vec![-scale; n], None, Some(&mut d_input));
        let d_action: Vec<f32> = d_input
            .chunks_exact(od + ad)
            .flat_map(|row| row[od..].iter().copied())
            .collect();
        let mut grads = self.actor.zero_grads();
        self.actor
            .backward(&actor_trace, d_action, Some(&mut grads), None);
        ActorShard { grads, loss }
    }
}

/// Runs `job` on every shard, in order: one shard on this thread, several on rayon's.
fn run_shards<T: Send>(
    shards: &[(usize, usize)],
    job: impl Fn((usize, usize)) -> T + Sync,
) -> Vec<T> {
    use rayon::prelude::*;
    match shards {
        [only] => vec![job(*only)],
        _ => shards.par_iter().map(|&rows| job(rows)).collect(),
    }
}

/// `members` as [`garla_nets::ThreeLayers::named_tensors`] lays them out: one member as
/// `[in, out]` and `[1, out]`, several stacked as `[members, in, out]` and `[members, 1, out]`.
fn named(members: &[&Mlp], prefix: &str) -> Vec<NamedTensor> {
    let stacked = members.len() > 1;
    let mut all = Vec::new();
    for i in 0..3 {
        for bias in [false, true] {
            let layer = |m: &Mlp| m.layers[i].clone();
            let first = layer(members[0]);
            let mut shape = if bias {
                vec![1, first.outputs]
            } else {
                vec![first.inputs, first.outputs]
            };
            if stacked {
                shape.insert(0, members.len());
            }
            let values = members
                .iter()
                .flat_map(|m| if bias { layer(m).b } else { layer(m).w })
                .collect();
            all.push(NamedTensor {
                name: format!("{prefix}.{}{}", if bias { "b" } else { "w" }, i + 1),
                shape,
                values,
            });
        }
    }
    all
}

#[cfg(test)]
#[path = "../native_tests.rs"]
mod tests;
