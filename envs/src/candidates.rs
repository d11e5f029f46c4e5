//! A task's fixed candidate set, from the simulated depth views through GEN and reachability
//! pruning to the cache: the one pipeline every command, the runtime and the ATOG study call.
//! The `[grasps]` table of a config says how the set is made and executed.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use garla_grasps::{
    Candidate, CandidateSet, GenConfig, Label, PointCloud, cache_key, generate_candidates,
    load_cache, save_cache,
};
use garla_types::GoalEnv;
use nalgebra::Rotation3;
use serde::{Deserialize, Serialize};

use crate::grasp::{self, GraspControllerConfig, TrialOutcome};
use crate::osc::Pose;
use crate::perception::{self, ObjectCloud, PerceptionConfig};
use crate::{EnvConfig, EnvError, ManipulationEnv};

/// The `[grasps]` table: how the fixed candidate set is made and executed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspsConfig {
    /// Simulated depth views of the graspable part.
    pub perception: PerceptionConfig,
    /// GEN: centroid sampling, normals, gripper model and geometric pruning.
    pub generator: GenConfig,
    /// The grasp controller (pre-grasp distance, closing).
    pub controller: GraspControllerConfig,
    /// Seed of GEN's centroid sampling (the candidate set is fixed by config and seed).
    pub seed: u64,
    /// Folder of the candidate caches, relative to the working directory.
    pub cache_dir: String,
}

impl Default for GraspsConfig {
    fn default() -> Self {
        GraspsConfig {
            perception: PerceptionConfig::default(),
            generator: GenConfig::default(),
            controller: GraspControllerConfig::default(),
            seed: 0,
            cache_dir: ".garla-cache".to_string(),
        }
    }
}

impl GraspsConfig {
    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), EnvError> {
        self.perception.validate()?;
        self.generator
            .validate()
            .map_err(|e| EnvError::CandidateConfig {
                key: format!("grasps.generator.{}", e.key),
                reason: e.reason,
            })?;
        self.controller.validate()?;
        if self.cache_dir.is_empty() {
            return Err(EnvError::CandidateConfig {
                key: "grasps.cache_dir".into(),
                reason: "is empty: name a folder for the candidate caches".into(),
            });
        }
        Ok(())
    }
}

/// A candidate's grasp pose in the world, from its object-frame pose.
pub fn world_pose(cloud: &ObjectCloud, candidate: &Candidate) -> Pose {
    let world = cloud.object_to_world * candidate.isometry();
    Pose {
        position: world.translation.vector,
        rotation: Rotation3::from(world.rotation),
    }
}

/// The candidate set of a task: the cloud, every GEN candidate (for drawing), and the
/// feasible set (cached by config).
#[derive(Debug, Clone)]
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

/// Builds (or loads) the candidates of the task of `env` (made from `env_config`) under
/// `grasps`; `cache` overrides the cache file (default: one per config under
/// `grasps.cache_dir`).
pub fn task_candidates(
    env: &mut ManipulationEnv,
    env_config: &EnvConfig,
    grasps: &GraspsConfig,
    cache: Option<&Path>,
    cache_use: CacheUse,
) -> Result<TaskCandidates, EnvError> {
    env.reset(0)?;
    let cloud = perception::capture(env, &grasps.perception)?;
    let point_cloud = PointCloud::new(cloud.points.clone(), cloud.viewpoints.clone())
        .map_err(|e| EnvError::Candidates(e.to_string()))?;
    let geometric = generate_candidates(&point_cloud, &grasps.generator, grasps.seed)
        .map_err(|e| EnvError::Candidates(e.to_string()))?;
    // The feasible set also depends on the robot, the task and the controller.
    let extra = serde_json::to_vec(&(env_config, &grasps.controller, &grasps.perception))
        .expect("configs serialise");
    let key = cache_key(&grasps.generator, &point_cloud, grasps.seed, &extra);
    let cache_file = match cache {
        Some(path) => path.to_path_buf(),
        None => PathBuf::from(&grasps.cache_dir).join(format!(
            "grasps-{}-{:016x}.json",
            env_config.task.name(),
            key.0
        )),
    };
    let (feasible, from_cache) = if cache_file.exists() {
        let set = load_cache(&cache_file, key).map_err(|e| EnvError::Candidates(e.to_string()))?;
        (set, true)
    } else if cache_use == CacheUse::MustExist {
        return Err(EnvError::CandidateCacheMissing {
            path: cache_file,
            cache_dir: grasps.cache_dir.clone(),
        });
    } else {
        let mut reachable = HashSet::new();
        for candidate in &geometric.candidates {
            if grasp::plan(env, &world_pose(&cloud, candidate), &grasps.controller)?.is_ok() {
                reachable.insert(candidate.id);
            }
        }
        // `retain` counts the dropped ones in `stats` (GEN's own set counts none).
        let mut feasible = geometric.clone();
        feasible.retain(|c| reachable.contains(&c.id));
        if let Some(dir) = cache_file.parent() {
            std::fs::create_dir_all(dir).map_err(|source| EnvError::CacheFolder {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        save_cache(&cache_file, key, &feasible).map_err(|e| EnvError::Candidates(e.to_string()))?;
        (feasible, false)
    };
    if feasible.candidates.is_empty() {
        return Err(EnvError::NoFeasibleCandidate {
            task: env_config.task.name(),
            generated: geometric.candidates.len(),
        });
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

/// Every geometric candidate's label after a trial of the feasible ones (`garla grasps
/// --label`): a grasp attempt and the scripted task policy from each.
#[derive(Debug, Clone)]
pub struct CandidateLabels {
    /// One per geometric candidate, in order: `Unreachable` where pruned, else the trial's.
    pub labels: Vec<Label>,
    /// Feasible candidates the grasp controller held.
    pub holds: usize,
    /// Feasible candidates from which the scripted policy completed the task.
    pub successes: usize,
}

/// Labels `task`'s candidates by trial with `controller` and the scripted task policy
/// (`with_trials: false`: only which are feasible, every feasible one `Unlabelled`).
pub fn label_candidates(
    env: &mut ManipulationEnv,
    task: &TaskCandidates,
    controller: &GraspControllerConfig,
    with_trials: bool,
) -> Result<CandidateLabels, EnvError> {
    let feasible: HashSet<u32> = task.feasible.candidates.iter().map(|c| c.id).collect();
    let policy = crate::scripted::ScriptedTaskPolicy::default();
    let mut out = CandidateLabels {
        labels: Vec::with_capacity(task.geometric.candidates.len()),
        holds: 0,
        successes: 0,
    };
    for candidate in &task.geometric.candidates {
        let label = if !feasible.contains(&candidate.id) {
            Label::Unreachable
        } else if !with_trials {
            Label::Unlabelled
        } else {
            let outcome = grasp::trial(
                env,
                &world_pose(&task.cloud, candidate),
                u64::from(candidate.id),
                controller,
                &policy,
            )?;
            out.holds += usize::from(matches!(
                outcome,
                TrialOutcome::Success | TrialOutcome::Failure
            ));
            out.successes += usize::from(outcome == TrialOutcome::Success);
            match outcome {
                TrialOutcome::Success => Label::Success,
                TrialOutcome::Unreachable(_) => Label::Unreachable,
                TrialOutcome::NoHold | TrialOutcome::Failure => Label::Failure,
            }
        };
        out.labels.push(label);
    }
    Ok(out)
}
