//! The replay snapshot target's receiver: a resume of a small buffer.

use garla_replay::{GoalStrategy, ReplayBuffer, ReplayConfig, ReplayDims};
use garla_types::{Episode, Transition};

/// The config the resuming run has.
pub fn config() -> ReplayConfig {
    ReplayConfig {
        capacity: 16,
        her: GoalStrategy::Future { k: 2 },
        seed: 3,
    }
}

/// The dimensions the resuming run has.
pub fn dims() -> ReplayDims {
    ReplayDims {
        obs_dim: 3,
        goal_dim: 2,
        action_dim: 2,
    }
}

fn episode(steps: usize, offset: f32) -> Episode {
    let d = dims();
    let v = |n: usize, x: f32| vec![x; n];
    let transitions = (0..steps)
        .map(|t| Transition {
            observation: v(d.obs_dim, offset + t as f32),
            achieved_goal: v(d.goal_dim, 0.5),
            desired_goal: v(d.goal_dim, 1.0),
            action: v(d.action_dim, -0.5),
            reward: 0.0,
            next_observation: v(d.obs_dim, offset + t as f32 + 1.0),
            next_achieved_goal: v(d.goal_dim, 0.5),
            terminated: false,
            truncated: t + 1 == steps,
            policy_version: t as u64,
        })
        .collect();
    Episode { transitions }
}

/// Snapshots of an empty buffer, of one holding two episodes, and of one that has wrapped
/// around its ring (evicted episodes).
pub fn seeds() -> Vec<Vec<u8>> {
    [0, 2, 6]
        .into_iter()
        .map(|episodes| {
            let mut buffer = ReplayBuffer::new(config(), dims()).expect("a valid config");
            for e in 0..episodes {
                buffer
                    .insert_episode(&episode(3, e as f32))
                    .expect("the episode fits");
            }
            let mut bytes = Vec::new();
            buffer.write_snapshot(&mut bytes).expect("writes");
            bytes
        })
        .collect()
}
