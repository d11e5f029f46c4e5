//! Read access to the stored episodes as their rollout actors played them (true goals, no
//! relabeling), for audits of the learner's values against the returns the episodes earned
//! (`garla critic-audit`). The sampling path ([`ReplayBuffer::sample`]) is untouched.

use crate::ReplayBuffer;

/// One stored episode with its own goal: what the critics' values at its states can be
/// checked against.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredEpisode {
    /// The policy inputs `s_t ++ g` for `t = 0..T` (the episode's own desired goal `g`).
    pub inputs: Vec<Vec<f32>>,
    /// The actions `a_t` the actor took.
    pub actions: Vec<Vec<f32>>,
    /// The rewards `r_t`.
    pub rewards: Vec<f32>,
    /// Whether the last transition terminated (the goal was reached); otherwise the episode
    /// was truncated by the step limit.
    pub succeeded: bool,
}

impl StoredEpisode {
    /// Its number of steps `T`.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether it has no steps (never true of a stored episode).
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

impl ReplayBuffer {
    /// The newest `n` stored episodes (all of them if fewer are held), oldest first.
    pub fn newest_episodes(&self, n: usize) -> Vec<StoredEpisode> {
        let (o, g, a) = (self.dims.obs_dim, self.dims.goal_dim, self.dims.action_dim);
        let skip = self.episodes.len().saturating_sub(n);
        self.episodes
            .iter()
            .skip(skip)
            .map(|slot| {
                let steps = slot.rows - 1;
                let rows = (0..steps).map(|t| (slot.start + t) % self.capacity);
                let mut episode = StoredEpisode {
                    inputs: Vec::with_capacity(steps),
                    actions: Vec::with_capacity(steps),
                    rewards: Vec::with_capacity(steps),
                    succeeded: false,
                };
                for row in rows {
                    let mut input = self.observation[row * o..(row + 1) * o].to_vec();
                    input.extend_from_slice(&self.desired_goal[row * g..(row + 1) * g]);
                    episode.inputs.push(input);
                    episode
                        .actions
                        .push(self.action[row * a..(row + 1) * a].to_vec());
                    episode.rewards.push(self.reward[row]);
                    episode.succeeded = self.terminated[row] != 0;
                }
                episode
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use garla_types::{Episode, Transition};

    use crate::{GoalStrategy, ReplayBuffer, ReplayConfig, ReplayDims};

    /// Episode `id` of `steps` steps, observation `10 id + t`, goal `id`, action `t`;
    /// it succeeds at its last step when `succeeds`.
    fn episode(id: u32, steps: usize, succeeds: bool) -> Episode {
        let obs = |t: usize| vec![10.0 * id as f32 + t as f32];
        let last = |t: usize| t + 1 == steps;
        Episode {
            transitions: (0..steps)
                .map(|t| Transition {
                    observation: obs(t),
                    achieved_goal: vec![t as f32],
                    desired_goal: vec![id as f32],
                    action: vec![t as f32],
                    reward: if succeeds && last(t) { 1.0 } else { 0.0 },
                    next_observation: obs(t + 1),
                    next_achieved_goal: vec![(t + 1) as f32],
                    terminated: succeeds && last(t),
                    truncated: !succeeds && last(t),
                    policy_version: 0,
                })
                .collect(),
        }
    }

    #[test]
    fn newest_episodes_are_the_stored_ones_with_their_own_goals() {
        let dims = ReplayDims {
            obs_dim: 1,
            goal_dim: 1,
            action_dim: 1,
        };
        let config = ReplayConfig {
            capacity: 12,
            her: GoalStrategy::Final,
            seed: 1,
        };
        let mut buffer = ReplayBuffer::new(config, dims).expect("valid config");
        // 4 + 5 + 3 rows fill the 12; the fourth episode (3 rows) evicts the first and
        // wraps around the ring.
        for (id, steps, succeeds) in [(1, 3, true), (2, 4, false), (3, 2, true), (4, 2, false)] {
            buffer
                .insert_episode(&episode(id, steps, succeeds))
                .expect("valid episode");
        }
        let newest = buffer.newest_episodes(2);
        assert_eq!(newest.len(), 2);
        assert_eq!(newest[0].inputs, vec![vec![30.0, 3.0], vec![31.0, 3.0]]);
        assert!(newest[0].succeeded);
        assert_eq!(newest[0].rewards, vec![0.0, 1.0]);
        assert_eq!(newest[1].inputs, vec![vec![40.0, 4.0], vec![41.0, 4.0]]);
        assert_eq!(newest[1].actions, vec![vec![0.0], vec![1.0]]);
        assert!(!newest[1].succeeded);
        let all = buffer.newest_episodes(10);
        assert_eq!(all.iter().map(|e| e.len()).collect::<Vec<_>>(), [4, 2, 2]);
    }
}
