//! Simulated depth views of the graspable part, by MuJoCo ray casting (`mj_multiRay`
//! restricted to the graspable geom group), so no OpenGL is needed. The fused cloud is
//! expressed in the fixed object frame: the graspable part's body frame at rest.

use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::error::check;
use crate::model::vec3;
use crate::{EnvError, ManipulationEnv};

/// One virtual depth camera, placed relative to the centre of the graspable part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Camera position minus the part's centre, world axes, metres.
    pub offset: [f64; 3],
    /// Image width, pixels (one ray per pixel).
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
}

/// The depth views and their noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionConfig {
    /// The cameras (two by default, left and right of the part, in front and above).
    pub cameras: Vec<CameraConfig>,
    /// Standard deviation of the Gaussian noise on each depth reading, metres.
    pub depth_noise: f64,
    /// MuJoCo geom group that holds the graspable part.
    pub graspable_group: usize,
    /// Readings farther than this are dropped, metres.
    pub max_range: f64,
    /// Seed of the depth noise.
    pub seed: u64,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        let camera = |y: f64| CameraConfig {
            offset: [-0.35, y, 0.15],
            // 320 × 240 (since 2026-12-16; 160 × 120 before): dense enough for GEN to find
            // over 1,000 feasible candidates per task (docs/grasps.md).
            width: 320,
            height: 240,
            fov_y_deg: 30.0,
        };
        PerceptionConfig {
            cameras: vec![camera(-0.25), camera(0.25)],
            depth_noise: 0.0005,
            graspable_group: 1,
            max_range: 2.0,
            seed: 0,
        }
    }
}

impl PerceptionConfig {
    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), EnvError> {
        check(
            !self.cameras.is_empty(),
            "grasps.perception.cameras",
            "[]",
            "at least one camera",
        )?;
        for c in &self.cameras {
            check(
                c.width != 0 && c.height != 0 && c.width * c.height <= 1_000_000,
                "grasps.perception.cameras.width",
                format!("{}x{}", c.width, c.height),
                "1 to 10^6 pixels per camera",
            )?;
            check(
                c.fov_y_deg > 0.0 && c.fov_y_deg < 170.0,
                "grasps.perception.cameras.fov_y_deg",
                c.fov_y_deg,
                "between 0 and 170 degrees",
            )?;
            let at_the_part = Vector3::from(c.offset).norm() < 1e-3;
            check(
                !at_the_part,
                "grasps.perception.cameras.offset",
                format!("{:?}", c.offset),
                "a camera away from the part",
            )?;
        }
        check(
            (0.0..0.05).contains(&self.depth_noise),
            "grasps.perception.depth_noise",
            self.depth_noise,
            "0 to 0.05 m",
        )?;
        check(
            self.graspable_group < 6,
            "grasps.perception.graspable_group",
            self.graspable_group,
            "a MuJoCo geom group, 0 to 5",
        )?;
        check(
            self.max_range > 0.0,
            "grasps.perception.max_range",
            self.max_range,
            "a distance > 0",
        )
    }
}

/// The fused point cloud of the graspable part.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectCloud {
    /// Points in the object frame, metres.
    pub points: Vec<Vector3<f64>>,
    /// Camera positions in the object frame (to orient normals towards the sensor).
    pub viewpoints: Vec<Vector3<f64>>,
    /// Pose of the object frame in the world (the part's body at rest).
    pub object_to_world: Isometry3<f64>,
    /// Points each camera contributed.
    pub points_per_camera: Vec<usize>,
}

/// The world pose of a body of the env's model now.
pub fn body_pose(env: &ManipulationEnv, body: usize) -> Isometry3<f64> {
    let d = env.data().ffi();
    // SAFETY: `body` indexes this model's bodies.
    let (p, q) = unsafe {
        let q = std::slice::from_raw_parts(d.xquat.add(4 * body), 4);
        (vec3(d.xpos, body), q)
    };
    let rotation =
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    Isometry3::from_parts(Translation3::from(p), rotation)
}

/// The body of the graspable part: that of the first geom of `group`.
pub fn graspable_body(model: &MjModel, group: usize) -> Result<usize, EnvError> {
    graspable_geoms(model, group).map(|(_, body)| body)
}

/// The geoms of `group`, and the body of the first (the part's body).
fn graspable_geoms(model: &MjModel, group: usize) -> Result<(Vec<usize>, usize), EnvError> {
    let m = model.ffi();
    // SAFETY: the loops stay within ngeom.
    let geoms: Vec<usize> = (0..m.ngeom as usize)
        .filter(|&g| unsafe { *m.geom_group.add(g) } as usize == group)
        .collect();
    let Some(&first) = geoms.first() else {
        return Err(EnvError::NoGraspablePart { group });
    };
    // SAFETY: as above.
    let body = unsafe { *m.geom_bodyid.add(first) } as usize;
    Ok((geoms, body))
}

/// Takes the depth views of the env's graspable part in its current state (call after a
/// reset, with the part at rest) and fuses them into one cloud in the object frame.
pub fn capture(
    env: &mut ManipulationEnv,
    config: &PerceptionConfig,
) -> Result<ObjectCloud, EnvError> {
    config.validate()?;
    let (geoms, body) = graspable_geoms(env.model(), config.graspable_group)?;
    let object_to_world = body_pose(env, body);
    let centre = {
        let d = env.data().ffi();
        let sum: Vector3<f64> = geoms
            .iter()
            // SAFETY: geom ids from this model.
            .map(|&g| unsafe { vec3(d.geom_xpos, g) })
            .sum();
        sum / geoms.len() as f64
    };
    let mut group_mask = [0u8; 6];
    group_mask[config.graspable_group] = 1;
    let noise = Normal::new(0.0, config.depth_noise.max(0.0)).expect("validated noise");
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let world_to_object = object_to_world.inverse();
    let mut points = Vec::new();
    let mut points_per_camera = Vec::new();
    let mut viewpoints = Vec::new();
    for (index, camera) in config.cameras.iter().enumerate() {
        let origin = centre + Vector3::from(camera.offset);
        let directions = ray_directions(camera, origin, centre);
        let (hits, distances) = env.data_mut_for_sensing().multi_ray(
            &origin.into(),
            &directions,
            Some(&group_mask),
            true,
            None,
            config.max_range,
            None,
        );
        let before = points.len();
        for ((hit, distance), direction) in hits.iter().zip(&distances).zip(&directions) {
            if hit.is_none() || *distance < 0.0 {
                continue;
            }
            let depth = distance
                + if config.depth_noise > 0.0 {
                    noise.sample(&mut rng)
                } else {
                    0.0
                };
            let world = origin + Vector3::from(*direction) * depth;
            points.push(world_to_object.transform_point(&world.into()).coords);
        }
        if points.len() == before {
            return Err(EnvError::CameraSeesNothing {
                camera: index,
                group: config.graspable_group,
            });
        }
        points_per_camera.push(points.len() - before);
        viewpoints.push(world_to_object.transform_point(&origin.into()).coords);
    }
    Ok(ObjectCloud {
        points,
        viewpoints,
        object_to_world,
        points_per_camera,
    })
}

/// Unit ray directions through every pixel of a pinhole camera at `origin` looking at
/// `target`, world z up.
pub fn ray_directions(
    camera: &CameraConfig,
    origin: Vector3<f64>,
    target: Vector3<f64>,
) -> Vec<[f64; 3]> {
    let forward = (target - origin).normalize();
    let up_hint = if forward.z.abs() > 0.99 {
        Vector3::x()
    } else {
        Vector3::z()
    };
    let right = forward.cross(&up_hint).normalize();
    let up = right.cross(&forward);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, up, forward]));
    let focal = 0.5 * camera.height as f64 / (0.5 * camera.fov_y_deg.to_radians()).tan();
    let mut directions = Vec::with_capacity(camera.width * camera.height);
    for row in 0..camera.height {
        for col in 0..camera.width {
            let x = col as f64 + 0.5 - 0.5 * camera.width as f64;
            let y = 0.5 * camera.height as f64 - (row as f64 + 0.5);
            let d = rotation * Vector3::new(x, y, focal).normalize();
            directions.push([d.x, d.y, d.z]);
        }
    }
    directions
}
