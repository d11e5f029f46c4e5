//! The clutter trial's carry and release (`MujocoClutterWorld`'s, a child module so that it
//! reads the world's state): the hand carried over the bin, lowered until the lowest point of
//! what it holds is `release_clearance` above the rim, opened, raised again and parked; and
//! where each carried object that missed the bin came to rest.

use garla_envs::adaptive_hand::HandGrip;
use garla_envs::arm_hand::{ARM_HOME, BIN_CENTRE, BIN_HEIGHT};
use garla_envs::osc::Pose;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::MujocoClutterWorld;

/// The palm's height above the bin's rim when it arrives over the bin, metres.
pub const CARRY_HEIGHT: f64 = 0.25;

/// The lowest the palm goes above the rim to release, metres (the fingers stay out of the bin).
pub const LOWEST_PALM: f64 = 0.08;

/// Where a carried object that did not land in the bin came to rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrayLanding {
    /// The object.
    pub object: String,
    /// Its position after the hand opened and parked, relative to the bin's centre on the
    /// floor (x, y, z), metres.
    pub from_bin_centre: [f64; 3],
}

/// What the carry did: how many were still up over the bin, how high the palm opened, and
/// where the strays went.
pub(super) struct Release {
    /// Lifted objects still above the rim when the hand was over the bin.
    pub carried: usize,
    /// The palm's height above the rim when the fingers opened, metres.
    pub palm_above_rim: f64,
    /// Lifted objects that came to rest outside the bin (before any put-back).
    pub strays: Vec<StrayLanding>,
}

/// The palm's height above the rim at which the lowest of the held objects' lowest points
/// (`lowest`, each above the rim, with the palm at `palm` above it) is `clearance` above the
/// rim, kept between [`LOWEST_PALM`] and [`CARRY_HEIGHT`]; [`CARRY_HEIGHT`] when nothing is
/// held.
pub fn release_height(palm: f64, lowest: &[f64], clearance: f64) -> f64 {
    let lowest = lowest.iter().copied().fold(f64::INFINITY, f64::min);
    if !lowest.is_finite() {
        return CARRY_HEIGHT;
    }
    (palm - (lowest - clearance)).clamp(LOWEST_PALM, CARRY_HEIGHT)
}

impl MujocoClutterWorld<'_> {
    /// The palm over the bin's centre at `above_rim`, palm down, solved from `initial`.
    fn over_bin(&mut self, above_rim: f64, initial: [f64; 6]) -> Option<[f64; 6]> {
        let target = Pose {
            position: Vector3::new(BIN_CENTRE[0], BIN_CENTRE[1], BIN_HEIGHT + above_rim),
            rotation: Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                Vector3::x(),
                -Vector3::y(),
                -Vector3::z(),
            ])),
        };
        self.solve(&target, initial)
    }

    /// The palm's height above the bin's rim now, metres.
    fn palm_above_rim(&self) -> f64 {
        self.arm.palm(&self.data).position.z - BIN_HEIGHT
    }

    /// [`release_height`] for the `carried` objects as they hang now.
    fn release_height_now(&self, carried: &[usize]) -> f64 {
        let lowest: Vec<f64> = carried
            .iter()
            .map(|&i| self.position(i).z - BIN_HEIGHT - 0.5 * self.pile.objects[i].largest_extent())
            .collect();
        release_height(self.palm_above_rim(), &lowest, self.robot.release_clearance)
    }

    /// Carries the `lifted` objects over the bin, lowers and opens the hand, raises it and
    /// parks the arm; then reports (the bin's contents are the caller's to update).
    pub(super) fn carry_and_release(&mut self, grip: &mut HandGrip, lifted: &[usize]) -> Release {
        let dt = self.pile.model.opt().timestep;
        let carry = self.over_bin(CARRY_HEIGHT, ARM_HOME);
        if let Some(bin) = carry {
            self.move_arm_at_speed(grip, bin, 1.0);
            self.move_arm(grip, bin, 0.3);
        }
        let carried: Vec<usize> = lifted
            .iter()
            .copied()
            .filter(|&i| self.position(i).z > BIN_HEIGHT + 0.05)
            .collect();
        let mut palm_above_rim = self.palm_above_rim();
        let mut lowered = false;
        if let Some(bin) = carry {
            let height = self.release_height_now(&carried);
            if height < palm_above_rim - 0.01 {
                let top = self.arm.palm(&self.data);
                let down = Vector3::new(BIN_CENTRE[0], BIN_CENTRE[1], BIN_HEIGHT + height);
                if !self.move_line(grip, &top, down)
                    && let Some(q) = self.over_bin(height, bin)
                {
                    self.move_arm(grip, q, 0.6);
                }
                // Let what is held stop swinging before the fingers open.
                self.move_arm(grip, self.arm.posture(&self.data), 0.3);
                palm_above_rim = self.palm_above_rim();
                lowered = true;
            }
        }
        // Open all the way (the fingers' targets run back at 1 rad/s from where they closed),
        // then let what was held fall.
        grip.open(&mut self.data);
        let here = self.arm.posture(&self.data);
        for _ in 0..(5.0 / dt).round() as usize {
            if self.data.act().iter().all(|&a| a <= 0.0) {
                break;
            }
            self.arm.command(&mut self.data, here);
            grip.step(&mut self.data);
        }
        self.move_arm(grip, here, 0.5);
        if let (Some(bin), true) = (carry, lowered) {
            // Straight up out of the bin before the joint path home, so the fingers do not
            // sweep through it.
            self.move_arm(grip, bin, 0.6);
        }
        self.move_arm_at_speed(grip, ARM_HOME, 0.8);
        self.move_arm(grip, ARM_HOME, 0.5);
        // (No lifted object is in the bin's record yet: the caller updates it after this.)
        let strays = lifted
            .iter()
            .filter(|&&i| !self.inside_bin(i))
            .map(|&i| {
                let p = self.position(i);
                StrayLanding {
                    object: self.pile.objects[i].name.clone(),
                    from_bin_centre: [p.x - BIN_CENTRE[0], p.y - BIN_CENTRE[1], p.z],
                }
            })
            .collect();
        Release {
            carried: carried.len(),
            palm_above_rim,
            strays,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hand_goes_down_until_the_lowest_held_point_is_the_clearance_above_the_rim() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // Palm 25 cm above the rim, two objects hanging with their lowest points 12 and 9 cm
        // above it: lowered 6 cm, so the lower one ends 3 cm above the rim.
        assert!(close(release_height(0.25, &[0.12, 0.09], 0.03), 0.19));
        // A small object just under the palm (lowest point 22 cm up) would take the palm to
        // 6 cm: it stops at the lowest it goes.
        assert!(close(release_height(0.25, &[0.22], 0.03), LOWEST_PALM));
        // A large object already hanging into the bin: not lowered, and never raised.
        assert!(close(release_height(0.25, &[-0.02], 0.03), CARRY_HEIGHT));
        // Nothing held, or a clearance of a metre (the first clutter run's release): stays.
        assert!(close(release_height(0.25, &[], 0.03), CARRY_HEIGHT));
        assert!(close(release_height(0.25, &[0.05], 1.0), CARRY_HEIGHT));
    }
}
