//! The gripper model (open hand) as boxes in the hand frame, and the geometric pruning test.
//!
//! Hand frame = the end-effector site `ee` at the grasp centre between the fingers:
//! z = approach (palm towards the object), x = closing direction (thumb on −x, two fingers on
//! +x), y = along the finger spread.

use nalgebra::{Matrix3, Vector3};
use parry3d::shape::Cuboid;
use serde::{Deserialize, Serialize};

use crate::cloud::PointCloud;
use crate::config::ConfigError;
use crate::kdtree::KdTree;
use crate::parry_convert::{cuboid, cuboid_contains};

/// An axis-aligned box in the hand frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperBox {
    /// Centre in the hand frame.
    pub centre: [f64; 3],
    /// Half-extents along the hand x, y, z axes.
    pub half: [f64; 3],
}

impl GripperBox {
    /// A box of half-extents `half` centred at `centre`.
    pub const fn new(centre: [f64; 3], half: [f64; 3]) -> Self {
        Self { centre, half }
    }

    fn validate(&self, key: &str) -> Result<(), ConfigError> {
        if !self.centre.iter().all(|c| c.is_finite()) {
            return Err(ConfigError::new(format!("{key}.centre"), "must be finite"));
        }
        if !self.half.iter().all(|h| h.is_finite() && *h > 0.0) {
            return Err(ConfigError::new(
                format!("{key}.half"),
                "half-extents must be finite and > 0",
            ));
        }
        Ok(())
    }
}

/// The open hand's boxes (defaults match `envs/assets/jaco_like.xml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// The palm.
    pub palm: GripperBox,
    /// Wrist and forearm behind the palm.
    pub wrist: GripperBox,
    /// The thumb, open, on −x.
    pub thumb: GripperBox,
    /// Finger 1, open, on +x, +y.
    pub finger1: GripperBox,
    /// Finger 2, open, on +x, −y.
    pub finger2: GripperBox,
    /// The region the fingers sweep when closing; it must hold enough cloud points.
    pub closing_region: GripperBox,
}

impl Default for GripperConfig {
    fn default() -> Self {
        Self {
            palm: GripperBox::new([0.0, 0.0, -0.048], [0.045, 0.040, 0.012]),
            wrist: GripperBox::new([0.0, 0.0, -0.115], [0.035, 0.035, 0.055]),
            thumb: GripperBox::new([-0.050, 0.0, 0.010], [0.025, 0.012, 0.046]),
            finger1: GripperBox::new([0.050, 0.025, 0.010], [0.025, 0.012, 0.046]),
            finger2: GripperBox::new([0.050, -0.025, 0.010], [0.025, 0.012, 0.046]),
            closing_region: GripperBox::new([0.0, 0.0, 0.010], [0.025, 0.035, 0.040]),
        }
    }
}

impl GripperConfig {
    /// Checks every box; the error names the bad key (e.g. `gripper.thumb.half`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, b) in self.named_boxes() {
            b.validate(&format!("gripper.{name}"))?;
        }
        Ok(())
    }

    fn named_boxes(&self) -> [(&'static str, &GripperBox); 6] {
        [
            ("palm", &self.palm),
            ("wrist", &self.wrist),
            ("thumb", &self.thumb),
            ("finger1", &self.finger1),
            ("finger2", &self.finger2),
            ("closing_region", &self.closing_region),
        ]
    }
}

/// Why a candidate was dropped by the geometric test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PruneReason {
    /// A cloud point lies inside the palm, the wrist or an open finger.
    Collision,
    /// The closing region holds fewer points than required.
    EmptyClosingRegion,
}

/// A parry cuboid placed at its centre in the hand frame.
#[derive(Debug, Clone)]
struct PlacedBox {
    centre: Vector3<f64>,
    shape: Cuboid,
}

impl PlacedBox {
    fn new(b: &GripperBox) -> Self {
        Self {
            centre: Vector3::from(b.centre),
            shape: cuboid(&Vector3::from(b.half)),
        }
    }

    fn contains(&self, p_hand: &Vector3<f64>) -> bool {
        cuboid_contains(&self.shape, &(p_hand - self.centre))
    }

    fn half(&self) -> Vector3<f64> {
        let h = self.shape.half_extents;
        Vector3::new(f64::from(h.x), f64::from(h.y), f64::from(h.z))
    }
}

/// The gripper boxes ready for point tests.
#[derive(Debug, Clone)]
pub struct GripperModel {
    solid: Vec<PlacedBox>,
    closing: PlacedBox,
    /// Hand-frame bounds of all boxes (closing region included).
    lower: Vector3<f64>,
    upper: Vector3<f64>,
}

impl GripperModel {
    /// Builds the model from a validated config.
    pub fn new(config: &GripperConfig) -> Self {
        // Every box but the closing region, the last.
        let solid: Vec<GripperBox> = config.named_boxes()[..5].iter().map(|(_, b)| **b).collect();
        Self::from_boxes(&solid, &config.closing_region)
    }

    /// A model of any hand: the open hand as `solid` boxes and the region its fingers sweep.
    pub fn from_boxes(solid: &[GripperBox], closing_region: &GripperBox) -> Self {
        let solid: Vec<PlacedBox> = solid.iter().map(PlacedBox::new).collect();
        let closing = PlacedBox::new(closing_region);
        let mut lower = Vector3::repeat(f64::INFINITY);
        let mut upper = Vector3::repeat(f64::NEG_INFINITY);
        for b in solid.iter().chain([&closing]) {
            lower = lower.inf(&(b.centre - b.half()));
            upper = upper.sup(&(b.centre + b.half()));
        }
        Self {
            solid,
            closing,
            lower,
            upper,
        }
    }

    /// The smallest ball (hand-frame centre, radius) around the box that bounds every box;
    /// only cloud points inside it are tested.
    pub fn bounding_ball(&self) -> (Vector3<f64>, f64) {
        let (lower, upper) = (self.lower, self.upper);
        ((lower + upper) / 2.0, (upper - lower).norm() / 2.0)
    }

    /// Tests the open hand at `position` with `rotation` (columns = hand x, y, z in the object
    /// frame) against the cloud: `Err(Collision)` if any point is inside a solid box, else
    /// `Err(EmptyClosingRegion)` if fewer than `min_closing_points` lie in the closing region,
    /// else the number of points in the closing region.
    pub fn check(
        &self,
        cloud: &PointCloud,
        tree: &KdTree,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        min_closing_points: usize,
    ) -> Result<usize, PruneReason> {
        let (centre, radius) = self.bounding_ball();
        let near = tree.within_radius(&(position + rotation * centre), radius);
        let to_hand = rotation.transpose();
        let mut in_closing = 0usize;
        for &i in &near {
            let p = to_hand * (cloud.points[i] - position);
            let outside = (0..3).any(|k| p[k] < self.lower[k] || p[k] > self.upper[k]);
            if outside {
                continue;
            }
            if self.solid.iter().any(|b| b.contains(&p)) {
                return Err(PruneReason::Collision);
            }
            if self.closing.contains(&p) {
                in_closing += 1;
            }
        }
        if in_closing < min_closing_points {
            return Err(PruneReason::EmptyClosingRegion);
        }
        Ok(in_closing)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_key_is_named() {
        GripperConfig::default().validate().unwrap();
        let mut g = GripperConfig::default();
        g.thumb.half[1] = -0.01;
        let err = g.validate().unwrap_err();
        assert_eq!(err.key, "gripper.thumb.half");
    }

    #[test]
    fn bounding_ball_covers_every_box() {
        let m = GripperModel::new(&GripperConfig::default());
        let (c, r) = m.bounding_ball();
        // Bounds: x ±0.075, y ±0.040, z from −0.170 (wrist) to 0.056 (finger tips).
        assert!((c - Vector3::new(0.0, 0.0, -0.057)).norm() < 1e-6, "{c:?}");
        let half_diagonal = Vector3::<f64>::new(0.075, 0.040, 0.113).norm();
        assert!((r - half_diagonal).abs() < 1e-6, "{r}");
    }
}
