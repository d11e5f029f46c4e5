use std::collections::BTreeMap;

use garla_types::{Episode, GoalReward, Transition};

use super::*;

/// A 1-D goal: met when within 0.05.
struct Line;

impl GoalReward for Line {
    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
        if (achieved[0] - desired[0]).abs() < 0.05 {
            1.0
        } else {
            0.0
        }
    }
    fn goal_dim(&self) -> usize {
        1
    }
}

const DIMS: ReplayDims = ReplayDims {
    obs_dim: 1,
    goal_dim: 1,
    action_dim: 1,
};

/// Episode `id` of `steps` steps: observation `100 id + t`, achieved goal `t`, goal 10.
fn episode(id: u32, steps: usize) -> Episode {
    let obs = |t: usize| vec![100.0 * id as f32 + t as f32];
    Episode {
        transitions: (0..steps)
            .map(|t| Transition {
                observation: obs(t),
                achieved_goal: vec![t as f32],
                desired_goal: vec![10.0],
                action: vec![0.5],
                reward: 0.0,
                next_observation: obs(t + 1),
                next_achieved_goal: vec![(t + 1) as f32],
                terminated: false,
                truncated: t + 1 == steps,
                policy_version: 0,
            })
            .collect(),
    }
}

fn buffer(capacity: usize, her: GoalStrategy) -> ReplayBuffer {
    ReplayBuffer::new(
        ReplayConfig {
            capacity,
            her,
            seed: 7,
        },
        DIMS,
    )
    .expect("valid config")
}

/// Counts of (step, goal, reward, terminated) over many samples of one 3-step episode.
/// (step, goal, reward, terminated) of a sampled transition.
type Key = (u32, u32, u32, u32);

fn histogram(her: GoalStrategy) -> (BTreeMap<Key, usize>, usize) {
    let mut buf = buffer(16, her);
    buf.insert_episode(&episode(0, 3)).expect("valid episode");
    let mut counts = BTreeMap::new();
    let n = 30_000;
    let mut batch = Batch::default();
    for j in 0..n {
        let i = j % 3;
        if i == 0 {
            buf.sample_into(3, &Line, &mut batch)
                .expect("enough transitions");
        }
        let step = batch.obs[2 * i] as u32;
        assert_eq!(batch.next_obs[2 * i], batch.obs[2 * i] + 1.0, "next state");
        assert_eq!(batch.obs[2 * i + 1], batch.next_obs[2 * i + 1], "same goal");
        let key = (
            step,
            batch.obs[2 * i + 1] as u32,
            batch.reward[i] as u32,
            batch.terminated[i] as u32,
        );
        *counts.entry(key).or_insert(0) += 1;
    }
    (counts, n)
}

#[test]
fn her_final_relabels_to_the_final_achieved_goal() {
    let (counts, n) = histogram(GoalStrategy::Final);
    // Hand-computed: achieved goals 0,1,2,3 at s_0..s_3; final goal 3. Relabeled rewards are
    // compute_reward(next_achieved, 3): step 0 → 1 vs 3 → 0, step 1 → 2 vs 3 → 0,
    // step 2 → 3 vs 3 → 1 (and terminated). True goal 10: reward 0 everywhere.
    let expected: BTreeMap<Key, f64> = [
        ((0, 10, 0, 0), 1.0 / 6.0),
        ((1, 10, 0, 0), 1.0 / 6.0),
        ((2, 10, 0, 0), 1.0 / 6.0),
        ((0, 3, 0, 0), 1.0 / 6.0),
        ((1, 3, 0, 0), 1.0 / 6.0),
        ((2, 3, 1, 1), 1.0 / 6.0),
    ]
    .into_iter()
    .collect();
    assert_eq!(
        counts.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>()
    );
    for (key, p) in expected {
        let freq = counts[&key] as f64 / n as f64;
        assert!((freq - p).abs() < 0.02, "{key:?}: {freq} vs {p}");
    }
}

#[test]
fn her_future_relabels_to_later_achieved_goals() {
    let (counts, n) = histogram(GoalStrategy::Future { k: 4 });
    // Each step is drawn with p = 1/3; it keeps its goal with p = 1/5, else a future goal
    // uniformly from the achieved goals after it: step 0 → {1,2,3}, step 1 → {2,3},
    // step 2 → {3}. Reward 1 (and terminated) exactly when the goal is the next achieved one.
    let s = 1.0 / 3.0;
    let r = 4.0 / 5.0;
    let expected: BTreeMap<Key, f64> = [
        ((0, 10, 0, 0), s / 5.0),
        ((1, 10, 0, 0), s / 5.0),
        ((2, 10, 0, 0), s / 5.0),
        ((0, 1, 1, 1), s * r / 3.0),
        ((0, 2, 0, 0), s * r / 3.0),
        ((0, 3, 0, 0), s * r / 3.0),
        ((1, 2, 1, 1), s * r / 2.0),
        ((1, 3, 0, 0), s * r / 2.0),
        ((2, 3, 1, 1), s * r),
    ]
    .into_iter()
    .collect();
    assert_eq!(
        counts.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>()
    );
    for (key, p) in expected {
        let freq = counts[&key] as f64 / n as f64;
        assert!((freq - p).abs() < 0.02, "{key:?}: {freq} vs {p}");
    }
}

#[test]
fn no_her_keeps_stored_rewards() {
    let (counts, _) = histogram(GoalStrategy::None);
    assert!(counts.keys().all(|k| k.1 == 10 && k.2 == 0));
}

#[test]
fn sampling_before_a_batch_is_an_error() {
    let mut buf = buffer(16, GoalStrategy::Final);
    let err = buf.sample(4, &Line).expect_err("empty buffer");
    assert_eq!(err, ReplayError::NotEnoughTransitions { held: 0, batch: 4 });
    buf.insert_episode(&episode(0, 3)).expect("valid");
    assert!(buf.sample(4, &Line).is_err());
    assert!(buf.sample(3, &Line).is_ok());
}

#[test]
fn mismatched_dimensions_name_the_field() {
    let mut buf = buffer(16, GoalStrategy::Final);
    let mut ep = episode(0, 3);
    ep.transitions[1].action = vec![0.0, 1.0];
    let err = buf.insert_episode(&ep).expect_err("action too long");
    assert_eq!(
        err,
        ReplayError::DimensionMismatch {
            field: "action",
            step: 1,
            expected: 1,
            got: 2
        }
    );
    assert!(err.to_string().contains("`action`"));
    assert!(buf.is_empty());
}

#[test]
fn non_finite_values_are_refused() {
    let mut buf = buffer(16, GoalStrategy::Final);
    let mut ep = episode(0, 3);
    ep.transitions[2].next_achieved_goal = vec![f32::NAN];
    assert_eq!(
        buf.insert_episode(&ep),
        Err(ReplayError::NonFinite {
            field: "next_achieved_goal",
            step: 2
        })
    );
    let mut ep = episode(0, 3);
    ep.transitions[0].reward = f32::INFINITY;
    assert!(buf.insert_episode(&ep).is_err());
}

#[test]
fn broken_trajectories_are_refused() {
    let mut buf = buffer(16, GoalStrategy::Final);
    let mut ep = episode(0, 3);
    ep.transitions[0].next_observation = vec![-1.0];
    assert_eq!(
        buf.insert_episode(&ep),
        Err(ReplayError::Discontinuous { step: 0 })
    );
    let mut ep = episode(0, 3);
    ep.transitions[0].terminated = true;
    assert!(matches!(
        buf.insert_episode(&ep),
        Err(ReplayError::MalformedEpisode { .. })
    ));
    assert!(matches!(
        buf.insert_episode(&Episode::default()),
        Err(ReplayError::MalformedEpisode { .. })
    ));
    assert!(matches!(
        buf.insert_episode(&episode(0, 16)),
        Err(ReplayError::EpisodeTooLong { .. })
    ));
}

#[test]
fn wrap_around_evicts_whole_episodes_and_keeps_successors() {
    // 10 rows; 3-step episodes take 4 rows, so the ring wraps every few episodes.
    let mut buf = buffer(10, GoalStrategy::Final);
    for id in 0..25 {
        let index = buf.insert_episode(&episode(id, 3)).expect("valid");
        assert_eq!(index, u64::from(id));
        assert!(
            buf.num_episodes() <= 2,
            "at most two 4-row episodes fit 10 rows"
        );
        assert_eq!(buf.len(), 3 * buf.num_episodes());
        let batch = buf.sample(3, &Line).expect("enough");
        for i in 0..3 {
            let obs = batch.obs[2 * i];
            let episode_id = (obs / 100.0).floor() as u32;
            assert!(
                episode_id + 2 > id,
                "sampled an evicted episode {episode_id} at {id}"
            );
            assert_eq!(
                batch.next_obs[2 * i],
                obs + 1.0,
                "successor across the wrap"
            );
            let step = obs - 100.0 * episode_id as f32;
            assert!(step < 3.0, "a final row was sampled as a transition");
            let goal = batch.obs[2 * i + 1];
            assert!(
                goal == 10.0 || goal == 3.0,
                "final goal of the same episode"
            );
        }
    }
    assert_eq!(buf.transitions_inserted(), 75);
}

#[test]
fn memory_is_about_185_bytes_per_door_row() {
    let buf = ReplayBuffer::new(
        ReplayConfig {
            capacity: 1000,
            ..ReplayConfig::default()
        },
        ReplayDims {
            obs_dim: 34,
            goal_dim: 2,
            action_dim: 6,
        },
    )
    .expect("valid");
    // (34 + 2 + 2 + 6 + 1) f32 + 1 byte flag + 4 byte remaining = 185 bytes per row.
    assert_eq!(buf.memory_bytes(), 1000 * 185);
}
