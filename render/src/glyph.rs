//! A grasp drawn as a small gripper (the seed's Figures 3.4 and 4.7): two fingers along the
//! approach axis on either side of the grasp centre, the palm joining their bases and a stem
//! behind it, in one colour.

use mujoco_rs::prelude::*;
use nalgebra::Vector3;

/// Geoms one glyph takes in the scene: two fingers, the palm, the stem.
pub const GEOMS_PER_GLYPH: usize = 4;

/// Half the distance between the glyph's fingers, metres.
const HALF_OPENING: f64 = 0.03;
/// How far the fingertips reach past the grasp centre along the approach, metres.
const TIP_AHEAD: f64 = 0.012;
/// How far behind the grasp centre the palm is, metres.
const PALM_BEHIND: f64 = 0.035;
/// The stem's length behind the palm, metres.
const STEM: f64 = 0.03;
/// The capsules' radius, metres.
const RADIUS: f64 = 0.0025;

/// One grasp to draw: the hand frame's origin and axes in the world, and a colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Glyph {
    /// The grasp centre (the hand frame's origin), world, metres.
    pub centre: Vector3<f64>,
    /// The closing direction (hand x), unit, world.
    pub closing: Vector3<f64>,
    /// The approach direction (hand z), unit, world.
    pub approach: Vector3<f64>,
    /// Red, green, blue, alpha in [0, 1].
    pub rgba: [f32; 4],
}

impl Glyph {
    /// The four capsules' end points: fingers, palm, stem.
    fn segments(&self) -> [(Vector3<f64>, Vector3<f64>); GEOMS_PER_GLYPH] {
        let side = self.closing * HALF_OPENING;
        let palm = self.centre - self.approach * PALM_BEHIND;
        let tip = self.centre + self.approach * TIP_AHEAD;
        [
            (palm + side, tip + side),
            (palm - side, tip - side),
            (palm - side, palm + side),
            (palm, palm - self.approach * STEM),
        ]
    }

    /// Adds the glyph's geoms to `scene` (which must have room for [`GEOMS_PER_GLYPH`] more).
    pub(crate) fn add_to(&self, scene: &mut MjvScene) {
        for (from, to) in self.segments() {
            // SAFETY: create_geom sets the material, texture and object ids to "none", which
            // the renderer accepts for a user geom; the capacity was checked by the caller.
            let geom = unsafe {
                scene.create_geom(MjtGeom::mjGEOM_CAPSULE, None, None, None, Some(self.rgba))
            };
            geom.connect(RADIUS, from.into(), to.into());
        }
    }
}

/// A colour from red (0) through yellow to green (1) for a success probability or label.
pub fn success_colour(p: f64) -> [f32; 4] {
    let p = p.clamp(0.0, 1.0) as f32;
    let red = if p < 0.5 { 1.0 } else { 2.0 * (1.0 - p) };
    let green = if p < 0.5 { 2.0 * p } else { 1.0 };
    [red, green, 0.0, 1.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingers_are_parallel_to_the_approach_and_a_closing_width_apart() {
        let glyph = Glyph {
            centre: Vector3::new(0.1, 0.2, 0.3),
            closing: Vector3::x(),
            approach: Vector3::z(),
            rgba: [1.0; 4],
        };
        let [f1, f2, palm, stem] = glyph.segments();
        for (from, to) in [f1, f2] {
            let d = to - from;
            assert!(d.x.abs() < 1e-12 && d.y.abs() < 1e-12);
            assert!((d.z - (TIP_AHEAD + PALM_BEHIND)).abs() < 1e-12);
        }
        assert!(((f1.0 - f2.0).norm() - 2.0 * HALF_OPENING).abs() < 1e-12);
        assert!((palm.1 - palm.0 - 2.0 * HALF_OPENING * Vector3::x()).norm() < 1e-12);
        assert!(stem.1.z < stem.0.z, "the stem points away from the object");
    }

    #[test]
    fn colours_run_from_red_to_green() {
        assert_eq!(success_colour(0.0), [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(success_colour(1.0), [0.0, 1.0, 0.0, 1.0]);
        assert_eq!(success_colour(0.5), [1.0, 1.0, 0.0, 1.0]);
        assert_eq!(success_colour(7.0), success_colour(1.0));
    }
}
