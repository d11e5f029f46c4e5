//! The three-finger adaptive hand of the seed's chapter 3 (`envs/assets/adaptive_hand.xml`,
//! after the Robotiq 3-Finger Adaptive Gripper), floating on a mocap body: its operating
//! modes, and scenes of it with objects on a plane. The model file says where each number
//! comes from and how the underactuation is made; `adaptive_hand_tests.rs` measures it.

use std::path::PathBuf;
use std::sync::Arc;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::MjVfs;

use crate::EnvError;
use crate::model::find;

/// The hand's MJCF (a floating hand, `hand` its mocap body).
pub const HAND_XML: &str = include_str!("../assets/adaptive_hand.xml");

/// The angle of finger B's spread joint (C mirrors it), radians: 0 parallel, negative apart
/// (the model's lower limit, -16°), positive together (+34°: the model file says why not the
/// URDF's +10°).
const WIDE_SPREAD: f64 = -0.2793;
const PINCHER_SPREAD: f64 = 0.6;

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

/// The simulation state of a hand scene.
pub type HandData = MjData<Arc<MjModel>>;

/// The grip torque of [`HandGrip`]'s usual setting, N·m on each joint of a finger.
pub const DEFAULT_GRIP: f64 = 1.5;

/// The finger motors' controller, the part of the real gripper's firmware the model needs: a
/// closing finger moves at its command's rate and pushes with at most `grip` (its servo's
/// target is kept at most `grip / gain` ahead of the tendon), and a closing finger never gives
/// way (the target never falls back: the real fingers' worm drives do not back-drive, so a
/// finger pushed by the other two holds up to the actuator's force range). Call
/// [`HandGrip::step`] in place of `MjData::step` while the hand acts.
#[derive(Debug, Clone)]
pub struct HandGrip {
    grip: f64,
    /// Per closing actuator: its activation's address, its tendon and its servo gain.
    fingers: [(usize, usize, f64); 3],
    /// The lowest target each finger may take while closing.
    floor: [f64; 3],
    closing: bool,
}

impl HandGrip {
    /// A controller for the hand in `model` gripping with `grip` N·m per joint.
    pub fn new(model: &MjModel, grip: f64) -> Self {
        let fingers = CLOSE_ACTUATORS.map(|a| {
            (
                model.actuator_actadr()[a] as usize,
                model.actuator_trnid()[a][0] as usize,
                model.actuator_gainprm()[a][0],
            )
        });
        HandGrip {
            grip,
            fingers,
            floor: [0.0; 3],
            closing: false,
        }
    }

    /// Starts closing every finger at the full rate.
    pub fn close(&mut self, data: &mut HandData) {
        for (i, a) in CLOSE_ACTUATORS.into_iter().enumerate() {
            data.ctrl_mut()[a] = 1.0;
            self.floor[i] = data.act()[self.fingers[i].0];
        }
        self.closing = true;
    }

    /// Starts opening every finger at the full rate.
    pub fn open(&mut self, data: &mut HandData) {
        for a in CLOSE_ACTUATORS {
            data.ctrl_mut()[a] = -1.0;
        }
        self.closing = false;
    }

    /// One physics step, then the closing fingers' targets held between their floor and
    /// `grip / gain` ahead of their tendons.
    pub fn step(&mut self, data: &mut HandData) {
        data.step();
        if !self.closing {
            return;
        }
        for (i, &(act, tendon, gain)) in self.fingers.iter().enumerate() {
            let ahead = data.ten_length()[tendon] + self.grip / gain;
            let target = data.act()[act].min(ahead).max(self.floor[i]);
            data.act_mut()[act] = target;
            self.floor[i] = target;
        }
    }
}

/// The mocap body that carries the plane of [`hand_scene_xml`].
pub const TABLE_BODY: &str = "table";

/// Takes the plane of a [`hand_scene_xml`] scene away (a metre down), as the seed's labelling
/// does once a grasp has closed: what stays between the fingers is held.
pub fn remove_table(model: &MjModel, data: &mut HandData) -> Result<(), EnvError> {
    let body = find(model, MjtObjBase::mjOBJ_BODY, TABLE_BODY)?;
    let mocap = usize::try_from(model.body_mocapid()[body]).map_err(|_| EnvError::ModelLoad {
        path: PathBuf::from("<embedded>/adaptive_hand_scene.xml"),
        message: format!("`{TABLE_BODY}` is not a mocap body"),
    })?;
    data.mocap_pos_mut()[mocap][2] -= 1.0;
    Ok(())
}

/// The position addresses of B's and C's spread joints, found once, to put the fingers in a
/// mode's spread at once (a labelling attempt does not wait for the spread actuator).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpreadJoints {
    b: usize,
    c: usize,
}

impl SpreadJoints {
    /// Finds the joints in a hand scene's `model`.
    pub fn new(model: &MjModel) -> Result<Self, EnvError> {
        let qpos = |name: &str| {
            find(model, MjtObjBase::mjOBJ_JOINT, name).map(|j| model.jnt_qposadr()[j] as usize)
        };
        Ok(SpreadJoints {
            b: qpos("b_spread")?,
            c: qpos("c_spread")?,
        })
    }

    /// Sets B's spread to `angle`, C's to its mirror, and the spread actuator's command to
    /// hold them there.
    pub fn set(&self, data: &mut HandData, angle: f64) {
        data.qpos_mut()[self.b] = angle;
        data.qpos_mut()[self.c] = -angle;
        data.ctrl_mut()[SPREAD_ACTUATOR] = angle;
    }
}

/// A scene of the floating hand above a plane (`plane`, at z = 0, on the mocap body
/// [`TABLE_BODY`] so that [`remove_table`] can take it away) with `bodies` (MJCF `<body>`
/// elements) in its world, and cameras `side` (looking along +y) and `front` (along +x) at
/// the origin.
pub fn hand_scene_xml(bodies: &str) -> String {
    hand_scene_xml_with("", bodies)
}

/// [`hand_scene_xml`] with `assets` (MJCF `<asset>` entries, e.g. an object's meshes).
pub fn hand_scene_xml_with(assets: &str, bodies: &str) -> String {
    format!(
        r#"<mujoco model="adaptive_hand_scene">
  <include file="adaptive_hand.xml"/>
  <asset>{assets}</asset>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <camera name="side" pos="0 -0.55 0.12" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <camera name="front" pos="-0.55 0 0.12" xyaxes="0 -1 0 0 0 1" fovy="40"/>
    <body name="table" mocap="true">
      <geom name="plane" type="plane" size="1 1 0.05" contype="3" conaffinity="3" priority="1" friction="0.3 0.005 0.0001" rgba="0.85 0.85 0.85 1"/>
    </body>
    {bodies}
  </worldbody>
</mujoco>"#
    )
}

/// Loads [`hand_scene_xml`]`(bodies)`.
pub fn load_hand_scene(bodies: &str) -> Result<Arc<MjModel>, EnvError> {
    load_hand_scene_with("", bodies, &[])
}

/// Loads [`hand_scene_xml_with`]`(assets, bodies)` with `files` (name, bytes: mesh files the
/// assets name) in its virtual file system. MuJoCo's message names a file it cannot read.
pub fn load_hand_scene_with(
    assets: &str,
    bodies: &str,
    files: &[(String, Vec<u8>)],
) -> Result<Arc<MjModel>, EnvError> {
    let error = |message: String| EnvError::ModelLoad {
        path: PathBuf::from("<embedded>/adaptive_hand_scene.xml"),
        message,
    };
    let mut vfs = MjVfs::new();
    vfs.add_from_buffer("adaptive_hand.xml", HAND_XML.as_bytes())
        .map_err(|e| error(e.to_string()))?;
    for (name, bytes) in files {
        vfs.add_from_buffer(name, bytes)
            .map_err(|e| error(format!("{name}: {e}")))?;
    }
    let scene = hand_scene_xml_with(assets, bodies);
    vfs.add_from_buffer("scene.xml", scene.as_bytes())
        .map_err(|e| error(e.to_string()))?;
    MjModel::from_xml_vfs("scene.xml", &vfs)
        .map(Arc::new)
        .map_err(|e| error(e.to_string()))
}

#[cfg(test)]
#[path = "adaptive_hand_tests.rs"]
mod tests;
