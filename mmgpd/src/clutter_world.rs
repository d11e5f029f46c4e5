//! The clutter trial's world in MuJoCo (§3.5; issue 25 item 7): a settled pile on the table,
//! the arm carrying the hand beside it (`garla_envs::arm_hand`), two depth views of the
//! objects 54° apart, the decision of [`crate::decide`], and a robot that plans and executes a
//! grasp: inverse kinematics to the pre-grasp (back along the approach) and the grasp, each
//! checked for collisions in the scene as it is; then approach, close, lift, carry to the bin,
//! open, back to the parked posture. What happened is judged from the objects' positions.
//!
//! What is not the seed's: the arm's path is straight in joint space to the pre-grasp and
//! straight in space along the approach and the lift, checked for collisions at its ends only
//! (the seed plans with MoveIt); the cameras see the objects' geoms only, so the table is
//! removed exactly and the arm never occludes.

use std::collections::HashMap;

use garla_envs::adaptive_hand::{HandData, HandGrip, SPREAD_ACTUATOR, SpreadJoints};
use garla_envs::arm_hand::{ARM_HOME, ArmHand, BIN_CENTRE, BIN_HALF, BIN_HEIGHT};
use garla_envs::ik::IkOptions;
use garla_envs::osc::Pose;
use garla_envs::perception::CameraConfig;
use garla_grasps::{GenConfig, KdTree, PointCloud};
use mujoco_rs::prelude::*;
use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
pub use crate::clutter_settings::{RobotConfig, SceneViews};
use crate::clutter_trial::{ClutterWorld, FailedGrasp, FailureCause, GraspResult, Proposal};
use crate::decide::{Decision, DecisionConfig, Scorer, decide};
use crate::grasp_type::GraspType;
use crate::hand_geometry::HandGeometry;
use crate::pile::{Pile, PileConfig};
use crate::views::{PAIR_ANGLE_DEG, ViewPose, cast_view};
pub use release::{CARRY_HEIGHT, LOWEST_PALM, StrayLanding};

/// Why the proposals a trial asked about were or were not reachable.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReachCounts {
    /// Reachable.
    pub reachable: usize,
    /// No inverse-kinematics solution for the pre-grasp.
    pub no_pregrasp_solution: usize,
    /// None for the grasp, from the pre-grasp.
    pub no_grasp_solution: usize,
    /// The robot at the pre-grasp touches the scene.
    pub pregrasp_collides: usize,
    /// The robot at the grasp goes into the table or another object, or the hand too deep
    /// into the target.
    pub grasp_collides: usize,
}

/// What one executed grasp did, object by object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExecutionDetail {
    /// The type.
    pub grasp_type: GraspType,
    /// The object aimed at (the one the candidate point is on).
    pub target: String,
    /// Its size class.
    pub class: crate::objects::SizeClass,
    /// Its mass, kg.
    pub mass: f64,
    /// Whether the hand touched it once the fingers had closed.
    pub touched: bool,
    /// Objects that came up with the lift.
    pub lifted: usize,
    /// Of them, those still up when the hand was over the bin, before it opened.
    pub carried: usize,
    /// Objects that reached the bin.
    pub arrived: usize,
    /// The palm's distance from its planned grasp pose when the fingers closed, metres.
    pub tracking_error: f64,
    /// The palm's height above the bin's rim when the fingers opened, metres (0 in reports
    /// written before it was recorded).
    #[serde(default)]
    pub palm_above_rim: f64,
    /// Where each lifted object that missed the bin came to rest (before it was put back;
    /// empty in reports written before it was recorded).
    #[serde(default)]
    pub strays: Vec<StrayLanding>,
}

/// A grasp's joint plan, found by [`ClutterWorld::reachable`].
#[derive(Debug, Clone, Copy)]
struct Plan {
    pre: [f64; 6],
    grasp: [f64; 6],
    pre_pose: Pose,
    grasp_pose: Pose,
}

/// The scene, the robot and the decision of one clutter trial.
pub struct MujocoClutterWorld<'a> {
    pile: &'a Pile,
    data: HandData,
    scratch: HandData,
    arm: ArmHand,
    spread: SpreadJoints,
    /// Per body: part of the robot; part of the hand.
    robot_body: Vec<bool>,
    hand_body: Vec<bool>,
    /// Per body: the pile object it is, if any.
    object_of_body: Vec<Option<usize>>,
    in_bin: Vec<bool>,
    geometry: &'a HandGeometry,
    scorer: Scorer<'a>,
    generator: GenConfig,
    min_closing_points: usize,
    types: Vec<GraspType>,
    views: SceneViews,
    robot: RobotConfig,
    table_half: [f64; 2],
    seed: u64,
    decisions: u64,
    /// The last decision and the object each of its candidates is on.
    decision: Option<(Decision, Vec<usize>)>,
    plans: HashMap<(usize, GraspType), Plan>,
    put_back: usize,
    reach: ReachCounts,
    details: Vec<ExecutionDetail>,
}

/// What a world is made of apart from its pile.
pub struct WorldParts<'a> {
    /// The five types' open hands.
    pub geometry: &'a HandGeometry,
    /// How candidates are rated.
    pub scorer: Scorer<'a>,
    /// GEN's settings (`num_centroids` is set per generation).
    pub generator: GenConfig,
    /// A type's closing region must hold this many points.
    pub min_closing_points: usize,
    /// The types the system may use.
    pub types: Vec<GraspType>,
    /// The cameras.
    pub views: SceneViews,
    /// The robot.
    pub robot: RobotConfig,
}

fn hand_error(e: impl std::fmt::Display) -> MmgpdError {
    MmgpdError::Hand(e.to_string())
}

impl<'a> MujocoClutterWorld<'a> {
    /// A world on a copy of the settled `pile` (built with `pile_config`) of `seed`.
    pub fn new(
        pile: &'a Pile,
        pile_config: &PileConfig,
        seed: u64,
        parts: WorldParts<'a>,
    ) -> Result<Self, MmgpdError> {
        let model = pile.model.clone();
        let arm = ArmHand::new(&model).map_err(hand_error)?;
        let spread = SpreadJoints::new(&model).map_err(hand_error)?;
        let base = garla_envs::model::find(&model, MjtObjBase::mjOBJ_BODY, "arm_base")
            .map_err(hand_error)?;
        let hand =
            garla_envs::model::find(&model, MjtObjBase::mjOBJ_BODY, "hand").map_err(hand_error)?;
        let nbody = model.ffi().nbody as usize;
        let descends = |body: usize, root: usize| {
            let mut b = body;
            loop {
                if b == root {
                    return true;
                }
                if b == 0 {
                    return false;
                }
                b = model.body_parentid()[b] as usize;
            }
        };
        let robot_body = (0..nbody).map(|b| descends(b, base)).collect();
        let hand_body = (0..nbody).map(|b| descends(b, hand)).collect();
        let mut object_of_body = vec![None; nbody];
        for (i, &b) in pile.bodies.iter().enumerate() {
            object_of_body[b] = Some(i);
        }
        let data = pile.settled.clone();
        let scratch = pile.settled.clone();
        let objects = pile.objects.len();
        Ok(MujocoClutterWorld {
            pile,
            data,
            scratch,
            arm,
            spread,
            robot_body,
            hand_body,
            object_of_body,
            in_bin: vec![false; objects],
            geometry: parts.geometry,
            scorer: parts.scorer,
            generator: parts.generator,
            min_closing_points: parts.min_closing_points,
            types: parts.types,
            views: parts.views,
            robot: parts.robot,
            table_half: pile_config.table_half,
            seed,
            decisions: 0,
            decision: None,
            plans: HashMap::new(),
            put_back: 0,
            reach: ReachCounts::default(),
            details: Vec::new(),
        })
    }

    /// The live state (for pictures and tests).
    pub fn data(&self) -> &HandData {
        &self.data
    }

    /// Objects in the bin.
    pub fn objects_in_bin(&self) -> usize {
        self.in_bin.iter().filter(|&&b| b).count()
    }

    fn position(&self, object: usize) -> Vector3<f64> {
        Vector3::from(self.data.xpos()[self.pile.bodies[object]])
    }

    fn on_table(&self, object: usize) -> bool {
        let p = self.position(object);
        !self.in_bin[object]
            && p.x.abs() <= self.table_half[0] + 0.05
            && p.y.abs() <= self.table_half[1] + 0.05
            && p.z > -0.05
    }

    fn inside_bin(&self, object: usize) -> bool {
        let p = self.position(object);
        (p.x - BIN_CENTRE[0]).abs() <= BIN_HALF + 0.01
            && (p.y - BIN_CENTRE[1]).abs() <= BIN_HALF + 0.01
            && p.z < BIN_HEIGHT + 0.1
    }

    /// The two views of the objects on the table, fused, with each point's object; `None`
    /// where the cameras see none (an object left out of view: no grasp is proposed).
    fn capture(&mut self) -> Result<Option<(PointCloud, Vec<usize>)>, MmgpdError> {
        let v = self.views.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ (self.decisions << 20) ^ 0xc1u64);
        let camera = CameraConfig {
            offset: [0.0; 3],
            width: v.width,
            height: v.height,
            fov_y_deg: v.fov_y_deg,
        };
        let on_table: Vec<bool> = (0..self.pile.objects.len())
            .map(|i| self.on_table(i))
            .collect();
        let model = self.pile.model.clone();
        let object_of_geom = |geom: usize| self.object_of_body[model.geom_bodyid()[geom] as usize];
        let object_of_geom: Vec<Option<usize>> = (0..model.ffi().ngeom as usize)
            .map(object_of_geom)
            .collect();
        let (mut points, mut owners, mut origins) = (Vec::new(), Vec::new(), Vec::new());
        for azimuth in [v.azimuth_deg, v.azimuth_deg + PAIR_ANGLE_DEG] {
            let view = cast_view(
                &mut self.data,
                &ViewPose {
                    centre: Vector3::new(0.0, 0.0, 0.05),
                    distance: v.distance,
                    azimuth_deg: azimuth,
                    elevation_deg: v.elevation_deg,
                },
                &camera,
                v.depth_noise,
                &mut rng,
                &mut |geom| object_of_geom[geom].is_some_and(|o| on_table[o]),
            );
            owners.extend(view.geoms.iter().map(|&g| object_of_geom[g].expect("kept")));
            points.extend(view.points);
            origins.push(view.origin);
        }
        if points.is_empty() {
            return Ok(None);
        }
        let cloud = PointCloud::new(points, origins)
            .map_err(|e| MmgpdError::object("pile", format!("the scene's views: {e}")))?;
        Ok(Some((cloud, owners)))
    }

    /// Robot contacts in the scratch state: the deepest with anything, and the deepest of an
    /// arm link (not the hand) or of the hand with anything but `target`.
    fn robot_contacts(&self, target: Option<usize>) -> (f64, f64) {
        let model = &self.pile.model;
        let (mut any, mut other) = (0.0f64, 0.0f64);
        for c in self.scratch.contact() {
            let (b1, b2) = (
                model.geom_bodyid()[c.geom1 as usize] as usize,
                model.geom_bodyid()[c.geom2 as usize] as usize,
            );
            let (robot, thing) = match (self.robot_body[b1], self.robot_body[b2]) {
                (true, false) => (b1, b2),
                (false, true) => (b2, b1),
                _ => continue,
            };
            let depth = -c.dist;
            any = any.max(depth);
            let on_target = self.hand_body[robot] && self.object_of_body[thing] == target;
            if !on_target {
                other = other.max(depth);
            }
        }
        (any, other)
    }

    /// Puts the scratch state at the live one with the arm at `q` and the fingers spread for
    /// `grasp_type`, kinematics and contacts computed.
    fn pose_scratch(&mut self, q: [f64; 6], grasp_type: GraspType) {
        self.scratch.qpos_mut().copy_from_slice(self.data.qpos());
        self.arm.place(&mut self.scratch, q);
        self.spread
            .set(&mut self.scratch, grasp_type.mode().spread());
        self.scratch.forward();
    }

    fn solve(&mut self, target: &Pose, initial: [f64; 6]) -> Option<[f64; 6]> {
        self.arm
            .solve(&mut self.scratch, target, initial, &IkOptions::default())
            .ok()
    }

    /// Steps the live state `seconds` with the arm servoed from its posture to `to` along a
    /// smooth joint path, `grip` acting on the fingers.
    fn move_arm(&mut self, grip: &mut HandGrip, to: [f64; 6], seconds: f64) {
        let from = self.arm.posture(&self.data);
        let steps = (seconds / self.pile.model.opt().timestep).round().max(1.0) as usize;
        for i in 1..=steps {
            let s = i as f64 / steps as f64;
            let s = s * s * (3.0 - 2.0 * s);
            let q = std::array::from_fn(|j| from[j] + (to[j] - from[j]) * s);
            self.arm.command(&mut self.data, q);
            grip.step(&mut self.data);
        }
    }

    /// [`Self::move_arm`] at the configured joint speed (at least `min_seconds`).
    fn move_arm_at_speed(&mut self, grip: &mut HandGrip, to: [f64; 6], min_seconds: f64) {
        let from = self.arm.posture(&self.data);
        let largest = from
            .iter()
            .zip(&to)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        self.move_arm(
            grip,
            to,
            (largest / self.robot.joint_speed).max(min_seconds),
        );
    }

    /// Moves the palm in a straight line from `start` to `end`, keeping `start`'s rotation, in
    /// six waypoints (inverse kinematics from each to the next); false where a waypoint has no
    /// solution.
    fn move_line(&mut self, grip: &mut HandGrip, start: &Pose, end: Vector3<f64>) -> bool {
        const WAYPOINTS: usize = 6;
        let mut q = self.arm.posture(&self.data);
        for k in 1..=WAYPOINTS {
            let s = k as f64 / WAYPOINTS as f64;
            let target = Pose {
                position: start.position + (end - start.position) * s,
                rotation: start.rotation,
            };
            let Some(next) = self.solve(&target, q) else {
                return false;
            };
            self.move_arm(grip, next, 0.15);
            q = next;
        }
        true
    }

    fn hand_touches(&self, object: usize) -> bool {
        let model = &self.pile.model;
        self.data.contact().iter().any(|c| {
            let (b1, b2) = (
                model.geom_bodyid()[c.geom1 as usize] as usize,
                model.geom_bodyid()[c.geom2 as usize] as usize,
            );
            (self.hand_body[b1] && self.object_of_body[b2] == Some(object))
                || (self.hand_body[b2] && self.object_of_body[b1] == Some(object))
        })
    }

    /// Puts every object that left the table (and is not in the bin) back at the table's edge
    /// where it left, as the seed does, and lets the scene settle.
    fn put_back_strays(&mut self, grip: &mut HandGrip) {
        let model = self.pile.model.clone();
        let mut moved = false;
        for i in 0..self.pile.objects.len() {
            if self.in_bin[i] || self.on_table(i) {
                continue;
            }
            let half = 0.5 * self.pile.objects[i].largest_extent();
            let p = self.position(i);
            let clamp = |v: f64, limit: f64| v.clamp(-(limit - half - 0.02), limit - half - 0.02);
            let joint = model.body_jntadr()[self.pile.bodies[i]] as usize;
            let (qpos, dof) = (
                model.jnt_qposadr()[joint] as usize,
                model.jnt_dofadr()[joint] as usize,
            );
            self.data.qpos_mut()[qpos..qpos + 3].copy_from_slice(&[
                clamp(p.x, self.table_half[0]),
                clamp(p.y, self.table_half[1]),
                half + 0.01,
            ]);
            self.data.qvel_mut()[dof..dof + 6].fill(0.0);
            self.put_back += 1;
            moved = true;
        }
        if moved {
            self.data.forward();
            self.move_arm(grip, ARM_HOME, 1.0);
        }
    }

    /// Objects put back on the table after leaving it.
    pub fn put_back(&self) -> usize {
        self.put_back
    }

    /// Why proposals were or were not reachable, so far.
    pub fn reach_counts(&self) -> ReachCounts {
        self.reach
    }

    /// Every executed grasp's detail, in order.
    pub fn details(&self) -> &[ExecutionDetail] {
        &self.details
    }
}

impl ClutterWorld for MujocoClutterWorld<'_> {
    fn objects_left(&self) -> usize {
        (0..self.pile.objects.len())
            .filter(|&i| self.on_table(i))
            .count()
    }

    fn objects_removed(&self) -> usize {
        self.objects_in_bin()
    }

    fn propose(&mut self, samples: usize) -> Result<Vec<Proposal>, MmgpdError> {
        let Some((cloud, owners)) = self.capture()? else {
            self.decision = None;
            return Ok(Vec::new());
        };
        let config = DecisionConfig {
            generator: GenConfig {
                num_centroids: samples,
                ..self.generator.clone()
            },
            min_closing_points: self.min_closing_points,
            table_z: 0.0,
            types: self.types.clone(),
        };
        let seed = self.seed.wrapping_mul(1_000_003) ^ self.decisions;
        self.decisions += 1;
        let decision = decide(&cloud, self.geometry, self.scorer, &config, seed)?;
        let tree = KdTree::new(&cloud.points);
        let on: Vec<usize> = decision
            .candidates
            .iter()
            .map(|c| owners[tree.nearest(&c.point, 1)[0].0])
            .collect();
        let proposals = decision
            .ranked
            .iter()
            .map(|&(candidate, grasp_type)| Proposal {
                candidate,
                grasp_type,
                probability: decision.candidates[candidate].scores[grasp_type.index()],
            })
            .collect();
        self.decision = Some((decision, on));
        self.plans.clear();
        Ok(proposals)
    }

    fn reachable(&mut self, proposal: &Proposal) -> Result<bool, MmgpdError> {
        let Some((decision, on)) = &self.decision else {
            return Ok(false);
        };
        let candidate = &decision.candidates[proposal.candidate];
        let target = on[proposal.candidate];
        let approach = candidate.rotation.column(2).into_owned();
        let grasp_pose = Pose {
            position: proposal
                .grasp_type
                .palm_position(&candidate.point, &approach),
            rotation: Rotation3::from_matrix_unchecked(candidate.rotation),
        };
        let pre_pose = Pose {
            position: grasp_pose.position - approach * self.robot.pregrasp_distance,
            ..grasp_pose
        };
        let Some(pre) = self.solve(&pre_pose, ARM_HOME) else {
            self.reach.no_pregrasp_solution += 1;
            return Ok(false);
        };
        let Some(grasp) = self.solve(&grasp_pose, pre) else {
            self.reach.no_grasp_solution += 1;
            return Ok(false);
        };
        self.pose_scratch(pre, proposal.grasp_type);
        if self.robot_contacts(None).0 > 0.001 {
            self.reach.pregrasp_collides += 1;
            return Ok(false);
        }
        self.pose_scratch(grasp, proposal.grasp_type);
        let (any, other) = self.robot_contacts(Some(target));
        if any > self.robot.placement_penetration || other > self.robot.placement_penetration {
            self.reach.grasp_collides += 1;
            return Ok(false);
        }
        self.reach.reachable += 1;
        self.plans.insert(
            (proposal.candidate, proposal.grasp_type),
            Plan {
                pre,
                grasp,
                pre_pose,
                grasp_pose,
            },
        );
        Ok(true)
    }

    fn execute(&mut self, proposal: &Proposal) -> Result<GraspResult, MmgpdError> {
        let Some(plan) = self
            .plans
            .get(&(proposal.candidate, proposal.grasp_type))
            .copied()
        else {
            return Err(MmgpdError::Hand(
                "execute was asked for a grasp reachable() did not plan".into(),
            ));
        };
        let target = self.decision.as_ref().map(|(_, on)| on[proposal.candidate]);
        let model = self.pile.model.clone();
        let start = target.map(|t| self.position(t));
        let mut grip = HandGrip::new(&model, self.robot.grip);
        self.data.ctrl_mut()[SPREAD_ACTUATOR] = proposal.grasp_type.mode().spread();
        self.move_arm_at_speed(&mut grip, plan.pre, 0.8);
        if !self.move_line(&mut grip, &plan.pre_pose, plan.grasp_pose.position) {
            self.move_arm(&mut grip, plan.grasp, 0.6);
        }
        self.move_arm(&mut grip, plan.grasp, 0.2);
        let before_close = target
            .zip(start)
            .map(|(t, at)| (self.position(t) - at, self.hand_touches(t)));
        // Close until the fingers stop (0.1 s without the targets moving).
        grip.close(&mut self.data);
        let dt = model.opt().timestep;
        let (patience, mut still) = ((0.1 / dt).round() as usize, 0usize);
        let mut last = self.data.act().to_vec();
        let mut touched_in_close = false;
        for _ in 0..(self.robot.close_seconds / dt).round() as usize {
            grip.step(&mut self.data);
            // Once touched, the contacts need not be read again.
            touched_in_close = touched_in_close || target.is_some_and(|t| self.hand_touches(t));
            let moved = self
                .data
                .act()
                .iter()
                .zip(&last)
                .any(|(a, b)| (a - b).abs() > 1e-5);
            still = if moved { 0 } else { still + 1 };
            last.copy_from_slice(self.data.act());
            if still >= patience {
                break;
            }
        }
        let touched_target = target.is_some_and(|t| self.hand_touches(t));
        if let (Some(t), Some(at), Some((moved, touching))) = (target, start, before_close) {
            let candidate = self
                .decision
                .as_ref()
                .map(|(d, _)| d.candidates[proposal.candidate].point);
            tracing::debug!(
                grasp_type = proposal.grasp_type.name(),
                target = %self.pile.objects[t].name,
                moved_before_close_mm = 1e3 * moved.norm(),
                touching_before_close = touching,
                touched_in_close,
                moved_by_close_mm = 1e3 * (self.position(t) - at - moved).norm(),
                touching_after_close = touched_target,
                candidate_to_centre_mm = candidate.map(|c| 1e3 * (c - at).norm()),
                "clutter grasp"
            );
        }
        let tracking_error = (self.arm.palm(&self.data).position - plan.grasp_pose.position).norm();
        let objects = self.pile.objects.len();
        let heights: Vec<f64> = (0..objects).map(|i| self.position(i).z).collect();
        let top = self.arm.palm(&self.data);
        let lift = top.position + Vector3::new(0.0, 0.0, self.robot.lift_height);
        if !self.move_line(&mut grip, &top, lift) {
            self.move_arm(&mut grip, plan.pre, 0.8);
        }
        self.move_arm(&mut grip, self.arm.posture(&self.data), 0.3);
        let lifted: Vec<usize> = (0..objects)
            .filter(|&i| {
                !self.in_bin[i] && self.position(i).z - heights[i] > 0.5 * self.robot.lift_height
            })
            .collect();
        let release = self.carry_and_release(&mut grip, &lifted);
        let arrived: Vec<usize> = (0..objects)
            .filter(|&i| !self.in_bin[i] && self.inside_bin(i))
            .collect();
        for &i in &arrived {
            self.in_bin[i] = true;
        }
        self.put_back_strays(&mut grip);
        let dropped = lifted.iter().any(|i| !arrived.contains(i));
        if let Some(t) = target {
            let object = &self.pile.objects[t];
            self.details.push(ExecutionDetail {
                grasp_type: proposal.grasp_type,
                target: object.name.clone(),
                class: object.class,
                mass: object.mass,
                touched: touched_target,
                lifted: lifted.len(),
                carried: release.carried,
                arrived: arrived.len(),
                tracking_error,
                palm_above_rim: release.palm_above_rim,
                strays: release.strays,
            });
        }
        if !arrived.is_empty() && !dropped {
            return Ok(GraspResult::Success { objects: arrived });
        }
        let cause = FailureCause::of(&FailedGrasp {
            lifted: lifted.len(),
            touched_in_close,
            held_at_close: touched_target,
            heavy: target.is_some_and(|t| self.pile.objects[t].mass >= self.robot.heavy_mass),
        });
        Ok(GraspResult::Failure {
            object: target,
            cause,
        })
    }
}

#[path = "clutter_release.rs"]
mod release;

#[cfg(test)]
#[path = "clutter_world_tests.rs"]
mod tests;
