//! Scripted end-effector behaviour for checks and labels: a hand-placed grasp on the handle,
//! lever or free object, and a task policy with waypoints in end-effector space (as the
//! dissertation's §4.4.1 policies do): it turns a grasped part about its known hinge axes, or
//! lifts a free object straight up (and, for the pitcher, then tilts it to pour).

use garla_types::{GoalEnv, StepOutcome};
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use crate::env::{ArmStart, ManipulationEnv, OPEN_FINGER_QPOS};
use crate::free_object::OBJECT_BODY;
use crate::ik::IkOptions;
use crate::model::{find, vec3};
use crate::osc::Pose;
use crate::{EnvError, TaskKind};

/// Distance from the handle's hub to the hand-placed grasp along the bar, metres.
const DOOR_GRASP_OFFSET: f64 = 0.085;
/// Distance from the lever's hub to the hand-placed grasp along the bar, metres.
const SWITCH_GRASP_OFFSET: f64 = 0.15;
/// Control steps the hand is given to close on the part before the policy acts.
pub const CLOSE_STEPS: usize = 40;

/// The hand-placed grasp of a task: approach along +x (towards the part), fingers closing
/// across the bar or the upright body (the mug: from above, see below). Read from the
/// model's geometry at rest.
pub fn hand_placed_grasp(env: &ManipulationEnv) -> Result<Pose, EnvError> {
    let model = env.model();
    let data = env.data().ffi();
    // SAFETY: `body` was looked up in this model.
    let xpos = |body: usize| unsafe { vec3(data.xpos, body) };
    let (position, closing, along_bar) = match env.config().task {
        TaskKind::Door => {
            let hub = xpos(find(model, MjtObjBase::mjOBJ_BODY, "handle")?);
            (
                hub + Vector3::new(0.0, -DOOR_GRASP_OFFSET, 0.0),
                Vector3::new(0.0, 0.0, -1.0),
                Vector3::new(0.0, 1.0, 0.0),
            )
        }
        TaskKind::Switch => {
            let hub = xpos(find(model, MjtObjBase::mjOBJ_BODY, "lever")?);
            (
                hub + Vector3::new(0.0, 0.0, -SWITCH_GRASP_OFFSET),
                Vector3::new(0.0, 1.0, 0.0),
                Vector3::new(0.0, 0.0, 1.0),
            )
        }
        // A side grasp at the middle of the upright body, the grasp centre on its axis (the
        // mug's handle is on the far side, between the finger tips).
        TaskKind::Pitcher | TaskKind::Cylinder | TaskKind::Mug => (
            xpos(find(model, MjtObjBase::mjOBJ_BODY, OBJECT_BODY)?),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
        ),
    };
    let approach = Vector3::new(1.0, 0.0, 0.0);
    Ok(Pose {
        position,
        rotation: Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            closing, along_bar, approach,
        ])),
    })
}

/// Puts the hand at `grasp` with open fingers (by inverse kinematics from rest, see
/// [`crate::grasp::solve_ik_from_rest`]),
/// then closes it for [`CLOSE_STEPS`] control steps. Returns the episode's start.
pub fn grasp_by_hand(
    env: &mut ManipulationEnv,
    grasp: &Pose,
    seed: u64,
) -> Result<ArmStart, EnvError> {
    let arm_qpos = crate::grasp::solve_ik_from_rest(env, grasp, &IkOptions::default())?;
    let start = ArmStart {
        arm_qpos,
        finger_qpos: OPEN_FINGER_QPOS,
        gripper_command: -1.0,
    };
    env.reset_to(&start, seed)?;
    env.hold_and_close(CLOSE_STEPS, env.config().controller.gripper_command)?;
    Ok(start)
}

/// The action that turns the end effector by `angle` about the world axis through `point`
/// along `axis`, expressed in the env's normalised action units.
pub fn turn_about(
    env: &ManipulationEnv,
    point: Vector3<f64>,
    axis: Vector3<f64>,
    angle: f64,
) -> [f32; 6] {
    let pose = env.ee_pose();
    let turn = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
    let desired = point + turn * (pose.position - point);
    let dp = (desired - pose.position) / env.config().max_delta_position;
    let (roll, pitch, yaw) = turn.euler_angles();
    let dor = env.config().max_delta_orientation;
    [dp.x, dp.y, dp.z, roll / dor, pitch / dor, yaw / dor].map(|v| v.clamp(-1.0, 1.0) as f32)
}

/// World anchor and axis of a joint now.
fn hinge_axis(env: &ManipulationEnv, joint: usize) -> (Vector3<f64>, Vector3<f64>) {
    let data = env.data().ffi();
    // SAFETY: `joint` was looked up in this model.
    unsafe { (vec3(data.xanchor, joint), vec3(data.xaxis, joint)) }
}

/// A waypoint policy: the switch's lever is turned upwards about its hinge; the door's handle
/// is turned past the latch, then the door is swung open; a free object is lifted straight up
/// and, for the pitcher, once above the lift height, tilted about the world x axis (negatively)
/// through the hand until it pours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedTaskPolicy {
    /// Turn per control step about the handle or lever hinge, radians.
    pub part_rate: f64,
    /// Turn per control step about the door hinge, radians.
    pub door_rate: f64,
    /// Handle angle beyond the latch angle at which the door phase starts, radians.
    pub handle_overturn: f64,
    /// Free objects: the lift continues to this far above the lift height before the pitcher
    /// is tilted, metres.
    pub lift_margin: f64,
}

impl Default for ScriptedTaskPolicy {
    fn default() -> Self {
        ScriptedTaskPolicy {
            part_rate: 0.08,
            door_rate: 0.03,
            handle_overturn: 0.1,
            lift_margin: 0.02,
        }
    }
}

impl ScriptedTaskPolicy {
    /// The action for the env's current state.
    pub fn act(&self, env: &ManipulationEnv) -> [f32; 6] {
        let q_o = env.observe().achieved_goal;
        let joints = &env.objects().joints;
        match env.config().task {
            TaskKind::Switch => {
                let (point, axis) = hinge_axis(env, joints[0].id);
                turn_about(env, point, axis, self.part_rate)
            }
            TaskKind::Mug | TaskKind::Cylinder => LIFT,
            TaskKind::Pitcher => {
                let height = f64::from(q_o[0]);
                if height < env.config().lift_height + self.lift_margin {
                    LIFT
                } else {
                    // Negative about +x: the hand-placed side grasp starts with the last wrist
                    // joint at +π/2, 1.3 rad from its upper limit and 4.5 from its lower.
                    let ee = env.ee_pose().position;
                    turn_about(env, ee, Vector3::x(), -self.part_rate)
                }
            }
            TaskKind::Door => {
                let handle = f64::from(q_o[0]);
                let door = f64::from(q_o[1]);
                if door < 0.02 && handle < env.config().latch_angle + self.handle_overturn {
                    let (point, axis) = hinge_axis(env, joints[0].id);
                    turn_about(env, point, axis, self.part_rate)
                } else {
                    let (point, axis) = hinge_axis(env, joints[1].id);
                    turn_about(env, point, axis, self.door_rate)
                }
            }
        }
    }
}

/// The action that moves the hand straight up as fast as it may, holding its orientation.
const LIFT: [f32; 6] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// What a scripted episode did.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedOutcome {
    /// Whether the task was completed.
    pub success: bool,
    /// Control steps the policy took.
    pub steps: usize,
    /// Object coordinates at the end.
    pub final_q_o: Vec<f32>,
    /// Largest touch reading seen on each finger link, newtons.
    pub max_touch: [f32; 6],
    /// Largest distance the end effector moved from where the episode started, in the frame
    /// of the graspable part's body (geom group 1 in every embedded model), metres: how far
    /// the hand slipped along the part (the seed's §4.6.2 counts more than 10 cm a failure).
    pub max_slip: f64,
}

/// Runs `policy` from the env's current state until the episode ends.
pub fn run_episode(
    env: &mut ManipulationEnv,
    policy: &ScriptedTaskPolicy,
) -> Result<ScriptedOutcome, EnvError> {
    let mut max_touch = [0.0f32; 6];
    let obs_dim = env.obs_dim();
    let part = crate::perception::graspable_body(env.model(), 1)?;
    let hand_on_part = |env: &ManipulationEnv| {
        let p = nalgebra::Point3::from(env.ee_pose().position);
        crate::perception::body_pose(env, part).inverse_transform_point(&p)
    };
    let start = hand_on_part(env);
    let mut max_slip = 0.0f64;
    loop {
        let action = policy.act(env);
        let StepOutcome {
            obs,
            terminated,
            truncated,
            ..
        } = env.step(&action)?;
        for (m, t) in max_touch.iter_mut().zip(&obs.observation[obs_dim - 6..]) {
            *m = m.max(*t);
        }
        max_slip = max_slip.max((hand_on_part(env) - start).norm());
        if terminated || truncated {
            return Ok(ScriptedOutcome {
                success: terminated,
                steps: env.steps(),
                final_q_o: obs.achieved_goal,
                max_touch,
                max_slip,
            });
        }
    }
}

/// The `env check` of a task: hand-placed grasp, then the scripted policy.
pub fn check_task(env: &mut ManipulationEnv, seed: u64) -> Result<ScriptedOutcome, EnvError> {
    env.reset(seed)?;
    let grasp = hand_placed_grasp(env)?;
    grasp_by_hand(env, &grasp, seed)?;
    run_episode(env, &ScriptedTaskPolicy::default())
}
