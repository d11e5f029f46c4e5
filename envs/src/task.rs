//! What distinguishes the door from the switch: the object joints (`q_o`), the goal and its
//! pure reward rule, and the door's latch.

use garla_types::GoalReward;
use mujoco_rs::mujoco_c::mjData;
use mujoco_rs::prelude::*;

use crate::model::{JointIndex, find, joint};
use crate::{EnvConfig, EnvError, TaskKind};

/// The pure success rule of a task: the goal is a target manipuland configuration, and it is
/// met when every *task* coordinate has turned at least as far as the goal asks (angles are
/// measured so that the task turns them upwards from 0). Coordinates that are not task
/// coordinates (the door's handle angle) are carried in the goal but do not decide success.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GoalRule {
    /// Length of a goal vector.
    pub goal_dim: usize,
    /// Goal coordinates that must be reached.
    pub task_dims: Vec<usize>,
}

impl GoalRule {
    /// The rule of a task; needs no simulation.
    pub fn for_task(kind: TaskKind) -> Self {
        match kind {
            // q_o = (handle angle, door angle): success is the door's opening.
            TaskKind::Door => GoalRule {
                goal_dim: 2,
                task_dims: vec![1],
            },
            // q_o = (lever angle).
            TaskKind::Switch => GoalRule {
                goal_dim: 1,
                task_dims: vec![0],
            },
        }
    }
}

impl GoalReward for GoalRule {
    fn compute_reward(&self, achieved_goal: &[f32], desired_goal: &[f32]) -> f32 {
        let met = self
            .task_dims
            .iter()
            .all(|&i| achieved_goal[i] >= desired_goal[i]);
        if met { 1.0 } else { 0.0 }
    }

    fn goal_dim(&self) -> usize {
        self.goal_dim
    }
}

/// The desired goal of a task under `config`.
pub fn desired_goal(config: &EnvConfig) -> Vec<f32> {
    match config.task {
        // The handle may rest anywhere once the door is open; its goal entry records the
        // unlatching turn for reference only.
        TaskKind::Door => vec![config.latch_angle as f32, config.door_open_angle as f32],
        TaskKind::Switch => vec![config.switch_angle as f32],
    }
}

/// The task's object joints and mechanisms inside a loaded model.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskObjects {
    /// Object joints, in `q_o` order.
    pub joints: Vec<JointIndex>,
    /// Door only: the latch constraint id and the handle angle that releases it.
    pub latch: Option<Latch>,
}

/// The door latch: an equality constraint pinning the door shut, engaged while the door is
/// closed and the handle is not turned far enough.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Latch {
    /// Equality constraint id.
    pub equality: usize,
    /// Handle angle (either way) beyond which the latch releases, radians.
    pub release_angle: f64,
    /// Door angle below which the bolt can engage, radians.
    pub engage_below: f64,
}

impl TaskObjects {
    /// Finds the task's joints and latch in `model`.
    pub fn new(model: &MjModel, config: &EnvConfig) -> Result<Self, EnvError> {
        Ok(match config.task {
            TaskKind::Door => TaskObjects {
                joints: vec![joint(model, "handle_hinge")?, joint(model, "door_hinge")?],
                latch: Some(Latch {
                    equality: find(model, MjtObjBase::mjOBJ_EQUALITY, "latch")?,
                    release_angle: config.latch_angle,
                    engage_below: 0.01,
                }),
            },
            TaskKind::Switch => TaskObjects {
                joints: vec![joint(model, "lever_hinge")?],
                latch: None,
            },
        })
    }

    /// Number of object coordinates `k`.
    pub fn dim(&self) -> usize {
        self.joints.len()
    }

    /// Switches the latch from the current handle and door angles: it holds while the handle
    /// is within the release angle and the door is shut. Call before each physics step.
    pub fn update_latch(&self, data: &mut mjData) {
        let Some(latch) = self.latch else { return };
        // SAFETY: the joint and equality ids were looked up in this model.
        unsafe {
            let handle = *data.qpos.add(self.joints[0].qpos);
            let door = *data.qpos.add(self.joints[1].qpos);
            let engaged = handle.abs() < latch.release_angle && door < latch.engage_below;
            *data.eq_active.add(latch.equality) = engaged;
        }
    }

    /// Whether the latch is engaged now.
    pub fn latched(&self, data: &mjData) -> bool {
        // SAFETY: as above.
        self.latch
            .is_some_and(|l| unsafe { *data.eq_active.add(l.equality) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn door_reward_depends_on_the_door_angle_only() {
        let rule = GoalRule::for_task(TaskKind::Door);
        assert_eq!(rule.compute_reward(&[0.0, 0.5], &[1.4, 0.5]), 1.0);
        assert_eq!(rule.compute_reward(&[1.6, 0.49], &[1.4, 0.5]), 0.0);
        assert_eq!(rule.compute_reward(&[-1.5, 0.7], &[1.4, 0.5]), 1.0);
    }

    #[test]
    fn switch_reward_needs_the_full_turn() {
        let rule = GoalRule::for_task(TaskKind::Switch);
        assert_eq!(rule.compute_reward(&[2.99], &[3.0]), 0.0);
        assert_eq!(rule.compute_reward(&[3.0], &[3.0]), 1.0);
        assert!(rule.is_success(&[3.1], &[3.0]));
    }
}
