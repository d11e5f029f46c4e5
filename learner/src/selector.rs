//! Grasp selection at the start of an episode (seed §5.3.3, SPEC §1 step 2 and §6).

use rand::distr::{Distribution, weighted::WeightedIndex};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::LearnerError;

/// Which selector an agent uses (TOML: `selector = { kind = "togc" }`, `{ kind = "random" }`,
/// `{ kind = "oracle", ids = [3, 17] }`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GraspSelector {
    /// garla and the unweighted ablation: uniform until the TOGC has been trained once, then
    /// with probability proportional to its predicted success (normalised).
    #[default]
    Togc,
    /// Uniform over all feasible candidates.
    Random,
    /// Uniform over the given grasp ids (those another run succeeded from) that are among the
    /// candidates.
    Oracle {
        /// The grasp ids to choose among.
        ids: Vec<u64>,
    },
}

/// A [`GraspSelector`] with its seeded RNG.
#[derive(Debug, Clone)]
pub struct Selector {
    kind: GraspSelector,
    rng: ChaCha8Rng,
}

impl Selector {
    /// A selector of the given kind drawing from a ChaCha8 RNG seeded with `seed`.
    pub fn new(kind: GraspSelector, seed: u64) -> Self {
        Self {
            kind,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The selector's kind.
    pub fn kind(&self) -> &GraspSelector {
        &self.kind
    }

    /// Chooses one of `candidate_ids`. `predicted_success[i]` is the TOGC's success
    /// probability for candidate `i`, or `None` while the TOGC has not been trained; only the
    /// `togc` kind uses it. If every prediction is 0 (or not finite), the choice is uniform.
    pub fn select(
        &mut self,
        candidate_ids: &[u64],
        predicted_success: Option<&[f32]>,
    ) -> Result<u64, LearnerError> {
        if candidate_ids.is_empty() {
            return Err(LearnerError::Selector(
                "no grasp candidates: GEN proposed none that passed pruning".into(),
            ));
        }
        match &self.kind {
            GraspSelector::Random => Ok(self.uniform(candidate_ids)),
            GraspSelector::Oracle { ids } => {
                let allowed: Vec<u64> = candidate_ids
                    .iter()
                    .copied()
                    .filter(|id| ids.contains(id))
                    .collect();
                if allowed.is_empty() {
                    return Err(LearnerError::Selector(format!(
                        "none of the oracle's {} grasp ids is among the {} candidates: \
                         was the oracle file written for this object and GEN config?",
                        ids.len(),
                        candidate_ids.len()
                    )));
                }
                Ok(self.uniform(&allowed))
            }
            GraspSelector::Togc => match predicted_success {
                None => Ok(self.uniform(candidate_ids)),
                Some(p) => {
                    if p.len() != candidate_ids.len() {
                        return Err(LearnerError::Dimension {
                            what: "predicted_success (count)",
                            expected: candidate_ids.len(),
                            got: p.len(),
                            hint: "predict one probability per candidate",
                        });
                    }
                    let w: Vec<f32> = p
                        .iter()
                        .map(|v| if v.is_finite() { v.max(0.0) } else { 0.0 })
                        .collect();
                    match WeightedIndex::new(&w) {
                        Ok(dist) => Ok(candidate_ids[dist.sample(&mut self.rng)]),
                        Err(_) => Ok(self.uniform(candidate_ids)),
                    }
                }
            },
        }
    }

    fn uniform(&mut self, ids: &[u64]) -> u64 {
        ids[self.rng.random_range(0..ids.len())]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn histogram(selector: &mut Selector, ids: &[u64], p: Option<&[f32]>) -> Vec<usize> {
        let mut counts = vec![0; ids.len()];
        for _ in 0..20_000 {
            let id = selector.select(ids, p).expect("candidates");
            counts[ids.iter().position(|&i| i == id).expect("a candidate")] += 1;
        }
        counts
    }

    #[test]
    fn togc_is_uniform_until_trained_then_proportional() {
        let ids = [10, 20, 30, 40];
        let mut s = Selector::new(GraspSelector::Togc, 1);
        let uniform = histogram(&mut s, &ids, None);
        assert!(
            uniform
                .iter()
                .all(|&c| (c as f64 / 20_000.0 - 0.25).abs() < 0.02)
        );
        // Predictions 0.1, 0.2, 0.3, 0.4 (already summing to 1) → those frequencies.
        let p = [0.1, 0.2, 0.3, 0.4];
        let counts = histogram(&mut s, &ids, Some(&p));
        for (c, want) in counts.iter().zip(p) {
            assert!(
                (*c as f64 / 20_000.0 - f64::from(want)).abs() < 0.02,
                "{counts:?}"
            );
        }
        // Unnormalised predictions are normalised; all-zero falls back to uniform.
        let counts = histogram(&mut s, &ids, Some(&[0.0, 0.0, 0.9, 0.9]));
        assert_eq!(counts[0] + counts[1], 0);
        assert!(
            histogram(&mut s, &ids, Some(&[0.0; 4]))
                .iter()
                .all(|&c| c > 4000)
        );
    }

    #[test]
    fn oracle_and_random() {
        let ids = [1, 2, 3, 4, 5];
        let mut oracle = Selector::new(
            GraspSelector::Oracle {
                ids: vec![2, 5, 99],
            },
            2,
        );
        let counts = histogram(&mut oracle, &ids, Some(&[1.0; 5]));
        assert_eq!(counts[0] + counts[2] + counts[3], 0);
        assert!(counts[1] > 9000 && counts[4] > 9000);
        let mut none = Selector::new(GraspSelector::Oracle { ids: vec![7] }, 2);
        assert!(none.select(&ids, None).is_err());
        let mut random = Selector::new(GraspSelector::Random, 3);
        assert!(
            histogram(&mut random, &ids, Some(&[0.0, 0.0, 0.0, 0.0, 1.0]))
                .iter()
                .all(|&c| c > 3500)
        );
        assert!(random.select(&[], None).is_err());
    }

    #[test]
    fn same_seed_same_choices() {
        let ids = [1, 2, 3];
        let mut a = Selector::new(GraspSelector::Random, 9);
        let mut b = Selector::new(GraspSelector::Random, 9);
        for _ in 0..50 {
            assert_eq!(a.select(&ids, None).ok(), b.select(&ids, None).ok());
        }
        let kind: GraspSelector = toml::from_str("kind = \"oracle\"\nids = [3, 4]").expect("toml");
        assert_eq!(kind, GraspSelector::Oracle { ids: vec![3, 4] });
    }
}
