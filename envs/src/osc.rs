//! Operational-space (impedance) control of the arm: a desired end-effector pose change becomes
//! a task-space wrench `F = Λ (Kp e − Kd ẋ)`, the site Jacobian turns it into joint torques
//! `τ = Jᵀ F`, a posture term acts in the Jacobian's null space, and MuJoCo's `qfrc_bias`
//! (gravity, Coriolis) is added back.
//!
//! The target pose persists across control steps: each action moves the *target* by its
//! pose change (so a zero action holds the pose without drift), and the target is kept within
//! a bounded lead of the actual pose (so a blocked arm does not wind up unbounded forces).
//!
//! Cost: the Jacobian, the task-space inertia `Λ = (J M⁻¹ Jᵀ)⁻¹` and the null-space projector
//! are computed once per control step ([`OperationalSpaceController::begin_control_step`]);
//! each physics sub-step only evaluates the pose error and a few 6×6 products
//! ([`OperationalSpaceController::arm_torques`]). All buffers are allocated once.

use mujoco_rs::mujoco_c::{mj_jacSite, mj_solveM, mjData, mjModel};
use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};

use crate::ControllerConfig;
use crate::model::{RobotIndex, vec3};

/// An end-effector pose in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position, metres.
    pub position: Vector3<f64>,
    /// Orientation.
    pub rotation: Rotation3<f64>,
}

impl Pose {
    /// Reads the pose of site `site` from MuJoCo's `site_xpos` / `site_xmat`.
    pub fn of_site(data: &mjData, site: usize) -> Pose {
        // SAFETY: `site` was looked up in this model, so it indexes arrays of length nsite.
        let (position, m) = unsafe {
            let m = std::slice::from_raw_parts(data.site_xmat.add(9 * site), 9);
            (vec3(data.site_xpos, site), m)
        };
        Pose {
            position,
            rotation: Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(m)),
        }
    }

    /// The 6-D error `[p* − p; axis·angle(R* Rᵀ)]` that drives `self` towards `target`.
    pub fn error_to(&self, target: &Pose) -> Vector6<f64> {
        let e_p = target.position - self.position;
        let e_o = (target.rotation * self.rotation.inverse()).scaled_axis();
        Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z)
    }
}

/// The rotation of an action's orientation part `(Δo_x, Δo_y, Δo_z)`: extrinsic X-Y-Z Euler
/// angles about the world axes, `R = Rz(Δo_z) Ry(Δo_y) Rx(Δo_x)`, applied on the left.
pub fn euler_delta(delta: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::from_euler_angles(delta.x, delta.y, delta.z)
}

/// The impedance controller of the arm, with its preallocated work buffers.
#[derive(Debug, Clone)]
pub struct OperationalSpaceController {
    kp: Vector6<f64>,
    kd: Vector6<f64>,
    kp_null: f64,
    kd_null: f64,
    /// Largest distance the target may lead the actual position, metres.
    lead_position: f64,
    /// Largest angle the target may lead the actual orientation, radians.
    lead_orientation: f64,
    /// Whether `qfrc_bias` is added.
    gravity_compensation: bool,
    /// Posture the null-space term pulls towards.
    home: Vector6<f64>,
    /// Pose the current control step drives to.
    target: Pose,
    /// Arm columns of the site Jacobian `[jacp; jacr]`.
    jacobian: Matrix6<f64>,
    /// Task-space inertia Λ.
    lambda: Matrix6<f64>,
    /// Transposed null-space projector on the arm joints, `I − Jᵀ J̄ᵀ`.
    null_projector_t: Matrix6<f64>,
    /// Full Jacobian rows, 6 × nv, row-major (`jacp` rows then `jacr` rows).
    jac_full: Vec<f64>,
    /// `J M⁻¹`, 6 × nv, row-major.
    jac_minv: Vec<f64>,
}

impl OperationalSpaceController {
    /// A controller for a model with `nv` dofs.
    pub fn new(config: &ControllerConfig, nv: usize, home: [f64; 6]) -> Self {
        let (p, o) = (config.kp_position, config.kp_orientation);
        let kp = Vector6::new(p, p, p, o, o, o);
        OperationalSpaceController {
            kp,
            kd: kp.map(|k| 2.0 * config.damping_ratio * k.sqrt()),
            kp_null: config.kp_null,
            kd_null: 2.0 * config.kp_null.sqrt(),
            gravity_compensation: config.gravity_compensation,
            lead_position: config.max_lead_position,
            lead_orientation: config.max_lead_orientation,
            home: Vector6::from_column_slice(&home),
            target: Pose {
                position: Vector3::zeros(),
                rotation: Rotation3::identity(),
            },
            jacobian: Matrix6::zeros(),
            lambda: Matrix6::zeros(),
            null_projector_t: Matrix6::identity(),
            jac_full: vec![0.0; 6 * nv],
            jac_minv: vec![0.0; 6 * nv],
        }
    }

    /// The pose the current control step drives towards.
    pub fn target(&self) -> &Pose {
        &self.target
    }

    /// Puts the target at the current end-effector pose (at a reset).
    pub fn reset_target(&mut self, data: &mjData, robot: &RobotIndex) {
        self.target = Pose::of_site(data, robot.ee_site);
    }

    /// Starts a control step: moves the target by `delta_position` and `delta_rotation`
    /// (world frame), bounds its lead over the current pose, and computes the Jacobian, Λ and the null-space
    /// projector at the current state. `data` must hold current kinematics and the inertia
    /// factorisation (after `mj_step1` or `mj_forward`).
    pub fn begin_control_step(
        &mut self,
        model: &mjModel,
        data: &mut mjData,
        robot: &RobotIndex,
        delta_position: Vector3<f64>,
        delta_rotation: Rotation3<f64>,
    ) {
        let current = Pose::of_site(data, robot.ee_site);
        let mut position = self.target.position + delta_position;
        let lead = position - current.position;
        if lead.norm() > self.lead_position {
            position = current.position + lead * (self.lead_position / lead.norm());
        }
        let mut rotation = delta_rotation * self.target.rotation;
        let lead = (rotation * current.rotation.inverse()).scaled_axis();
        if lead.norm() > self.lead_orientation {
            rotation =
                Rotation3::new(lead * (self.lead_orientation / lead.norm())) * current.rotation;
        }
        self.target = Pose { position, rotation };
        let nv = robot.nv;
        // SAFETY: the buffers hold 6·nv values each, as site_jacobian and mj_solveM require;
        // the site id belongs to this model.
        unsafe {
            site_jacobian(model, data, robot.ee_site, &mut self.jac_full);
            // Solves M x = y for the 6 Jacobian rows: x = rows of J M⁻¹ (M is symmetric).
            mj_solveM(
                model,
                data,
                self.jac_minv.as_mut_ptr(),
                self.jac_full.as_ptr(),
                6,
            );
        }
        self.jacobian = arm_columns(&self.jac_full, nv, robot);
        let jac_minv_arm = arm_columns(&self.jac_minv, nv, robot);
        let lambda_inv = Matrix6::from_fn(|r, c| {
            let row_x = &self.jac_minv[r * nv..(r + 1) * nv];
            let row_j = &self.jac_full[c * nv..(c + 1) * nv];
            row_x.iter().zip(row_j).map(|(x, j)| x * j).sum()
        });
        self.lambda = invert_damped(&lambda_inv);
        // J̄ᵀ = Λ J M⁻¹ (arm columns); the projector lets the posture term act only where it
        // does not disturb the end effector.
        self.null_projector_t =
            Matrix6::identity() - self.jacobian.transpose() * self.lambda * jac_minv_arm;
    }

    /// Arm joint torques for the current sub-step: impedance towards the target, the null-space
    /// posture term, and bias compensation. `data` must hold current kinematics (after
    /// `mj_step1`).
    pub fn arm_torques(&self, data: &mjData, robot: &RobotIndex) -> Vector6<f64> {
        let current = Pose::of_site(data, robot.ee_site);
        let error = current.error_to(&self.target);
        let mut q = Vector6::zeros();
        let mut qdot = Vector6::zeros();
        let mut bias = Vector6::zeros();
        // SAFETY: the addresses were looked up in this model.
        unsafe {
            for (i, arm) in robot.arm.iter().enumerate() {
                q[i] = *data.qpos.add(arm.qpos);
                qdot[i] = *data.qvel.add(arm.dof);
                if self.gravity_compensation {
                    bias[i] = *data.qfrc_bias.add(arm.dof);
                }
            }
        }
        let ee_velocity = self.jacobian * qdot;
        let acceleration = self.kp.component_mul(&error) - self.kd.component_mul(&ee_velocity);
        let wrench = self.lambda * acceleration;
        let posture = (self.home - q) * self.kp_null - qdot * self.kd_null;
        self.jacobian.transpose() * wrench + self.null_projector_t * posture + bias
    }
}

/// Writes the site Jacobian of `site` into `jac` as 6 rows of `jac.len() / 6` values: the
/// `jacp` rows, then the `jacr` rows.
///
/// # Safety
/// `data` must belong to `model`, `site` must be a site of it and `jac` hold 6·nv values.
pub(crate) unsafe fn site_jacobian(model: &mjModel, data: &mjData, site: usize, jac: &mut [f64]) {
    let (jacp, jacr) = jac.split_at_mut(jac.len() / 2);
    let site = site as i32;
    // SAFETY: the caller's promise; each half holds 3·nv values.
    unsafe { mj_jacSite(model, data, jacp.as_mut_ptr(), jacr.as_mut_ptr(), site) };
}

/// The arm columns of a 6 × nv row-major matrix.
pub(crate) fn arm_columns(rows: &[f64], nv: usize, robot: &RobotIndex) -> Matrix6<f64> {
    Matrix6::from_fn(|r, c| rows[r * nv + robot.arm[c].dof])
}

/// Inverse of the symmetric positive semi-definite 6×6 matrix `J M⁻¹ Jᵀ`, with a small
/// Tikhonov term so the controller stays bounded when the arm is stretched out (the matrix
/// loses rank at a singularity).
fn invert_damped(m: &Matrix6<f64>) -> Matrix6<f64> {
    let damping = 1e-6 * m.trace().max(1e-12);
    let regularised = m + Matrix6::identity() * damping;
    match regularised.cholesky() {
        Some(c) => c.inverse(),
        None => Matrix6::zeros(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_error_is_zero_at_target_and_signed() {
        let a = Pose {
            position: Vector3::new(0.1, 0.2, 0.3),
            rotation: Rotation3::from_euler_angles(0.1, -0.2, 0.3),
        };
        assert!(a.error_to(&a).norm() < 1e-12);
        let b = Pose {
            position: a.position + Vector3::new(0.01, 0.0, 0.0),
            rotation: Rotation3::from_axis_angle(&Vector3::z_axis(), 0.05) * a.rotation,
        };
        let e = a.error_to(&b);
        assert!((e[0] - 0.01).abs() < 1e-12);
        assert!((e[5] - 0.05).abs() < 1e-9, "{e}");
    }

    #[test]
    fn damped_inverse_matches_inverse_when_well_conditioned() {
        let a = Matrix6::from_fn(|r, c| if r == c { 2.0 + r as f64 } else { 0.1 });
        let inv = invert_damped(&a);
        assert!((inv * a - Matrix6::identity()).norm() < 1e-4);
    }
}
