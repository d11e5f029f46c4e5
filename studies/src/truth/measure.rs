//! Ground truth for one policy: every candidate grasp executed `repeats` times with the
//! policy acting deterministically and `repeats` times with its training noise, in parallel
//! over threads ([`garla_support::parallel::try_map`]), each thread with its own MuJoCo
//! instance and copy of the policy. The success
//! rate from a grasp is what a perfect task-oriented grasp classifier for that policy would
//! predict (`garla truth`, and the weighting study's reference).

use garla_envs::grasp::{self, GraspControllerConfig};
use garla_envs::{EnvConfig, ManipulationEnv};
use garla_learner::{Device, Policy};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use garla_actors::rollout::play;
use garla_actors::run_config::actor_seed;
use garla_actors::{GraspTable, RuntimeError};

/// How one policy's ground truth is measured.
#[derive(Debug, Clone)]
pub struct TruthConfig {
    /// The task.
    pub env: EnvConfig,
    /// The grasp controller.
    pub controller: GraspControllerConfig,
    /// Episodes per grasp and per mode (deterministic, with training noise); ≥ 1.
    pub repeats: usize,
    /// Worker threads, each with its own environment; ≥ 1.
    pub threads: usize,
    /// Seed of the episodes' resets and noise: attempt `r` of grasp `g` in mode `m` is
    /// seeded from (seed, g, 2r + m), the same whatever the thread count.
    pub seed: u64,
}

/// One grasp's measured outcomes for one policy (a row of `garla truth`'s CSV).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspTruth {
    /// The candidate's id.
    pub grasp_id: u32,
    /// Episodes per mode.
    pub repeats: usize,
    /// Of all `2 · repeats` executions, those where enough fingers touched the part.
    pub held: usize,
    /// Successes with deterministic actions.
    pub deterministic_successes: usize,
    /// `deterministic_successes / repeats`.
    pub deterministic_rate: f64,
    /// Successes with the training's exploration noise.
    pub noisy_successes: usize,
    /// `noisy_successes / repeats`.
    pub noisy_rate: f64,
    /// The critics' value of the policy at the post-grasp state, `min(Q1, Q2)(s_g, π(s_g))`,
    /// averaged over all `2 · repeats` executions: what the critics expect from this grasp.
    pub q_value: f64,
    /// The distance `‖achieved − desired goal‖` at the end of the deterministic episodes,
    /// averaged: how far the policy got from this grasp (radians for the switch and door).
    pub final_goal_distance: f64,
}

/// Measures every grasp of `table` for the policy serialized in `policy_bytes`; the rows are
/// in table order.
pub fn measure_truth(
    config: &TruthConfig,
    table: &GraspTable,
    policy_bytes: &[u8],
) -> Result<Vec<GraspTruth>, RuntimeError> {
    if config.repeats == 0 || config.threads == 0 {
        return Err(RuntimeError::Actor {
            actor: "truth",
            problem: format!(
                "repeats is {} and threads is {}: both must be ≥ 1",
                config.repeats, config.threads
            ),
        });
    }
    let ids = table.ids();
    garla_support::parallel::try_map(
        ids,
        config.threads,
        || -> Result<_, RuntimeError> {
            let env = ManipulationEnv::new(config.env.clone())?;
            let policy = Policy::from_bytes(policy_bytes, &Device::flex())?;
            Ok((env, policy))
        },
        |(env, policy), &id| measure_grasp(env, policy, table, id, config),
    )
}

fn measure_grasp(
    env: &mut ManipulationEnv,
    policy: &Policy,
    table: &GraspTable,
    id: u64,
    config: &TruthConfig,
) -> Result<GraspTruth, RuntimeError> {
    let entry = table.get(id).expect("ids come from the table");
    let plan = grasp::plan(env, &entry.world_pose, &config.controller)?.map_err(|reason| {
        RuntimeError::Actor {
            actor: "truth",
            problem: format!(
                "grasp {id} of the candidate set is not reachable ({reason:?}): the candidate \
                 cache does not belong to this config"
            ),
        }
    })?;
    let mut row = GraspTruth {
        grasp_id: entry.id,
        repeats: config.repeats,
        ..GraspTruth::default()
    };
    let mut q_sum = 0.0;
    let mut distance_sum = 0.0;
    for r in 0..config.repeats as u64 {
        for explore in [false, true] {
            let seed = actor_seed(config.seed ^ id, 2 * r + u64::from(explore));
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let execution =
                grasp::execute(env, &plan, &entry.world_pose, seed, &config.controller)?;
            row.held += usize::from(execution.holds);
            let pair = policy.q_values_of_policy(&[execution.s_g.policy_input()])?;
            q_sum += f64::from(pair[0].iter().copied().fold(f32::INFINITY, f32::min));
            let episode = play(env, policy, execution.s_g, explore, &mut rng)?;
            let success = episode.succeeded();
            if explore {
                row.noisy_successes += usize::from(success);
            } else {
                row.deterministic_successes += usize::from(success);
                distance_sum += episode.final_goal_distance();
            }
        }
    }
    let n = config.repeats as f64;
    row.deterministic_rate = row.deterministic_successes as f64 / n;
    row.noisy_rate = row.noisy_successes as f64 / n;
    row.q_value = q_sum / (2.0 * n);
    row.final_goal_distance = distance_sum / n;
    Ok(row)
}
