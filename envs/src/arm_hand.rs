//! The adaptive hand on an arm, for the seed's clutter clearing (§3.5; issue 25 item 7): the
//! six-joint arm of `jaco_like.xml` (its link lengths and axes) carrying the hand of
//! `adaptive_hand.xml` at its wrist, standing beside a table, with a bin on the table's side.
//!
//! The mounted hand is written from the floating one, not copied: [`arm_hand_xml`] takes
//! `adaptive_hand.xml`, makes its mocap root a plain body at the end of the arm's chain and
//! adds the arm's joints and servos, so the fingers, tendons, springs and contact settings the
//! hand's tests measured are the ones the arm carries. The arm's joints are position servos
//! (MuJoCo `position` actuators with a velocity term) with gravity compensation on the
//! links, the way a robot controller tracks a planned joint path; the hand's four actuators
//! keep their indices (0–3, [`crate::adaptive_hand::CLOSE_ACTUATORS`]) and the arm's follow.
//!
//! Departures from `jaco_like.xml`, each needed here: joints 4 and 6 turn ±2π (the real
//! Kinova Jaco's wrist joints turn without end; at ±2.9 rad half of GEN's frames about a top
//! grasp's approach were out of reach), and the arm has no fingers of its own.

use std::path::PathBuf;
use std::sync::Arc;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::MjVfs;

use crate::EnvError;
use crate::adaptive_hand::{HAND_XML, HandData};
use crate::ik::{ArmChain, IkOptions, solve};
use crate::model::{ARM_JOINTS, find, joint};
use crate::osc::Pose;

/// Where the arm's base stands, world frame (the table's centre is the origin).
pub const ARM_BASE: [f64; 3] = [-0.55, 0.0, 0.0];

/// The arm's parked posture: the hand folded back over the table's near edge, palm down,
/// out of the drop zone and the cameras' way.
pub const ARM_HOME: [f64; 6] = [0.0, -0.3, 2.2, 0.0, 1.2, 0.0];

/// The bin's centre on the floor (x, y), metres: beside the table (whose objects stay within
/// ±0.4 m; the bin's near wall is 4.5 cm clear of it), within the arm's reach.
pub const BIN_CENTRE: [f64; 2] = [-0.45, 0.65];
/// The bin's inner half-width, metres: 40 cm inside, so the largest object (25 cm, the
/// seed's large class) lies flat in it. (A 20 cm bin made 8–15 % of the first clutter run's
/// grasps fail: large objects toppled over its walls.)
pub const BIN_HALF: f64 = 0.2;
/// The bin's walls' height, metres.
pub const BIN_HEIGHT: f64 = 0.12;

/// The site at the centre of the palm's surface (the seed's p): the pose a grasp places.
pub const PALM_SITE: &str = "palm_centre";

/// The floating hand's root as `adaptive_hand.xml` writes it.
const FLOATING_ROOT: &str = r#"<body name="hand" mocap="true" pos="0 0 0.3">"#;

/// The arm's defaults, added to the hand's `<default>`.
const ARM_DEFAULTS: &str = r#"<default>
    <default class="arm">
      <joint damping="0.6" armature="0.08" frictionloss="0.05"/>
      <geom type="capsule" contype="1" conaffinity="2" group="2" density="800" rgba="0.25 0.25 0.3 1"/>
      <position ctrlrange="-6.3 6.3" forcelimited="true" forcerange="-150 150"/>
    </default>
"#;

/// The arm's servos: stiffness (N·m/rad) and damping (N·m·s/rad) per joint, about critically
/// damped for the links' inertia, stiff enough that a 2 kg object held at full reach bends the
/// shoulder by about 1 cm at the hand.
const ARM_SERVOS: [(&str, f64, f64); 6] = [
    ("j1", 2000.0, 60.0),
    ("j2", 3000.0, 80.0),
    ("j3", 2000.0, 50.0),
    ("j4", 400.0, 10.0),
    ("j5", 400.0, 10.0),
    ("j6", 300.0, 6.0),
];

/// The arm's chain round the hand: `jaco_like.xml`'s links, the hand's root in place of its
/// gripper (the palm's back 3 cm past the wrist's flange).
fn arm_chain_open() -> String {
    let [x, y, z] = ARM_BASE;
    format!(
        r#"<body name="arm_base" pos="{x} {y} {z}" childclass="arm">
      <geom name="base_link" type="cylinder" size="0.06 0.075" pos="0 0 0.075"/>
      <body name="link1" pos="0 0 0.15" gravcomp="1">
        <joint name="j1" axis="0 0 1" range="-3.14 3.14"/>
        <geom name="link1" fromto="0 0 0 0 0 0.13" size="0.045"/>
        <body name="link2" pos="0 0 0.13" gravcomp="1">
          <joint name="j2" axis="0 1 0" range="-2.35 2.35"/>
          <geom name="link2" fromto="0 0 0 0 0 0.41" size="0.04"/>
          <body name="link3" pos="0 0 0.41" gravcomp="1">
            <joint name="j3" axis="0 1 0" range="-2.6 2.6"/>
            <geom name="link3" fromto="0 0 0 0 0 0.2" size="0.035"/>
            <body name="link4" pos="0 0 0.2" gravcomp="1">
              <joint name="j4" axis="0 0 1" range="-6.28 6.28"/>
              <geom name="link4" fromto="0 0 0 0 0 0.15" size="0.032"/>
              <body name="link5" pos="0 0 0.15" gravcomp="1">
                <joint name="j5" axis="0 1 0" range="-2.3 2.3"/>
                <geom name="link5" fromto="0 0 0 0 0 0.08" size="0.03"/>
                <body name="wrist" pos="0 0 0.08" gravcomp="1">
                  <joint name="j6" axis="0 0 1" range="-6.28 6.28"/>
                  <geom name="wrist" type="cylinder" size="0.035 0.015" pos="0 0 0.015"/>
                  <body name="hand" pos="0 0 0.09">"#
    )
}

/// The bodies [`arm_chain_open`] opens, closed after the hand's root.
const ARM_CHAIN_DEPTH: usize = 7;

fn replace_once(text: &str, from: &str, to: &str) -> Result<String, EnvError> {
    match text.matches(from).count() {
        1 => Ok(text.replacen(from, to, 1)),
        n => Err(EnvError::ModelLoad {
            path: PathBuf::from("<embedded>/adaptive_hand.xml"),
            message: format!(
                "mounting the hand on the arm expects `{from}` once in adaptive_hand.xml, found \
                 it {n} times: update envs/src/arm_hand.rs with the hand file"
            ),
        }),
    }
}

/// The hand of `adaptive_hand.xml` on the arm: its root at the wrist, the arm's defaults,
/// joints and servos added (the servos after the hand's actuators).
pub fn arm_hand_xml() -> Result<String, EnvError> {
    let mounted = replace_once(HAND_XML, FLOATING_ROOT, &arm_chain_open())?;
    let closers = "</body>".repeat(ARM_CHAIN_DEPTH);
    let mounted = replace_once(
        &mounted,
        "</worldbody>",
        &format!("{closers}\n  </worldbody>"),
    )?;
    let mounted = replace_once(&mounted, "<default>\n", ARM_DEFAULTS)?;
    let servos: String = ARM_SERVOS
        .iter()
        .map(|(name, kp, kv)| {
            format!(r#"<position name="{name}" joint="{name}" class="arm" kp="{kp}" kv="{kv}"/>"#)
        })
        .collect();
    replace_once(&mounted, "</actuator>", &format!("{servos}\n  </actuator>"))
}

/// A scene of the arm and hand at a table: the plane `plane` at z = 0 (the table, whose
/// working area is the caller's), the bin `bin` beside it, `assets` and `bodies` (MJCF, e.g.
/// a pile's objects).
pub fn arm_hand_scene_xml(assets: &str, bodies: &str) -> String {
    let [bx, by] = BIN_CENTRE;
    let (h, t, z) = (BIN_HALF, 0.005, BIN_HEIGHT / 2.0);
    let walls: String = [
        (bx + h + t, by, t, h + 2.0 * t),
        (bx - h - t, by, t, h + 2.0 * t),
        (bx, by + h + t, h, t),
        (bx, by - h - t, h, t),
    ]
    .iter()
    .map(|(x, y, hx, hy)| {
        format!(
            r#"<geom type="box" pos="{x} {y} {z}" size="{hx} {hy} {z}" contype="3" conaffinity="3" rgba="0.3 0.45 0.7 1"/>"#
        )
    })
    .collect();
    format!(
        r#"<mujoco model="arm_hand_scene">
  <include file="arm_hand.xml"/>
  <asset>{assets}</asset>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <camera name="overview" pos="1.2 -1.2 1.1" xyaxes="0.707 0.707 0 -0.42 0.42 0.8" fovy="45"/>
    <geom name="plane" type="plane" size="1.5 1.5 0.05" contype="3" conaffinity="3" priority="1" friction="0.3 0.005 0.0001" rgba="0.85 0.85 0.85 1"/>
    <body name="bin">{walls}</body>
    {bodies}
  </worldbody>
</mujoco>"#
    )
}

/// Loads [`arm_hand_scene_xml`]`(assets, bodies)` with `files` (name, bytes: mesh files the
/// assets name) in its virtual file system.
pub fn load_arm_hand_scene(
    assets: &str,
    bodies: &str,
    files: &[(String, Vec<u8>)],
) -> Result<Arc<MjModel>, EnvError> {
    let error = |message: String| EnvError::ModelLoad {
        path: PathBuf::from("<embedded>/arm_hand_scene.xml"),
        message,
    };
    let mut vfs = MjVfs::new();
    vfs.add_from_buffer("arm_hand.xml", arm_hand_xml()?.as_bytes())
        .map_err(|e| error(e.to_string()))?;
    for (name, bytes) in files {
        vfs.add_from_buffer(name, bytes)
            .map_err(|e| error(format!("{name}: {e}")))?;
    }
    let scene = arm_hand_scene_xml(assets, bodies);
    vfs.add_from_buffer("scene.xml", scene.as_bytes())
        .map_err(|e| error(e.to_string()))?;
    MjModel::from_xml_vfs("scene.xml", &vfs)
        .map(Arc::new)
        .map_err(|e| error(e.to_string()))
}

/// The arm's joints, servos and palm in a loaded arm-and-hand scene, looked up once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmHand {
    /// The joints inverse kinematics moves and the palm site it places.
    pub chain: ArmChain,
    /// The six servos, base first.
    pub servos: [usize; 6],
}

impl ArmHand {
    /// Finds the arm in `model`.
    pub fn new(model: &MjModel) -> Result<Self, EnvError> {
        let mut arm = [joint(model, ARM_JOINTS[0])?; 6];
        let mut servos = [0; 6];
        for (i, name) in ARM_JOINTS.iter().enumerate() {
            arm[i] = joint(model, name)?;
            servos[i] = find(model, MjtObjBase::mjOBJ_ACTUATOR, name)?;
        }
        Ok(ArmHand {
            chain: ArmChain {
                arm,
                ee_site: find(model, MjtObjBase::mjOBJ_SITE, PALM_SITE)?,
                nv: model.ffi().nv as usize,
            },
            servos,
        })
    }

    /// The arm's joint positions in `data`.
    pub fn posture(&self, data: &HandData) -> [f64; 6] {
        self.chain.arm.map(|j| data.qpos()[j.qpos])
    }

    /// Puts the arm at `q` at rest, its servos holding it there (no physics step).
    pub fn place(&self, data: &mut HandData, q: [f64; 6]) {
        for (j, value) in self.chain.arm.iter().zip(q) {
            data.qpos_mut()[j.qpos] = value;
            data.qvel_mut()[j.dof] = 0.0;
        }
        self.command(data, q);
    }

    /// Sets the servos' targets to `q`.
    pub fn command(&self, data: &mut HandData, q: [f64; 6]) {
        for (&a, value) in self.servos.iter().zip(q) {
            data.ctrl_mut()[a] = value;
        }
    }

    /// The palm's pose in `data`'s current kinematics.
    pub fn palm(&self, data: &HandData) -> Pose {
        Pose::of_site(data.ffi(), self.chain.ee_site)
    }

    /// Arm joints that put the palm at `target`, from `initial`, by damped least squares in
    /// `scratch` (its arm `qpos` and kinematics are overwritten).
    pub fn solve(
        &self,
        scratch: &mut HandData,
        target: &Pose,
        initial: [f64; 6],
        options: &IkOptions,
    ) -> Result<[f64; 6], EnvError> {
        let model: *const mujoco_rs::mujoco_c::mjModel = scratch.model().ffi();
        // SAFETY: the model is held by `scratch` (behind its `Arc`) for the whole call and the
        // solver only reads it; `scratch`'s mjData is borrowed mutably for the call only.
        let (model, data) = unsafe { (&*model, scratch.ffi_mut()) };
        solve(model, data, &self.chain, target, initial, options)
    }
}

#[cfg(test)]
#[path = "arm_hand_tests.rs"]
mod tests;
