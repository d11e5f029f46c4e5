//! One labelled grasp attempt (§3.3.1): a singulated object at rest on the table, the floating
//! hand placed open at a candidate's pose for one grasp type, the fingers closed, the table
//! taken away; the label is whether the object stays between the fingers.

use std::sync::Arc;

use garla_envs::EnvError;
use garla_envs::adaptive_hand::{
    DEFAULT_GRIP, HandData, HandGrip, SpreadJoints, load_hand_scene_with, remove_table,
};
use garla_envs::model::find;
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::grasp_type::GraspType;
use crate::objects::ObjectSpec;

/// The object's body in a scene.
const OBJECT_BODY: &str = "object";

/// How an attempt is run and judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AttemptConfig {
    /// The fingers' grip, N·m per joint.
    pub grip: f64,
    /// The longest the fingers may take to close, seconds (they usually stop sooner: the
    /// attempt moves on once no finger's target has advanced for 0.1 s).
    pub close_seconds: f64,
    /// How long the object must stay after the table is gone, seconds.
    pub hold_seconds: f64,
    /// The farthest the object may sink and still count as held, metres.
    pub max_drop: f64,
    /// The deepest the open hand may touch the object or the table when placed, metres;
    /// deeper and the type collides before execution.
    pub placement_penetration: f64,
    /// How long a dropped object settles on the table before the views, seconds.
    pub settle_seconds: f64,
}

impl Default for AttemptConfig {
    fn default() -> Self {
        AttemptConfig {
            grip: DEFAULT_GRIP,
            close_seconds: 4.5,
            hold_seconds: 1.0,
            max_drop: 0.03,
            placement_penetration: 0.002,
            settle_seconds: 1.5,
        }
    }
}

impl AttemptConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        for (key, v, lo, hi) in [
            ("grip", self.grip, 0.05, 4.0),
            ("close_seconds", self.close_seconds, 0.2, 20.0),
            ("hold_seconds", self.hold_seconds, 0.1, 10.0),
            ("max_drop", self.max_drop, 0.001, 0.2),
            (
                "placement_penetration",
                self.placement_penetration,
                0.0,
                0.02,
            ),
            ("settle_seconds", self.settle_seconds, 0.1, 10.0),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(MmgpdError::config(
                    format!("attempt.{key}"),
                    format!("{v} is outside {lo}..={hi}"),
                ));
            }
        }
        Ok(())
    }
}

/// What one attempt of one type did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The object stayed between the fingers once the table was gone: label 1.
    Held,
    /// It fell out: label 0.
    Dropped,
    /// The open hand, placed, went into the object or the table: label 0, not simulated.
    Collides,
    /// The type's open hand failed the geometric test on the cloud: label 0, not simulated.
    Pruned,
}

impl Outcome {
    /// The training label.
    pub fn label(self) -> bool {
        self == Outcome::Held
    }
}

/// A singulated object at rest on the table of a hand scene, ready for attempts.
pub struct ObjectScene {
    model: Arc<MjModel>,
    /// The object's free joint's position (x, y, z, quaternion) at rest.
    rest: [f64; 7],
    qpos_adr: usize,
    body: usize,
    hand_root: usize,
    plane: usize,
    spread: SpreadJoints,
}

impl ObjectScene {
    /// Loads `object` (with `files`: its mesh, if any) into a hand scene, drops it upright with
    /// a yaw drawn from `seed` from just above the table, and lets it settle.
    pub fn settle(
        object: &ObjectSpec,
        files: &[(String, Vec<u8>)],
        seed: u64,
        config: &AttemptConfig,
    ) -> Result<Self, MmgpdError> {
        let yaw = ChaCha8Rng::seed_from_u64(seed).random_range(0.0..std::f64::consts::TAU);
        let q = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        let height = 0.5 * object.largest_extent() + 0.01;
        let body = object.body_xml(OBJECT_BODY, "o_", [0.0, 0.0, height], [q.w, q.i, q.j, q.k]);
        let model = load_hand_scene_with(&object.assets_xml("o_"), &body, files)
            .map_err(|e| MmgpdError::object(&object.name, e.to_string()))?;
        let hand = |e: EnvError| MmgpdError::Hand(e.to_string());
        let body = find(&model, MjtObjBase::mjOBJ_BODY, OBJECT_BODY).map_err(hand)?;
        let hand_root = find(&model, MjtObjBase::mjOBJ_BODY, "hand").map_err(hand)?;
        let plane = find(&model, MjtObjBase::mjOBJ_GEOM, "plane").map_err(hand)?;
        let spread = SpreadJoints::new(&model).map_err(hand)?;
        let joint = model.body_jntadr()[body] as usize;
        let qpos_adr = model.jnt_qposadr()[joint] as usize;
        let dof_adr = model.jnt_dofadr()[joint] as usize;
        let mut scene = ObjectScene {
            model: model.clone(),
            rest: [0.0; 7],
            qpos_adr,
            body,
            hand_root,
            plane,
            spread,
        };
        let mut data = scene.parked_data();
        let steps = (config.settle_seconds / model.opt().timestep).round() as usize;
        for _ in 0..steps {
            data.step();
        }
        let speed: f64 = data.qvel()[dof_adr..dof_adr + 3]
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        let z = data.xpos()[body][2];
        if !(speed < 0.05 && z > 0.0 && z < 1.0) {
            return Err(MmgpdError::object(
                &object.name,
                format!(
                    "did not come to rest on the table (height {z:.3} m, speed {speed:.3} m/s \
                     after {} s); raise attempt.settle_seconds",
                    config.settle_seconds
                ),
            ));
        }
        scene
            .rest
            .copy_from_slice(&data.qpos()[qpos_adr..qpos_adr + 7]);
        Ok(scene)
    }

    /// The scene's model.
    pub fn model(&self) -> &Arc<MjModel> {
        &self.model
    }

    /// The object's centre (its body's origin) at rest, world frame.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::new(self.rest[0], self.rest[1], self.rest[2])
    }

    /// A fresh state with the hand parked two metres up, the object at rest (or at its drop
    /// pose before [`ObjectScene::settle`] has run).
    pub fn parked_data(&self) -> HandData {
        let mut data = MjData::new(self.model.clone());
        data.mocap_pos_mut()[0] = [0.0, 0.0, 2.0];
        if self.rest != [0.0; 7] {
            data.qpos_mut()[self.qpos_adr..self.qpos_adr + 7].copy_from_slice(&self.rest);
        }
        data.forward();
        data
    }

    /// The state with the open hand placed for `grasp_type` at candidate point `c` with hand
    /// axes `rotation` (columns: closing, spread, approach), or `None` where the open hand goes
    /// deeper than `placement_penetration` into the object or the table: the type collides
    /// before execution.
    pub fn place(
        &self,
        grasp_type: GraspType,
        c: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        config: &AttemptConfig,
    ) -> Option<HandData> {
        let mut data = self.parked_data();
        let palm = grasp_type.palm_position(c, &rotation.column(2).into_owned());
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*rotation));
        data.mocap_pos_mut()[0] = [palm.x, palm.y, palm.z];
        data.mocap_quat_mut()[0] = [q.w, q.i, q.j, q.k];
        self.spread.set(&mut data, grasp_type.mode().spread());
        data.forward();
        (self.deepest_hand_contact(&data) <= config.placement_penetration).then_some(data)
    }

    /// Attempts `grasp_type` at candidate point `c` with hand axes `rotation` (columns:
    /// closing, spread, approach): placed ([`ObjectScene::place`]), closed, the table taken
    /// away.
    pub fn attempt(
        &self,
        grasp_type: GraspType,
        c: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        config: &AttemptConfig,
    ) -> Outcome {
        self.attempt_observed(grasp_type, c, rotation, config, |_| {})
    }

    /// [`ObjectScene::attempt`], handing `closed` the state once the fingers have closed,
    /// before the table is taken away (for pictures).
    pub fn attempt_observed(
        &self,
        grasp_type: GraspType,
        c: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        config: &AttemptConfig,
        closed: impl FnMut(&HandData),
    ) -> Outcome {
        match self.place(grasp_type, c, rotation, config) {
            Some(placed) => self.execute(placed, config, closed),
            None => Outcome::Collides,
        }
    }

    /// Closes the fingers from a state [`ObjectScene::place`] returned, hands `closed` the
    /// state once they have closed, takes the table away and judges the hold.
    pub fn execute(
        &self,
        mut data: HandData,
        config: &AttemptConfig,
        mut closed: impl FnMut(&HandData),
    ) -> Outcome {
        let mut grip = HandGrip::new(&self.model, config.grip);
        grip.close(&mut data);
        let dt = self.model.opt().timestep;
        let patience = (0.1 / dt).round() as usize;
        let mut still = 0usize;
        let mut last = data.act().to_vec();
        for _ in 0..(config.close_seconds / dt).round() as usize {
            grip.step(&mut data);
            let moved = data
                .act()
                .iter()
                .zip(&last)
                .any(|(a, b)| (a - b).abs() > 1e-5);
            still = if moved { 0 } else { still + 1 };
            last.copy_from_slice(data.act());
            if still >= patience {
                break;
            }
        }
        closed(&data);
        let before = data.xpos()[self.body][2];
        remove_table(&self.model, &mut data).expect("hand scenes carry the table");
        for _ in 0..(config.hold_seconds / dt).round() as usize {
            grip.step(&mut data);
            // An object sunk past `max_drop` has fallen out of the hand, and nothing lifts it
            // back: the attempt ends there (the probe's 1,640 labels are the same with and
            // without this early end: docs/results/mmgpd/README.md).
            if before - data.xpos()[self.body][2] >= config.max_drop {
                return Outcome::Dropped;
            }
        }
        let drop = before - data.xpos()[self.body][2];
        if drop < config.max_drop && self.touches_hand(&data) {
            Outcome::Held
        } else {
            Outcome::Dropped
        }
    }

    fn is_hand(&self, geom: i32) -> bool {
        let body = self.model.geom_bodyid()[geom as usize] as usize;
        self.model.body_rootid()[body] as usize == self.hand_root
    }

    fn is_object(&self, geom: i32) -> bool {
        self.model.geom_bodyid()[geom as usize] as usize == self.body
    }

    /// The deepest contact of the hand with the object or the table, metres.
    fn deepest_hand_contact(&self, data: &HandData) -> f64 {
        data.contact()
            .iter()
            .filter(|c| {
                let (a, b) = (c.geom1, c.geom2);
                let other = |g: i32| self.is_object(g) || g as usize == self.plane;
                (self.is_hand(a) && other(b)) || (self.is_hand(b) && other(a))
            })
            .map(|c| -c.dist)
            .fold(0.0, f64::max)
    }

    fn touches_hand(&self, data: &HandData) -> bool {
        data.contact().iter().any(|c| {
            (self.is_hand(c.geom1) && self.is_object(c.geom2))
                || (self.is_hand(c.geom2) && self.is_object(c.geom1))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::{Shape, SizeClass};

    fn object(shape: Shape, mass: f64) -> ObjectSpec {
        ObjectSpec {
            name: "test".into(),
            shape,
            mass,
            friction: 0.8,
            class: SizeClass::Small,
        }
    }

    /// Hand axes approaching along `approach`, closing along `closing`.
    fn axes(closing: Vector3<f64>, approach: Vector3<f64>) -> Matrix3<f64> {
        Matrix3::from_columns(&[closing, approach.cross(&closing), approach])
    }

    #[test]
    fn a_pincher_holds_a_small_cube_from_above_where_a_power_grasp_collides_with_the_table() {
        let config = AttemptConfig::default();
        let cube = object(Shape::Cuboid { half: [0.01; 3] }, 0.05);
        let scene = ObjectScene::settle(&cube, &[], 1, &config).unwrap();
        let top = scene.centre() + Vector3::new(0.0, 0.0, 0.01);
        let down = axes(Vector3::x(), -Vector3::z());
        assert_eq!(
            scene.attempt(GraspType::Pincher, &top, &down, &config),
            Outcome::Held
        );
        assert_eq!(
            scene.attempt(GraspType::BasicPower, &top, &down, &config),
            Outcome::Collides
        );
    }

    #[test]
    fn a_basic_power_grasp_holds_a_2_kg_can_from_the_side_where_a_pincher_lets_it_slip() {
        let config = AttemptConfig::default();
        let can = object(
            Shape::Cylinder {
                radius: 0.03,
                half_height: 0.09,
            },
            2.0,
        );
        let scene = ObjectScene::settle(&can, &[], 2, &config).unwrap();
        let side = scene.centre() + Vector3::new(-0.03, 0.0, 0.0);
        let sideways = axes(Vector3::y(), Vector3::x());
        assert_eq!(
            scene.attempt(GraspType::BasicPower, &side, &sideways, &config),
            Outcome::Held
        );
        // Measured on this can: the pincher from the side holds it at 0.3, 0.6 and 1.2 kg
        // and drops it at 2 kg (issue 25's note).
        assert_eq!(
            scene.attempt(GraspType::Pincher, &side, &sideways, &config),
            Outcome::Dropped
        );
    }
}
