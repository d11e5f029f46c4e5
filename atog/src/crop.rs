//! The grasp-centred cloud a PointConv branch reads (seed §3.3, the transform TF): the object
//! cloud moved into the grasp frame (origin at the grasp centre, axes the hand's: z approach,
//! x closing, y finger spread), cropped to a box around the fingers and the region they
//! sweep, scaled so the box's longest half-extent is 1, and resampled to a fixed count.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::seq::index::sample;
use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use crate::AtogError;

/// The crop box and the point count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CropConfig {
    /// Centre of the box in the grasp frame, metres.
    pub centre: [f64; 3],
    /// Half-extents along the grasp x, y, z axes, metres.
    pub half: [f64; 3],
    /// Points in every cropped cloud (the seed: 1,024).
    pub points: usize,
    /// Fewest cloud points inside the box for a candidate to be encoded at all; below this
    /// the candidate is an error, never a silently padded cloud.
    pub min_points: usize,
}

impl Default for CropConfig {
    /// The Jaco-like hand of `envs/assets/jaco_like.xml` open: the thumb's and the fingers'
    /// outer faces at x = ±0.075 m, the finger spread within y = ±0.037 m, the palm's face at
    /// z = −0.036 m and the finger tips at z = 0.056 m (`garla_grasps::GripperConfig`), with
    /// a little margin.
    fn default() -> Self {
        CropConfig {
            centre: [0.0, 0.0, 0.01],
            half: [0.075, 0.05, 0.05],
            points: 1024,
            min_points: 32,
        }
    }
}

impl CropConfig {
    /// Checks the values; the error names the key.
    pub fn validate(&self) -> Result<(), AtogError> {
        if !self.centre.iter().all(|c| c.is_finite()) {
            return Err(AtogError::config("crop.centre", "must be finite"));
        }
        if !self.half.iter().all(|h| h.is_finite() && *h > 0.0) {
            return Err(AtogError::config("crop.half", "half-extents must be > 0"));
        }
        if self.points == 0 || self.points > 1 << 16 {
            return Err(AtogError::config("crop.points", "1 to 65,536"));
        }
        if self.min_points == 0 || self.min_points > self.points {
            return Err(AtogError::config(
                "crop.min_points",
                "at least 1 and at most crop.points",
            ));
        }
        Ok(())
    }

    /// The factor that maps metres in the grasp frame to the network's units.
    pub fn scale(&self) -> f64 {
        1.0 / self.half.iter().copied().fold(0.0, f64::max)
    }
}

/// A point of `cloud` (object frame) in the grasp frame, in the network's units.
pub fn to_grasp_frame(
    point: &Vector3<f64>,
    grasp: &Isometry3<f64>,
    config: &CropConfig,
) -> [f32; 3] {
    let local = grasp.inverse_transform_point(&Point3::from(*point)).coords;
    let centred = local - Vector3::from(config.centre);
    (centred * config.scale()).map(|v| v as f32).into()
}

fn inside(point: &Vector3<f64>, grasp: &Isometry3<f64>, config: &CropConfig) -> bool {
    let local = grasp.inverse_transform_point(&Point3::from(*point)).coords;
    (0..3).all(|i| (local[i] - config.centre[i]).abs() <= config.half[i])
}

/// The cropped, resampled cloud of the grasp `grasp_id` at pose `grasp` (object frame):
/// `config.points` points, a random subset when the box holds more, every point and then
/// random repeats when it holds fewer. Fewer than `config.min_points` is an error naming the
/// grasp.
pub fn crop_for_grasp(
    cloud: &[Vector3<f64>],
    grasp_id: u32,
    grasp: &Isometry3<f64>,
    config: &CropConfig,
    rng: &mut dyn RngCore,
) -> Result<Vec<[f32; 3]>, AtogError> {
    let kept: Vec<[f32; 3]> = cloud
        .iter()
        .filter(|p| inside(p, grasp, config))
        .map(|p| to_grasp_frame(p, grasp, config))
        .collect();
    if kept.len() < config.min_points {
        return Err(AtogError::TooFewPoints {
            grasp: grasp_id,
            found: kept.len(),
            needed: config.min_points,
        });
    }
    if kept.len() >= config.points {
        let chosen = sample(rng, kept.len(), config.points);
        return Ok(chosen.into_iter().map(|i| kept[i]).collect());
    }
    let mut out = kept.clone();
    while out.len() < config.points {
        out.push(kept[rng.random_range(0..kept.len())]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_point_at_a_known_pose_lands_at_a_known_coordinate() {
        // The grasp at (1, 2, 3), turned 90° about z: its x axis is the object's y.
        let grasp = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let config = CropConfig {
            centre: [0.0, 0.0, 0.0],
            half: [0.1, 0.05, 0.05],
            ..CropConfig::default()
        };
        // 2 cm along the object's y from the grasp centre = 2 cm along the grasp's x; scaled
        // by 1 / 0.1: 0.2.
        let p = to_grasp_frame(&Vector3::new(1.0, 2.02, 3.0), &grasp, &config);
        assert!(
            (p[0] - 0.2).abs() < 1e-6 && p[1].abs() < 1e-6 && p[2].abs() < 1e-6,
            "{p:?}"
        );
        // 1 cm along the object's −x = 1 cm along the grasp's +y: 0.1.
        let q = to_grasp_frame(&Vector3::new(0.99, 2.0, 3.0), &grasp, &config);
        assert!(q[0].abs() < 1e-6 && (q[1] - 0.1).abs() < 1e-6, "{q:?}");
        // The crop keeps the first, not one 6 cm along the grasp's y (past the 5 cm half).
        assert!(inside(&Vector3::new(1.0, 2.02, 3.0), &grasp, &config));
        assert!(!inside(&Vector3::new(0.94, 2.0, 3.0), &grasp, &config));
    }

    #[test]
    fn a_crop_is_resampled_to_the_count_and_too_few_points_name_the_grasp() {
        let grasp = Isometry3::identity();
        let config = CropConfig {
            points: 8,
            min_points: 3,
            ..CropConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let near: Vec<Vector3<f64>> = (0..5)
            .map(|i| Vector3::new(0.01 * i as f64, 0.0, 0.01))
            .collect();
        let far = vec![Vector3::new(1.0, 1.0, 1.0); 100];
        let cloud: Vec<Vector3<f64>> = near.iter().chain(&far).copied().collect();
        let crop = crop_for_grasp(&cloud, 7, &grasp, &config, &mut rng).unwrap();
        assert_eq!(crop.len(), 8);
        // Every near point is there, and nothing else.
        for p in &near {
            let want = to_grasp_frame(p, &grasp, &config);
            assert!(crop.contains(&want), "{want:?} missing from {crop:?}");
        }
        assert!(crop.iter().all(|c| {
            near.iter()
                .any(|p| to_grasp_frame(p, &grasp, &config) == *c)
        }));
        let err = crop_for_grasp(&far, 7, &grasp, &config, &mut rng).unwrap_err();
        assert!(err.to_string().contains("grasp 7"), "{err}");
    }
}
