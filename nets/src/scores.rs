//! Scores of a grasp classifier's predictions against a policy's ground truth (the success
//! rate from each candidate, `garla truth`): accuracy, precision, the seed's PoMS (§4.4.4,
//! eq. 4.1) and the expected success of the selector that draws grasps in proportion to the
//! predictions (SPEC §1, step 2).
//!
//! A grasp counts as truly positive when its success rate is at least one half; a prediction
//! is positive when its probability is above one half. PoMS's SUCCESS(g) is the grasp's
//! success rate (the expectation of the 0/1 outcome the seed counts).

/// PoMS settings: `m` top grasps at least `spacing` apart, the grasps within `epsilon` of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PomsConfig {
    /// Top grasps (the seed: 3).
    pub m: usize,
    /// Radius around each top grasp, metres (the seed: 1 cm).
    pub epsilon: f64,
    /// Least distance between top grasps, metres (the seed: 4ε for door and switch).
    pub spacing: f64,
}

impl Default for PomsConfig {
    fn default() -> Self {
        Self {
            m: 3,
            epsilon: 0.01,
            spacing: 0.04,
        }
    }
}

fn truly_positive(rate: f64) -> bool {
    rate >= 0.5
}

fn predicted_positive(p: f32) -> bool {
    p > 0.5
}

/// The fraction of grasps whose predicted class matches the true one.
pub fn accuracy(predictions: &[f32], truth: &[f64]) -> f64 {
    let right = predictions
        .iter()
        .zip(truth)
        .filter(|(p, t)| predicted_positive(**p) == truly_positive(**t))
        .count();
    right as f64 / predictions.len().max(1) as f64
}

/// Of the grasps predicted positive, the fraction truly positive; `None` when none is
/// predicted positive.
pub fn precision(predictions: &[f32], truth: &[f64]) -> Option<f64> {
    let predicted: Vec<f64> = predictions
        .iter()
        .zip(truth)
        .filter(|(p, _)| predicted_positive(**p))
        .map(|(_, t)| *t)
        .collect();
    if predicted.is_empty() {
        return None;
    }
    let right = predicted.iter().filter(|t| truly_positive(**t)).count();
    Some(right as f64 / predicted.len() as f64)
}

fn distance(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The indices of the top grasps: highest prediction first (ties: lower index), each at least
/// `spacing` from those already taken, at most `m`.
pub fn top_grasps(positions: &[[f32; 3]], predictions: &[f32], config: &PomsConfig) -> Vec<usize> {
    let mut order: Vec<usize> = (0..predictions.len()).collect();
    order.sort_by(|&a, &b| predictions[b].total_cmp(&predictions[a]).then(a.cmp(&b)));
    let mut top: Vec<usize> = Vec::with_capacity(config.m);
    for g in order {
        if top.len() == config.m {
            break;
        }
        if top
            .iter()
            .all(|&t| distance(&positions[t], &positions[g]) >= config.spacing)
        {
            top.push(g);
        }
    }
    top
}

/// PoMS (eq. 4.1): the mean success rate of the grasps within `epsilon` of any top grasp
/// (the top grasps included).
pub fn poms(
    positions: &[[f32; 3]],
    predictions: &[f32],
    truth: &[f64],
    config: &PomsConfig,
) -> f64 {
    let top = top_grasps(positions, predictions, config);
    let near: Vec<f64> = (0..positions.len())
        .filter(|&g| {
            top.iter()
                .any(|&t| distance(&positions[t], &positions[g]) <= config.epsilon)
        })
        .map(|g| truth[g])
        .collect();
    near.iter().sum::<f64>() / near.len().max(1) as f64
}

/// The success rate of the selector that draws each grasp with probability proportional to
/// its prediction: `Σ_g (p_g / Σ p) · truth_g` (uniform when every prediction is 0).
pub fn expected_success(predictions: &[f32], truth: &[f64]) -> f64 {
    let total: f64 = predictions.iter().map(|&p| f64::from(p)).sum();
    if total <= 0.0 {
        return truth.iter().sum::<f64>() / truth.len().max(1) as f64;
    }
    predictions
        .iter()
        .zip(truth)
        .map(|(&p, &t)| f64::from(p) / total * t)
        .sum()
}

/// Every score of one set of predictions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scores {
    /// Mean predicted probability.
    pub mean_prediction: f64,
    /// See [`accuracy`].
    pub accuracy: f64,
    /// See [`precision`].
    pub precision: Option<f64>,
    /// See [`poms`].
    pub poms: f64,
    /// See [`expected_success`].
    pub expected_success: f64,
}

/// Scores `predictions` (one per grasp, with its object-frame position) against `truth`.
pub fn score(
    positions: &[[f32; 3]],
    predictions: &[f32],
    truth: &[f64],
    config: &PomsConfig,
) -> Scores {
    let total: f64 = predictions.iter().map(|&p| f64::from(p)).sum();
    Scores {
        mean_prediction: total / predictions.len().max(1) as f64,
        accuracy: accuracy(predictions, truth),
        precision: precision(predictions, truth),
        poms: poms(positions, predictions, truth, config),
        expected_success: expected_success(predictions, truth),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accuracy_and_precision_by_hand() {
        // Predicted positive: 0, 2, 3. Truly positive (rate ≥ 0.5): 0, 1, 3.
        let p = [0.9, 0.2, 0.7, 0.6, 0.1];
        let t = [1.0, 0.5, 0.4, 0.8, 0.0];
        // Right: 0 (+,+), 3 (+,+), 4 (−,−); wrong: 1 (−,+), 2 (+,−).
        assert_eq!(accuracy(&p, &t), 3.0 / 5.0);
        assert_eq!(precision(&p, &t), Some(2.0 / 3.0));
        assert_eq!(precision(&[0.1, 0.2], &[1.0, 1.0]), None);
    }

    #[test]
    fn poms_by_hand_with_the_spacing_rule() {
        // Positions along x, in metres. The three highest predictions are grasps 0, 1 and 2,
        // but 1 is 2 cm from 0 (closer than the 4 cm spacing), so the top three are 0, 2, 4.
        let x = |v: f32| [v, 0.0, 0.0];
        let positions = [
            x(0.0),
            x(0.02),
            x(0.10),
            x(0.105),
            x(0.30),
            x(0.309),
            x(0.5),
        ];
        let predictions = [0.95, 0.9, 0.85, 0.1, 0.8, 0.2, 0.7];
        let truth = [1.0, 1.0, 0.0, 1.0, 0.6, 0.2, 1.0];
        let config = PomsConfig::default();
        assert_eq!(top_grasps(&positions, &predictions, &config), vec![0, 2, 4]);
        // Within 1 cm of a top grasp: 0 (itself), 2 and 3 (0.5 cm away), 4 and 5 (0.9 cm).
        // Grasp 1 is 2 cm from grasp 0 and 6 is far from all. Mean of 1, 0, 1, 0.6, 0.2.
        let expected = (1.0 + 0.0 + 1.0 + 0.6 + 0.2) / 5.0;
        assert!((poms(&positions, &predictions, &truth, &config) - expected).abs() < 1e-12);
        // With m = 1 only grasp 0 and nothing within 1 cm of it: PoMS = its own rate.
        let one = PomsConfig { m: 1, ..config };
        assert_eq!(poms(&positions, &predictions, &truth, &one), 1.0);
    }

    #[test]
    fn expected_success_by_hand() {
        // Weights 0.5, 0.25, 0.25 over rates 1, 0, 0.4 → 0.5 + 0 + 0.1.
        let e = expected_success(&[0.6, 0.3, 0.3], &[1.0, 0.0, 0.4]);
        assert!((e - 0.6).abs() < 1e-6, "{e}");
        // No prediction above 0: the uniform selector's mean rate.
        assert!((expected_success(&[0.0, 0.0], &[1.0, 0.0]) - 0.5).abs() < 1e-12);
    }
}
