//! What distinguishes the tasks: the object coordinates (`q_o`: the hinge angles of the door
//! and the switch, the height gain and tilt of a free object), the goal and its pure reward
//! rule, and the door's latch.

use garla_types::GoalReward;
use mujoco_rs::mujoco_c::mjData;
use mujoco_rs::prelude::*;

use crate::free_object::FreeBody;
use crate::model::{JointIndex, find, joint};
use crate::{DoorGoalRule, EnvConfig, EnvError, TaskKind};

/// Door angle below which the door counts as shut: the latch's bolt can engage, and a goal
/// with its door this far counts the handle (see [`DoorGoalRule::HandleWhileShut`]).
pub const DOOR_SHUT_BELOW: f64 = 0.01;

/// The pure success rule of a task: the goal is a target manipuland configuration, met when
/// the manipuland has turned at least as far as the goal asks (angles are measured so that
/// the task turns them upwards from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalRule {
    /// `q_o = (lever angle)`: met when the lever has turned at least as far as the goal's.
    Switch,
    /// `q_o = (handle angle, door angle)`, met as [`DoorGoalRule`] says.
    Door(DoorGoalRule),
    /// `q_o = (height gain, tilt)` of a free object: met when it has risen at least as high
    /// as the goal's (mug, cylinder).
    Lift,
    /// `q_o = (height gain, tilt)`: met when the container has risen and tilted at least as
    /// far as the goal's (pitcher).
    Pour,
}

impl GoalRule {
    /// The rule of a task under `config`; needs no simulation.
    pub fn for_config(config: &EnvConfig) -> Self {
        match config.task {
            TaskKind::Door => GoalRule::Door(config.door_goal_rule),
            TaskKind::Switch => GoalRule::Switch,
            TaskKind::Mug | TaskKind::Cylinder => GoalRule::Lift,
            TaskKind::Pitcher => GoalRule::Pour,
        }
    }
}

impl GoalReward for GoalRule {
    fn compute_reward(&self, achieved_goal: &[f32], desired_goal: &[f32]) -> f32 {
        let met = match *self {
            GoalRule::Switch => achieved_goal[0] >= desired_goal[0],
            GoalRule::Door(rule) => {
                let door_reached = achieved_goal[1] >= desired_goal[1];
                let handle_reached = achieved_goal[0].abs() >= desired_goal[0].abs();
                let goal_shut = f64::from(desired_goal[1]) < DOOR_SHUT_BELOW;
                match rule {
                    DoorGoalRule::DoorOnly => door_reached,
                    DoorGoalRule::HandleWhileShut => door_reached && (handle_reached || !goal_shut),
                    DoorGoalRule::HandleOnly => handle_reached,
                }
            }
            GoalRule::Lift => achieved_goal[0] >= desired_goal[0],
            GoalRule::Pour => {
                achieved_goal[0] >= desired_goal[0] && achieved_goal[1] >= desired_goal[1]
            }
        };
        if met { 1.0 } else { 0.0 }
    }

    fn goal_dim(&self) -> usize {
        match self {
            GoalRule::Switch => 1,
            GoalRule::Door(_) | GoalRule::Lift | GoalRule::Pour => 2,
        }
    }
}

/// The desired goal of a task under `config`.
pub fn desired_goal(config: &EnvConfig) -> Vec<f32> {
    match config.task {
        // The handle may rest anywhere once the door is open; its goal entry records the
        // unlatching turn for reference only.
        TaskKind::Door => vec![config.latch_angle as f32, config.door_open_angle as f32],
        TaskKind::Switch => vec![config.switch_angle as f32],
        // The tilt entry of a lift goal is not checked (the object may tilt in the hand).
        TaskKind::Mug | TaskKind::Cylinder => vec![config.lift_height as f32, 0.0],
        TaskKind::Pitcher => vec![config.lift_height as f32, config.pour_angle as f32],
    }
}

/// The task's object joints and mechanisms inside a loaded model.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskObjects {
    /// Hinged parts' joints, in `q_o` order (empty for a free object).
    pub joints: Vec<JointIndex>,
    /// Free-object tasks: the object's free joint (`q_o` = its height gain and tilt).
    pub free_body: Option<FreeBody>,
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
                free_body: None,
                latch: Some(Latch {
                    equality: find(model, MjtObjBase::mjOBJ_EQUALITY, "latch")?,
                    release_angle: config.latch_angle,
                    engage_below: DOOR_SHUT_BELOW,
                }),
            },
            TaskKind::Switch => TaskObjects {
                joints: vec![joint(model, "lever_hinge")?],
                free_body: None,
                latch: None,
            },
            TaskKind::Mug | TaskKind::Pitcher | TaskKind::Cylinder => TaskObjects {
                joints: Vec::new(),
                free_body: Some(FreeBody::new(model)?),
                latch: None,
            },
        })
    }

    /// Number of object coordinates `k`.
    pub fn dim(&self) -> usize {
        if self.free_body.is_some() {
            2
        } else {
            self.joints.len()
        }
    }

    /// The object coordinates `q_o` now.
    pub fn coordinates(&self, data: &mjData) -> Vec<f32> {
        // SAFETY: joint addresses were looked up in this model.
        let qpos = |j: &JointIndex| unsafe { *data.qpos.add(j.qpos) } as f32;
        match &self.free_body {
            Some(body) => body.coordinates(data).map(|v| v as f32).to_vec(),
            None => self.joints.iter().map(qpos).collect(),
        }
    }

    /// The rates `q̇_o` now.
    pub fn velocities(&self, data: &mjData) -> Vec<f32> {
        // SAFETY: as above.
        let qvel = |j: &JointIndex| unsafe { *data.qvel.add(j.dof) } as f32;
        match &self.free_body {
            Some(body) => body.velocities(data).map(|v| v as f32).to_vec(),
            None => self.joints.iter().map(qvel).collect(),
        }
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

    fn door(rule: DoorGoalRule) -> GoalRule {
        GoalRule::for_config(&EnvConfig {
            task: TaskKind::Door,
            door_goal_rule: rule,
            ..EnvConfig::default()
        })
    }

    #[test]
    fn the_task_goal_of_the_door_depends_on_the_door_angle_under_both_rules() {
        for rule in [DoorGoalRule::HandleWhileShut, DoorGoalRule::DoorOnly] {
            let rule = door(rule);
            assert_eq!(rule.compute_reward(&[0.0, 0.5], &[1.4, 0.5]), 1.0);
            assert_eq!(rule.compute_reward(&[1.6, 0.49], &[1.4, 0.5]), 0.0);
            assert_eq!(rule.compute_reward(&[-1.5, 0.7], &[1.4, 0.5]), 1.0);
        }
    }

    #[test]
    fn a_relabelled_goal_with_a_shut_door_counts_the_handle_unless_door_only() {
        // The episode ended with the handle turned 0.6 rad and the door still shut.
        let goal = [0.6, 0.001];
        let strict = door(DoorGoalRule::HandleWhileShut);
        assert_eq!(
            strict.compute_reward(&[0.1, 0.002], &goal),
            0.0,
            "handle short"
        );
        assert_eq!(strict.compute_reward(&[0.6, 0.001], &goal), 1.0);
        assert_eq!(
            strict.compute_reward(&[-0.7, 0.001], &goal),
            1.0,
            "either way"
        );
        assert_eq!(strict.compute_reward(&[0.9, 0.0], &goal), 0.0, "door short");
        // The old rule: any state with the door where it was meets it.
        let old = door(DoorGoalRule::DoorOnly);
        assert_eq!(old.compute_reward(&[0.1, 0.002], &goal), 1.0);
        // An opened door needs no handle condition (it could not open without the turn).
        assert_eq!(strict.compute_reward(&[0.0, 0.25], &[1.2, 0.2]), 1.0);
        // Chapter 4's rule: the handle alone, either way, the door wherever it is.
        let handle = door(DoorGoalRule::HandleOnly);
        assert_eq!(handle.compute_reward(&[-0.61, 0.0], &[0.6, 0.5]), 1.0);
        assert_eq!(handle.compute_reward(&[0.59, 0.9], &[0.6, 0.5]), 0.0);
    }

    #[test]
    fn a_lift_needs_the_height_and_a_pour_the_tilt_too() {
        let lift = GoalRule::Lift;
        assert_eq!(lift.compute_reward(&[0.149, 0.0], &[0.15, 0.0]), 0.0);
        assert_eq!(lift.compute_reward(&[0.16, 1.0], &[0.15, 0.0]), 1.0);
        let pour = GoalRule::Pour;
        assert_eq!(pour.compute_reward(&[0.16, 1.5], &[0.15, 1.57]), 0.0);
        assert_eq!(pour.compute_reward(&[0.10, 1.8], &[0.15, 1.57]), 0.0);
        assert_eq!(pour.compute_reward(&[0.16, 1.8], &[0.15, 1.57]), 1.0);
    }

    #[test]
    fn switch_reward_needs_the_full_turn() {
        let rule = GoalRule::Switch;
        assert_eq!(rule.compute_reward(&[2.99], &[3.0]), 0.0);
        assert_eq!(rule.compute_reward(&[3.0], &[3.0]), 1.0);
        assert!(rule.is_success(&[3.1], &[3.0]));
    }
}
