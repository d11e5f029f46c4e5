//! The episode-aware ring buffer.
//!
//! Layout: one *row* per state. An episode of `T` steps occupies `T + 1` consecutive rows
//! (modulo the capacity): row `t < T` holds `s_t`, the achieved goal at `s_t`, the episode's
//! goal, `a_t`, `r_t` and `terminated_t`; the last row holds only the final state `s_T` and its
//! achieved goal. The next observation of row `t` is therefore row `t + 1` of the same
//! episode, and `remaining[t] = T - t` finds the episode's final row (for HER "final") and its
//! later rows (for "future"). Rows with `remaining == 0` (final rows and evicted or free rows)
//! are never sampled as transitions. Whole episodes are evicted, oldest first, so a stored
//! transition always has its successor and its episode's end.

use std::collections::VecDeque;

use garla_types::{Episode, GoalReward, TransitionDims, TransitionFault};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tracing::debug;

use crate::{Batch, GoalStrategy, ReplayConfig, ReplayError};

/// Vector lengths the buffer stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplayDims {
    /// Length of an observation `S`.
    pub obs_dim: usize,
    /// Length of a goal (achieved and desired).
    pub goal_dim: usize,
    /// Length of an action.
    pub action_dim: usize,
}

impl ReplayDims {
    /// Width of the policy input `observation ++ goal`.
    pub fn policy_input_dim(&self) -> usize {
        self.obs_dim + self.goal_dim
    }
}

/// The rows of one stored episode: `rows` consecutive rows (modulo the capacity) from `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct EpisodeSlot {
    pub(crate) start: usize,
    pub(crate) rows: usize,
}

/// Fixed-capacity, episode-aware replay buffer with HER relabeling at sampling time.
#[derive(Debug)]
pub struct ReplayBuffer {
    // Crate-visible so that `snapshot.rs` can write and restore every field.
    pub(crate) config: ReplayConfig,
    pub(crate) dims: ReplayDims,
    pub(crate) capacity: usize,
    pub(crate) observation: Vec<f32>,
    pub(crate) achieved_goal: Vec<f32>,
    pub(crate) desired_goal: Vec<f32>,
    pub(crate) action: Vec<f32>,
    pub(crate) reward: Vec<f32>,
    pub(crate) terminated: Vec<u8>,
    pub(crate) remaining: Vec<u32>,
    pub(crate) episodes: VecDeque<EpisodeSlot>,
    pub(crate) write: usize,
    pub(crate) used_rows: usize,
    pub(crate) filled_rows: usize,
    pub(crate) transitions: usize,
    pub(crate) episodes_inserted: u64,
    pub(crate) transitions_inserted: u64,
    pub(crate) rng: ChaCha8Rng,
}

impl ReplayBuffer {
    /// An empty buffer of `config.capacity` rows for vectors of the given lengths.
    pub fn new(config: ReplayConfig, dims: ReplayDims) -> Result<Self, ReplayError> {
        config.validate()?;
        let n = config.capacity;
        Ok(Self {
            dims,
            capacity: n,
            observation: vec![0.0; n * dims.obs_dim],
            achieved_goal: vec![0.0; n * dims.goal_dim],
            desired_goal: vec![0.0; n * dims.goal_dim],
            action: vec![0.0; n * dims.action_dim],
            reward: vec![0.0; n],
            terminated: vec![0; n],
            remaining: vec![0; n],
            episodes: VecDeque::new(),
            write: 0,
            used_rows: 0,
            filled_rows: 0,
            transitions: 0,
            episodes_inserted: 0,
            transitions_inserted: 0,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
        })
    }

    /// Transitions currently held (sampleable).
    pub fn len(&self) -> usize {
        self.transitions
    }

    /// Whether no transition is held.
    pub fn is_empty(&self) -> bool {
        self.transitions == 0
    }

    /// Capacity in rows (an episode of `T` steps uses `T + 1`).
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Episodes currently held.
    pub fn num_episodes(&self) -> usize {
        self.episodes.len()
    }

    /// Episodes inserted since creation; the index the next episode gets.
    pub fn episodes_inserted(&self) -> u64 {
        self.episodes_inserted
    }

    /// Transitions inserted since creation (for rate limiting and metrics).
    pub fn transitions_inserted(&self) -> u64 {
        self.transitions_inserted
    }

    /// The vector lengths this buffer stores.
    pub fn dims(&self) -> ReplayDims {
        self.dims
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &ReplayConfig {
        &self.config
    }

    /// Bytes of storage allocated for the rows (the arrays' capacities).
    pub fn memory_bytes(&self) -> usize {
        let f = std::mem::size_of::<f32>();
        self.observation.capacity() * f
            + self.achieved_goal.capacity() * f
            + self.desired_goal.capacity() * f
            + self.action.capacity() * f
            + self.reward.capacity() * f
            + self.terminated.capacity()
            + self.remaining.capacity() * std::mem::size_of::<u32>()
    }

    /// Stores a whole episode, evicting the oldest whole episodes if needed, and returns its
    /// episode index. Refuses mismatched lengths, non-finite values, and broken trajectories.
    pub fn insert_episode(&mut self, episode: &Episode) -> Result<u64, ReplayError> {
        self.check_episode(episode)?;
        let steps = episode.len();
        let rows = steps + 1;
        while self.capacity - self.used_rows < rows {
            self.evict_oldest();
        }
        let (o, g, a) = (self.dims.obs_dim, self.dims.goal_dim, self.dims.action_dim);
        let start = self.write;
        for (t, tr) in episode.transitions.iter().enumerate() {
            let row = (start + t) % self.capacity;
            self.observation[row * o..(row + 1) * o].copy_from_slice(&tr.observation);
            self.achieved_goal[row * g..(row + 1) * g].copy_from_slice(&tr.achieved_goal);
            self.desired_goal[row * g..(row + 1) * g].copy_from_slice(&tr.desired_goal);
            self.action[row * a..(row + 1) * a].copy_from_slice(&tr.action);
            self.reward[row] = tr.reward;
            self.terminated[row] = u8::from(tr.terminated);
            self.remaining[row] = (steps - t) as u32;
        }
        let last = &episode.transitions[steps - 1];
        let row = (start + steps) % self.capacity;
        self.observation[row * o..(row + 1) * o].copy_from_slice(&last.next_observation);
        self.achieved_goal[row * g..(row + 1) * g].copy_from_slice(&last.next_achieved_goal);
        self.desired_goal[row * g..(row + 1) * g].copy_from_slice(&last.desired_goal);
        self.action[row * a..(row + 1) * a].fill(0.0);
        self.reward[row] = 0.0;
        self.terminated[row] = 0;
        self.remaining[row] = 0;

        self.episodes.push_back(EpisodeSlot { start, rows });
        self.write = (start + rows) % self.capacity;
        self.used_rows += rows;
        self.filled_rows = (self.filled_rows + rows).min(self.capacity);
        self.transitions += steps;
        self.transitions_inserted += steps as u64;
        let index = self.episodes_inserted;
        self.episodes_inserted += 1;
        Ok(index)
    }

    fn evict_oldest(&mut self) {
        if let Some(slot) = self.episodes.pop_front() {
            for i in 0..slot.rows {
                self.remaining[(slot.start + i) % self.capacity] = 0;
            }
            self.used_rows -= slot.rows;
            self.transitions -= slot.rows - 1;
            debug!(rows = slot.rows, "replay evicted the oldest episode");
        }
    }

    fn check_episode(&self, episode: &Episode) -> Result<(), ReplayError> {
        let len = episode.len();
        if len == 0 {
            return Err(ReplayError::MalformedEpisode { len, step: 0 });
        }
        if len + 1 > self.capacity {
            return Err(ReplayError::EpisodeTooLong {
                len,
                capacity: self.capacity,
            });
        }
        let d = self.dims;
        let dims = TransitionDims {
            obs_dim: d.obs_dim,
            goal_dim: d.goal_dim,
            action_dim: d.action_dim,
        };
        for (step, tr) in episode.transitions.iter().enumerate() {
            tr.check(&dims).map_err(|fault| match fault {
                TransitionFault::WrongLength {
                    field,
                    expected,
                    got,
                } => ReplayError::DimensionMismatch {
                    field,
                    step,
                    expected,
                    got,
                },
                TransitionFault::NonFinite { field, .. } => ReplayError::NonFinite { field, step },
            })?;
            if step + 1 < len {
                if tr.terminated || tr.truncated {
                    return Err(ReplayError::MalformedEpisode { len, step });
                }
                let next = &episode.transitions[step + 1];
                if tr.next_observation != next.observation
                    || tr.next_achieved_goal != next.achieved_goal
                {
                    return Err(ReplayError::Discontinuous { step });
                }
            }
        }
        Ok(())
    }

    /// Samples `batch_size` transitions uniformly (with replacement) and relabels them with
    /// the configured HER strategy, using `reward_fn` for relabeled rewards.
    pub fn sample(
        &mut self,
        batch_size: usize,
        reward_fn: &dyn GoalReward,
    ) -> Result<Batch, ReplayError> {
        let d = self.dims;
        let mut batch = Batch::with_capacity(batch_size, d.policy_input_dim(), d.action_dim);
        self.sample_into(batch_size, reward_fn, &mut batch)?;
        Ok(batch)
    }

    /// Like [`ReplayBuffer::sample`], reusing `batch`'s allocations.
    pub fn sample_into(
        &mut self,
        batch_size: usize,
        reward_fn: &dyn GoalReward,
        batch: &mut Batch,
    ) -> Result<(), ReplayError> {
        if batch_size == 0 || self.transitions < batch_size {
            return Err(ReplayError::NotEnoughTransitions {
                held: self.transitions,
                batch: batch_size,
            });
        }
        if reward_fn.goal_dim() != self.dims.goal_dim {
            return Err(ReplayError::DimensionMismatch {
                field: "goal_dim",
                step: 0,
                expected: self.dims.goal_dim,
                got: reward_fn.goal_dim(),
            });
        }
        batch.clear();
        batch.obs_width = self.dims.policy_input_dim();
        batch.action_width = self.dims.action_dim;
        let relabel_p = self.config.her.relabel_probability();
        let (o, g, a) = (self.dims.obs_dim, self.dims.goal_dim, self.dims.action_dim);
        let cap = self.capacity;
        let mut goal = vec![0.0_f32; g];
        for _ in 0..batch_size {
            let row = loop {
                let r = self.rng.random_range(0..self.filled_rows);
                if self.remaining[r] > 0 {
                    break r;
                }
            };
            let next = (row + 1) % cap;
            let remaining = self.remaining[row] as usize;
            let relabel = relabel_p > 0.0 && self.rng.random_bool(relabel_p);
            let (reward, terminated) = if relabel {
                let offset = match self.config.her {
                    GoalStrategy::Future { .. } => self.rng.random_range(1..=remaining),
                    GoalStrategy::Final | GoalStrategy::None => remaining,
                };
                goal.copy_from_slice(row_of(&self.achieved_goal, (row + offset) % cap, g));
                let next_achieved = row_of(&self.achieved_goal, next, g);
                let r = reward_fn.compute_reward(next_achieved, &goal);
                (r, reward_fn.is_success(next_achieved, &goal))
            } else {
                goal.copy_from_slice(row_of(&self.desired_goal, row, g));
                (self.reward[row], self.terminated[row] != 0)
            };
            batch
                .obs
                .extend_from_slice(row_of(&self.observation, row, o));
            batch.obs.extend_from_slice(&goal);
            batch
                .next_obs
                .extend_from_slice(row_of(&self.observation, next, o));
            batch.next_obs.extend_from_slice(&goal);
            batch.action.extend_from_slice(row_of(&self.action, row, a));
            batch.reward.push(reward);
            batch.terminated.push(if terminated { 1.0 } else { 0.0 });
        }
        batch.size = batch_size;
        Ok(())
    }
}

/// Row `row` of a row-major array of `width` values per row.
fn row_of(values: &[f32], row: usize, width: usize) -> &[f32] {
    &values[row * width..(row + 1) * width]
}

#[cfg(test)]
#[path = "buffer_tests.rs"]
mod tests;
