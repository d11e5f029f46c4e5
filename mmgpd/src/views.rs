//! The dataset's two depth views of a singulated object (§3.3.1): two cameras at the same
//! elevation and distance, 54° apart in azimuth round the object (BigBIRD's turntable views,
//! which the seed pairs), seeing only the object's geom group, by MuJoCo ray casting.

use garla_envs::adaptive_hand::HandData;
use garla_envs::perception::{CameraConfig, ray_directions};
use garla_grasps::PointCloud;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::objects::OBJECT_GROUP;

/// The seed's angle between a candidate's cloud and its second cloud, degrees (§3.3.1).
pub const PAIR_ANGLE_DEG: f64 = 54.0;

/// Where the cameras of the dataset stand and what they see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ViewConfig {
    /// Distance from the object's centre, metres.
    pub distance: f64,
    /// The elevations the view pairs take in turn, degrees above the table.
    pub elevations_deg: Vec<f64>,
    /// Image width, pixels (one ray per pixel).
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
    /// Standard deviation of the depth noise, metres.
    pub depth_noise: f64,
}

impl Default for ViewConfig {
    fn default() -> Self {
        ViewConfig {
            distance: 0.5,
            elevations_deg: vec![30.0, 45.0, 60.0],
            width: 160,
            height: 120,
            fov_y_deg: 30.0,
            depth_noise: 0.0005,
        }
    }
}

impl ViewConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        let bad =
            |key: &str, problem: &str| Err(MmgpdError::config(format!("views.{key}"), problem));
        if !(self.distance.is_finite() && self.distance > 0.05) {
            return bad("distance", "must be more than 0.05 m");
        }
        if self.elevations_deg.is_empty()
            || !self.elevations_deg.iter().all(|e| (5.0..=85.0).contains(e))
        {
            return bad(
                "elevations_deg",
                "must list elevations between 5 and 85 degrees",
            );
        }
        if self.width == 0 || self.height == 0 || self.width * self.height > 1_000_000 {
            return bad("width", "width × height must be 1 to 1,000,000 pixels");
        }
        if !(1.0..=120.0).contains(&self.fov_y_deg) {
            return bad("fov_y_deg", "must be between 1 and 120 degrees");
        }
        if !(self.depth_noise.is_finite() && self.depth_noise >= 0.0) {
            return bad("depth_noise", "must be ≥ 0 m");
        }
        Ok(())
    }
}

/// One view pair: the candidate cloud (first camera) and both views fused (the network's
/// input), world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewPair {
    /// The first camera's azimuth, degrees.
    pub azimuth_deg: f64,
    /// Both cameras' elevation, degrees.
    pub elevation_deg: f64,
    /// The first camera's cloud, with its viewpoint (GEN's normals face it).
    pub first: PointCloud,
    /// Both cameras' points, with both viewpoints.
    pub fused: PointCloud,
}

/// Takes the view pair at `azimuth_deg`, `elevation_deg` round `centre` in `data`'s current
/// state, with noise drawn from `seed`. An object neither camera sees is an error naming it.
pub fn capture_pair(
    data: &mut HandData,
    centre: Vector3<f64>,
    config: &ViewConfig,
    azimuth_deg: f64,
    elevation_deg: f64,
    seed: u64,
    object: &str,
) -> Result<ViewPair, MmgpdError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let camera = CameraConfig {
        offset: [0.0; 3],
        width: config.width,
        height: config.height,
        fov_y_deg: config.fov_y_deg,
    };
    let mut clouds = Vec::with_capacity(2);
    for azimuth in [azimuth_deg, azimuth_deg + PAIR_ANGLE_DEG] {
        let view = cast_view(
            data,
            &ViewPose {
                centre,
                distance: config.distance,
                azimuth_deg: azimuth,
                elevation_deg,
            },
            &camera,
            config.depth_noise,
            &mut rng,
            &mut |_| true,
        );
        if view.points.is_empty() {
            return Err(MmgpdError::object(
                object,
                format!(
                    "the camera at azimuth {azimuth:.0}°, elevation {elevation_deg:.0}° sees \
                     nothing of it; is it on the table, inside views.distance?"
                ),
            ));
        }
        clouds.push((view.points, view.origin));
    }
    let (second, second_origin) = clouds.pop().expect("two views");
    let (first, first_origin) = clouds.pop().expect("two views");
    let fused_points: Vec<Vector3<f64>> = first.iter().chain(&second).copied().collect();
    let cloud = |points, viewpoints| {
        PointCloud::new(points, viewpoints).map_err(|e| MmgpdError::object(object, e.to_string()))
    };
    Ok(ViewPair {
        azimuth_deg,
        elevation_deg,
        first: cloud(first, vec![first_origin])?,
        fused: cloud(fused_points, vec![first_origin, second_origin])?,
    })
}

/// Where a camera stands: `distance` from `centre` at an azimuth and an elevation, looking at
/// `centre`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewPose {
    /// The point looked at, world frame.
    pub centre: Vector3<f64>,
    /// The camera's distance from it, metres.
    pub distance: f64,
    /// Azimuth, degrees (0: from +x).
    pub azimuth_deg: f64,
    /// Elevation above the table, degrees.
    pub elevation_deg: f64,
}

/// One camera's view of the objects' geom group: where it stood, and its kept hits' points
/// with the geom each one hit.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraView {
    /// The camera's origin, world frame.
    pub origin: Vector3<f64>,
    /// The kept hits' points, world frame, with depth noise.
    pub points: Vec<Vector3<f64>>,
    /// The geom each point is on.
    pub geoms: Vec<usize>,
}

/// Casts one camera at `pose` through `camera`'s rays (one per pixel), seeing the objects'
/// geom group only; keeps the hits whose geom `keep` accepts, each depth with Gaussian noise of
/// standard deviation `depth_noise` drawn from `rng` (one draw per kept hit, in ray order).
pub fn cast_view(
    data: &mut HandData,
    pose: &ViewPose,
    camera: &CameraConfig,
    depth_noise: f64,
    rng: &mut ChaCha8Rng,
    keep: &mut dyn FnMut(usize) -> bool,
) -> CameraView {
    let noise = Normal::new(0.0, depth_noise.max(0.0)).expect("a finite noise");
    let mut group = [0u8; 6];
    group[OBJECT_GROUP] = 1;
    let (a, e) = (
        pose.azimuth_deg.to_radians(),
        pose.elevation_deg.to_radians(),
    );
    let origin =
        pose.centre + pose.distance * Vector3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
    let directions = ray_directions(camera, origin, pose.centre);
    let (hits, distances) = data.multi_ray(
        &origin.into(),
        &directions,
        Some(&group),
        true,
        None,
        4.0 * pose.distance,
        None,
    );
    let (mut points, mut geoms) = (Vec::new(), Vec::new());
    for ((hit, &d), dir) in hits.iter().zip(&distances).zip(&directions) {
        let Some(geom) = *hit else {
            continue;
        };
        if d < 0.0 || !keep(geom) {
            continue;
        }
        let depth = d + if depth_noise > 0.0 {
            noise.sample(rng)
        } else {
            0.0
        };
        points.push(origin + Vector3::from(*dir) * depth);
        geoms.push(geom);
    }
    CameraView {
        origin,
        points,
        geoms,
    }
}
