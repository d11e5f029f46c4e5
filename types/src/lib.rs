//! Shared vocabulary of garla: the goal-conditioned environment interface and the named
//! structs (observations, transitions, episodes) that cross role boundaries.
//!
//! Conventions, fixed here once for every crate:
//! - the policy's input is `observation ++ desired_goal` ([`GoalObs::policy_input`]);
//! - rewards are sparse: 1 when the achieved goal meets the desired goal, else 0, and
//!   reaching it *terminates* the episode; hitting the step limit *truncates* it;
//! - every transition carries the policy version that produced its action;
//! - a grasp pose is [`POSE_DIM`] values, `[px, py, pz, qw, qx, qy, qz]`.

use serde::{Deserialize, Serialize};

/// Width of a grasp pose as the grasp classifiers read it: position (3) + unit quaternion
/// `(w, x, y, z)` with `w ≥ 0` (4), in the object frame.
pub const POSE_DIM: usize = 7;

/// The pure goal-conditioned reward of an environment, callable without a live simulation,
/// so that hindsight relabeling can recompute rewards for goals the episode did not have.
pub trait GoalReward {
    /// Reward for reaching `achieved_goal` when `desired_goal` was asked for: 1.0 if the goal
    /// is met, 0.0 otherwise. Both slices have length [`GoalReward::goal_dim`].
    fn compute_reward(&self, achieved_goal: &[f32], desired_goal: &[f32]) -> f32;

    /// Whether `achieved_goal` meets `desired_goal` (the episode terminates when it does).
    fn is_success(&self, achieved_goal: &[f32], desired_goal: &[f32]) -> bool {
        self.compute_reward(achieved_goal, desired_goal) > 0.5
    }

    /// Length of a goal vector.
    fn goal_dim(&self) -> usize;
}

/// What a goal-conditioned environment shows the agent after a reset or a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalObs {
    /// The state vector `S` (for the MuJoCo tasks: `q_r, q̇_r, q_g, q̇_g, q_o, q̇_o, t`).
    pub observation: Vec<f32>,
    /// The goal-space coordinates the environment is in now (`q_o` for the MuJoCo tasks).
    pub achieved_goal: Vec<f32>,
    /// The goal the episode asks for.
    pub desired_goal: Vec<f32>,
}

impl GoalObs {
    /// The actor's and critics' state input: `observation` followed by `desired_goal`.
    pub fn policy_input(&self) -> Vec<f32> {
        let mut input = Vec::with_capacity(self.observation.len() + self.desired_goal.len());
        input.extend_from_slice(&self.observation);
        input.extend_from_slice(&self.desired_goal);
        input
    }
}

/// The result of one environment step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepOutcome {
    /// Observation after the step.
    pub obs: GoalObs,
    /// Sparse reward of the step (1 on success, else 0).
    pub reward: f32,
    /// The task was completed: the episode ends and this transition must not bootstrap.
    pub terminated: bool,
    /// The step limit was reached: the episode ends but the value of the next state still
    /// counts (bootstrap through time-limit truncation).
    pub truncated: bool,
}

/// A goal-conditioned environment, as HER needs it. Implemented by the MuJoCo tasks and by
/// the small test environments of the learner.
pub trait GoalEnv: GoalReward {
    /// Error of a reset or step (for example a NaN action).
    type Error: std::error::Error + Send + Sync + 'static;

    /// Starts a new episode; the same seed gives the same initial state.
    fn reset(&mut self, seed: u64) -> Result<GoalObs, Self::Error>;

    /// Applies one action of length [`GoalEnv::action_dim`], each entry in `[-1, 1]`.
    fn step(&mut self, action: &[f32]) -> Result<StepOutcome, Self::Error>;

    /// Length of [`GoalObs::observation`].
    fn obs_dim(&self) -> usize;

    /// Length of an action.
    fn action_dim(&self) -> usize;

    /// Maximum number of steps of an episode (it is truncated after that many).
    fn max_episode_steps(&self) -> usize;
}

/// One stored step `(s, a, r, s')` with its goals, as the replay buffer ingests it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// `S` before the action.
    pub observation: Vec<f32>,
    /// Achieved goal before the action.
    pub achieved_goal: Vec<f32>,
    /// The episode's goal.
    pub desired_goal: Vec<f32>,
    /// The action taken, each entry in `[-1, 1]`.
    pub action: Vec<f32>,
    /// Reward received.
    pub reward: f32,
    /// `S` after the action.
    pub next_observation: Vec<f32>,
    /// Achieved goal after the action (what HER relabels against).
    pub next_achieved_goal: Vec<f32>,
    /// The task was completed by this step: no bootstrap.
    pub terminated: bool,
    /// The step limit ended the episode at this step: bootstrap still applies.
    pub truncated: bool,
    /// Version of the policy whose action this is.
    pub policy_version: u64,
}

/// The vector lengths every transition of a task has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionDims {
    /// Length of an observation `S`.
    pub obs_dim: usize,
    /// Length of a goal (achieved and desired).
    pub goal_dim: usize,
    /// Length of an action.
    pub action_dim: usize,
}

/// The first thing wrong with a transition, as [`Transition::check`] finds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TransitionFault {
    /// A vector has the wrong length.
    WrongLength {
        /// The field (`observation`, `action`, ...).
        field: &'static str,
        /// The length the task's dimensions ask for.
        expected: usize,
        /// The length found.
        got: usize,
    },
    /// A value is NaN or infinite.
    NonFinite {
        /// The field (`observation`, ..., `reward`).
        field: &'static str,
        /// Index of the value within the field's vector (`None` for the scalar reward).
        index: Option<usize>,
        /// The value.
        value: f32,
    },
}

impl Transition {
    /// `‖achieved − desired goal‖` after this step: how far from its goal it left the task.
    pub fn goal_distance(&self) -> f64 {
        self.next_achieved_goal
            .iter()
            .zip(&self.desired_goal)
            .map(|(a, d)| f64::from(a - d).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// Checks every vector's length against `dims`, then that every value (and the reward) is
    /// finite; returns the first fault, field by field in declaration order. The replay
    /// buffer and the message codec both refuse transitions with this one check.
    pub fn check(&self, dims: &TransitionDims) -> Result<(), TransitionFault> {
        let vectors: [(&'static str, &[f32], usize); 6] = [
            ("observation", &self.observation, dims.obs_dim),
            ("achieved_goal", &self.achieved_goal, dims.goal_dim),
            ("desired_goal", &self.desired_goal, dims.goal_dim),
            ("action", &self.action, dims.action_dim),
            ("next_observation", &self.next_observation, dims.obs_dim),
            (
                "next_achieved_goal",
                &self.next_achieved_goal,
                dims.goal_dim,
            ),
        ];
        for (field, values, expected) in vectors {
            if values.len() != expected {
                return Err(TransitionFault::WrongLength {
                    field,
                    expected,
                    got: values.len(),
                });
            }
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(TransitionFault::NonFinite {
                    field,
                    index: Some(index),
                    value,
                });
            }
        }
        if !self.reward.is_finite() {
            return Err(TransitionFault::NonFinite {
                field: "reward",
                index: None,
                value: self.reward,
            });
        }
        Ok(())
    }
}

/// A finished episode: its transitions in order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Episode {
    /// The steps of the episode, first to last.
    pub transitions: Vec<Transition>,
}

impl Episode {
    /// Whether the episode ended by completing the task.
    pub fn succeeded(&self) -> bool {
        self.transitions.last().is_some_and(|t| t.terminated)
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    /// `‖achieved − desired goal‖` after the last step (0 for an empty episode): how far from
    /// its goal the episode ended.
    pub fn final_goal_distance(&self) -> f64 {
        self.transitions
            .last()
            .map_or(0.0, Transition::goal_distance)
    }

    /// Whether the episode holds no step.
    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_final_goal_distance_is_measured_after_the_last_step() {
        let mut episode = Episode {
            transitions: vec![step(false), step(false)],
        };
        episode.transitions[1].next_achieved_goal = vec![0.25];
        assert_eq!(episode.final_goal_distance(), 0.75);
        assert_eq!(Episode::default().final_goal_distance(), 0.0);
    }

    fn step(terminated: bool) -> Transition {
        Transition {
            observation: vec![0.0],
            achieved_goal: vec![0.0],
            desired_goal: vec![1.0],
            action: vec![0.5],
            reward: if terminated { 1.0 } else { 0.0 },
            next_observation: vec![1.0],
            next_achieved_goal: vec![1.0],
            terminated,
            truncated: false,
            policy_version: 3,
        }
    }

    #[test]
    fn check_finds_the_first_wrong_length_then_non_finite_values() {
        let dims = TransitionDims {
            obs_dim: 1,
            goal_dim: 1,
            action_dim: 1,
        };
        let mut t = step(false);
        assert_eq!(t.check(&dims), Ok(()));
        t.action = vec![0.0, 1.0];
        assert_eq!(
            t.check(&dims),
            Err(TransitionFault::WrongLength {
                field: "action",
                expected: 1,
                got: 2
            })
        );
        t.action = vec![0.0];
        t.next_observation = vec![f32::INFINITY];
        assert!(matches!(
            t.check(&dims),
            Err(TransitionFault::NonFinite {
                field: "next_observation",
                index: Some(0),
                ..
            })
        ));
        t.next_observation = vec![0.0];
        t.reward = f32::NAN;
        assert!(matches!(
            t.check(&dims),
            Err(TransitionFault::NonFinite {
                field: "reward",
                index: None,
                ..
            })
        ));
    }

    #[test]
    fn policy_input_is_observation_then_goal() {
        let obs = GoalObs {
            observation: vec![1.0, 2.0],
            achieved_goal: vec![2.0],
            desired_goal: vec![9.0],
        };
        assert_eq!(obs.policy_input(), vec![1.0, 2.0, 9.0]);
    }

    #[test]
    fn episode_success_is_its_last_step_terminating() {
        let mut episode = Episode::default();
        assert!(!episode.succeeded());
        episode.transitions.push(step(false));
        assert!(!episode.succeeded());
        episode.transitions.push(step(true));
        assert!(episode.succeeded());
        assert_eq!(episode.len(), 2);
    }
}
