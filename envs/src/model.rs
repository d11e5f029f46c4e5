//! Loading the task MJCF (embedded or from a file) and finding, once, the indices of every
//! element the controller and the observation read.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::MjVfs;
use nalgebra::Vector3;

use crate::{EnvConfig, EnvError, TaskKind};

/// The arm MJCF shared by every task, embedded in the binary.
const ROBOT_XML: &str = include_str!("../assets/jaco_like.xml");
/// The door task MJCF (includes the robot).
const DOOR_XML: &str = include_str!("../assets/door.xml");
/// The switch task MJCF (includes the robot).
const SWITCH_XML: &str = include_str!("../assets/switch.xml");

/// Names of the arm joints, base to wrist.
pub const ARM_JOINTS: [&str; 6] = ["j1", "j2", "j3", "j4", "j5", "j6"];
/// Names of the finger joints, in observation order.
pub const FINGER_JOINTS: [&str; 6] = [
    "thumb_j1",
    "thumb_j2",
    "finger1_j1",
    "finger1_j2",
    "finger2_j1",
    "finger2_j2",
];
/// Names of the touch sensors, one per finger link, in observation order.
pub const TOUCH_SENSORS: [&str; 6] = [
    "thumb_proximal_touch",
    "thumb_distal_touch",
    "finger1_proximal_touch",
    "finger1_distal_touch",
    "finger2_proximal_touch",
    "finger2_distal_touch",
];
/// The end-effector (grasp centre) site.
pub const EE_SITE: &str = "ee";

/// Sends MuJoCo's warnings to the log (`tracing`, target `mujoco`) instead of a
/// `MUJOCO_LOG.TXT` in the working directory, once per process. garla acts on the warnings
/// that matter (instability) by reading them from `mjData` after each step.
fn log_mujoco_warnings() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: MuJoCo reads the handler when it warns; it is set once, before any model
        // of this process is loaded, and the handler only reads the C string it is given.
        unsafe {
            mujoco_rs::mujoco_c::mju_user_warning = Some(log_warning);
        }
    });
}

unsafe extern "C" fn log_warning(message: *const std::os::raw::c_char) {
    if message.is_null() {
        return;
    }
    // SAFETY: MuJoCo passes a NUL-terminated message that lives for the call.
    let text = unsafe { std::ffi::CStr::from_ptr(message) }.to_string_lossy();
    tracing::warn!(target: "mujoco", "{text}");
}

/// Loads the model of `config.task`: the embedded MJCF (for a free-object task, written from
/// `config.object`), or `config.model_path` when it is not empty.
pub fn load_model(config: &EnvConfig) -> Result<Arc<MjModel>, EnvError> {
    log_mujoco_warnings();
    let mut model = if config.model_path.is_empty() {
        let task = config.task;
        let name = format!("{}.xml", task.name());
        match task {
            TaskKind::Door => load_embedded(&name, DOOR_XML)?,
            TaskKind::Switch => load_embedded(&name, SWITCH_XML)?,
            TaskKind::Mug | TaskKind::Pitcher | TaskKind::Cylinder => {
                load_embedded(&name, &crate::free_object::scene_xml(task, &config.object))?
            }
        }
    } else {
        load_file(Path::new(&config.model_path))?
    };
    model.opt_mut().timestep = config.timestep;
    Ok(Arc::new(model))
}

fn load_embedded(name: &str, xml: &str) -> Result<MjModel, EnvError> {
    let model_error = |message: String| EnvError::ModelLoad {
        path: PathBuf::from(format!("<embedded>/{name}")),
        message,
    };
    let mut vfs = MjVfs::new();
    vfs.add_from_buffer("jaco_like.xml", ROBOT_XML.as_bytes())
        .map_err(|e| model_error(e.to_string()))?;
    vfs.add_from_buffer(name, xml.as_bytes())
        .map_err(|e| model_error(e.to_string()))?;
    MjModel::from_xml_vfs(name, &vfs).map_err(|e| model_error(e.to_string()))
}

/// Loads an MJCF file from disk; the error names the file and carries MuJoCo's message.
pub fn load_file(path: &Path) -> Result<MjModel, EnvError> {
    let model_error = |message: String| EnvError::ModelLoad {
        path: path.to_path_buf(),
        message,
    };
    if !path.is_file() {
        return Err(model_error("no such file".to_string()));
    }
    MjModel::from_xml(path).map_err(|e| model_error(e.to_string()))
}

/// Where a named hinge joint lives in `qpos` / `qvel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JointIndex {
    /// Joint id.
    pub id: usize,
    /// Address in `qpos`.
    pub qpos: usize,
    /// Address in `qvel` (the dof).
    pub dof: usize,
}

/// Indices of the robot's elements in a loaded model, looked up once by name.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotIndex {
    /// The 6 arm joints.
    pub arm: [JointIndex; 6],
    /// The 6 finger joints.
    pub fingers: [JointIndex; 6],
    /// Actuator ids of the arm motors.
    pub arm_actuators: [usize; 6],
    /// Actuator ids of the finger motors.
    pub finger_actuators: [usize; 6],
    /// Address of each touch sensor in `sensordata`.
    pub touch_adr: [usize; 6],
    /// The end-effector site.
    pub ee_site: usize,
    /// The arm's root body (`base`): a geom belongs to the robot when its body's root is it.
    pub base_body: usize,
    /// Number of dofs of the whole model.
    pub nv: usize,
}

fn model_name(model: &MjModel) -> String {
    // SAFETY: `names` starts with the model's name, a NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(model.ffi().names) }
        .to_string_lossy()
        .into_owned()
}

/// Finds a named element, or names what is missing.
pub fn find(model: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, EnvError> {
    model
        .name_to_id(kind, name)
        .ok_or_else(|| EnvError::MissingElement {
            model: model_name(model),
            kind: match kind {
                MjtObjBase::mjOBJ_JOINT => "joint",
                MjtObjBase::mjOBJ_SITE => "site",
                MjtObjBase::mjOBJ_SENSOR => "sensor",
                MjtObjBase::mjOBJ_ACTUATOR => "actuator",
                MjtObjBase::mjOBJ_EQUALITY => "equality constraint",
                MjtObjBase::mjOBJ_GEOM => "geom",
                MjtObjBase::mjOBJ_BODY => "body",
                _ => "element",
            },
            name: name.to_string(),
        })
}

/// Looks up a hinge joint's addresses.
pub fn joint(model: &MjModel, name: &str) -> Result<JointIndex, EnvError> {
    let id = find(model, MjtObjBase::mjOBJ_JOINT, name)?;
    Ok(JointIndex {
        id,
        qpos: model.jnt_qposadr()[id] as usize,
        dof: model.jnt_dofadr()[id] as usize,
    })
}

/// Vector `i` of a MuJoCo array of 3-vectors (`xpos`, `site_xpos`, `xaxis`, ...).
///
/// # Safety
/// `array` must hold at least `3 * (i + 1)` values.
pub(crate) unsafe fn vec3(array: *const f64, i: usize) -> Vector3<f64> {
    // SAFETY: the caller's promise.
    Vector3::from_column_slice(unsafe { std::slice::from_raw_parts(array.add(3 * i), 3) })
}

impl RobotIndex {
    /// Looks up every robot element of `model`.
    pub fn new(model: &MjModel) -> Result<Self, EnvError> {
        let joints = |names: &[&str; 6]| -> Result<[JointIndex; 6], EnvError> {
            let v = names
                .iter()
                .map(|n| joint(model, n))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(v.try_into().expect("six names give six joints"))
        };
        let actuators = |names: &[&str; 6]| -> Result<[usize; 6], EnvError> {
            let v = names
                .iter()
                .map(|n| find(model, MjtObjBase::mjOBJ_ACTUATOR, n))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(v.try_into().expect("six names give six actuators"))
        };
        let mut touch_adr = [0usize; 6];
        for (slot, name) in touch_adr.iter_mut().zip(TOUCH_SENSORS) {
            let id = find(model, MjtObjBase::mjOBJ_SENSOR, name)?;
            *slot = model.sensor_adr()[id] as usize;
        }
        Ok(RobotIndex {
            arm: joints(&ARM_JOINTS)?,
            fingers: joints(&FINGER_JOINTS)?,
            arm_actuators: actuators(&ARM_JOINTS)?,
            finger_actuators: actuators(&FINGER_JOINTS)?,
            touch_adr,
            ee_site: find(model, MjtObjBase::mjOBJ_SITE, EE_SITE)?,
            base_body: find(model, MjtObjBase::mjOBJ_BODY, "base")?,
            nv: model.ffi().nv as usize,
        })
    }
}
