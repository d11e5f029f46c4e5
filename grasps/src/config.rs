//! GEN settings: sampling, neighbourhoods, grasp depth, pruning threshold and the gripper.

use serde::{Deserialize, Serialize};

use crate::gripper::GripperConfig;

/// A config value that cannot be used, with the key that holds it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid grasp config `{key}`: {reason}")]
pub struct ConfigError {
    /// Dotted key of the bad value, e.g. `normal_radius` or `gripper.palm.half`.
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

impl ConfigError {
    /// An error for `key`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Settings for candidate generation. Every field has a default, unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GenConfig {
    /// k: how many centroids to sample from the cloud (without replacement while k ≤ the
    /// cloud size, with replacement beyond). Each yields two candidates before pruning.
    pub num_centroids: usize,
    /// Radius (m) of the neighbourhood whose covariance gives a point's normal.
    pub normal_radius: f64,
    /// Radius (m) of the neighbourhood whose normals give the principal curvature axis.
    pub axis_radius: f64,
    /// A neighbourhood with fewer points is degenerate (the centroid is skipped).
    pub min_neighbours: usize,
    /// How far (m) the grasp centre sits inside the surface along the approach: the hand
    /// origin is `surface point + grasp_depth · approach`. The default, 12 mm, is about a
    /// handle bar's radius, so the fingers close around the bar's axis.
    pub grasp_depth: f64,
    /// A candidate whose closing region holds fewer cloud points is pruned.
    pub min_points_in_closing_region: usize,
    /// The open-hand box model.
    pub gripper: GripperConfig,
}

impl Default for GenConfig {
    fn default() -> Self {
        Self {
            num_centroids: 500,
            normal_radius: 0.010,
            axis_radius: 0.015,
            min_neighbours: 6,
            grasp_depth: 0.012,
            min_points_in_closing_region: 10,
            gripper: GripperConfig::default(),
        }
    }
}

impl GenConfig {
    /// Checks every value; the error names the bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.num_centroids == 0 {
            return Err(ConfigError::new("num_centroids", "must be at least 1"));
        }
        for (key, v) in [
            ("normal_radius", self.normal_radius),
            ("axis_radius", self.axis_radius),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::new(
                    key,
                    format!("must be a finite radius > 0 m, got {v}"),
                ));
            }
        }
        if self.min_neighbours < 3 {
            return Err(ConfigError::new(
                "min_neighbours",
                "PCA needs at least 3 points",
            ));
        }
        if !self.grasp_depth.is_finite() {
            return Err(ConfigError::new("grasp_depth", "must be finite"));
        }
        self.gripper.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let c = GenConfig::default();
        c.validate().unwrap();
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<GenConfig>(&json).unwrap(), c);
    }

    #[test]
    fn partial_config_takes_defaults_and_unknown_keys_are_refused() {
        let c: GenConfig = serde_json::from_str(r#"{"num_centroids": 7, "gripper": {}}"#).unwrap();
        assert_eq!(c.num_centroids, 7);
        assert_eq!(c.gripper, GripperConfig::default());
        let err = serde_json::from_str::<GenConfig>(r#"{"num_centriods": 7}"#).unwrap_err();
        assert!(err.to_string().contains("num_centriods"), "{err}");
    }

    #[test]
    fn validate_names_the_key() {
        let c = GenConfig {
            normal_radius: 0.0,
            ..GenConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "normal_radius");
        let c = GenConfig {
            min_neighbours: 2,
            ..GenConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "min_neighbours");
    }
}
