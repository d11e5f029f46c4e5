//! One labelled attempt at a feasible candidate, as the stability dataset and the task domains
//! both make it: the candidate's grasp-centred crop, then the grasp controller and the task's
//! scripted policy from the grasp. The outcome is the label.

use garla_envs::grasp::{self, TrialOutcome};
use garla_envs::scripted::ScriptedTaskPolicy;
use garla_envs::{GraspsConfig, ManipulationEnv, TaskCandidates, world_pose};
use garla_grasps::Candidate;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{AtogError, CropConfig, crop_for_grasp};

/// A candidate's crop and what its attempt did.
#[derive(Debug, Clone)]
pub(crate) struct Attempted {
    /// The grasp-centred crop, in crop units.
    pub crop: Vec<[f32; 3]>,
    /// The trial's outcome; never `Unreachable` (that is an error: see [`attempt`]).
    pub outcome: TrialOutcome,
    /// How far the hand slipped along the part while the task policy ran, metres.
    pub max_slip: f64,
}

/// Crops the cloud at `candidate` (resampled with `crop_seed`) and runs its trial. `Ok(None)`
/// when the crop holds too few points (the caller counts it); an environment failure, or a
/// feasible candidate found unreachable (a stale candidate cache), is `env_error`'s error.
pub(crate) fn attempt(
    env: &mut ManipulationEnv,
    candidates: &TaskCandidates,
    candidate: &Candidate,
    grasps: &GraspsConfig,
    crop: &CropConfig,
    crop_seed: u64,
    env_error: &dyn Fn(String) -> AtogError,
) -> Result<Option<Attempted>, AtogError> {
    let mut rng = ChaCha8Rng::seed_from_u64(crop_seed);
    let crop = match crop_for_grasp(
        &candidates.cloud.points,
        candidate.id,
        &candidate.isometry(),
        crop,
        &mut rng,
    ) {
        Ok(crop) => crop,
        Err(AtogError::TooFewPoints { .. }) => return Ok(None),
        Err(e) => return Err(e),
    };
    let grasp::Trial { outcome, max_slip } = grasp::trial_with_slip(
        env,
        &world_pose(&candidates.cloud, candidate),
        u64::from(candidate.id),
        &grasps.controller,
        &ScriptedTaskPolicy::default(),
    )
    .map_err(|e| env_error(e.to_string()))?;
    if let TrialOutcome::Unreachable(reason) = outcome {
        // The candidate set holds only plannable grasps, and planning is deterministic.
        return Err(env_error(format!(
            "feasible candidate {} was unreachable at its attempt ({reason:?}); the candidate \
             cache {} is stale: delete it",
            candidate.id,
            candidates.cache_file.display()
        )));
    }
    Ok(Some(Attempted {
        crop,
        outcome,
        max_slip,
    }))
}
