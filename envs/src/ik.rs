//! Inverse kinematics of the arm by damped least squares on MuJoCo's site Jacobian:
//! `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`, clamped to the joint limits.

use mujoco_rs::mujoco_c::{mj_comPos, mj_kinematics, mjData, mjModel};
use nalgebra::{Matrix6, Vector6};

use crate::EnvError;
use crate::model::{JointIndex, RobotIndex};
use crate::osc::{Pose, site_jacobian};

/// The joints the solver moves and the site it places: the GARLA robot's arm and `ee`
/// ([`ArmChain::of_robot`]), or the arm carrying the adaptive hand and its palm
/// (`arm_hand::ArmHand`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmChain {
    /// The six arm joints, base first.
    pub arm: [JointIndex; 6],
    /// The site placed at the target.
    pub ee_site: usize,
    /// The model's degrees of freedom (the Jacobian's width).
    pub nv: usize,
}

impl ArmChain {
    /// The GARLA robot's arm and end-effector site.
    pub fn of_robot(robot: &RobotIndex) -> Self {
        ArmChain {
            arm: robot.arm,
            ee_site: robot.ee_site,
            nv: robot.nv,
        }
    }
}

/// Settings of the solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Iterations before giving up.
    pub max_iterations: usize,
    /// Damping λ.
    pub damping: f64,
    /// Accepted position error, metres.
    pub position_tolerance: f64,
    /// Accepted orientation error, radians.
    pub orientation_tolerance: f64,
    /// Largest joint change per iteration, radians.
    pub max_step: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 300,
            damping: 0.05,
            position_tolerance: 5e-4,
            orientation_tolerance: 5e-3,
            max_step: 0.2,
        }
    }
}

/// Finds arm joint positions that put the chain's site at `target`, starting from
/// `initial`. Overwrites the arm's `qpos` and the kinematics in `data`; the other joints keep
/// their positions. Returns the joint positions, within the joint limits.
pub fn solve(
    model: &mjModel,
    data: &mut mjData,
    robot: &ArmChain,
    target: &Pose,
    initial: [f64; 6],
    options: &IkOptions,
) -> Result<[f64; 6], EnvError> {
    let nv = robot.nv;
    let mut jac_full = vec![0.0; 6 * nv];
    let mut q = Vector6::from_column_slice(&initial);
    let mut limits = [(f64::NEG_INFINITY, f64::INFINITY); 6];
    // SAFETY: joint ids come from this model; jnt_range holds 2 values per joint.
    unsafe {
        for (limit, arm) in limits.iter_mut().zip(&robot.arm) {
            if *model.jnt_limited.add(arm.id) {
                *limit = (
                    *model.jnt_range.add(2 * arm.id),
                    *model.jnt_range.add(2 * arm.id + 1),
                );
            }
        }
    }
    let mut error = Vector6::zeros();
    for _ in 0..options.max_iterations {
        // SAFETY: as above; the Jacobian buffer holds 6·nv values.
        unsafe {
            for (i, arm) in robot.arm.iter().enumerate() {
                *data.qpos.add(arm.qpos) = q[i];
            }
            mj_kinematics(model, data);
            mj_comPos(model, data);
        }
        error = Pose::of_site(data, robot.ee_site).error_to(target);
        let position_error = error.fixed_rows::<3>(0).norm();
        let orientation_error = error.fixed_rows::<3>(3).norm();
        if position_error < options.position_tolerance
            && orientation_error < options.orientation_tolerance
        {
            return Ok(q.into());
        }
        // SAFETY: as above.
        unsafe { site_jacobian(model, data, robot.ee_site, &mut jac_full) };
        let jac = Matrix6::from_fn(|r, c| jac_full[r * nv + robot.arm[c].dof]);
        let damped = jac * jac.transpose() + Matrix6::identity() * options.damping.powi(2);
        let Some(solved) = damped.cholesky().map(|c| c.solve(&error)) else {
            break;
        };
        let mut dq = jac.transpose() * solved;
        let norm = dq.amax();
        if norm > options.max_step {
            dq *= options.max_step / norm;
        }
        q += dq;
        for (i, (lo, hi)) in limits.iter().enumerate() {
            q[i] = q[i].clamp(*lo, *hi);
        }
    }
    Err(EnvError::IkFailed {
        position_error: error.fixed_rows::<3>(0).norm(),
        orientation_error: error.fixed_rows::<3>(3).norm(),
    })
}
