//! The clutter benchmark's cameras and robot settings (`[clutter.views]`, `[clutter.robot]`),
//! with their defaults; validated with the rest of `[clutter]` (`crate::clutter`).

use serde::{Deserialize, Serialize};

/// The scene's two cameras: 54° apart in azimuth round the table's centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneViews {
    /// Distance from the point looked at, metres.
    pub distance: f64,
    /// Elevation above the table, degrees.
    pub elevation_deg: f64,
    /// The first camera's azimuth, degrees (0: from +x, the far side from the arm).
    pub azimuth_deg: f64,
    /// Image width, pixels (one ray per pixel).
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
    /// Standard deviation of the depth noise, metres.
    pub depth_noise: f64,
}

impl Default for SceneViews {
    fn default() -> Self {
        // About 1.8 mm between rays on the table, as the dataset's views (2.2 mm).
        SceneViews {
            distance: 0.8,
            elevation_deg: 60.0,
            azimuth_deg: -27.0,
            width: 480,
            height: 360,
            fov_y_deg: 45.0,
            depth_noise: 0.0005,
        }
    }
}

/// How the robot moves and what counts as what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// The fingers' grip, N·m per joint (the dataset's).
    pub grip: f64,
    /// The pre-grasp's distance back along the approach, metres.
    pub pregrasp_distance: f64,
    /// How far the grasp is lifted before the carry, metres.
    pub lift_height: f64,
    /// The arm's fastest joint speed along a joint path, rad/s.
    pub joint_speed: f64,
    /// The longest the fingers close, seconds.
    pub close_seconds: f64,
    /// The open hand may go this deep into the scene at the grasp pose, metres (the
    /// dataset's `placement_penetration`).
    pub placement_penetration: f64,
    /// An object this heavy that did not come up is a heavy-object failure, kg.
    pub heavy_mass: f64,
    /// Over the bin the hand is lowered until the lowest point of what it holds (half an
    /// object's largest extent below its centre) is this far above the rim, then opens,
    /// metres; the palm stays between 8 and 25 cm above the rim (25 cm: not lowered, as
    /// the first clutter run was).
    pub release_clearance: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            grip: 1.5,
            pregrasp_distance: 0.1,
            lift_height: 0.15,
            joint_speed: 1.5,
            close_seconds: 3.0,
            placement_penetration: 0.002,
            heavy_mass: 1.0,
            release_clearance: 0.03,
        }
    }
}
