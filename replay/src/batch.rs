//! A sampled training batch as flat row-major `f32` arrays.

/// `n` transitions ready for a TD3 update; every field is row-major with `n` rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// Number of transitions.
    pub size: usize,
    /// Width of one row of `obs` / `next_obs`: observation length + goal length.
    pub obs_width: usize,
    /// Width of one row of `action`.
    pub action_width: usize,
    /// Policy input before the step: `observation ++ goal`, `size × obs_width`.
    pub obs: Vec<f32>,
    /// The action taken, `size × action_width`.
    pub action: Vec<f32>,
    /// Reward (relabeled ones recomputed with `compute_reward(next_achieved_goal, goal)`).
    pub reward: Vec<f32>,
    /// Policy input after the step: `next_observation ++ goal` (same goal), `size × obs_width`.
    pub next_obs: Vec<f32>,
    /// 1.0 where the transition terminated (the goal was met): no bootstrap there. Time-limit
    /// truncation is *not* marked here, so it bootstraps.
    pub terminated: Vec<f32>,
}

impl Batch {
    /// An empty batch of the given widths with room for `size` rows.
    pub fn with_capacity(size: usize, obs_width: usize, action_width: usize) -> Self {
        Self {
            size: 0,
            obs_width,
            action_width,
            obs: Vec::with_capacity(size * obs_width),
            action: Vec::with_capacity(size * action_width),
            reward: Vec::with_capacity(size),
            next_obs: Vec::with_capacity(size * obs_width),
            terminated: Vec::with_capacity(size),
        }
    }

    /// Empties every array, keeping the allocations.
    pub fn clear(&mut self) {
        self.size = 0;
        self.obs.clear();
        self.action.clear();
        self.reward.clear();
        self.next_obs.clear();
        self.terminated.clear();
    }
}
