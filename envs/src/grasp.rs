//! The fixed grasp controller of GARLA: plan a candidate (inverse kinematics to the pre-grasp
//! pose 10 cm back along the approach and to the grasp pose, both free of collisions and
//! within the joint limits), then execute it: start at the pre-grasp, approach, close the
//! fingers until contact, close a fixed number of steps more, and report whether it holds.

use garla_types::GoalObs;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::env::{ArmStart, HOME_ARM_QPOS, OPEN_FINGER_QPOS};
use crate::error::check;
use crate::ik::IkOptions;
use crate::osc::Pose;
use crate::{EnvError, ManipulationEnv};

/// A second start of the inverse kinematics for free objects: the hand pointing down in front
/// of the robot (from the home posture, the solver stalls 4 cm and 0.24 rad short of a grasp
/// from above on the mug).
pub const FROM_ABOVE_ARM_QPOS: [f64; 6] = [0.0, 0.3, 1.9, 0.0, 0.9, 0.0];

/// Arm joints that put the hand at `target`, by inverse kinematics from the home posture and,
/// for a free object, then from [`FROM_ABOVE_ARM_QPOS`]; the last attempt's error if none
/// converges. The door's and switch's candidate sets were built from the home posture alone;
/// a free object is also grasped from above, which the solver does not reach from home.
pub fn solve_ik_from_rest(
    env: &mut ManipulationEnv,
    target: &Pose,
    options: &IkOptions,
) -> Result<[f64; 6], EnvError> {
    let first = env.solve_ik(target, HOME_ARM_QPOS, options);
    if first.is_ok() || !env.config().task.is_free_object() {
        return first;
    }
    env.solve_ik(target, FROM_ABOVE_ARM_QPOS, options)
}

/// Settings of the grasp controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspControllerConfig {
    /// Distance of the pre-grasp pose back along the approach axis, metres.
    pub pregrasp_distance: f64,
    /// Control steps allowed for the approach.
    pub approach_steps: usize,
    /// The approach ends when the hand is this close to the grasp pose, metres.
    pub approach_tolerance: f64,
    /// Control steps allowed for closing until contact.
    pub close_steps: usize,
    /// Extra closing steps after contact.
    pub extra_close_steps: usize,
    /// Fingers (of 3) that must touch the part for the grasp to hold.
    pub min_fingers_in_contact: usize,
}

impl Default for GraspControllerConfig {
    fn default() -> Self {
        GraspControllerConfig {
            pregrasp_distance: 0.10,
            approach_steps: 40,
            approach_tolerance: 0.004,
            close_steps: 40,
            extra_close_steps: 20,
            min_fingers_in_contact: 2,
        }
    }
}

impl GraspControllerConfig {
    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), EnvError> {
        check(
            self.pregrasp_distance > 0.0 && self.pregrasp_distance <= 0.3,
            "grasps.controller.pregrasp_distance",
            self.pregrasp_distance,
            "0 to 0.3 m",
        )?;
        check(
            self.approach_steps != 0 && self.close_steps != 0,
            "grasps.controller.approach_steps",
            0,
            "at least 1 approach and 1 closing step",
        )?;
        check(
            self.approach_tolerance > 0.0,
            "grasps.controller.approach_tolerance",
            self.approach_tolerance,
            "> 0 m",
        )?;
        check(
            (1..=3).contains(&self.min_fingers_in_contact),
            "grasps.controller.min_fingers_in_contact",
            self.min_fingers_in_contact,
            "1 to 3 fingers",
        )
    }
}

/// Why a candidate cannot be executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Unreachable {
    /// No IK solution for the pre-grasp pose.
    PregraspIk,
    /// No IK solution for the grasp pose.
    GraspIk,
    /// The arm collides with the task objects at the pre-grasp configuration.
    PregraspCollision,
    /// The open hand collides with the task objects at the grasp configuration.
    GraspCollision,
}

/// Arm configurations of a reachable candidate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspPlan {
    /// Arm joints at the pre-grasp pose.
    pub pregrasp_qpos: [f64; 6],
    /// Arm joints at the grasp pose.
    pub grasp_qpos: [f64; 6],
}

/// The pose `distance` back along the approach (z) axis of `grasp`.
pub fn pregrasp_pose(grasp: &Pose, distance: f64) -> Pose {
    let approach = grasp.rotation * Vector3::z();
    Pose {
        position: grasp.position - approach * distance,
        rotation: grasp.rotation,
    }
}

/// Plans a grasp at `grasp` (world frame) with the objects at rest: IK from the home posture
/// (for a free object, also from [`FROM_ABOVE_ARM_QPOS`]) to the pre-grasp, then from there to the grasp; both must be collision-free with the hand
/// open. Leaves the env reset to rest.
pub fn plan(
    env: &mut ManipulationEnv,
    grasp: &Pose,
    config: &GraspControllerConfig,
) -> Result<Result<GraspPlan, Unreachable>, EnvError> {
    let rest = ArmStart::home(-1.0);
    env.reset_to(&rest, 0)?;
    let ik = IkOptions::default();
    let pregrasp = pregrasp_pose(grasp, config.pregrasp_distance);
    let Ok(pregrasp_qpos) = solve_ik_from_rest(env, &pregrasp, &ik) else {
        env.reset_to(&rest, 0)?;
        return Ok(Err(Unreachable::PregraspIk));
    };
    let verdict = match env.solve_ik(grasp, pregrasp_qpos, &ik) {
        Err(_) => Err(Unreachable::GraspIk),
        Ok(grasp_qpos) => {
            if env.contacts_at(&pregrasp_qpos, &OPEN_FINGER_QPOS) > 0 {
                Err(Unreachable::PregraspCollision)
            } else if env.contacts_at(&grasp_qpos, &OPEN_FINGER_QPOS) > 0 {
                Err(Unreachable::GraspCollision)
            } else {
                Ok(GraspPlan {
                    pregrasp_qpos,
                    grasp_qpos,
                })
            }
        }
    };
    env.reset_to(&rest, 0)?;
    Ok(verdict)
}

/// What executing a grasp did.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspExecution {
    /// Enough fingers touch the part.
    pub holds: bool,
    /// Fingers (of 3) touching the part at the end.
    pub fingers_in_contact: usize,
    /// Distance from the grasp pose when the approach ended, metres.
    pub approach_error: f64,
    /// The full RL state after the grasp, where the policy takes over (`s_g`).
    pub s_g: GoalObs,
}

/// The action (normalised) that moves the end effector towards `target`.
pub fn action_towards(env: &ManipulationEnv, target: &Pose) -> [f32; 6] {
    let pose = env.ee_pose();
    let dp = (target.position - pose.position) / env.config().max_delta_position;
    let (roll, pitch, yaw) = (target.rotation * pose.rotation.inverse()).euler_angles();
    let dor = env.config().max_delta_orientation;
    [dp.x, dp.y, dp.z, roll / dor, pitch / dor, yaw / dor].map(|v| v.clamp(-1.0, 1.0) as f32)
}

/// Executes a planned grasp at `grasp` (world frame) and leaves the env ready for the policy:
/// episode step 0, fingers holding their closing command.
pub fn execute(
    env: &mut ManipulationEnv,
    plan: &GraspPlan,
    grasp: &Pose,
    seed: u64,
    config: &GraspControllerConfig,
) -> Result<GraspExecution, EnvError> {
    let start = ArmStart {
        arm_qpos: plan.pregrasp_qpos,
        finger_qpos: OPEN_FINGER_QPOS,
        gripper_command: -1.0,
    };
    env.reset_to(&start, seed)?;
    for _ in 0..config.approach_steps {
        if (env.ee_pose().position - grasp.position).norm() < config.approach_tolerance {
            break;
        }
        let action = action_towards(env, grasp);
        env.act_untimed(&action, -1.0)?;
    }
    let approach_error = (env.ee_pose().position - grasp.position).norm();
    let close = env.config().controller.gripper_command;
    let mut closing = 0;
    while closing < config.close_steps && env.fingers_in_contact() < config.min_fingers_in_contact {
        env.act_untimed(&[0.0; 6], close)?;
        closing += 1;
    }
    for _ in 0..config.extra_close_steps {
        env.act_untimed(&[0.0; 6], close)?;
    }
    let fingers_in_contact = env.fingers_in_contact();
    Ok(GraspExecution {
        holds: fingers_in_contact >= config.min_fingers_in_contact,
        fingers_in_contact,
        approach_error,
        s_g: env.observe(),
    })
}

/// What happened when a candidate was tried with the grasp controller and a task policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "outcome", content = "reason")]
pub enum TrialOutcome {
    /// The candidate cannot be executed.
    Unreachable(Unreachable),
    /// The hand closed but did not hold the part.
    NoHold,
    /// The grasp held but the policy did not complete the task.
    Failure,
    /// The policy completed the task from this grasp.
    Success,
}

/// Plans and executes the grasp at `grasp` (world frame), then runs `policy` until the
/// episode ends; the label of the candidate for that policy.
pub fn trial(
    env: &mut ManipulationEnv,
    grasp: &Pose,
    seed: u64,
    config: &GraspControllerConfig,
    policy: &crate::scripted::ScriptedTaskPolicy,
) -> Result<TrialOutcome, EnvError> {
    trial_with_slip(env, grasp, seed, config, policy).map(|t| t.outcome)
}

/// What [`trial_with_slip`] saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The label.
    pub outcome: TrialOutcome,
    /// How far the hand slipped along the part while the policy ran, metres
    /// ([`crate::scripted::ScriptedOutcome::max_slip`]); 0 when the policy did not run.
    pub max_slip: f64,
}

/// [`trial`], also reporting how far the hand slipped along the part.
pub fn trial_with_slip(
    env: &mut ManipulationEnv,
    grasp: &Pose,
    seed: u64,
    config: &GraspControllerConfig,
    policy: &crate::scripted::ScriptedTaskPolicy,
) -> Result<Trial, EnvError> {
    let ended = |outcome| Trial {
        outcome,
        max_slip: 0.0,
    };
    let plan = match plan(env, grasp, config)? {
        Ok(plan) => plan,
        Err(reason) => return Ok(ended(TrialOutcome::Unreachable(reason))),
    };
    let execution = execute(env, &plan, grasp, seed, config)?;
    if !execution.holds {
        return Ok(ended(TrialOutcome::NoHold));
    }
    let episode = crate::scripted::run_episode(env, policy)?;
    Ok(Trial {
        outcome: if episode.success {
            TrialOutcome::Success
        } else {
            TrialOutcome::Failure
        },
        max_slip: episode.max_slip,
    })
}
