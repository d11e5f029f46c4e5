//! The typed environment config, read from the `[env]` table of a garla TOML file, with its
//! defaults and its validation in one place.

use serde::{Deserialize, Serialize};

use crate::EnvError;
use crate::error::check;

/// Which manipulation task to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TaskKind {
    /// Turn a latched door handle, then pull the door open.
    #[default]
    Door,
    /// Rotate a hinged lever upwards.
    Switch,
    /// Lift a free mug (a cylinder with a handle that obstructs some grasps) by
    /// `env.lift_height` (the seed's §4.4.1 mug domain).
    Mug,
    /// Lift a free cylindrical container by `env.lift_height` and tilt its opening below the
    /// horizontal (the seed's §4.4.1 pitcher domain).
    Pitcher,
    /// Lift a free cylinder by `env.lift_height`: the grasp-and-lift attempts of the
    /// stability dataset (the seed's §4.3.2).
    Cylinder,
}

impl TaskKind {
    /// The lower-case name used in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Door => "door",
            TaskKind::Switch => "switch",
            TaskKind::Mug => "mug",
            TaskKind::Pitcher => "pitcher",
            TaskKind::Cylinder => "cylinder",
        }
    }

    /// Every task, in the order the commands list them.
    pub const ALL: [TaskKind; 5] = [
        TaskKind::Door,
        TaskKind::Switch,
        TaskKind::Mug,
        TaskKind::Pitcher,
        TaskKind::Cylinder,
    ];

    /// Whether the task's object is a free body standing on a table (its `q_o` is the
    /// object's height gain and tilt) rather than a hinged part.
    pub fn is_free_object(self) -> bool {
        matches!(self, TaskKind::Mug | TaskKind::Pitcher | TaskKind::Cylinder)
    }
}

impl std::str::FromStr for TaskKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        TaskKind::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                format!("unknown task `{s}`: expected door, switch, mug, pitcher or cylinder")
            })
    }
}

/// How the door's goal is met (the pure reward rule that HER relabels with, §5.3.2: "the
/// reward is one if the manipuland had reached this final sub-goal state").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DoorGoalRule {
    /// The whole configuration counts: the door must have opened at least as far as the
    /// goal's door angle, and while the goal's door is shut the handle must also have turned
    /// at least as far as the goal's (either way: the latch releases either way). A goal with
    /// the door open needs no handle condition: the door cannot open unless the handle was
    /// turned. For the task's own goal (door 0.5 rad open) this is the door rule alone.
    #[default]
    HandleWhileShut,
    /// Only the door angle counts (garla's rule before 2026-12-16): a relabelled goal from an
    /// episode whose door never moved is met by almost every state, whatever the handle did.
    DoorOnly,
    /// Only the handle counts: met when it has turned at least as far as the goal's (either
    /// way), whatever the door did. The seed's chapter-4 door task ("turn the handle past
    /// 0.6 rad", §4.4.1) is this rule with `latch_angle` = 0.6 (`garla atog`'s door).
    HandleOnly,
}

/// Gains of the operational-space (impedance) controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Translational stiffness, 1/s² (multiplied by the task-space inertia).
    pub kp_position: f64,
    /// Rotational stiffness, 1/s².
    pub kp_orientation: f64,
    /// Damping ratio of the task-space impedance (1 = critical).
    pub damping_ratio: f64,
    /// Stiffness of the null-space pull towards the home posture, N·m/rad.
    pub kp_null: f64,
    /// Largest distance the controller's target may lead the end effector, metres.
    pub max_lead_position: f64,
    /// Largest angle the controller's target may lead the end effector, radians.
    pub max_lead_orientation: f64,
    /// Closing command held on the fingers while the policy acts, in [-1, 1].
    pub gripper_command: f64,
    /// Add MuJoCo's `qfrc_bias` (gravity and Coriolis forces) to the arm torques. Turn off
    /// only to see what it does.
    pub gravity_compensation: bool,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            kp_position: 400.0,
            kp_orientation: 300.0,
            damping_ratio: 1.0,
            kp_null: 2.0,
            max_lead_position: 0.05,
            max_lead_orientation: 0.3,
            gripper_command: 1.0,
            gravity_compensation: true,
        }
    }
}

/// The free object's top end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ObjectTop {
    /// A flat top: the object is a cylinder.
    #[default]
    Flat,
    /// A half-sphere of the object's radius on its top end: the upright capsules of the
    /// seed's §4.6.1 stability dataset ("the same sizes as the original cylinders with a
    /// half-sphere on their top ends").
    Dome,
}

impl ObjectTop {
    /// Whether the top is flat (the default, left out of a serialised config so that the
    /// hashes naming the caches of cylinders stay what they were).
    pub fn is_flat(&self) -> bool {
        *self == ObjectTop::Flat
    }
}

/// The free object of the mug, pitcher and cylinder tasks: an upright cylinder standing on
/// the table in front of the robot (the mug adds a handle on its side), or with `top =
/// "dome"` a capsule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FreeObjectConfig {
    /// Radius of the cylinder, metres (the open hand spans about 7 cm).
    pub radius: f64,
    /// Height of the cylinder, metres.
    pub height: f64,
    /// Mass, kilograms.
    pub mass: f64,
    /// Sliding friction coefficient of the object's surface (MuJoCo's first friction entry).
    pub friction: f64,
    /// The top end: flat (a cylinder) or a half-sphere (a capsule, `height + radius` tall;
    /// `mass` is the whole object's).
    #[serde(skip_serializing_if = "ObjectTop::is_flat")]
    pub top: ObjectTop,
}

impl Default for FreeObjectConfig {
    fn default() -> Self {
        FreeObjectConfig {
            // GEN's hand model (`garla_grasps::GripperConfig`) closes on at most 5 cm: at
            // 2.8 cm every one of the mug's 1,000 candidates collided with the cloud.
            radius: 0.022,
            height: 0.16,
            mass: 0.2,
            friction: 1.0,
            top: ObjectTop::Flat,
        }
    }
}

impl FreeObjectConfig {
    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), EnvError> {
        let within = |key, v: f64, lo: f64, hi: f64, expected| {
            check(v.is_finite() && v >= lo && v <= hi, key, v, expected)
        };
        within(
            "env.object.radius",
            self.radius,
            0.005,
            0.04,
            "0.005 to 0.04 m (the open hand spans about 7 cm)",
        )?;
        within("env.object.height", self.height, 0.03, 0.4, "0.03 to 0.4 m")?;
        within("env.object.mass", self.mass, 0.005, 3.0, "0.005 to 3 kg")?;
        within("env.object.friction", self.friction, 0.05, 3.0, "0.05 to 3")
    }
}

/// Everything that defines a task environment. Every field has a default, so a config file
/// names only what it changes; unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// The task.
    pub task: TaskKind,
    /// An MJCF file to load instead of the embedded model of the task (it must define the
    /// same arm, object joints and sites). Empty: the embedded model.
    pub model_path: String,
    /// Physics timestep, seconds (overrides the model's).
    pub timestep: f64,
    /// Physics steps per control step (the control rate is 1 / (timestep · frame_skip)).
    pub frame_skip: usize,
    /// Control steps after which an episode is truncated.
    pub max_episode_steps: usize,
    /// Largest end-effector translation per control step, metres (action 1.0 maps to it).
    pub max_delta_position: f64,
    /// Largest end-effector rotation per control step per Euler angle, radians.
    pub max_delta_orientation: f64,
    /// Door: angle the door must open to, radians.
    pub door_open_angle: f64,
    /// Door: handle angle (either way) beyond which the latch releases, radians.
    pub latch_angle: f64,
    /// Switch: angle the lever must turn upwards, radians.
    pub switch_angle: f64,
    /// Door: how a goal (the task's or a relabelled one) is met.
    pub door_goal_rule: DoorGoalRule,
    /// Mug, pitcher, cylinder: the free object.
    pub object: FreeObjectConfig,
    /// Mug, pitcher, cylinder: how far the object must rise above its resting height, metres.
    pub lift_height: f64,
    /// Pitcher: how far the container's axis must tilt from upright, radians (π/2 puts the
    /// opening at the horizontal; beyond it, liquid would pour).
    pub pour_angle: f64,
    /// Uniform noise added to the arm joints at reset, radians (drawn from the reset seed).
    pub reset_noise: f64,
    /// Operational-space controller gains.
    pub controller: ControllerConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            task: TaskKind::Door,
            model_path: String::new(),
            timestep: 0.002,
            frame_skip: 10,
            max_episode_steps: 200,
            max_delta_position: 0.02,
            door_goal_rule: DoorGoalRule::HandleWhileShut,
            object: FreeObjectConfig::default(),
            lift_height: 0.15,
            pour_angle: std::f64::consts::FRAC_PI_2,
            max_delta_orientation: 0.1,
            door_open_angle: 0.5,
            latch_angle: 1.4,
            switch_angle: 3.0,
            reset_noise: 0.0,
            controller: ControllerConfig::default(),
        }
    }
}

impl EnvConfig {
    /// The default config of a task.
    pub fn for_task(task: TaskKind) -> Self {
        EnvConfig {
            task,
            ..EnvConfig::default()
        }
    }

    /// Parses an `[env]`-less TOML text (the table's contents) and validates it. `origin`
    /// names the text in errors (usually the file path).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, EnvError> {
        let config: EnvConfig = toml::from_str(text).map_err(|e| EnvError::ConfigParse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every value against its range; the error names the first bad key.
    pub fn validate(&self) -> Result<(), EnvError> {
        let positive = |key, v: f64| check(v.is_finite() && v > 0.0, key, v, "a finite number > 0");
        positive("env.timestep", self.timestep)?;
        check(
            self.timestep <= 0.02,
            "env.timestep",
            self.timestep,
            "at most 0.02 s",
        )?;
        check(
            (1..=1000).contains(&self.frame_skip),
            "env.frame_skip",
            self.frame_skip,
            "1 to 1000",
        )?;
        check(
            self.max_episode_steps > 0,
            "env.max_episode_steps",
            self.max_episode_steps,
            "at least 1",
        )?;
        positive("env.max_delta_position", self.max_delta_position)?;
        check(
            self.max_delta_position <= 0.2,
            "env.max_delta_position",
            self.max_delta_position,
            "at most 0.2 m per control step",
        )?;
        positive("env.max_delta_orientation", self.max_delta_orientation)?;
        check(
            self.max_delta_orientation <= 1.0,
            "env.max_delta_orientation",
            self.max_delta_orientation,
            "at most 1 rad per control step",
        )?;
        check(
            self.door_open_angle > 0.0 && self.door_open_angle < 1.6,
            "env.door_open_angle",
            self.door_open_angle,
            "between 0 and 1.6 rad (the hinge's range)",
        )?;
        check(
            self.latch_angle > 0.0 && self.latch_angle < 1.7,
            "env.latch_angle",
            self.latch_angle,
            "between 0 and 1.7 rad (the handle's range)",
        )?;
        check(
            self.switch_angle > 0.0 && self.switch_angle < 3.3,
            "env.switch_angle",
            self.switch_angle,
            "between 0 and 3.3 rad (the lever's range)",
        )?;
        check(
            (0.0..=0.5).contains(&self.reset_noise),
            "env.reset_noise",
            self.reset_noise,
            "0 to 0.5 rad",
        )?;
        self.object.validate()?;
        check(
            self.object.top != ObjectTop::Dome || self.task == TaskKind::Cylinder,
            "env.object.top",
            "dome",
            "\"flat\" for the mug and pitcher (a dome top is for the stability dataset's \
             capsules, task \"cylinder\")",
        )?;
        check(
            self.lift_height > 0.0 && self.lift_height <= 0.3,
            "env.lift_height",
            self.lift_height,
            "between 0 and 0.3 m",
        )?;
        check(
            self.pour_angle > 0.0 && self.pour_angle < 2.5,
            "env.pour_angle",
            self.pour_angle,
            "between 0 and 2.5 rad",
        )?;
        let c = &self.controller;
        positive("env.controller.kp_position", c.kp_position)?;
        positive("env.controller.kp_orientation", c.kp_orientation)?;
        positive("env.controller.damping_ratio", c.damping_ratio)?;
        check(
            c.kp_null >= 0.0 && c.kp_null.is_finite(),
            "env.controller.kp_null",
            c.kp_null,
            "a finite number >= 0",
        )?;
        positive("env.controller.max_lead_position", c.max_lead_position)?;
        positive(
            "env.controller.max_lead_orientation",
            c.max_lead_orientation,
        )?;
        check(
            (-1.0..=1.0).contains(&c.gripper_command),
            "env.controller.gripper_command",
            c.gripper_command,
            "-1 (open) to 1 (closed)",
        )
    }

    /// Control steps per second.
    pub fn control_hz(&self) -> f64 {
        1.0 / (self.timestep * self.frame_skip as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        EnvConfig::default().validate().unwrap();
        for task in TaskKind::ALL {
            EnvConfig::for_task(task).validate().unwrap();
            assert_eq!(task.name().parse::<TaskKind>().unwrap(), task);
        }
        let err = "cup".parse::<TaskKind>().unwrap_err();
        assert!(err.contains("`cup`") && err.contains("pitcher"), "{err}");
    }

    #[test]
    fn a_bad_object_is_named() {
        let err = EnvConfig::from_toml_str("task = \"pitcher\"\n[object]\nradius = 0.08\n", "x")
            .unwrap_err();
        assert!(err.to_string().contains("env.object.radius"), "{err}");
        let err = EnvConfig::from_toml_str("lift_height = -0.1\n", "x").unwrap_err();
        assert!(err.to_string().contains("env.lift_height"), "{err}");
        let err = EnvConfig::from_toml_str("task = \"mug\"\n[object]\ntop = \"dome\"\n", "x")
            .unwrap_err();
        assert!(err.to_string().contains("env.object.top"), "{err}");
        let capsule =
            EnvConfig::from_toml_str("task = \"cylinder\"\n[object]\ntop = \"dome\"\n", "x")
                .unwrap();
        assert_eq!(capsule.object.top, ObjectTop::Dome);
    }

    /// A flat top is left out of the serialised object, so the JSON that names the cylinders'
    /// caches is what it was before capsules existed; a dome is written.
    #[test]
    fn a_flat_top_leaves_the_serialised_object_unchanged() {
        let flat = serde_json::to_string(&FreeObjectConfig::default()).unwrap();
        assert_eq!(
            flat,
            r#"{"radius":0.022,"height":0.16,"mass":0.2,"friction":1.0}"#
        );
        let dome = FreeObjectConfig {
            top: ObjectTop::Dome,
            ..FreeObjectConfig::default()
        };
        assert!(
            serde_json::to_string(&dome)
                .unwrap()
                .contains(r#""top":"dome""#)
        );
    }

    #[test]
    fn partial_toml_keeps_defaults() {
        let c = EnvConfig::from_toml_str("task = \"switch\"\nframe_skip = 5\n", "test").unwrap();
        assert_eq!(c.task, TaskKind::Switch);
        assert_eq!(c.frame_skip, 5);
        assert_eq!(c.max_episode_steps, EnvConfig::default().max_episode_steps);
    }

    #[test]
    fn unknown_key_is_named() {
        let err = EnvConfig::from_toml_str("frame_skp = 5\n", "door.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("frame_skp"), "{msg}");
        assert!(msg.contains("door.toml"), "{msg}");
    }

    #[test]
    fn unknown_nested_key_is_named() {
        let err = EnvConfig::from_toml_str("[controller]\nkp = 1.0\n", "x").unwrap_err();
        assert!(err.to_string().contains("`kp`"), "{err}");
    }

    #[test]
    fn out_of_range_value_is_named() {
        let err = EnvConfig::from_toml_str("frame_skip = 0\n", "x").unwrap_err();
        assert!(err.to_string().contains("env.frame_skip"), "{err}");
        let err =
            EnvConfig::from_toml_str("[controller]\ngripper_command = 2.0\n", "x").unwrap_err();
        assert!(
            err.to_string().contains("env.controller.gripper_command"),
            "{err}"
        );
        let err = EnvConfig::from_toml_str("timestep = -1.0\n", "x").unwrap_err();
        assert!(err.to_string().contains("env.timestep"), "{err}");
    }
}
