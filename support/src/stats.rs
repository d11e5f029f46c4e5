//! The statistics of the summaries: smoothed success curves, means with standard errors, paired differences with
//! Student-t and percentile-bootstrap 95 % intervals, and the seeds a paired test would need
//! for 80 % power at the observed spread.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// Success over the last `window` episodes, per episode (fewer at the start): a run's
/// learning curve, as the seed's Figure 5.3 smooths it.
pub fn smoothed(successes: &[bool], window: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(successes.len());
    let mut sum = 0usize;
    for (i, &s) in successes.iter().enumerate() {
        sum += usize::from(s);
        if i >= window {
            sum -= usize::from(successes[i - window]);
        }
        out.push(sum as f64 / (i + 1).min(window) as f64);
    }
    out
}

/// Mean and standard error (of the mean) of `values`; the error is 0 for fewer than two.
pub fn mean_and_stderr(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// The two-sided 95 % quantile of Student's t with `df` degrees of freedom (NaN for 0).
pub fn t95(df: usize) -> f64 {
    if df == 0 {
        return f64::NAN;
    }
    StudentsT::new(0.0, 1.0, df as f64)
        .expect("df ≥ 1 is a valid t distribution")
        .inverse_cdf(0.975)
}

/// Mean and 95 % Student-t confidence half-width of paired differences.
pub fn paired_interval(diffs: &[f64]) -> (f64, f64) {
    let (mean, se) = mean_and_stderr(diffs);
    (mean, t95(diffs.len().saturating_sub(1)) * se)
}

/// Resamples of the percentile bootstrap.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The percentile-bootstrap 95 % interval `(low, high)` of the mean of `values`:
/// [`BOOTSTRAP_RESAMPLES`] resamples with replacement, seeded by `seed` so a summary is
/// reproducible; `None` for an empty sample.
pub fn bootstrap_interval(values: &[f64], seed: u64) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = values.len();
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| means[((q * (BOOTSTRAP_RESAMPLES - 1) as f64).round()) as usize];
    Some((at(0.025), at(0.975)))
}

/// Seeds a two-sided paired t-test at α = 0.05 needs for 80 % power to detect a mean
/// difference `difference` when the differences have standard deviation `sd`: the normal
/// approximation `((z₀.₉₇₅ + z₀.₈) · sd / difference)²` with Guenther's correction
/// `+ z₀.₉₇₅² / 2` for the t-test, rounded up (at least 2). `None` when the observed
/// difference is 0 (no finite number of seeds detects it) or a value is not finite.
pub fn seeds_for_power(difference: f64, sd: f64) -> Option<u64> {
    if difference == 0.0 || !difference.is_finite() || !sd.is_finite() {
        return None;
    }
    let z = Normal::standard();
    let (z_alpha, z_power) = (z.inverse_cdf(0.975), z.inverse_cdf(0.8));
    let n = ((z_alpha + z_power) * sd / difference).powi(2) + z_alpha * z_alpha / 2.0;
    Some((n.ceil() as u64).max(2))
}

/// Two agents compared seed by seed: the differences `a − b` of one score over the seeds both
/// have.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedComparison {
    /// Seeds in both.
    pub seeds: usize,
    /// Mean difference.
    pub mean: f64,
    /// Student-t 95 % half-width (NaN for one seed).
    pub t_half_width: f64,
    /// Percentile-bootstrap 95 % interval of the mean difference.
    pub bootstrap: (f64, f64),
    /// Seeds an 80 %-power paired test of the observed difference would need at the observed
    /// spread (`None` when the mean difference is 0).
    pub seeds_for_power: Option<u64>,
}

/// Compares `a` and `b` (score by seed) over their common seeds; `None` when they share none.
pub fn compare_paired(
    a: &std::collections::BTreeMap<u64, f64>,
    b: &std::collections::BTreeMap<u64, f64>,
    seed: u64,
) -> Option<PairedComparison> {
    let diffs: Vec<f64> = a
        .iter()
        .filter_map(|(k, x)| b.get(k).map(|y| x - y))
        .collect();
    let (mean, t_half_width) = paired_interval(&diffs);
    Some(PairedComparison {
        seeds: diffs.len(),
        mean,
        t_half_width,
        bootstrap: bootstrap_interval(&diffs, seed)?,
        seeds_for_power: seeds_for_power(mean, sample_sd(&diffs)),
    })
}

/// The sample standard deviation of `values` (0 for fewer than two).
pub fn sample_sd(values: &[f64]) -> f64 {
    let (_, se) = mean_and_stderr(values);
    se * (values.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::Distribution;

    #[test]
    fn t_quantiles_match_the_table() {
        // Student-t two-sided 95 % quantiles from any table.
        for (df, q) in [
            (1, 12.706),
            (4, 2.776),
            (9, 2.262),
            (30, 2.042),
            (120, 1.980),
        ] {
            assert!((t95(df) - q).abs() < 1e-3, "df {df}: {}", t95(df));
        }
        assert!(t95(0).is_nan());
        let (m, half) = paired_interval(&[1.0, 2.0, 3.0]);
        // mean 2, sd 1, se 1/√3, t(2) = 4.303.
        assert!((m - 2.0).abs() < 1e-12 && (half - 4.303 / 3f64.sqrt()).abs() < 1e-3);
    }

    #[test]
    fn the_bootstrap_interval_of_a_known_normal_sample_covers_its_mean_with_the_right_width() {
        // 400 draws of N(1, 2²): the mean's 95 % interval is about 1 ± 1.96 · 2 / 20.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let normal = rand_distr::Normal::new(1.0, 2.0).unwrap();
        let sample: Vec<f64> = (0..400).map(|_| normal.sample(&mut rng)).collect();
        let (mean, _) = mean_and_stderr(&sample);
        let (low, high) = bootstrap_interval(&sample, 1).unwrap();
        assert!(low < mean && mean < high, "{low} {mean} {high}");
        assert!(
            low < 1.0 && 1.0 < high,
            "covers the true mean: {low} {high}"
        );
        let width = high - low;
        let expected = 2.0 * 1.96 * sample_sd(&sample) / 20.0;
        assert!(
            (width / expected - 1.0).abs() < 0.1,
            "width {width} vs {expected}"
        );
        // Reproducible by seed; a constant sample has a zero-width interval.
        assert_eq!(bootstrap_interval(&sample, 1), Some((low, high)));
        assert_eq!(bootstrap_interval(&[0.3; 5], 2), Some((0.3, 0.3)));
        assert_eq!(bootstrap_interval(&[], 2), None);
    }

    #[test]
    fn a_paired_comparison_uses_only_the_seeds_both_agents_have() {
        let a = std::collections::BTreeMap::from([(0, 0.5), (1, 0.7), (2, 0.9), (5, 1.0)]);
        let b = std::collections::BTreeMap::from([(0, 0.4), (1, 0.4), (2, 0.6), (3, 0.0)]);
        let c = compare_paired(&a, &b, 0).unwrap();
        // Differences 0.1, 0.3, 0.3 (seeds 0, 1, 2): mean 0.7 / 3.
        assert_eq!(c.seeds, 3);
        assert!((c.mean - 0.7 / 3.0).abs() < 1e-12, "{c:?}");
        let (low, high) = c.bootstrap;
        assert!((0.1 - 1e-12..=0.3 + 1e-12).contains(&low) && low <= c.mean && c.mean <= high);
        assert!(high <= 0.3 + 1e-12, "{c:?}");
        let sd = sample_sd(&[0.1, 0.3, 0.3]);
        assert_eq!(c.seeds_for_power, seeds_for_power(0.7 / 3.0, sd));
        let none = std::collections::BTreeMap::from([(9, 1.0)]);
        assert_eq!(compare_paired(&a, &none, 0), None);
    }

    #[test]
    fn the_seeds_for_power_of_a_case_computed_by_hand() {
        // sd 1, difference 0.5: ((1.959964 + 0.841621) · 2)² = 31.3955, + 1.959964² / 2 =
        // 1.9207 → 33.32 → 34 seeds.
        assert_eq!(seeds_for_power(0.5, 1.0), Some(34));
        // The sign of the difference does not matter; a large effect still needs 2.
        assert_eq!(seeds_for_power(-0.5, 1.0), Some(34));
        assert_eq!(seeds_for_power(10.0, 0.1), Some(2));
        assert_eq!(seeds_for_power(0.0, 1.0), None);
        assert!((sample_sd(&[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-12);
    }
}
