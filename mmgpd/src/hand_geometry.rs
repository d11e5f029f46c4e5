//! The open hand of each grasp type as boxes in the palm frame, measured from the hand's MJCF
//! (`envs/assets/adaptive_hand.xml`) in the type's mode, for GEN's pruning (§3.3.1): a type is
//! feasible at a candidate where its open hand holds no cloud point and does not reach below
//! the table, and its closing region holds enough points. Which types must be feasible for a
//! candidate to be kept is the dataset's `keep` rule (`dataset.rs`).
//!
//! Palm frame: origin at the centre of the palm's surface (the seed's p), z the approach, x the
//! closing direction (thumb on −x), as `HAND_XML` and GEN's candidate frames.

use std::collections::HashMap;

use garla_envs::EnvError;
use garla_envs::adaptive_hand::{FINGER_LINKS, HandMode, SpreadJoints, load_hand_scene};
use garla_envs::model::find;
use garla_grasps::{GripperBox, GripperModel, KdTree, PointCloud, PruneReason};
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Vector3};

use crate::MmgpdError;
use crate::grasp_type::{GraspType, Grip};

/// How far outside its links an open finger's box reaches, metres: the depth cameras' noise
/// and the links' swing while the spread actuator settles.
const MARGIN: f64 = 0.002;

/// How far the open hand may reach below the table's surface and still be feasible, metres:
/// fingertips that start on the table slide along it as the fingers close (the hand tests of
/// `garla_envs::adaptive_hand` pinch a 2 cm cube so), and the open tip's box is a little larger
/// than the tip.
const TABLE_TOLERANCE: f64 = 0.003;

/// The boxes before the fingers' in an open hand's list: the palm and the two knuckles.
const OPEN_HAND_FIXED_BOXES: usize = 3;

/// The open hand of one grasp type, ready for point tests.
#[derive(Debug, Clone)]
pub struct TypeGeometry {
    /// The grasp type.
    pub grasp_type: GraspType,
    /// The palm, the knuckles and every link of the open fingers, palm frame.
    pub solid: Vec<GripperBox>,
    /// The region the closing fingers sweep around the candidate point, palm frame.
    pub closing_region: GripperBox,
    model: GripperModel,
}

/// Why a candidate pose was dropped for one type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pruned {
    /// A cloud point inside the open hand, or too few in its closing region.
    Cloud(PruneReason),
    /// The open hand reaches below the table's plane.
    Table,
}

impl TypeGeometry {
    /// Tests this type's open hand at candidate point `c` with hand axes `rotation` (columns:
    /// closing, spread, approach; the cloud's frame, z up, the table at `table_z`).
    pub fn check(
        &self,
        cloud: &PointCloud,
        tree: &KdTree,
        c: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        table_z: f64,
        min_points: usize,
    ) -> Result<usize, Pruned> {
        let palm = self
            .grasp_type
            .palm_position(c, &rotation.column(2).into_owned());
        let lowest = self
            .solid
            .iter()
            .map(|b| lowest_corner(b, &palm, rotation))
            .fold(f64::INFINITY, f64::min);
        if lowest < table_z - TABLE_TOLERANCE {
            return Err(Pruned::Table);
        }
        self.model
            .check(cloud, tree, &palm, rotation, min_points)
            .map_err(Pruned::Cloud)
    }
}

/// The world height of a box's lowest corner with the palm at `palm`, axes `rotation`.
fn lowest_corner(b: &GripperBox, palm: &Vector3<f64>, rotation: &Matrix3<f64>) -> f64 {
    let centre = palm + rotation * Vector3::from(b.centre);
    let reach: f64 = (0..3).map(|k| (rotation[(2, k)] * b.half[k]).abs()).sum();
    centre.z - reach
}

/// The five types' open hands, measured once from the model.
#[derive(Debug, Clone)]
pub struct HandGeometry {
    types: Vec<TypeGeometry>,
}

impl HandGeometry {
    /// Measures the open hand in each mode from the hand's MJCF.
    pub fn measure() -> Result<Self, MmgpdError> {
        let mut by_mode = HashMap::new();
        for mode in HandMode::ALL {
            by_mode.insert(mode, open_hand_boxes(mode)?);
        }
        let types = GraspType::ALL
            .into_iter()
            .map(|t| {
                let solid = by_mode[&t.mode()].clone();
                let closing_region = closing_region(t, &solid);
                let model = GripperModel::from_boxes(&solid, &closing_region);
                TypeGeometry {
                    grasp_type: t,
                    solid,
                    closing_region,
                    model,
                }
            })
            .collect();
        Ok(HandGeometry { types })
    }

    /// The geometry of type `t`.
    pub fn of(&self, t: GraspType) -> &TypeGeometry {
        &self.types[t.index()]
    }

    /// Tests every type at one candidate, in [`GraspType::ALL`]'s order.
    pub fn check_each(
        &self,
        cloud: &PointCloud,
        tree: &KdTree,
        c: &Vector3<f64>,
        rotation: &Matrix3<f64>,
        table_z: f64,
        min_points: usize,
    ) -> [Result<usize, Pruned>; 5] {
        std::array::from_fn(|i| self.types[i].check(cloud, tree, c, rotation, table_z, min_points))
    }
}

/// The palm's and knuckles' boxes and one box round each link of the open fingers in `mode`,
/// palm frame, from the model's kinematics (the hand at the origin, unrotated, fingers open).
fn open_hand_boxes(mode: HandMode) -> Result<Vec<GripperBox>, MmgpdError> {
    let model = load_hand_scene("").map_err(|e| MmgpdError::Hand(e.to_string()))?;
    let mut data = MjData::new(model.clone());
    data.mocap_pos_mut()[0] = [0.0; 3];
    data.mocap_quat_mut()[0] = [1.0, 0.0, 0.0, 0.0];
    let hand = |e: EnvError| MmgpdError::Hand(e.to_string());
    SpreadJoints::new(&model)
        .map_err(hand)?
        .set(&mut data, mode.spread());
    data.forward();
    let geom = |name: &str| find(&model, MjtObjBase::mjOBJ_GEOM, name).map_err(hand);
    let mut boxes = Vec::new();
    for name in ["palm", "b_knuckle", "c_knuckle"] {
        let g = geom(name)?;
        let centre = data.geom_xpos()[g];
        let rotation = Matrix3::from_row_slice(&data.geom_xmat()[g]);
        let size = model.geom_size()[g];
        let half: [f64; 3] =
            std::array::from_fn(|k| (0..3).map(|j| (rotation[(k, j)] * size[j]).abs()).sum());
        boxes.push(GripperBox::new(centre, half));
    }
    for link in FINGER_LINKS.iter().flatten() {
        let g = geom(link)?;
        let centre = Vector3::from(data.geom_xpos()[g]);
        let axis = Matrix3::from_row_slice(&data.geom_xmat()[g])
            .column(2)
            .into_owned();
        let [radius, half_length, _] = model.geom_size()[g];
        let (a, e) = (centre - axis * half_length, centre + axis * half_length);
        let lower = a.inf(&e).add_scalar(-(radius + MARGIN));
        let upper = a.sup(&e).add_scalar(radius + MARGIN);
        boxes.push(GripperBox::new(
            ((lower + upper) / 2.0).into(),
            ((upper - lower) / 2.0).into(),
        ));
    }
    Ok(boxes)
}

/// The region a type's closing fingers sweep round the candidate point: between the open
/// fingers' inner faces across x and y, and along the approach from the palm to the fingertips
/// for an encompassing grip, from half-way to the fingertips for a fingertip grip.
fn closing_region(t: GraspType, solid: &[GripperBox]) -> GripperBox {
    let fingers = &solid[OPEN_HAND_FIXED_BOXES..];
    let reach = fingers
        .iter()
        .map(|b| b.centre[2] + b.half[2])
        .fold(0.0, f64::max);
    let across = fingers
        .iter()
        .map(|b| (b.centre[1].abs() - b.half[1]).max(0.0))
        .fold(0.0, f64::max);
    let (z0, z1) = match t.grip() {
        Grip::Encompassing => (0.0, 0.6 * reach),
        Grip::Fingertip => (0.4 * reach, reach),
    };
    GripperBox::new(
        [0.0, 0.0, (z0 + z1) / 2.0],
        [0.045, across.max(0.02), (z1 - z0) / 2.0],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_boxes_hold_the_open_fingers_as_the_model_file_gives_them() {
        let geometry = HandGeometry::measure().unwrap();
        for t in GraspType::ALL {
            let solid = &geometry.of(t).solid;
            let extent = |k: usize, sign: f64| {
                solid
                    .iter()
                    .map(|b| sign * b.centre[k] + b.half[k])
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            // The open thumb's tip: x = −103.0 mm, 90.2 mm out of the palm, radius 11 mm.
            let outer = 0.011 + MARGIN;
            assert!(
                (extent(2, 1.0) - (0.0902 + outer)).abs() < 0.001,
                "{t}: reach"
            );
            assert!(
                (extent(0, -1.0) - (0.1030 + outer)).abs() < 0.001,
                "{t}: thumb"
            );
            // The palm: 3 cm deep behind the surface.
            assert!((extent(2, -1.0) - 0.06).abs() < 1e-9, "{t}: palm");
        }
        // B's open fingertip turns with the spread about the knuckle at y = 36.5 mm.
        let tip_y = |t: GraspType| {
            // Boxes: palm, two knuckles, then A's, B's and C's links, proximal first.
            let b = &geometry.of(t).solid[8];
            b.centre[1]
        };
        assert!(tip_y(GraspType::Pincher) > tip_y(GraspType::BasicPower));
        assert!(tip_y(GraspType::WidePower) < tip_y(GraspType::BasicPower));
    }

    #[test]
    fn on_a_small_cube_the_power_types_reach_below_the_table_and_the_fingertip_types_do_not() {
        let geometry = HandGeometry::measure().unwrap();
        // A 2 cm cube's top face approached from above: at d_e the open fingers (9 cm long)
        // reach through the table, at d_f they clear it. Approached sideways at mid-height the
        // palm (6 cm half-width) reaches the table for every type.
        let cloud = PointCloud::new(cube_top(0.01), vec![Vector3::new(0.0, 0.0, 1.0)]).unwrap();
        let tree = KdTree::new(&cloud.points);
        let down = Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]);
        let c = Vector3::new(0.0, 0.0, 0.02);
        let each = geometry.check_each(&cloud, &tree, &c, &down, 0.0, 5);
        for (t, result) in GraspType::ALL.into_iter().zip(each) {
            match t.grip() {
                Grip::Encompassing => assert_eq!(result, Err(Pruned::Table), "{t}"),
                Grip::Fingertip => assert!(matches!(result, Ok(n) if n >= 5), "{t}"),
            }
        }
        let sideways = Matrix3::from_columns(&[Vector3::z(), -Vector3::y(), Vector3::x()]);
        let side = Vector3::new(-0.01, 0.0, 0.01);
        let each = geometry.check_each(&cloud, &tree, &side, &sideways, 0.0, 0);
        assert!(each.iter().all(|r| *r == Err(Pruned::Table)), "{each:?}");
    }

    /// Points 2 mm apart on the top face of a cube of half-size `h` standing on z = 0.
    fn cube_top(h: f64) -> Vec<Vector3<f64>> {
        let n = (2.0 * h / 0.002) as i32;
        (0..=n)
            .flat_map(|i| (0..=n).map(move |j| (i, j)))
            .map(|(i, j)| {
                Vector3::new(
                    -h + 0.002 * f64::from(i),
                    -h + 0.002 * f64::from(j),
                    2.0 * h,
                )
            })
            .collect()
    }
}
