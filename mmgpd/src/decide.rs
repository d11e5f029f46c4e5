//! One grasp decision (§3.3, §3.5; issue 25 items 7–8): GEN's frames on a scene's fused cloud,
//! each type's open hand tested on the cloud, the detector's five success probabilities at
//! every candidate where some type passes, and the candidates ranked by (candidate, type) for
//! the types a system may use, most probable first: the first is the decision, the next ones
//! what the top-25 replanning falls back on. The no-learning baseline
//! ([`Scorer::ClosingPoints`]) ranks by the points in each type's closing region instead. Each
//! stage is timed, for the latency benchmark.

use std::time::Instant;

use garla_atog::crop_for_grasp;
use garla_atog::pointconv::GroupingPlan;
use garla_grasps::{GenConfig, KdTree, PointCloud, candidate_frames};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::MmgpdError;
use crate::detector::TYPES;
use crate::detector_file::TrainedDetector;
use crate::grasp_type::GraspType;
use crate::hand_geometry::HandGeometry;

/// What shapes a decision.
#[derive(Debug, Clone)]
pub struct DecisionConfig {
    /// GEN's settings (its `gripper` is unused: the types prune).
    pub generator: GenConfig,
    /// A type's closing region must hold this many cloud points.
    pub min_closing_points: usize,
    /// The table's height, metres (no open finger may reach below it).
    pub table_z: f64,
    /// The types the system may use (5Type: all; 2Type: the basic ones; 1Type: the pincher).
    pub types: Vec<GraspType>,
}

/// How candidates are rated.
#[derive(Debug, Clone, Copy)]
pub enum Scorer<'a> {
    /// A trained detector's success probability (5Type, 2Type, 1Type).
    Detector(&'a TrainedDetector),
    /// The no-learning baseline: the most cloud points in the type's closing region.
    ClosingPoints,
}

/// One candidate: its pose, which types passed the cloud test, and each type's rating.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// The candidate point c (a cloud point), world frame.
    pub point: Vector3<f64>,
    /// The hand axes (columns: closing, spread, approach).
    pub rotation: Matrix3<f64>,
    /// Which types passed the open-hand test, in [`GraspType::ALL`]'s order.
    pub feasible: [bool; TYPES],
    /// The points in each type's closing region (0 where it did not pass).
    pub closing_points: [usize; TYPES],
    /// The rating per type: the detector's success probability, or for the baseline the
    /// closing points (0 where the type did not pass).
    pub scores: [f32; TYPES],
}

/// How long each stage took, seconds.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StageSeconds {
    /// GEN's frames on the cloud.
    pub generate: f64,
    /// The five open-hand tests at every frame.
    pub prune: f64,
    /// The crops and their grouping plans.
    pub crop: f64,
    /// The detector's forward pass over the kept candidates.
    pub detect: f64,
}

impl StageSeconds {
    /// All stages.
    pub fn total(&self) -> f64 {
        self.generate + self.prune + self.crop + self.detect
    }
}

/// A decision's candidates and their ranking.
#[derive(Debug, Clone)]
pub struct Decision {
    /// GEN's frames before the tests.
    pub frames: usize,
    /// The candidates where at least one allowed type passed and the crop held enough points.
    pub candidates: Vec<Candidate>,
    /// (candidate index, type) pairs of allowed, feasible types, most probable first.
    pub ranked: Vec<(usize, GraspType)>,
    /// The time of each stage.
    pub seconds: StageSeconds,
}

impl Decision {
    /// The most probable (candidate, type), if any.
    pub fn best(&self) -> Option<(&Candidate, GraspType)> {
        self.ranked.first().map(|&(i, t)| (&self.candidates[i], t))
    }
}

/// A candidate's frame: origin c, rotation the hand's axes (what its crop is taken in).
pub(crate) fn hand_frame(point: &Vector3<f64>, rotation: &Matrix3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*point),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*rotation)),
    )
}

/// Decides on `cloud` (a scene's fused views, table removed) rated by `scorer`; `seed` draws
/// GEN's samples and the crops' subsampling.
pub fn decide(
    cloud: &PointCloud,
    geometry: &HandGeometry,
    scorer: Scorer,
    config: &DecisionConfig,
    seed: u64,
) -> Result<Decision, MmgpdError> {
    if config.types.is_empty() {
        return Err(MmgpdError::config(
            "decision.types",
            "names no grasp type; give at least one",
        ));
    }
    let mut seconds = StageSeconds::default();
    let started = Instant::now();
    let frames = candidate_frames(cloud, &config.generator, seed)
        .map(|(frames, _)| frames)
        .unwrap_or_default();
    seconds.generate = started.elapsed().as_secs_f64();

    let started = Instant::now();
    let tree = KdTree::new(&cloud.points);
    let mut candidates = Vec::new();
    for f in &frames {
        let c = cloud.points[f.centroid_index];
        let checks = geometry.check_each(
            cloud,
            &tree,
            &c,
            &f.rotation,
            config.table_z,
            config.min_closing_points,
        );
        let feasible = checks.map(|r| r.is_ok());
        if config.types.iter().any(|t| feasible[t.index()]) {
            candidates.push(Candidate {
                point: c,
                rotation: f.rotation,
                feasible,
                closing_points: checks.map(|r| r.unwrap_or(0)),
                scores: [0.0; TYPES],
            });
        }
    }
    seconds.prune = started.elapsed().as_secs_f64();

    let kept = match scorer {
        Scorer::Detector(detector) => {
            rate_by_detector(cloud, detector, candidates, seed, &mut seconds)?
        }
        Scorer::ClosingPoints => {
            for c in &mut candidates {
                c.scores = c.closing_points.map(|n| n as f32);
            }
            candidates
        }
    };

    let mut ranked: Vec<(usize, GraspType)> = kept
        .iter()
        .enumerate()
        .flat_map(|(i, c)| {
            config
                .types
                .iter()
                .filter(|t| c.feasible[t.index()])
                .map(move |&t| (i, t))
        })
        .collect();
    ranked.sort_by(|a, b| {
        let p = |&(i, t): &(usize, GraspType)| kept[i].scores[t.index()];
        p(b).total_cmp(&p(a)).then(a.cmp(b))
    });
    Ok(Decision {
        frames: frames.len(),
        candidates: kept,
        ranked,
        seconds,
    })
}

/// The detector's probabilities at the candidates whose crop holds enough points (the others
/// are dropped), timing the crops and the forward pass.
fn rate_by_detector(
    cloud: &PointCloud,
    detector: &TrainedDetector,
    candidates: Vec<Candidate>,
    seed: u64,
    seconds: &mut StageSeconds,
) -> Result<Vec<Candidate>, MmgpdError> {
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xc409);
    let mut plans = Vec::with_capacity(candidates.len());
    let mut kept = Vec::with_capacity(candidates.len());
    for (i, c) in candidates.into_iter().enumerate() {
        let Ok(crop) = crop_for_grasp(
            &cloud.points,
            i as u32,
            &hand_frame(&c.point, &c.rotation),
            &detector.crop,
            &mut rng,
        ) else {
            continue; // too few points round it to score
        };
        let plan = GroupingPlan::new(&crop, &detector.branch.layers)
            .map_err(|e| MmgpdError::config("detector.branch", e.to_string()))?;
        plans.push(plan);
        kept.push(c);
    }
    seconds.crop = started.elapsed().as_secs_f64();

    let started = Instant::now();
    let device = burn::tensor::Device::flex();
    for (chunk, out) in plans.chunks(64).zip(kept.chunks_mut(64)) {
        let refs: Vec<&GroupingPlan> = chunk.iter().collect();
        for (c, p) in out.iter_mut().zip(detector.probabilities(&refs, &device)) {
            c.scores = std::array::from_fn(|t| if c.feasible[t] { p[t] } else { 0.0 });
        }
    }
    seconds.detect = started.elapsed().as_secs_f64();
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::Architecture;
    use garla_atog::{BranchConfig, CropConfig};

    /// The upper half of a sphere of radius 4 cm resting on the table, seen from two sides.
    fn ball() -> PointCloud {
        let mut points = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let theta = std::f64::consts::PI * (i as f64 + 0.5) / 40.0;
                let phi = std::f64::consts::TAU * j as f64 / 40.0;
                let p = Vector3::new(
                    0.04 * theta.sin() * phi.cos(),
                    0.04 * theta.sin() * phi.sin(),
                    0.04 + 0.04 * theta.cos(),
                );
                if p.z > 0.03 {
                    points.push(p);
                }
            }
        }
        PointCloud::new(
            points,
            vec![Vector3::new(0.4, 0.0, 0.4), Vector3::new(0.2, 0.35, 0.4)],
        )
        .unwrap()
    }

    fn config(types: Vec<GraspType>) -> DecisionConfig {
        DecisionConfig {
            generator: GenConfig {
                num_centroids: 30,
                grasp_depth: 0.0,
                ..GenConfig::default()
            },
            min_closing_points: 10,
            table_z: 0.0,
            types,
        }
    }

    fn untrained() -> TrainedDetector {
        TrainedDetector::untrained(
            Architecture::Combined,
            &BranchConfig::default(),
            &CropConfig {
                centre: [0.0, 0.0, 0.035],
                half: [0.09, 0.07, 0.065],
                points: 256,
                min_points: 16,
            },
        )
        .unwrap()
    }

    #[test]
    fn a_calibration_rescales_its_types_scores_and_leaves_the_others() {
        let geometry = HandGeometry::measure().unwrap();
        let plain = untrained();
        let mut calibration = crate::calibration::Calibration::fit("by hand", &[], &[]);
        for (t, c) in calibration.per_type.iter_mut().enumerate() {
            c.scaling = crate::calibration::PlattScaling::IDENTITY;
            if t == GraspType::BasicPrecision.index() {
                c.scaling.b = -20.0;
            }
        }
        let calibrated = TrainedDetector {
            calibration: Some(calibration),
            ..plain.clone()
        };
        let types = config(GraspType::ALL.to_vec());
        let cloud = ball();
        let before = decide(&cloud, &geometry, Scorer::Detector(&plain), &types, 1).unwrap();
        let after = decide(&cloud, &geometry, Scorer::Detector(&calibrated), &types, 1).unwrap();
        let basic = GraspType::BasicPrecision.index();
        for (b, a) in before.candidates.iter().zip(&after.candidates) {
            for t in 0..TYPES {
                if t == basic && b.feasible[t] {
                    assert!(a.scores[t] < 1e-6 && b.scores[t] > 1e-3, "{:?}", a.scores);
                } else {
                    assert!((a.scores[t] - b.scores[t]).abs() < 1e-6);
                }
            }
        }
        let top = after.ranked.iter().position(|&(_, t)| t.index() == basic);
        let others = after
            .ranked
            .iter()
            .filter(|&&(_, t)| t.index() != basic)
            .count();
        assert!(
            top.is_none_or(|at| at >= others),
            "basic precision ranks last"
        );
    }

    #[test]
    fn the_ranking_holds_only_allowed_feasible_types_most_probable_first() {
        let geometry = HandGeometry::measure().unwrap();
        let detector = untrained();
        let cloud = ball();
        let scorer = Scorer::Detector(&detector);
        let all = decide(
            &cloud,
            &geometry,
            scorer,
            &config(GraspType::ALL.to_vec()),
            1,
        )
        .unwrap();
        assert!(all.frames > 0 && !all.ranked.is_empty(), "{}", all.frames);
        let p = |&(i, t): &(usize, GraspType)| all.candidates[i].scores[t.index()];
        for pair in all.ranked.windows(2) {
            assert!(p(&pair[0]) >= p(&pair[1]));
        }
        for &(i, t) in &all.ranked {
            assert!(all.candidates[i].feasible[t.index()]);
        }
        let pincher = decide(
            &cloud,
            &geometry,
            scorer,
            &config(vec![GraspType::Pincher]),
            1,
        )
        .unwrap();
        assert!(pincher.ranked.iter().all(|&(_, t)| t == GraspType::Pincher));
        assert_eq!(
            pincher.ranked.len(),
            all.ranked
                .iter()
                .filter(|&&(_, t)| t == GraspType::Pincher)
                .count(),
            "the same candidates, fewer types"
        );
        assert!(all.seconds.total() > 0.0);
        let baseline = decide(
            &cloud,
            &geometry,
            Scorer::ClosingPoints,
            &config(GraspType::ALL.to_vec()),
            1,
        )
        .unwrap();
        let (best, t) = baseline.best().unwrap();
        let most = baseline
            .candidates
            .iter()
            .flat_map(|c| c.closing_points)
            .max()
            .unwrap();
        assert_eq!(
            best.closing_points[t.index()],
            most,
            "the baseline takes the fullest"
        );
        assert_eq!(baseline.seconds.detect, 0.0);
        let none = decide(&cloud, &geometry, scorer, &config(vec![]), 1)
            .unwrap_err()
            .to_string();
        assert!(none.contains("decision.types"), "{none}");
    }
}
