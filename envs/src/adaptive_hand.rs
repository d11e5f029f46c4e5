//! The three-finger adaptive hand of the seed's chapter 3 (`envs/assets/adaptive_hand.xml`,
//! after the Robotiq 3-Finger Adaptive Gripper), floating on a mocap body: its operating
//! modes, and scenes of it with objects on a plane. The model file says where each number
//! comes from and how the underactuation is made; `adaptive_hand_tests.rs` measures it.

use std::path::PathBuf;
use std::sync::Arc;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::MjVfs;

use crate::EnvError;

/// The hand's MJCF (a floating hand, `hand` its mocap body).
pub const HAND_XML: &str = include_str!("../assets/adaptive_hand.xml");

/// The angle of finger B's spread joint (C mirrors it), radians: 0 parallel, negative apart
/// (the model's lower limit, -16°), positive together (the upper limit, +10°).
const WIDE_SPREAD: f64 = -0.2793;
const PINCHER_SPREAD: f64 = 0.1745;

/// The hand's three operating modes (the seed's §3.3: the non-thumb fingers parallel in
/// basic mode, spread apart in wide mode, brought together in pincher mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HandMode {
    /// Fingers B and C parallel, facing the thumb.
    Basic,
    /// B and C spread apart.
    Wide,
    /// B and C brought together: a two-jaw pinch against the thumb.
    Pincher,
}

impl HandMode {
    /// Every mode.
    pub const ALL: [HandMode; 3] = [HandMode::Basic, HandMode::Wide, HandMode::Pincher];

    /// Finger B's spread angle in this mode, radians (the spread actuator's command).
    pub fn spread(self) -> f64 {
        match self {
            HandMode::Basic => 0.0,
            HandMode::Wide => WIDE_SPREAD,
            HandMode::Pincher => PINCHER_SPREAD,
        }
    }
}

/// The names of the fingers' links, finger by finger (thumb A, then B, C), proximal first.
pub const FINGER_LINKS: [[&str; 3]; 3] = [
    ["a_proximal", "a_medial", "a_distal"],
    ["b_proximal", "b_medial", "b_distal"],
    ["c_proximal", "c_medial", "c_distal"],
];

/// The closing actuators, thumb first, and the spread actuator's index after them.
pub const CLOSE_ACTUATORS: [usize; 3] = [0, 1, 2];
/// The spread actuator's index.
pub const SPREAD_ACTUATOR: usize = 3;

/// A scene of the floating hand above a plane (`plane`, at z = 0) with `bodies` (MJCF
/// `<body>` elements) in its world, and cameras `side` (looking along +y) and `front` (along
/// +x) at the origin.
pub fn hand_scene_xml(bodies: &str) -> String {
    format!(
        r#"<mujoco model="adaptive_hand_scene">
  <include file="adaptive_hand.xml"/>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <camera name="side" pos="0 -0.55 0.12" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <camera name="front" pos="-0.55 0 0.12" xyaxes="0 -1 0 0 0 1" fovy="40"/>
    <geom name="plane" type="plane" size="1 1 0.05" contype="3" conaffinity="3" priority="1" friction="0.3 0.005 0.0001" rgba="0.85 0.85 0.85 1"/>
    {bodies}
  </worldbody>
</mujoco>"#
    )
}

/// Loads [`hand_scene_xml`]`(bodies)`.
pub fn load_hand_scene(bodies: &str) -> Result<Arc<MjModel>, EnvError> {
    let error = |message: String| EnvError::ModelLoad {
        path: PathBuf::from("<embedded>/adaptive_hand_scene.xml"),
        message,
    };
    let mut vfs = MjVfs::new();
    vfs.add_from_buffer("adaptive_hand.xml", HAND_XML.as_bytes())
        .map_err(|e| error(e.to_string()))?;
    let scene = hand_scene_xml(bodies);
    vfs.add_from_buffer("scene.xml", scene.as_bytes())
        .map_err(|e| error(e.to_string()))?;
    MjModel::from_xml_vfs("scene.xml", &vfs)
        .map(Arc::new)
        .map_err(|e| error(e.to_string()))
}

#[cfg(test)]
#[path = "adaptive_hand_tests.rs"]
mod tests;
