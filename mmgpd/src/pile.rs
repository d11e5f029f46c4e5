//! A clutter pile (§3.5; issue 25 item 7): small and medium held-out objects dropped from a box
//! above the table's centre and settled, and large ones placed upright in a ring round the
//! pile, all drawn from one seed, so that every system of a comparison faces the same pile,
//! in the scene of the arm carrying the hand (`garla_envs::arm_hand`).

use std::path::Path;
use std::sync::Arc;

use garla_envs::adaptive_hand::HandData;
use garla_envs::arm_hand::{ARM_HOME, ArmHand, load_arm_hand_scene};
use garla_envs::model::find;
use mujoco_rs::prelude::*;
use nalgebra::UnitQuaternion;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::mesh_folder::load_mesh_folder;
use crate::objects::{ObjectSpec, SizeClass, held_out_objects};

/// The drop box's mocap body.
const BOX_BODY: &str = "pile_box";

/// How many times objects that left the table are put back as they lay.
const PUT_BACK_ROUNDS: usize = 3;

/// How many more times such objects are put back standing upright (a cone on its side rolls
/// in circles and can leave again however often it is put back) before the pile is refused.
/// These rounds come after the first ones, so a pile that settled within
/// [`PUT_BACK_ROUNDS`] is the same pile as before they existed.
const UPRIGHT_ROUNDS: usize = 2;

/// How a pile is made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PileConfig {
    /// Small and medium objects dropped from the box (the seed: 10).
    pub dropped: usize,
    /// Large objects placed upright round the pile (the seed: 3).
    pub large: usize,
    /// The box's half-width, metres: the dropped objects start inside it.
    pub box_half: f64,
    /// The ring's radius from the table's centre to a large object's axis, metres.
    pub ring_radius: f64,
    /// The table's half-extents (x, y), metres: every object must come to rest on it.
    pub table_half: [f64; 2],
    /// How long the pile settles in the box, and again once the box is lifted, seconds.
    pub settle_seconds: f64,
    /// The held-out family the objects are drawn from (its size, and its seed).
    pub family_size: usize,
    /// The held-out family's seed.
    pub family_seed: u64,
    /// A user's own objects instead of the held-out family: a folder of OBJ/STL meshes and
    /// its `objects.toml` (`crate::mesh_folder`); empty for the held-out family.
    pub objects_dir: String,
}

impl Default for PileConfig {
    fn default() -> Self {
        PileConfig {
            dropped: 10,
            large: 3,
            box_half: 0.08,
            ring_radius: 0.2,
            table_half: [0.4, 0.4],
            settle_seconds: 2.0,
            family_size: 60,
            family_seed: 0,
            objects_dir: String::new(),
        }
    }
}

impl PileConfig {
    /// Checks every value, and that the pile fits on the table; the error names the key.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        let bad =
            |key: &str, problem: String| Err(MmgpdError::config(format!("pile.{key}"), problem));
        if self.dropped + self.large == 0 || self.dropped > 40 || self.large > 12 {
            return bad(
                "dropped",
                format!(
                    "{} dropped and {} large: at least one object, at most 40 dropped and 12 large",
                    self.dropped, self.large
                ),
            );
        }
        if !(0.02..=0.5).contains(&self.box_half) {
            return bad(
                "box_half",
                format!("{} m is outside 0.02..=0.5", self.box_half),
            );
        }
        if !(self.settle_seconds.is_finite() && (0.2..=20.0).contains(&self.settle_seconds)) {
            return bad(
                "settle_seconds",
                format!("{} is outside 0.2..=20", self.settle_seconds),
            );
        }
        // A large object is at most 25 cm across its top (SizeClass::Large), half of it past
        // the ring; the box and the ring must lie inside the table.
        let reach = (self.ring_radius + SizeClass::Large.extent().1 / 2.0)
            .max(self.box_half * std::f64::consts::SQRT_2);
        let half = self.table_half[0].min(self.table_half[1]);
        if !(half.is_finite() && reach <= half) {
            return bad(
                "table_half",
                format!(
                    "the pile reaches {reach:.3} m from the centre (ring_radius {} plus half a \
                     large object, or the box's corner) but the table's nearest edge is at \
                     {half:.3} m: enlarge table_half or shrink ring_radius and box_half",
                    self.ring_radius
                ),
            );
        }
        if self.ring_radius < self.box_half + 0.03 {
            return bad(
                "ring_radius",
                format!(
                    "{} m puts the large objects inside the box ({} m half-width)",
                    self.ring_radius, self.box_half
                ),
            );
        }
        Ok(())
    }
}

/// A settled pile in a hand scene.
pub struct Pile {
    /// Its objects; object `i` is body `pile{i}`.
    pub objects: Vec<ObjectSpec>,
    /// The scene.
    pub model: Arc<MjModel>,
    /// The state once settled (the arm parked at `ARM_HOME`).
    pub settled: HandData,
    /// Each object's body index.
    pub bodies: Vec<usize>,
    /// How many times an object that left the table was put back while it settled.
    pub put_back: usize,
}

impl Pile {
    /// The name of object `i`'s body.
    pub fn body_name(i: usize) -> String {
        format!("pile{i}")
    }

    /// Each object's position (x, y, z) once settled, world frame.
    pub fn positions(&self) -> Vec<[f64; 3]> {
        self.bodies
            .iter()
            .map(|&b| self.settled.xpos()[b])
            .collect()
    }
}

/// Draws the pile of `seed` by `config`, drops and settles it; an object that does not come to
/// rest on the table is an error naming it.
pub fn build_pile(config: &PileConfig, seed: u64) -> Result<Pile, MmgpdError> {
    config.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9113);
    let (family, source) = if config.objects_dir.is_empty() {
        (
            held_out_objects(config.family_size, config.family_seed),
            format!("the held-out family of {}", config.family_size),
        )
    } else {
        (
            load_mesh_folder(Path::new(&config.objects_dir))?,
            format!("the folder {}", config.objects_dir),
        )
    };
    let mut pick = |wanted: &dyn Fn(SizeClass) -> bool, n: usize, what: &str| {
        let mut pool: Vec<&ObjectSpec> = family.iter().filter(|o| wanted(o.class)).collect();
        if pool.len() < n {
            return Err(MmgpdError::config(
                "pile.dropped",
                format!(
                    "{source} has {} {what} objects, the pile needs {n}: lower pile.dropped or \
                     pile.large, or add objects",
                    pool.len()
                ),
            ));
        }
        pool.shuffle(&mut rng);
        Ok(pool.into_iter().take(n).cloned().collect::<Vec<_>>())
    };
    let dropped = pick(
        &|c| c != SizeClass::Large,
        config.dropped,
        "small or medium",
    )?;
    let large = pick(&|c| c == SizeClass::Large, config.large, "large")?;

    let mut assets = String::new();
    let mut bodies = String::new();
    let mut files = Vec::new();
    let mut height = 0.0;
    let mut objects = Vec::new();
    for (i, object) in dropped.iter().enumerate() {
        let prefix = format!("p{i}_");
        let x = rng.random_range(-config.box_half..config.box_half);
        let y = rng.random_range(-config.box_half..config.box_half);
        let q = UnitQuaternion::from_euler_angles(
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        // Stacked in the box, each clear of the one below whatever its orientation.
        let extent = object.largest_extent();
        height += 0.5 * extent + 0.005;
        assets.push_str(&object.assets_xml(&prefix));
        bodies.push_str(&object.body_xml(
            &Pile::body_name(i),
            &prefix,
            [x, y, height],
            [q.w, q.i, q.j, q.k],
        ));
        height += 0.5 * extent;
        files.extend(object.asset_files(&prefix)?);
        objects.push(object.clone());
    }
    let phase = rng.random_range(0.0..std::f64::consts::TAU);
    for (k, object) in large.iter().enumerate() {
        let i = dropped.len() + k;
        let prefix = format!("p{i}_");
        let angle = phase + std::f64::consts::TAU * k as f64 / large.len() as f64;
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, rng.random_range(0.0..1.0));
        let [x, y] = [
            config.ring_radius * angle.cos(),
            config.ring_radius * angle.sin(),
        ];
        assets.push_str(&object.assets_xml(&prefix));
        bodies.push_str(&object.body_xml(
            &Pile::body_name(i),
            &prefix,
            [x, y, 0.5 * object.largest_extent() + 0.002],
            [yaw.w, yaw.i, yaw.j, yaw.k],
        ));
        files.extend(object.asset_files(&prefix)?);
        objects.push(object.clone());
    }
    // The box: four walls on a mocap body round the drop zone, touching objects only (bit 4),
    // lifted away once the objects inside have settled, as the seed dumps a box.
    let wall = config.box_half + 0.01;
    let walls: String = [(wall, 0.0, 0.005, wall), (-wall, 0.0, 0.005, wall), (0.0, wall, wall, 0.005), (0.0, -wall, wall, 0.005)]
        .iter()
        .map(|(x, y, hx, hy)| {
            format!(
                r#"<geom type="box" pos="{x} {y} 0.25" size="{hx} {hy} 0.25" contype="4" conaffinity="4" group="3" rgba="0.5 0.5 0.6 0.3"/>"#
            )
        })
        .collect();
    bodies.push_str(&format!(
        r#"<body name="{BOX_BODY}" mocap="true">{walls}</body>"#
    ));
    let model = load_arm_hand_scene(&assets, &bodies, &files)
        .map_err(|e| MmgpdError::object("pile", e.to_string()))?;
    let body_ids = (0..objects.len())
        .map(|i| {
            find(&model, MjtObjBase::mjOBJ_BODY, &Pile::body_name(i))
                .map_err(|e| MmgpdError::Hand(e.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let box_body = find(&model, MjtObjBase::mjOBJ_BODY, BOX_BODY)
        .map_err(|e| MmgpdError::Hand(e.to_string()))?;
    let box_mocap = model.body_mocapid()[box_body] as usize;
    let mut data = MjData::new(model.clone());
    ArmHand::new(&model)
        .map_err(|e| MmgpdError::Hand(e.to_string()))?
        .place(&mut data, ARM_HOME);
    data.forward();
    let steps = (config.settle_seconds / model.opt().timestep).round() as usize;
    for _ in 0..steps {
        data.step();
    }
    data.mocap_pos_mut()[box_mocap] = [0.0, 0.0, 10.0];
    for _ in 0..steps {
        data.step();
    }
    // An object that left the table (a mug or a can rolls) is put back next to the pile in
    // the direction it left, as the seed puts back an object that leaves the workspace, and
    // the pile settles again.
    let on_table = |p: [f64; 3]| {
        p[0].abs() <= config.table_half[0] && p[1].abs() <= config.table_half[1] && p[2] > 0.0
    };
    let mut put_back = 0;
    let rounds = PUT_BACK_ROUNDS + UPRIGHT_ROUNDS;
    for round in 0..=rounds {
        let off: Vec<usize> = (0..body_ids.len())
            .filter(|&i| !on_table(data.xpos()[body_ids[i]]))
            .collect();
        if off.is_empty() {
            break;
        }
        if round == rounds {
            let i = off[0];
            let [x, y, z] = data.xpos()[body_ids[i]];
            return Err(MmgpdError::object(
                &objects[i].name,
                format!(
                    "in pile {seed}, it left the table's ±{:.2} × ±{:.2} m again after being put \
                     back {rounds} times (now at ({x:.3}, {y:.3}, {z:.3})): enlarge \
                     pile.table_half or shrink pile.box_half",
                    config.table_half[0], config.table_half[1]
                ),
            ));
        }
        put_back += off.len();
        for &i in &off {
            let joint = model.body_jntadr()[body_ids[i]] as usize;
            let (qpos, dof) = (
                model.jnt_qposadr()[joint] as usize,
                model.jnt_dofadr()[joint] as usize,
            );
            let [x, y, _] = data.xpos()[body_ids[i]];
            let r = x.hypot(y).max(1e-9);
            let back = config.box_half + 0.5 * objects[i].largest_extent();
            data.qpos_mut()[qpos..qpos + 3].copy_from_slice(&[
                back * x / r,
                back * y / r,
                0.5 * objects[i].largest_extent() + 0.01,
            ]);
            if round >= PUT_BACK_ROUNDS {
                data.qpos_mut()[qpos + 3..qpos + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
            }
            data.qvel_mut()[dof..dof + 6].fill(0.0);
        }
        data.forward();
        for _ in 0..steps {
            data.step();
        }
    }
    Ok(Pile {
        objects,
        model,
        settled: data,
        bodies: body_ids,
        put_back,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_pile_and_another_seed_another() {
        let config = PileConfig::default();
        let a = build_pile(&config, 7).unwrap();
        let b = build_pile(&config, 7).unwrap();
        let c = build_pile(&config, 8).unwrap();
        assert_eq!(a.objects.len(), 13);
        assert_eq!(a.objects, b.objects);
        assert_eq!(a.positions(), b.positions());
        assert_ne!(a.positions(), c.positions());
        let large = a
            .objects
            .iter()
            .filter(|o| o.class == SizeClass::Large)
            .count();
        assert_eq!(large, 3);
        // The dropped objects piled up near the centre, the large ones stand round it.
        for (o, p) in a.objects.iter().zip(a.positions()) {
            let r = p[0].hypot(p[1]);
            if o.class == SizeClass::Large {
                assert!((r - config.ring_radius).abs() < 0.05, "{}: {r}", o.name);
            } else {
                assert!(r < config.ring_radius, "{}: {r}", o.name);
            }
        }
    }

    #[test]
    fn a_pile_of_a_users_own_meshes_is_built_and_too_few_of_them_are_named() {
        let dir = tempfile::tempdir().unwrap();
        // Two 4 cm cubes as OBJ files, in millimetres.
        let mut cube = String::new();
        for x in [-20, 20] {
            for y in [-20, 20] {
                for z in [-20, 20] {
                    cube.push_str(&format!("v {x} {y} {z}\n"));
                }
            }
        }
        for f in [
            "1 2 4 3", "5 7 8 6", "1 5 6 2", "3 4 8 7", "1 3 7 5", "2 6 8 4",
        ] {
            cube.push_str(&format!("f {f}\n"));
        }
        std::fs::write(dir.path().join("a.obj"), &cube).unwrap();
        std::fs::write(dir.path().join("b.obj"), &cube).unwrap();
        std::fs::write(
            dir.path().join("objects.toml"),
            "[[object]]\nfile = \"a.obj\"\nmass = 0.1\nscale = 0.001\n\n\
             [[object]]\nfile = \"b.obj\"\nmass = 0.2\nscale = 0.001\n",
        )
        .unwrap();
        let config = PileConfig {
            dropped: 2,
            large: 0,
            objects_dir: dir.path().display().to_string(),
            ..PileConfig::default()
        };
        let pile = build_pile(&config, 1).unwrap();
        let mut masses: Vec<f64> = pile.objects.iter().map(|o| o.mass).collect();
        masses.sort_by(f64::total_cmp);
        assert_eq!(masses, [0.1, 0.2]);
        for p in pile.positions() {
            assert!(p[0].abs() < 0.4 && p[1].abs() < 0.4 && p[2] > 0.0, "{p:?}");
        }
        let three = PileConfig {
            dropped: 3,
            ..config
        };
        let Err(err) = build_pile(&three, 1) else {
            panic!("a pile of three was built from two objects");
        };
        let err = err.to_string();
        assert!(
            err.contains("pile.dropped") && err.contains("has 2"),
            "{err}"
        );
    }

    #[test]
    fn a_pile_whose_rolling_object_leaves_again_settles_once_it_is_stood_upright() {
        // Pile 21 of the shipped config: a held-out object on its side left the table again
        // after each of the first three put-backs (the clutter run stopped there).
        let pile = build_pile(&PileConfig::default(), 21).unwrap();
        assert!(pile.put_back > PUT_BACK_ROUNDS, "{}", pile.put_back);
        for p in pile.positions() {
            assert!(
                p[0].abs() <= 0.4 && p[1].abs() <= 0.4 && p[2] > 0.0,
                "{p:?}"
            );
        }
    }

    #[test]
    fn a_pile_that_does_not_fit_the_table_is_named() {
        let config = PileConfig {
            table_half: [0.25, 0.4],
            ..PileConfig::default()
        };
        let Err(err) = build_pile(&config, 0) else {
            panic!("a pile wider than its table was built");
        };
        let err = err.to_string();
        assert!(
            err.contains("pile.table_half") && err.contains("enlarge table_half"),
            "{err}"
        );
        let crowded = PileConfig {
            ring_radius: 0.09,
            ..PileConfig::default()
        };
        let err = crowded.validate().unwrap_err().to_string();
        assert!(err.contains("pile.ring_radius"), "{err}");
    }
}
