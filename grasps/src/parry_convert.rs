//! The one place where nalgebra f64 types become parry3d 0.31's glam-based f32 types.
//!
//! parry3d 0.31 does its math in `glamx` (glam 0.33, `f32`); the rest of this crate and its
//! public API use nalgebra `f64`. Geometry here is at most a few tenths of a metre from the
//! hand origin, so the f32 rounding (≈ 10⁻⁸ m) is far below the cloud's noise.

use nalgebra::Vector3;
use parry3d::math::Vector;
use parry3d::query::PointQuery;
use parry3d::shape::Cuboid;

/// A nalgebra f64 vector as a parry (glam f32) vector.
pub(crate) fn to_parry(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A parry (glam f32) vector as a nalgebra f64 vector.
#[cfg(test)]
pub(crate) fn from_parry(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// A parry cuboid with the given half-extents.
pub(crate) fn cuboid(half: &Vector3<f64>) -> Cuboid {
    Cuboid::new(to_parry(half))
}

/// Whether `local` (in the cuboid's own frame, i.e. relative to its centre) is inside it.
pub(crate) fn cuboid_contains(cuboid: &Cuboid, local: &Vector3<f64>) -> bool {
    cuboid.contains_local_point(to_parry(local))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_containment() {
        let v = Vector3::new(0.25, -0.5, 0.125);
        assert_eq!(from_parry(to_parry(&v)), v);
        let c = cuboid(&Vector3::new(0.1, 0.2, 0.3));
        assert!(cuboid_contains(&c, &Vector3::new(0.09, -0.19, 0.29)));
        assert!(!cuboid_contains(&c, &Vector3::new(0.11, 0.0, 0.0)));
    }
}
