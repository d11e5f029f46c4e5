//! `garla grasps`: the candidate grasps of a task, from the simulated depth views through
//! GEN and reachability pruning to (optionally) a label per candidate from the grasp
//! controller and the scripted task policy, a label map picture and a JSON summary.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use garla_envs::ManipulationEnv;
use garla_envs::grasp::{self, TrialOutcome};
use garla_envs::osc::Pose;
use garla_envs::perception::{self, ObjectCloud};
use garla_envs::scripted::ScriptedTaskPolicy;
use garla_grasps::{
    Candidate, CandidateSet, Label, PointCloud, cache_key, generate_candidates, load_cache,
    save_cache,
};
use garla_types::GoalEnv;
use nalgebra::Rotation3;
use serde::Serialize;

use crate::config::GarlaConfig;

/// Options of `garla grasps`.
#[derive(Debug, Clone)]
pub struct GraspsOptions {
    /// Execute every feasible candidate and record success.
    pub label: bool,
    /// Draw the label map to this PNG file.
    pub png: Option<PathBuf>,
    /// Print one JSON object.
    pub json: bool,
    /// Candidate cache file (default: one per config under the config's cache folder).
    pub cache: Option<PathBuf>,
}

/// What `garla grasps` prints with `--json`.
#[derive(Debug, Serialize)]
pub struct GraspsReport {
    /// Task name.
    pub task: &'static str,
    /// Points in the fused cloud.
    pub cloud_points: usize,
    /// Candidates GEN proposed (before any pruning).
    pub candidates_generated: usize,
    /// Pruned because the open hand collides with the cloud.
    pub pruned_collision: usize,
    /// Pruned because the closing region holds too few points.
    pub pruned_empty_closing_region: usize,
    /// Pruned because the arm cannot reach them (IK or collision with the objects).
    pub pruned_unreachable: usize,
    /// Candidates left: the fixed set the agent chooses from.
    pub candidates_feasible: usize,
    /// Whether the set came from the cache.
    pub from_cache: bool,
    /// The cache file.
    pub cache_file: String,
    /// With `--label`: fraction of feasible candidates the grasp controller held.
    pub hold_fraction: Option<f64>,
    /// With `--label`: fraction of feasible candidates from which the scripted policy succeeded.
    pub positive_fraction: Option<f64>,
    /// With `--label`: seconds taken to label.
    pub label_seconds: Option<f64>,
}

/// A candidate's grasp pose in the world, from its object-frame pose.
pub fn world_pose(cloud: &ObjectCloud, candidate: &Candidate) -> Pose {
    let world = cloud.object_to_world * candidate.isometry();
    Pose {
        position: world.translation.vector,
        rotation: Rotation3::from(world.rotation),
    }
}

/// The candidate set of the config's task: the cloud, every GEN candidate (for drawing), and
/// the feasible set (cached by config).
pub struct TaskCandidates {
    /// The fused cloud with its object-to-world pose.
    pub cloud: ObjectCloud,
    /// The cloud as GEN sees it.
    pub point_cloud: PointCloud,
    /// Every geometric candidate (before reachability pruning).
    pub geometric: CandidateSet,
    /// The feasible candidates, ids as in `geometric`.
    pub feasible: CandidateSet,
    /// Whether `feasible` was loaded from the cache.
    pub from_cache: bool,
    /// The cache file.
    pub cache_file: PathBuf,
}

/// Whether a missing candidate cache may be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheUse {
    /// Load the cache, or build and write it (training, `garla grasps`).
    LoadOrBuild,
    /// Load the cache; a missing one is an error (commands that study a finished run must
    /// see the very candidates it trained on).
    MustExist,
}

/// Builds (or loads) the task's candidates.
pub fn task_candidates(
    env: &mut ManipulationEnv,
    config: &GarlaConfig,
    cache: Option<&Path>,
    cache_use: CacheUse,
) -> anyhow::Result<TaskCandidates> {
    let grasps = &config.grasps;
    env.reset(0)?;
    let cloud = perception::capture(env, &grasps.perception)?;
    let point_cloud = PointCloud::new(cloud.points.clone(), cloud.viewpoints.clone())?;
    let geometric = generate_candidates(&point_cloud, &grasps.generator, grasps.seed)?;
    // The feasible set also depends on the robot, the task and the controller.
    let extra = serde_json::to_vec(&(&config.env, &grasps.controller, &grasps.perception))?;
    let key = cache_key(&grasps.generator, &point_cloud, grasps.seed, &extra);
    let cache_file = match cache {
        Some(path) => path.to_path_buf(),
        None => PathBuf::from(&grasps.cache_dir).join(format!(
            "grasps-{}-{:016x}.json",
            config.env.task.name(),
            key.0
        )),
    };
    let (feasible, from_cache) = if cache_file.exists() {
        (load_cache(&cache_file, key)?, true)
    } else if cache_use == CacheUse::MustExist {
        anyhow::bail!(
            "the candidate cache {} of this config is missing: run from the folder the run was \
             started in (grasps.cache_dir = {:?} is relative to it), or rebuild it with \
             `garla grasps --config <the run's config.toml>` (same config, same candidates)",
            cache_file.display(),
            grasps.cache_dir
        );
    } else {
        let mut reachable = std::collections::HashSet::new();
        for candidate in &geometric.candidates {
            if grasp::plan(env, &world_pose(&cloud, candidate), &grasps.controller)?.is_ok() {
                reachable.insert(candidate.id);
            }
        }
        let mut feasible = geometric.clone();
        let unreachable = feasible.retain(|c| reachable.contains(&c.id));
        feasible.stats.unreachable = unreachable;
        feasible.stats.feasible = feasible.candidates.len();
        if let Some(dir) = cache_file.parent() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create the cache folder {}", dir.display()))?;
        }
        save_cache(&cache_file, key, &feasible)?;
        (feasible, false)
    };
    if feasible.candidates.is_empty() {
        anyhow::bail!(
            "no feasible grasp candidate for the {} task ({} generated): check the cameras and the gripper model",
            config.env.task.name(),
            geometric.candidates.len()
        );
    }
    Ok(TaskCandidates {
        cloud,
        point_cloud,
        geometric,
        feasible,
        from_cache,
        cache_file,
    })
}

/// Runs `garla grasps`.
pub fn run(config: &GarlaConfig, options: &GraspsOptions) -> anyhow::Result<GraspsReport> {
    let mut env = ManipulationEnv::new(config.env.clone())?;
    let task = task_candidates(
        &mut env,
        config,
        options.cache.as_deref(),
        CacheUse::LoadOrBuild,
    )?;
    let feasible_ids: std::collections::HashSet<u32> =
        task.feasible.candidates.iter().map(|c| c.id).collect();
    let mut labels: Vec<Label> = task
        .geometric
        .candidates
        .iter()
        .map(|c| {
            if feasible_ids.contains(&c.id) {
                Label::Unlabelled
            } else {
                Label::Unreachable
            }
        })
        .collect();
    let mut report = GraspsReport {
        task: config.env.task.name(),
        cloud_points: task.cloud.points.len(),
        candidates_generated: task.geometric.stats.generated,
        pruned_collision: task.geometric.stats.collision,
        pruned_empty_closing_region: task.geometric.stats.empty_closing_region,
        pruned_unreachable: task.geometric.candidates.len() - task.feasible.candidates.len(),
        candidates_feasible: task.feasible.candidates.len(),
        from_cache: task.from_cache,
        cache_file: task.cache_file.display().to_string(),
        hold_fraction: None,
        positive_fraction: None,
        label_seconds: None,
    };
    if options.label {
        let started = Instant::now();
        let policy = ScriptedTaskPolicy::default();
        let (mut holds, mut successes) = (0usize, 0usize);
        for (label, candidate) in labels.iter_mut().zip(&task.geometric.candidates) {
            if *label == Label::Unreachable {
                continue;
            }
            let outcome = grasp::trial(
                &mut env,
                &world_pose(&task.cloud, candidate),
                u64::from(candidate.id),
                &config.grasps.controller,
                &policy,
            )?;
            *label = match outcome {
                TrialOutcome::Success => Label::Success,
                TrialOutcome::Unreachable(_) => Label::Unreachable,
                TrialOutcome::NoHold | TrialOutcome::Failure => Label::Failure,
            };
            holds += usize::from(matches!(
                outcome,
                TrialOutcome::Success | TrialOutcome::Failure
            ));
            successes += usize::from(outcome == TrialOutcome::Success);
        }
        let n = task.feasible.candidates.len() as f64;
        report.hold_fraction = Some(holds as f64 / n);
        report.positive_fraction = Some(successes as f64 / n);
        report.label_seconds = Some(started.elapsed().as_secs_f64());
    }
    if let Some(png) = &options.png {
        garla_plots::draw_label_map(
            &task.point_cloud,
            &task.geometric.candidates,
            &labels,
            png,
            1200,
            760,
        )
        .with_context(|| format!("cannot draw the label map to {}", png.display()))?;
    }
    if options.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "grasps {}: {} cloud points, {} candidates generated, {} feasible ({} from cache: {})",
            report.task,
            report.cloud_points,
            report.candidates_generated,
            report.candidates_feasible,
            if report.from_cache {
                "loaded"
            } else {
                "written"
            },
            report.cache_file
        );
        if let (Some(h), Some(p), Some(s)) = (
            report.hold_fraction,
            report.positive_fraction,
            report.label_seconds,
        ) {
            println!(
                "  labelled in {s:.1} s: {:.1} % held, {:.1} % completed the task",
                100.0 * h,
                100.0 * p
            );
        }
    }
    Ok(report)
}
