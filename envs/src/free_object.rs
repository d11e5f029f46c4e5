//! The free-object tasks (mug, pitcher, cylinder): their MJCF, written from the
//! `[env.object]` table, and the object coordinates `q_o = (height gain, tilt)` read from the
//! free joint.

use mujoco_rs::mujoco_c::mjData;
use mujoco_rs::prelude::*;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::model::{find, joint};
use crate::{EnvError, FreeObjectConfig, ObjectTop, TaskKind};

/// Height of the table top the object stands on, metres.
pub const TABLE_TOP_Z: f64 = 0.30;
/// Where the object's axis stands on the table (x, y), metres: in front of the robot, within
/// the reach of an approach along +x.
pub const OBJECT_XY: [f64; 2] = [0.55, 0.0];
/// Name of the object's free joint.
pub const FREE_JOINT: &str = "object_free";
/// Name of the object's body.
pub const OBJECT_BODY: &str = "object";

/// The MJCF of a free-object task. The cylinder (its dome, and the mug's handle) are geom
/// group 1, the graspable part the depth views see; the table collides with the robot and the
/// object.
pub fn scene_xml(task: TaskKind, object: &FreeObjectConfig) -> String {
    let FreeObjectConfig {
        radius: r,
        height: h,
        mass,
        friction,
        top,
    } = *object;
    let [x, y] = OBJECT_XY;
    let z = TABLE_TOP_Z + 0.5 * h;
    let half_h = 0.5 * h;
    let handle = if task == TaskKind::Mug {
        mug_handle(r, h)
    } else {
        String::new()
    };
    let rgba = match task {
        TaskKind::Mug => "0.85 0.85 0.8 1",
        TaskKind::Pitcher => "0.3 0.5 0.8 1",
        _ => "0.8 0.45 0.2 1",
    };
    let table_z = 0.5 * TABLE_TOP_Z;
    let (body_mass, dome) = match top {
        ObjectTop::Flat => (mass, String::new()),
        ObjectTop::Dome => dome(r, half_h, mass, friction, rgba),
    };
    format!(
        r#"<mujoco model="{name}">
  <include file="jaco_like.xml"/>
  <worldbody>
    <light pos="0.3 0 2.5" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.05" contype="0" conaffinity="0" rgba="0.85 0.85 0.85 1"/>
    <geom name="table" type="box" size="0.12 0.25 {table_z}" pos="{x} {y} {table_z}" contype="4" conaffinity="3" group="2" rgba="0.55 0.45 0.35 1"/>
    <body name="{OBJECT_BODY}" pos="{x} {y} {z}">
      <freejoint name="{FREE_JOINT}"/>
      <geom name="object_body" type="cylinder" size="{r} {half_h}" mass="{body_mass}" group="1" contype="2" conaffinity="1" condim="4" priority="1" friction="{friction} 0.02 0.001" rgba="{rgba}"/>
{dome}{handle}    </body>
  </worldbody>
</mujoco>
"#,
        name = task.name(),
    )
}

/// A capsule's top: a sphere of the body's radius centred on its top face, so the half above
/// the face is the dome (the lower half lies inside the cylinder). The object's `mass` is
/// split by volume: the dome's share, (2/3)πr³ of πr²h + (2/3)πr³, goes to the sphere. (MuJoCo
/// puts that share at the sphere's centre, the top face, not at the dome's own centroid 3r/8
/// above it: a shift of the centre of mass by at most a few millimetres.) Returns the body
/// cylinder's mass and the sphere's geom.
fn dome(r: f64, half_h: f64, mass: f64, friction: f64, rgba: &str) -> (f64, String) {
    let cylinder = std::f64::consts::PI * r * r * 2.0 * half_h;
    let hemisphere = 2.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let dome_mass = mass * hemisphere / (cylinder + hemisphere);
    let geom = format!(
        "      <geom name=\"object_dome\" type=\"sphere\" size=\"{r}\" pos=\"0 0 {half_h}\" mass=\"{dome_mass}\" group=\"1\" contype=\"2\" conaffinity=\"1\" condim=\"4\" priority=\"1\" friction=\"{friction} 0.02 0.001\" rgba=\"{rgba}\"/>\n"
    );
    (mass - dome_mass, geom)
}

/// Three capsules forming a handle on the mug's +x side, away from the robot: grasps from
/// the robot's side pass it, and it blocks the otherwise stable grasps whose fingers reach
/// round the body to it (from above, and from the sides near its height). Facing the robot
/// or at 45° it blocked almost every grasp of GEN's hand model (10 and 61 of 1,000 feasible:
/// docs/results/atog).
fn mug_handle(r: f64, h: f64) -> String {
    let (dx, dy) = (1.0, 0.0);
    let inner = r - 0.003;
    let outer = r + 0.035;
    let top = 0.25 * h;
    let p = |d: f64, z: f64| format!("{:.4} {:.4} {z:.4}", d * dx, d * dy);
    let capsule = |name: &str, a: String, b: String| {
        format!(
            "      <geom name=\"{name}\" type=\"capsule\" fromto=\"{a} {b}\" size=\"0.007\" mass=\"0.01\" group=\"1\" contype=\"2\" conaffinity=\"1\" condim=\"4\" rgba=\"0.85 0.85 0.8 1\"/>\n"
        )
    };
    [
        capsule("handle_top", p(inner, top), p(outer, top)),
        capsule("handle_bottom", p(inner, -top), p(outer, -top)),
        capsule("handle_grip", p(outer, top), p(outer, -top)),
    ]
    .concat()
}

/// Where the free object's state lives, and its resting height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeBody {
    /// Address of the free joint's 7 `qpos` entries (position, then quaternion w, x, y, z).
    pub qpos: usize,
    /// Address of its 6 `qvel` entries (linear, then angular velocity).
    pub dof: usize,
    /// The object's body id.
    pub body: usize,
    /// Height of the body frame at rest (the model's initial pose), metres.
    pub rest_height: f64,
}

impl FreeBody {
    /// Finds the free joint and body of a free-object task.
    pub fn new(model: &MjModel) -> Result<Self, EnvError> {
        let j = joint(model, FREE_JOINT)?;
        Ok(FreeBody {
            qpos: j.qpos,
            dof: j.dof,
            body: find(model, MjtObjBase::mjOBJ_BODY, OBJECT_BODY)?,
            // SAFETY: `qpos0` holds nq entries; the free joint's 7 start at its address.
            rest_height: unsafe { *model.ffi().qpos0.add(j.qpos + 2) },
        })
    }

    /// `q_o` now: how far the object has risen above its resting height (metres) and how
    /// far its axis has tilted from upright (radians, 0 to π).
    pub fn coordinates(&self, data: &mjData) -> [f64; 2] {
        // SAFETY: the free joint's 7 qpos entries are within nq.
        let q = unsafe { std::slice::from_raw_parts(data.qpos.add(self.qpos), 7) };
        let rotation = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[4], q[5], q[6]));
        let up = rotation * Vector3::z();
        [q[2] - self.rest_height, up.z.clamp(-1.0, 1.0).acos()]
    }

    /// The rates of `q_o`: vertical speed (m/s) and angular speed (rad/s).
    pub fn velocities(&self, data: &mjData) -> [f64; 2] {
        // SAFETY: the free joint's 6 qvel entries are within nv.
        let v = unsafe { std::slice::from_raw_parts(data.qvel.add(self.dof), 6) };
        [v[2], Vector3::new(v[3], v[4], v[5]).norm()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mug_has_a_handle_and_the_cylinder_none() {
        let object = FreeObjectConfig::default();
        let mug = scene_xml(TaskKind::Mug, &object);
        let cylinder = scene_xml(TaskKind::Cylinder, &object);
        assert_eq!(mug.matches("handle_").count(), 3);
        assert!(!cylinder.contains("handle_"));
        // The body stands on the table: its centre half a height above the top.
        assert!(cylinder.contains(&format!("pos=\"0.55 0 {}\"", TABLE_TOP_Z + 0.08)));
        assert!(!cylinder.contains("object_dome"));
    }

    /// A capsule is the cylinder with a sphere on its top face, the mass split by volume:
    /// r = 2 cm, h = 10 cm: cylinder 1.2566e-4 m³, hemisphere 1.6755e-5 m³, so the dome
    /// takes 0.1176 of 1 kg. Loaded in MuJoCo, the body weighs the configured kilogram.
    #[test]
    fn a_capsule_has_a_dome_and_keeps_its_mass() {
        let object = FreeObjectConfig {
            radius: 0.02,
            height: 0.1,
            mass: 1.0,
            top: ObjectTop::Dome,
            ..FreeObjectConfig::default()
        };
        let (body_mass, geom) = dome(0.02, 0.05, 1.0, 0.5, "1 1 1 1");
        assert!((1.0 - body_mass - 0.117_647).abs() < 1e-5, "{body_mass}");
        assert!(geom.contains("pos=\"0 0 0.05\"") && geom.contains("size=\"0.02\""));
        let xml = scene_xml(TaskKind::Cylinder, &object);
        assert!(xml.contains("object_dome"));
        let env = crate::ManipulationEnv::new(crate::EnvConfig {
            object,
            ..crate::EnvConfig::for_task(TaskKind::Cylinder)
        })
        .unwrap();
        let body = find(env.model(), MjtObjBase::mjOBJ_BODY, OBJECT_BODY).unwrap();
        // SAFETY: `body_mass` holds nbody entries.
        let weighed = unsafe { *env.model().ffi().body_mass.add(body) };
        assert!((weighed - 1.0).abs() < 1e-9, "{weighed}");
    }
}
