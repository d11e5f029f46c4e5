//! The stability prior of a run's candidates (the seed's §6.2, "feeding the stability prior
//! into the task classifier"): the frozen, pre-trained branch's probability that each feasible
//! candidate holds, read off the candidate's grasp-centred crop of the task's cloud, for the
//! TOGC's optional eighth input (`togc.stability_branch`). Computed once per process when the
//! candidate table is built.

use std::path::Path;

use burn::tensor::Device;
use garla_envs::TaskCandidates;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::pointconv::GroupingPlan;
use crate::{AtogError, crop_for_grasp, load_frozen_branch};

/// The branch in `branch_file`'s success probability for every feasible candidate of
/// `candidates`, in their order. Each crop is drawn as the labelled domains draw it (resampled
/// with the candidate's id as the seed), so a candidate's prior is the one `garla atog compare`
/// gives it. A candidate whose crop holds too few points is an error naming it (the run cannot
/// give it a prior, and dropping it would change the candidate set silently); so is an
/// unreadable or foreign checkpoint.
pub fn stability_priors(
    candidates: &TaskCandidates,
    branch_file: &Path,
) -> Result<Vec<f32>, AtogError> {
    let (net, branch, crop) = load_frozen_branch(branch_file, None)?;
    let plans = candidates
        .feasible
        .candidates
        .iter()
        .map(|c| {
            let mut rng = ChaCha8Rng::seed_from_u64(u64::from(c.id));
            let points = crop_for_grasp(
                &candidates.cloud.points,
                c.id,
                &c.isometry(),
                &crop,
                &mut rng,
            )?;
            GroupingPlan::new(&points, &branch.layers)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<&GroupingPlan> = plans.iter().collect();
    let priors = net.success_probabilities(&refs, &Device::flex());
    if let Some((k, p)) = priors.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(AtogError::file(branch_file)(format!(
            "gives candidate {} a stability of {p}: its weights are not finite (pre-train the \
             branch again)",
            candidates.feasible.candidates[k].id
        )));
    }
    Ok(priors)
}
