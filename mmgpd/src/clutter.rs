//! `garla mmgpd clutter` (§3.5; issue 25 item 7): the seed's clutter-clearing benchmark, each
//! system on the same piles (one seed, one pile, for every system), trials side by side over
//! the cores, each cached as it finishes so that a stopped run resumes; then per system the
//! grasp success rate, attempts and removal rate (Table 3.3), the type-usage histogram,
//! failure causes and stop reasons, and the per-pile differences from 5Type with 95 % intervals.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use garla_grasps::GenConfig;
use garla_support::cache_file::{read_cache, write_cache};
use garla_support::hash::Fnv1a;
use garla_support::stats::paired_interval;
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::calibration::Calibration;
use crate::clutter_trial::{
    FailureCause, GraspResult, StopReason, TrialResult, TrialRules, run_trial,
};
use crate::clutter_world::{
    ExecutionDetail, MujocoClutterWorld, ReachCounts, RobotConfig, SceneViews, WorldParts,
};
use crate::decide::Scorer;
use crate::detector_file::TrainedDetector;
use crate::grasp_type::GraspType;
use crate::hand_geometry::HandGeometry;
use crate::pile::{PileConfig, build_pile};

/// The systems the seed compares (§3.5), and garla's no-learning baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum System {
    /// The detector with all five types.
    #[serde(rename = "5type")]
    FiveType,
    /// The detector with basic power and basic precision only.
    #[serde(rename = "2type")]
    TwoType,
    /// The detector with the pincher only.
    #[serde(rename = "1type")]
    OneType,
    /// No learning: the (candidate, type) with the most points in its closing region.
    #[serde(rename = "geometric")]
    Geometric,
}

impl System {
    /// Every system, 5Type first (the one the others are compared with).
    pub const ALL: [System; 4] = [
        System::FiveType,
        System::TwoType,
        System::OneType,
        System::Geometric,
    ];

    /// Its name in configs and reports.
    pub fn name(self) -> &'static str {
        match self {
            System::FiveType => "5type",
            System::TwoType => "2type",
            System::OneType => "1type",
            System::Geometric => "geometric",
        }
    }

    /// The system named `name`; an unknown name is an error listing the known ones.
    pub fn parse(name: &str) -> Result<Self, MmgpdError> {
        System::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| {
                MmgpdError::config(
                    "clutter.systems",
                    format!("unknown system `{name}`: use 5type, 2type, 1type or geometric"),
                )
            })
    }

    /// The types it may use.
    pub fn types(self) -> Vec<GraspType> {
        match self {
            System::FiveType | System::Geometric => GraspType::ALL.to_vec(),
            System::TwoType => vec![GraspType::BasicPower, GraspType::BasicPrecision],
            System::OneType => vec![GraspType::Pincher],
        }
    }
}

/// `[clutter]`: the benchmark's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClutterConfig {
    /// Piles per system (the seed ran 10).
    pub piles: usize,
    /// The first pile's seed; pile k has seed `first_pile + k`.
    pub first_pile: u64,
    /// The systems compared, by name.
    pub systems: Vec<String>,
    /// GEN's samples at a decision's first generation (doubled at each regeneration).
    pub samples: usize,
    /// garla's cap on grasps per trial.
    pub max_attempts: usize,
    /// A type's closing region must hold this many cloud points.
    pub min_closing_points: usize,
    /// The trained detector (`garla mmgpd train --save`).
    pub detector: String,
    /// A per-type scaling of the detector's probabilities (`garla mmgpd calibrate --out`;
    /// `crate::calibration`), or empty for none: the seed's method, the default.
    pub calibration: String,
    /// Where each finished trial is cached.
    pub cache_dir: String,
    /// Trials run side by side (0: one per core).
    pub workers: usize,
    /// The piles.
    pub pile: PileConfig,
    /// The cameras.
    pub views: SceneViews,
    /// The robot.
    pub robot: RobotConfig,
}

impl Default for ClutterConfig {
    fn default() -> Self {
        ClutterConfig {
            piles: 50,
            first_pile: 0,
            systems: System::ALL.iter().map(|s| s.name().to_string()).collect(),
            samples: 100,
            max_attempts: 30,
            min_closing_points: 10,
            detector: "docs/results/mmgpd/train/combined-random-seed0.detector".into(),
            calibration: String::new(),
            cache_dir: "docs/results/mmgpd/clutter-causes/trials".into(),
            workers: 0,
            pile: PileConfig::default(),
            views: SceneViews::default(),
            robot: RobotConfig::default(),
        }
    }
}

impl ClutterConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        let bad =
            |key: &str, problem: String| Err(MmgpdError::config(format!("clutter.{key}"), problem));
        if self.piles == 0 || self.piles > 100_000 {
            return bad("piles", format!("{} is outside 1..=100000", self.piles));
        }
        if self.systems.is_empty() {
            return bad("systems", "names no system; give at least one".into());
        }
        for s in &self.systems {
            System::parse(s)?;
        }
        if !(1..=20_000).contains(&self.samples) {
            return bad("samples", format!("{} is outside 1..=20000", self.samples));
        }
        if !(1..=1000).contains(&self.max_attempts) {
            return bad(
                "max_attempts",
                format!("{} is outside 1..=1000", self.max_attempts),
            );
        }
        let v = &self.views;
        let views_ok = v.distance.is_finite()
            && v.distance > 0.1
            && (5.0..=90.0).contains(&v.elevation_deg)
            && (1..=4_000_000).contains(&(v.width * v.height))
            && (1.0..=120.0).contains(&v.fov_y_deg)
            && v.depth_noise.is_finite()
            && v.depth_noise >= 0.0;
        if !views_ok {
            return bad(
                "views",
                "distance > 0.1 m, elevation 5–90°, 1 to 4,000,000 pixels, fov 1–120°, noise ≥ 0"
                    .into(),
            );
        }
        let r = &self.robot;
        for (key, value) in [
            ("grip", r.grip),
            ("pregrasp_distance", r.pregrasp_distance),
            ("lift_height", r.lift_height),
            ("joint_speed", r.joint_speed),
            ("close_seconds", r.close_seconds),
            ("heavy_mass", r.heavy_mass),
            ("release_clearance", r.release_clearance),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return bad(
                    &format!("robot.{key}"),
                    format!("{value} must be more than 0"),
                );
            }
        }
        self.pile.validate()
    }

    /// The systems, parsed.
    pub fn systems(&self) -> Result<Vec<System>, MmgpdError> {
        self.systems.iter().map(|s| System::parse(s)).collect()
    }

    /// What a cached trial must share with this run: everything but the piles' count, the
    /// workers and the folders, with the detector's bytes and the calibration's scalings by
    /// hash.
    fn trial_key(&self, files_hash: u64, generator: &GenConfig, system: System) -> String {
        let mut h = Fnv1a::new();
        let shape = ClutterConfig {
            piles: 0,
            first_pile: 0,
            systems: Vec::new(),
            workers: 0,
            cache_dir: String::new(),
            detector: String::new(),
            calibration: String::new(),
            ..self.clone()
        };
        h.write(format!("{shape:?}{generator:?}{}", system.name()).as_bytes());
        h.write_u64(files_hash);
        format!("{:016x}", h.finish())
    }
}

/// One trial in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// The system.
    pub system: System,
    /// The pile's seed.
    pub pile: u64,
    /// What happened.
    pub result: TrialResult,
    /// Each executed grasp, object by object.
    pub details: Vec<ExecutionDetail>,
    /// Why the proposals asked about were or were not reachable.
    pub reach: ReachCounts,
    /// Objects put back on the table after leaving it.
    pub put_back: usize,
    /// Wall seconds it took.
    pub seconds: f64,
}

/// One system's figures over its piles.
#[derive(Debug, Clone, Serialize)]
pub struct SystemSummary {
    /// The system.
    pub system: System,
    /// Trials (piles).
    pub trials: usize,
    /// Successful grasps over attempted ones, all piles pooled.
    pub success_rate: f64,
    /// The mean of the piles' success rates.
    pub success_rate_per_pile: f64,
    /// Attempts per pile, mean.
    pub attempts_per_pile: f64,
    /// Objects carried to the bin over objects at the start, mean over piles.
    pub removal_rate: f64,
    /// Executed grasps per type, the seed's order (its histogram: 3 / 33 / 6 / 38 / 45).
    pub type_usage: [usize; 5],
    /// Of them, the successful ones per type.
    pub successes_by_type: [usize; 5],
    /// Failed grasps by cause.
    pub failures: BTreeMap<FailureCause, usize>,
    /// Trials by why they ended.
    pub stops: BTreeMap<StopReason, usize>,
}

/// A paired difference over the piles both systems ran.
#[derive(Debug, Clone, Serialize)]
pub struct PairedDifference {
    /// The metric: `success_rate` or `removal_rate` (per pile).
    pub metric: &'static str,
    /// 5Type.
    pub reference: System,
    /// The system it is compared with.
    pub other: System,
    /// Piles both ran.
    pub piles: usize,
    /// Mean of reference − other.
    pub mean: f64,
    /// 95 % Student-t interval, low.
    pub low: f64,
    /// High.
    pub high: f64,
}

/// What `garla mmgpd clutter` reports.
#[derive(Debug, Clone, Serialize)]
pub struct ClutterReport {
    /// Piles reported (every pile asked for, unless only the cached trials were).
    pub piles: usize,
    /// The detector used.
    pub detector: String,
    /// Per system.
    pub systems: Vec<SystemSummary>,
    /// 5Type − each other system, per pile.
    pub paired: Vec<PairedDifference>,
    /// Trials loaded from the cache.
    pub from_cache: usize,
    /// Every trial.
    pub trials: Vec<TrialRow>,
    /// Wall seconds of this call.
    pub seconds: f64,
}

/// The cache's layout version: 4 since a grasp whose closing fingers pushed the target away
/// is told from one that never touched it (`FailureCause::PushedAway`), which changes the
/// stop rule's streaks.
const FORMAT: u32 = 4;

fn summarise(system: System, rows: &[&TrialRow]) -> SystemSummary {
    let mean = |f: &dyn Fn(&TrialResult) -> f64| {
        rows.iter().map(|r| f(&r.result)).sum::<f64>() / rows.len().max(1) as f64
    };
    let attempts: usize = rows.iter().map(|r| r.result.attempts.len()).sum();
    let successes = rows
        .iter()
        .flat_map(|r| &r.result.attempts)
        .filter(|a| matches!(a.result, GraspResult::Success { .. }))
        .count();
    let mut type_usage = [0; 5];
    let mut successes_by_type = [0; 5];
    let mut failures = BTreeMap::new();
    let mut stops = BTreeMap::new();
    for r in rows {
        for (u, n) in type_usage.iter_mut().zip(r.result.type_usage()) {
            *u += n;
        }
        for a in &r.result.attempts {
            match a.result {
                GraspResult::Failure { cause, .. } => *failures.entry(cause).or_insert(0) += 1,
                GraspResult::Success { .. } => successes_by_type[a.grasp_type.index()] += 1,
            }
        }
        *stops.entry(r.result.stop).or_insert(0) += 1;
    }
    SystemSummary {
        system,
        trials: rows.len(),
        success_rate: successes as f64 / attempts.max(1) as f64,
        success_rate_per_pile: mean(&|t| t.success_rate()),
        attempts_per_pile: mean(&|t| t.attempts.len() as f64),
        removal_rate: mean(&|t| t.removal_rate()),
        type_usage,
        successes_by_type,
        failures,
        stops,
    }
}

fn paired(rows: &[TrialRow], systems: &[System]) -> Vec<PairedDifference> {
    let Some(&reference) = systems.first() else {
        return Vec::new();
    };
    let by = |s: System| -> BTreeMap<u64, &TrialResult> {
        rows.iter()
            .filter(|r| r.system == s)
            .map(|r| (r.pile, &r.result))
            .collect()
    };
    let base = by(reference);
    let mut out = Vec::new();
    for &other in &systems[1..] {
        let theirs = by(other);
        for (metric, f) in [
            (
                "success_rate",
                TrialResult::success_rate as fn(&TrialResult) -> f64,
            ),
            ("removal_rate", TrialResult::removal_rate),
        ] {
            let diffs: Vec<f64> = base
                .iter()
                .filter_map(|(pile, a)| theirs.get(pile).map(|b| f(a) - f(b)))
                .collect();
            let (mean, half) = paired_interval(&diffs);
            out.push(PairedDifference {
                metric,
                reference,
                other,
                piles: diffs.len(),
                mean,
                low: mean - half,
                high: mean + half,
            });
        }
    }
    out
}

/// Runs `system` on pile `pile` (built once into `built` for all the systems of a pile).
fn run_one(
    config: &ClutterConfig,
    generator: &GenConfig,
    detector: &TrainedDetector,
    geometry: &HandGeometry,
    pile: u64,
    built: &mut Option<crate::pile::Pile>,
    system: System,
) -> Result<TrialRow, MmgpdError> {
    let t = Instant::now();
    if built.is_none() {
        *built = Some(build_pile(&config.pile, pile)?);
    }
    let scorer = match system {
        System::Geometric => Scorer::ClosingPoints,
        _ => Scorer::Detector(detector),
    };
    let parts = WorldParts {
        geometry,
        scorer,
        generator: generator.clone(),
        min_closing_points: config.min_closing_points,
        types: system.types(),
        views: config.views.clone(),
        robot: config.robot.clone(),
    };
    let mut world = MujocoClutterWorld::new(
        built.as_ref().expect("built above"),
        &config.pile,
        pile,
        parts,
    )?;
    let rules = TrialRules {
        samples: config.samples,
        max_attempts: config.max_attempts,
    };
    let result = run_trial(&mut world, &rules)?;
    Ok(TrialRow {
        system,
        pile,
        result,
        details: world.details().to_vec(),
        reach: world.reach_counts(),
        put_back: world.put_back(),
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// Runs (or loads from the cache) every system on `config.piles` piles, `progress` told of
/// each finished trial, and reports; with `cached_only`, only the trials already cached (a run
/// still going, reported so far). GEN's other settings are `generator`'s (the dataset's).
pub fn run_clutter(
    config: &ClutterConfig,
    generator: &GenConfig,
    cached_only: bool,
    progress: &(dyn Fn(&TrialRow, bool) + Sync),
) -> Result<ClutterReport, MmgpdError> {
    config.validate()?;
    let started = Instant::now();
    let systems = config.systems()?;
    let detector_path = PathBuf::from(&config.detector);
    let detector_bytes = std::fs::read(&detector_path).map_err(|e| MmgpdError::File {
        path: detector_path.clone(),
        problem: format!(
            "cannot be read ({e}): train one with `garla mmgpd train --save FILE` and set \
             clutter.detector"
        ),
    })?;
    let calibration = (!config.calibration.is_empty())
        .then(|| Calibration::load(Path::new(&config.calibration)))
        .transpose()?;
    let files_hash = match &calibration {
        None => Fnv1a::of(&detector_bytes),
        Some(c) => {
            let scalings: Vec<_> = c.per_type.iter().map(|t| t.scaling).collect();
            Fnv1a::of(&detector_bytes) ^ Fnv1a::of(format!("{scalings:?}").as_bytes())
        }
    };
    TrainedDetector::load(&detector_path)?;
    let piles: Vec<u64> = (0..config.piles as u64)
        .map(|k| config.first_pile + k)
        .collect();
    let workers =
        garla_support::parallel::threads_or_cores((config.workers > 0).then_some(config.workers));
    let init = || -> Result<(TrainedDetector, HandGeometry), MmgpdError> {
        let detector = TrainedDetector {
            calibration: calibration.clone(),
            ..TrainedDetector::load(&detector_path)?
        };
        Ok((detector, HandGeometry::measure()?))
    };
    let per_pile =
        garla_support::parallel::try_map(&piles, workers, init, |(detector, geometry), &pile| {
            let mut built = None;
            let mut rows = Vec::new();
            for &system in &systems {
                let path = Path::new(&config.cache_dir)
                    .join(format!("{}-pile{pile:05}.bin", system.name()));
                let key = config.trial_key(files_hash, generator, system);
                let found = read_cache::<TrialRow>(&path, FORMAT, &key, "this trial").map_err(
                    |e| MmgpdError::File {
                        path: e.path,
                        problem: format!(
                            "{} (a changed [clutter] config needs a clutter.cache_dir of its own)",
                            e.problem
                        ),
                    },
                )?;
                let (row, cached) = match found {
                    Some(row) => (row, true),
                    None if cached_only => continue,
                    None => {
                        let row = run_one(
                            config, generator, detector, geometry, pile, &mut built, system,
                        )?;
                        write_cache(&path, FORMAT, &key, &row)?;
                        (row, false)
                    }
                };
                progress(&row, cached);
                rows.push((row, cached));
            }
            Ok(rows)
        })?;
    let rows: Vec<(TrialRow, bool)> = per_pile.into_iter().flatten().collect();
    let from_cache = rows.iter().filter(|(_, c)| *c).count();
    let trials: Vec<TrialRow> = rows.into_iter().map(|(r, _)| r).collect();
    let summaries = systems
        .iter()
        .map(|&s| {
            summarise(
                s,
                &trials.iter().filter(|r| r.system == s).collect::<Vec<_>>(),
            )
        })
        .collect();
    let mut reported: Vec<u64> = trials.iter().map(|r| r.pile).collect();
    reported.sort_unstable();
    reported.dedup();
    Ok(ClutterReport {
        piles: reported.len(),
        detector: config.detector.clone(),
        systems: summaries,
        paired: paired(&trials, &systems),
        from_cache,
        trials,
        seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trials_key_holds_the_files_bytes_by_hash_and_not_their_paths() {
        let config = ClutterConfig::default();
        let key = |c: &ClutterConfig, files: u64| {
            c.trial_key(files, &GenConfig::default(), System::FiveType)
        };
        let elsewhere = ClutterConfig {
            calibration: "c.json".into(),
            detector: "d.detector".into(),
            cache_dir: "elsewhere".into(),
            ..config.clone()
        };
        assert_eq!(key(&elsewhere, 0), key(&config, 0));
        assert_ne!(key(&config, 1), key(&config, 0));
        let fewer_samples = ClutterConfig {
            samples: 50,
            ..config.clone()
        };
        assert_ne!(key(&fewer_samples, 0), key(&config, 0));
    }
}
