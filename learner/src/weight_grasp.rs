//! WeightGrasp: flipping-mass weights of the TOGC's grasp labels (seed §5.3.4, SPEC §4).
//!
//! For each grasp `g` of the TOGC dataset, with its stored post-grasp state `s_g` and latest
//! label `l_g`: `a_g = π(s_g)`, `q_g = Q(s_g, a_g)` (a vector), `t_D = median` of all values
//! of all `q_g`, flipping mass `fm_g` = sum of the values that disagree with the label when
//! thresholded at `t_D`, flipping probability `fp_g = fm_g / Σ_i q_{g,i}`, and the weight
//! `w_g = 1 / (fp_g + c)`. The pure maths is [`flipping_weights`], over plain values.

use serde::{Deserialize, Serialize};

use crate::{LearnerError, Policy};

/// Which values of the twin critics form `q_g`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum QValues {
    /// `q_g = [Q1, Q2]`: the twin critics as a two-value distribution (default).
    #[default]
    TwoValue,
    /// `q_g = [min(Q1, Q2)]`: a scalar critic (TD3's clipped value).
    Min,
}

/// Whether labels are weighted at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// garla: flipping-mass weights.
    #[default]
    FlippingMass,
    /// The unweighted ablation: `w = 1` for every grasp.
    Unweighted,
}

/// WeightGrasp settings (TOML table `[weight_grasp]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WeightGraspConfig {
    /// Weighted (garla) or unweighted (ablation).
    pub weighting: Weighting,
    /// Which critic values form `q_g`.
    pub q_values: QValues,
    /// The stability constant `c` of `w = 1 / (fp + c)`.
    pub c: f32,
}

impl Default for WeightGraspConfig {
    fn default() -> Self {
        Self {
            weighting: Weighting::FlippingMass,
            q_values: QValues::TwoValue,
            c: 0.1,
        }
    }
}

impl WeightGraspConfig {
    /// Checks value ranges; the error names the offending key.
    pub fn validate(&self) -> Result<(), LearnerError> {
        if !(self.c.is_finite() && self.c > 0.0) {
            return Err(LearnerError::InvalidConfig {
                key: "weight_grasp.c",
                problem: format!("is {}; it must be > 0 (default 0.1)", self.c),
            });
        }
        Ok(())
    }
}

/// Every intermediate quantity of WeightGrasp, per grasp in dataset order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspWeights {
    /// `t_D`, the median of all values (mean of the two middle ones for an even count).
    pub threshold: f32,
    /// `fm_g`.
    pub flipping_mass: Vec<f32>,
    /// `fp_g`.
    pub flipping_probability: Vec<f32>,
    /// `w_g`.
    pub weights: Vec<f32>,
    /// The fraction of grasps whose critic verdict at `t_D` agrees with the stored label: the
    /// verdict is "success" when the mean of `q_g` is above `t_D`, "failure" otherwise (a tie
    /// counts as failure). It measures how far the critics and the labels disagree, for the
    /// per-training log; the weights do not use it.
    pub critic_agreement: f32,
}

/// The median of `values` (mean of the two middle values when their count is even).
pub fn median(values: &[f32]) -> f32 {
    let mut v = values.to_vec();
    v.sort_by(f32::total_cmp);
    let n = v.len();
    if n == 0 {
        return f32::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Eqs. 5.14–5.17 over plain values: `values[g]` is `q_g`, `labels[g]` is `l_g` (true = 1).
///
/// A value *equal* to `t_D` never flips (eq. 5.15 uses strict inequalities).
/// Fallback (SPEC §4): critic estimates can be ≤ 0, so whenever `Σ_i q_{g,i}` is not strictly
/// positive, `fp_g` is the *count* ratio (flipping values / values) instead of the mass ratio.
/// Guard: with mixed signs a positive sum can still give a mass ratio outside `[0, 1]`; it is
/// clamped to `[0, 1]` so that `w_g` stays in `[1/(1+c), 1/c]`.
pub fn flipping_weights(
    values: &[Vec<f32>],
    labels: &[bool],
    c: f32,
) -> Result<GraspWeights, LearnerError> {
    if values.len() != labels.len() {
        return Err(LearnerError::Dimension {
            what: "labels (count)",
            expected: values.len(),
            got: labels.len(),
            hint: "pass one label per grasp's q-values",
        });
    }
    let all: Vec<f32> = values.iter().flatten().copied().collect();
    let threshold = median(&all);
    let mut flipping_mass = Vec::with_capacity(values.len());
    let mut flipping_probability = Vec::with_capacity(values.len());
    let mut weights = Vec::with_capacity(values.len());
    let mut agreeing = 0usize;
    for (q_g, &l_g) in values.iter().zip(labels) {
        let mean = q_g.iter().sum::<f32>() / q_g.len().max(1) as f32;
        agreeing += usize::from((mean > threshold) == l_g);
        let flips = |q: f32| (q < threshold && l_g) || (q > threshold && !l_g);
        let fm_g: f32 = q_g.iter().copied().filter(|&q| flips(q)).sum();
        let total: f32 = q_g.iter().sum();
        let fp_g = if total > 0.0 {
            (fm_g / total).clamp(0.0, 1.0)
        } else {
            // Fallback: the sum is not strictly positive, use the count ratio.
            let flipping = q_g.iter().filter(|&&q| flips(q)).count();
            flipping as f32 / q_g.len().max(1) as f32
        };
        flipping_mass.push(fm_g);
        flipping_probability.push(fp_g);
        weights.push(1.0 / (fp_g + c));
    }
    Ok(GraspWeights {
        threshold,
        flipping_mass,
        flipping_probability,
        weights,
        critic_agreement: agreeing as f32 / values.len().max(1) as f32,
    })
}

/// `q_g` from a twin-critic pair `[Q1, Q2]` in the configured form.
pub fn q_vector(pair: &[f32], mode: QValues) -> Vec<f32> {
    match mode {
        QValues::TwoValue => pair.to_vec(),
        QValues::Min => vec![pair.iter().copied().fold(f32::INFINITY, f32::min)],
    }
}

/// WeightGrasp for a dataset of post-grasp states `s_g` and labels `l_g` with the current
/// policy and critics (eqs. 5.12–5.17). The unweighted ablation returns `w = 1` everywhere;
/// its threshold, flipping quantities and critic agreement are still computed, so that the
/// per-training log of both agents shows what the critics said.
pub fn weigh_grasps(
    policy: &Policy,
    states: &[Vec<f32>],
    labels: &[bool],
    config: &WeightGraspConfig,
) -> Result<GraspWeights, LearnerError> {
    config.validate()?;
    let pairs = policy.q_values_of_policy(states)?;
    let values: Vec<Vec<f32>> = pairs.iter().map(|p| q_vector(p, config.q_values)).collect();
    let weighed = flipping_weights(&values, labels, config.c)?;
    Ok(match config.weighting {
        Weighting::FlippingMass => weighed,
        Weighting::Unweighted => GraspWeights {
            weights: vec![1.0; labels.len()],
            ..weighed
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-5, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn scalar_critic_by_hand() {
        // Values 1, 2, 3, 4 → t_D = 2.5. Labels 1, 0, 1, 0.
        // g0: 1 < 2.5 with l = 1 flips → fp 1 → w 1/1.1. g1: 2 < 2.5 with l = 0 agrees → w 10.
        // g2: 3 > 2.5 with l = 1 agrees → w 10. g3: 4 > 2.5 with l = 0 flips → w 1/1.1.
        let values = vec![vec![1.0], vec![2.0], vec![3.0], vec![4.0]];
        let w = flipping_weights(&values, &[true, false, true, false], 0.1).expect("sizes");
        assert_eq!(w.threshold, 2.5);
        close(&w.flipping_mass, &[1.0, 0.0, 0.0, 4.0]);
        close(&w.flipping_probability, &[1.0, 0.0, 0.0, 1.0]);
        close(&w.weights, &[1.0 / 1.1, 10.0, 10.0, 1.0 / 1.1]);
        // Verdicts at 2.5: fail, fail, success, success against labels 1, 0, 1, 0.
        assert_eq!(w.critic_agreement, 0.5);
        let all_agree = flipping_weights(&values, &[false, false, true, true], 0.1).unwrap();
        assert_eq!(all_agree.critic_agreement, 1.0);
    }

    #[test]
    fn two_value_critic_by_hand_with_ties_at_the_median() {
        // All values 1, 3, 2, 2, 4, 0.5 → sorted 0.5 1 2 2 3 4 → t_D = 2.
        // g0 = [1, 3], l = 1: 1 flips → fm 1, sum 4 → fp 0.25 → w 1/0.35.
        // g1 = [2, 2], l = 1: both tie with t_D, none flips → fp 0 → w 10.
        // g2 = [4, 0.5], l = 0: 4 flips → fm 4, sum 4.5 → fp 8/9 → w 1/(8/9 + 0.1).
        let values = vec![vec![1.0, 3.0], vec![2.0, 2.0], vec![4.0, 0.5]];
        let w = flipping_weights(&values, &[true, true, false], 0.1).expect("sizes");
        assert_eq!(w.threshold, 2.0);
        close(&w.flipping_mass, &[1.0, 0.0, 4.0]);
        close(&w.flipping_probability, &[0.25, 0.0, 8.0 / 9.0]);
        close(&w.weights, &[1.0 / 0.35, 10.0, 1.0 / (8.0 / 9.0 + 0.1)]);
        // A scalar tie: the single value equal to t_D does not flip either label.
        let w = flipping_weights(
            &[vec![1.0], vec![2.0], vec![3.0]],
            &[true, false, true],
            0.1,
        )
        .expect("sizes");
        assert_eq!(w.threshold, 2.0);
        close(&w.flipping_probability, &[1.0, 0.0, 0.0]);
    }

    #[test]
    fn non_positive_values_fall_back_to_the_count_ratio() {
        // All values −1, −2, 0.5, −3 → sorted −3 −2 −1 0.5 → t_D = −1.5.
        // g0 = [−1, −2], l = 1: −2 flips → fm −2; sum −3 ≤ 0 → fp = 1/2 → w 1/0.6.
        // g1 = [0.5, −3], l = 0: 0.5 flips → fm 0.5; sum −2.5 ≤ 0 → fp = 1/2 → w 1/0.6.
        let values = vec![vec![-1.0, -2.0], vec![0.5, -3.0]];
        let w = flipping_weights(&values, &[true, false], 0.1).expect("sizes");
        assert_eq!(w.threshold, -1.5);
        close(&w.flipping_mass, &[-2.0, 0.5]);
        close(&w.flipping_probability, &[0.5, 0.5]);
        close(&w.weights, &[1.0 / 0.6, 1.0 / 0.6]);
        // Scalar zero: sum 0 is not strictly positive → count ratio.
        let w = flipping_weights(&[vec![0.0], vec![1.0]], &[true, true], 0.1).expect("sizes");
        assert_eq!(w.threshold, 0.5);
        close(&w.flipping_probability, &[1.0, 0.0]);
    }

    #[test]
    fn min_mode_takes_the_smaller_twin() {
        assert_eq!(q_vector(&[0.3, -0.2], QValues::Min), vec![-0.2]);
        assert_eq!(q_vector(&[0.3, -0.2], QValues::TwoValue), vec![0.3, -0.2]);
    }

    #[test]
    fn weighs_a_dataset_with_the_current_policy_and_critics() {
        let td3 = crate::Td3::new(
            crate::Td3Config {
                hidden: [8, 8],
                ..crate::Td3Config::default()
            },
            3,
            2,
            &crate::Device::flex(),
        )
        .expect("valid");
        let states: Vec<Vec<f32>> = (0..6)
            .map(|i| vec![i as f32 * 0.3 - 1.0, 0.5, 0.1])
            .collect();
        let labels = [true, false, true, true, false, false];
        let policy = td3.policy();
        let config = WeightGraspConfig::default();
        let w = weigh_grasps(&policy, &states, &labels, &config).expect("dims");
        // Same numbers as the pure function on q_g = [Q1, Q2](s_g, π(s_g)).
        let q = policy.q_values_of_policy(&states).expect("dims");
        assert_eq!(w, flipping_weights(&q, &labels, 0.1).expect("sizes"));
        assert!(
            w.weights
                .iter()
                .all(|&x| (1.0 / 1.1 - 1e-6..=10.0 + 1e-6).contains(&x))
        );
        let min = WeightGraspConfig {
            q_values: QValues::Min,
            ..config.clone()
        };
        let w_min = weigh_grasps(&policy, &states, &labels, &min).expect("dims");
        let q_min: Vec<Vec<f32>> = q.iter().map(|p| q_vector(p, QValues::Min)).collect();
        assert_eq!(
            w_min,
            flipping_weights(&q_min, &labels, 0.1).expect("sizes")
        );
        let unweighted = WeightGraspConfig {
            weighting: Weighting::Unweighted,
            ..config
        };
        let w1 = weigh_grasps(&policy, &states, &labels, &unweighted).expect("dims");
        assert_eq!(w1.weights, vec![1.0; 6]);
        // The critics' view is logged for the ablation too.
        assert_eq!(w1.threshold, w.threshold);
        assert_eq!(w1.critic_agreement, w.critic_agreement);
    }

    #[test]
    fn mismatched_counts_are_an_error() {
        assert!(flipping_weights(&[vec![1.0]], &[], 0.1).is_err());
        let bad = WeightGraspConfig {
            c: 0.0,
            ..WeightGraspConfig::default()
        };
        assert!(
            bad.validate()
                .expect_err("c 0")
                .to_string()
                .contains("weight_grasp.c")
        );
    }
}
