//! TD3 + HER must learn a sparse-reward point-mass reaching task that TD3 alone does not.

mod point_mass;

use garla_learner::{Device, Engine, Td3, Td3Config};
use garla_replay::{GoalStrategy, ReplayBuffer, ReplayConfig, ReplayDims};
use garla_types::{Episode, GoalEnv, Transition};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use point_mass::PointMass;

const EPISODES: u64 = 250;
const RANDOM_EPISODES: u64 = 10;
const MAX_STEPS: usize = 25;

fn rollout(env: &mut PointMass, td3: &Td3, seed: u64, mode: Mode, rng: &mut ChaCha8Rng) -> Episode {
    let mut obs = env.reset(seed).expect("infallible");
    let mut episode = Episode::default();
    loop {
        let input = obs.policy_input();
        let action = match mode {
            Mode::Random => vec![rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)],
            Mode::Explore => td3.act(&input, true, rng).expect("dims"),
            Mode::Greedy => td3.act(&input, false, rng).expect("dims"),
        };
        let out = env.step(&action).expect("infallible");
        episode.transitions.push(Transition {
            observation: obs.observation.clone(),
            achieved_goal: obs.achieved_goal.clone(),
            desired_goal: obs.desired_goal.clone(),
            action,
            reward: out.reward,
            next_observation: out.obs.observation.clone(),
            next_achieved_goal: out.obs.achieved_goal.clone(),
            terminated: out.terminated,
            truncated: out.truncated,
            policy_version: td3.policy_version(),
        });
        if out.terminated || out.truncated {
            return episode;
        }
        obs = out.obs;
    }
}

#[derive(Clone, Copy)]
enum Mode {
    Random,
    Explore,
    Greedy,
}

/// Trains for `EPISODES` episodes (one update per environment step) and returns the greedy
/// success rate over 100 evaluation episodes with unseen seeds.
fn train(her: GoalStrategy, engine: Engine) -> f64 {
    let mut env = PointMass::new(MAX_STEPS);
    let config = Td3Config {
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        gamma: 0.95,
        batch_size: 128,
        hidden: [64, 64],
        exploration_noise: 0.2,
        seed: 3,
        engine,
        ..Td3Config::default()
    };
    let batch_size = config.batch_size;
    let mut td3 = Td3::new(config, 4, 2, &Device::flex()).expect("valid config");
    let mut replay = ReplayBuffer::new(
        ReplayConfig {
            capacity: 100_000,
            her,
            seed: 4,
        },
        ReplayDims {
            obs_dim: 2,
            goal_dim: 2,
            action_dim: 2,
        },
    )
    .expect("valid replay");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut batch = garla_replay::Batch::default();
    for ep in 0..EPISODES {
        let mode = if ep < RANDOM_EPISODES {
            Mode::Random
        } else {
            Mode::Explore
        };
        let episode = rollout(&mut env, &td3, ep, mode, &mut rng);
        replay.insert_episode(&episode).expect("valid episode");
        if replay.len() >= batch_size {
            for _ in 0..episode.len() {
                replay
                    .sample_into(batch_size, &env, &mut batch)
                    .expect("enough");
                td3.update(&batch).expect("dims");
            }
        }
    }
    let evals = 100;
    let successes = (0..evals)
        .filter(|i| rollout(&mut env, &td3, 1_000_000 + i, Mode::Greedy, &mut rng).succeeded())
        .count();
    successes as f64 / evals as f64
}

#[test]
fn td3_with_her_learns_point_mass_reaching_and_without_her_does_not() {
    let with_her = train(GoalStrategy::Future { k: 4 }, Engine::Burn);
    let without_her = train(GoalStrategy::None, Engine::Burn);
    println!("success: with HER {with_her:.2}, without HER {without_her:.2}");
    assert!(with_her >= 0.9, "TD3 + HER success {with_her}");
    assert!(without_her <= 0.5, "TD3 without HER success {without_her}");
}

#[test]
fn td3_with_her_learns_point_mass_reaching_on_the_native_engine_too() {
    let with_her = train(GoalStrategy::Future { k: 4 }, Engine::Native);
    println!("success: native engine with HER {with_her:.2}");
    assert!(with_her >= 0.9, "native TD3 + HER success {with_her}");
}
