//! A small goal-conditioned environment for testing the learner without MuJoCo.

use std::convert::Infallible;

use garla_types::{GoalEnv, GoalObs, GoalReward, StepOutcome};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A point mass in the square `[-1, 1]²` that must reach a random goal: the action moves it by
/// `0.1 · a` (a ∈ [-1, 1]²); success (reward 1, terminated) within `0.1` of the goal; sparse
/// reward 0 otherwise; truncated after `max_steps`. Observation = achieved goal = position.
#[derive(Debug, Clone)]
pub struct PointMass {
    position: [f32; 2],
    goal: [f32; 2],
    steps: usize,
    max_steps: usize,
}

/// Success radius of [`PointMass`].
const POINT_MASS_RADIUS: f32 = 0.1;

impl PointMass {
    /// A point mass whose episodes last at most `max_steps` steps.
    pub fn new(max_steps: usize) -> Self {
        Self {
            position: [0.0; 2],
            goal: [0.0; 2],
            steps: 0,
            max_steps,
        }
    }

    fn obs(&self) -> GoalObs {
        GoalObs {
            observation: self.position.to_vec(),
            achieved_goal: self.position.to_vec(),
            desired_goal: self.goal.to_vec(),
        }
    }
}

impl GoalReward for PointMass {
    fn compute_reward(&self, achieved_goal: &[f32], desired_goal: &[f32]) -> f32 {
        let d2: f32 = achieved_goal
            .iter()
            .zip(desired_goal)
            .map(|(a, d)| (a - d) * (a - d))
            .sum();
        if d2.sqrt() < POINT_MASS_RADIUS {
            1.0
        } else {
            0.0
        }
    }

    fn goal_dim(&self) -> usize {
        2
    }
}

impl GoalEnv for PointMass {
    type Error = Infallible;

    fn reset(&mut self, seed: u64) -> Result<GoalObs, Infallible> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        loop {
            self.position = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            self.goal = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            if self.compute_reward(&self.position, &self.goal) == 0.0 {
                break;
            }
        }
        self.steps = 0;
        Ok(self.obs())
    }

    fn step(&mut self, action: &[f32]) -> Result<StepOutcome, Infallible> {
        for (p, a) in self.position.iter_mut().zip(action) {
            *p = (*p + 0.1 * a.clamp(-1.0, 1.0)).clamp(-1.0, 1.0);
        }
        self.steps += 1;
        let reward = self.compute_reward(&self.position, &self.goal);
        let terminated = reward > 0.5;
        Ok(StepOutcome {
            obs: self.obs(),
            reward,
            terminated,
            truncated: !terminated && self.steps >= self.max_steps,
        })
    }

    fn obs_dim(&self) -> usize {
        2
    }

    fn action_dim(&self) -> usize {
        2
    }

    fn max_episode_steps(&self) -> usize {
        self.max_steps
    }
}
