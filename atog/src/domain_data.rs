//! A task domain's labelled candidates (seed §4.4.1): the task's feasible GEN candidates, each
//! with its grasp-centred crop, its pose in the object frame and the label of one attempt (the
//! grasp controller, then the task's scripted waypoint policy from the grasp). The §4.4.2
//! procedure draws its training examples and its test set from these. Attempts run on
//! `workers` threads, each with its own simulator; the result is cached in one file per
//! domain and config.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use garla_envs::grasp::TrialOutcome;
use garla_envs::{CacheUse, EnvConfig, GraspsConfig, ManipulationEnv, TaskKind, task_candidates};
use garla_grasps::CacheKey;
use garla_support::parallel::{threads_or_cores, try_map};
use serde::{Deserialize, Serialize};

use crate::attempt::attempt;
use crate::{AtogError, CropConfig};
use garla_support::cache_file::load_or_build;

/// Layout of a domain's cache file; bump when [`DomainData`] changes.
const FORMAT: u32 = 1;

/// One feasible candidate of a domain, labelled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DomainExample {
    /// The candidate's id in the task's candidate set.
    pub candidate: u32,
    /// The grasp pose in the object frame, `[px, py, pz, qw, qx, qy, qz]`.
    pub pose: [f32; 7],
    /// The grasp-centred crop, in crop units.
    pub crop: Vec<[f32; 3]>,
    /// Whether the hand held the part after closing.
    pub held: bool,
    /// Whether the scripted policy completed the task from the grasp: the label.
    pub success: bool,
}

/// A domain's labelled candidates and how they were made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DomainData {
    /// The task.
    pub task: TaskKind,
    /// GEN candidates after geometric pruning.
    pub generated: usize,
    /// Feasible candidates (reachable, collision-free), each attempted once.
    pub feasible: usize,
    /// Feasible candidates whose crop held too few points (counted, not labelled).
    pub too_few_points: usize,
    /// The labelled candidates, in candidate order.
    pub examples: Vec<DomainExample>,
    /// Seconds the labelling took when built.
    pub seconds: f64,
}

impl DomainData {
    /// Fraction of labelled candidates from which the task succeeded.
    pub fn positive_fraction(&self) -> f64 {
        let positives = self.examples.iter().filter(|e| e.success).count();
        positives as f64 / self.examples.len().max(1) as f64
    }
}

/// How a domain is labelled: the task's env and candidate settings (its shipped config) and
/// the crop the branch reads.
#[derive(Debug, Clone, Copy)]
pub struct DomainSpec<'a> {
    /// The task's environment.
    pub env: &'a EnvConfig,
    /// Its depth views, GEN settings, grasp controller and candidate cache folder.
    pub grasps: &'a GraspsConfig,
    /// The crop stored with each label (the branch's).
    pub crop: &'a CropConfig,
    /// The seed's §4.6.2: a trial whose hand slipped further than this along the part
    /// (metres; the seed: 10 cm) is a failure, though the task was completed. `None`: slipping
    /// does not matter (§4.4's labels).
    pub slip_limit: Option<f64>,
}

impl DomainSpec<'_> {
    /// The domain's cache file under `dir`: named by the task and a hash of the settings.
    pub fn cache_file(&self, dir: &Path) -> PathBuf {
        dir.join(format!("{}-{}.bin", self.env.task.name(), self.key()))
    }

    fn key(&self) -> String {
        let shaping = serde_json::to_vec(&(
            FORMAT,
            self.env,
            &self.grasps.perception,
            &self.grasps.generator,
            &self.grasps.controller,
            self.grasps.seed,
            self.crop,
        ))
        .expect("configs serialise");
        match self.slip_limit {
            // The key of §4.4's labels is what it was before slip limits existed.
            None => CacheKey::of(&shaping).to_string(),
            Some(limit) => {
                let both = serde_json::to_vec(&(shaping, limit)).expect("bytes serialise");
                CacheKey::of(&both).to_string()
            }
        }
    }
}

/// Loads the domain from its cache file under `cache_dir`, or labels it on `workers` threads
/// (0: one per core) and writes the file; `progress(done, total)` sees the labelling advance.
/// Returns the data and whether it came from the cache.
pub fn build_domain(
    spec: DomainSpec<'_>,
    workers: usize,
    cache_dir: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(DomainData, bool), AtogError> {
    spec.crop.validate()?;
    if spec.slip_limit.is_some_and(|l| !(l.is_finite() && l > 0.0)) {
        return Err(AtogError::config(
            "slip_limit",
            "a distance > 0 in metres (the seed's §4.6.2: 0.1)",
        ));
    }
    let task = spec.env.task;
    let env_error = |message: String| AtogError::Domain {
        task: task.name().to_string(),
        message,
    };
    let file = spec.cache_file(cache_dir);
    let key = spec.key();
    load_or_build(&file, FORMAT, &key, "the domain's labels", || {
        build_domain_data(&spec, workers, progress, &env_error)
    })
}

/// Labels every feasible candidate of `spec`'s domain, `workers` at a time.
fn build_domain_data(
    spec: &DomainSpec<'_>,
    workers: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    env_error: &(dyn Fn(String) -> AtogError + Sync),
) -> Result<DomainData, AtogError> {
    let task = spec.env.task;
    let started = Instant::now();
    let mut env = ManipulationEnv::new(spec.env.clone()).map_err(|e| env_error(e.to_string()))?;
    let candidates = task_candidates(&mut env, spec.env, spec.grasps, None, CacheUse::LoadOrBuild)
        .map_err(|e| env_error(e.to_string()))?;
    let feasible = &candidates.feasible.candidates;
    drop(env);
    let done = AtomicUsize::new(0);
    // Per feasible candidate, its example (`None`: too few points in its crop).
    let attempted = try_map(
        feasible,
        threads_or_cores(Some(workers).filter(|&w| w > 0)),
        || ManipulationEnv::new(spec.env.clone()).map_err(|e| env_error(e.to_string())),
        |env, candidate| {
            let attempted = attempt(
                env,
                &candidates,
                candidate,
                spec.grasps,
                spec.crop,
                u64::from(candidate.id),
                &env_error,
            )?;
            progress(done.fetch_add(1, Ordering::SeqCst) + 1, feasible.len());
            Ok(attempted.map(|a| DomainExample {
                candidate: candidate.id,
                pose: candidate.togc_input(),
                crop: a.crop,
                held: matches!(a.outcome, TrialOutcome::Success | TrialOutcome::Failure),
                success: a.outcome == TrialOutcome::Success
                    && spec.slip_limit.is_none_or(|limit| a.max_slip <= limit),
            }))
        },
    )?;
    let too_few_points = attempted.iter().filter(|a| a.is_none()).count();
    let examples: Vec<DomainExample> = attempted.into_iter().flatten().collect();
    let data = DomainData {
        task,
        generated: candidates.geometric.candidates.len(),
        feasible: feasible.len(),
        too_few_points,
        examples,
        seconds: started.elapsed().as_secs_f64(),
    };
    Ok(data)
}
