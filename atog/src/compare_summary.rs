//! What the §4.5 comparison's curves say: per domain and method, each metric's mean over
//! seeds at every training-set size with its standard error (the seed's Figure 4.9), its
//! average over sizes (the figure's legend), the first size at which mean PoMS reaches a
//! level, and ATOG's difference from each baseline paired by seed with a 95 % interval.

use serde::Serialize;

use garla_envs::TaskKind;
use garla_support::stats::{mean_and_stderr, t95};

use crate::compare::{CurvePoint, Method};

/// A metric of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// PoMS.
    Poms,
    /// Test-set accuracy.
    Accuracy,
    /// Test-set precision (runs that predict nothing positive are left out of its means).
    Precision,
}

impl Metric {
    /// Every metric, in the figure's column order.
    pub const ALL: [Metric; 3] = [Metric::Poms, Metric::Accuracy, Metric::Precision];

    /// The name in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            Metric::Poms => "PoMS",
            Metric::Accuracy => "accuracy",
            Metric::Precision => "precision",
        }
    }

    fn of(self, point: &CurvePoint) -> Option<f64> {
        match self {
            Metric::Poms => Some(point.poms),
            Metric::Accuracy => Some(point.accuracy),
            Metric::Precision => point.precision,
        }
    }
}

/// Mean and standard error over seeds at one training-set size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SizePoint {
    /// Training examples.
    pub examples: usize,
    /// Mean over the seeds that have a value.
    pub mean: f64,
    /// Standard error of that mean (0 with one seed).
    pub se: f64,
    /// Seeds with a value.
    pub seeds: usize,
}

/// One metric's curve of one method on one domain.
pub fn curve(
    points: &[CurvePoint],
    task: TaskKind,
    method: Method,
    metric: Metric,
) -> Vec<SizePoint> {
    let max = points
        .iter()
        .filter(|p| p.task == task && p.method == method)
        .map(|p| p.examples)
        .max()
        .unwrap_or(0);
    (1..=max)
        .filter_map(|examples| {
            let values: Vec<f64> = points
                .iter()
                .filter(|p| p.task == task && p.method == method && p.examples == examples)
                .filter_map(|p| metric.of(p))
                .collect();
            (!values.is_empty()).then(|| {
                let (mean, se) = mean_and_stderr(&values);
                SizePoint {
                    examples,
                    mean,
                    se,
                    seeds: values.len(),
                }
            })
        })
        .collect()
}

/// One method on one domain, summarised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodSummary {
    /// The domain.
    pub task: TaskKind,
    /// The method.
    pub method: Method,
    /// Seeds run.
    pub seeds: usize,
    /// Per metric, the average over sizes of the mean over seeds (the figure's legend).
    pub average: Vec<(Metric, f64)>,
    /// Mean PoMS ± SE at 5, 10, 20 and 50 examples (those reached).
    pub poms_at: Vec<SizePoint>,
    /// The fewest examples at which mean PoMS reaches 60, 70 and 80 % (`None`: never).
    pub poms_reaches: Vec<(f64, Option<usize>)>,
}

/// The distinct seeds of the points `keep` selects, in increasing order.
fn seeds_of(points: &[CurvePoint], keep: impl Fn(&CurvePoint) -> bool) -> Vec<u64> {
    let mut seeds: Vec<u64> = points.iter().filter(|p| keep(p)).map(|p| p.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    seeds
}

/// Summarises each (domain, method) of `points`.
pub fn summarise(points: &[CurvePoint]) -> Vec<MethodSummary> {
    let mut keys: Vec<(TaskKind, Method)> = Vec::new();
    for p in points {
        if !keys.contains(&(p.task, p.method)) {
            keys.push((p.task, p.method));
        }
    }
    keys.into_iter()
        .map(|(task, method)| {
            let average = Metric::ALL
                .iter()
                .map(|&metric| {
                    let c = curve(points, task, method, metric);
                    let mean = c.iter().map(|p| p.mean).sum::<f64>() / c.len().max(1) as f64;
                    (metric, mean)
                })
                .collect();
            let poms = curve(points, task, method, Metric::Poms);
            MethodSummary {
                task,
                method,
                seeds: seeds_of(points, |p| p.task == task && p.method == method).len(),
                average,
                poms_at: poms
                    .iter()
                    .filter(|p| [5, 10, 20, 50].contains(&p.examples))
                    .copied()
                    .collect(),
                poms_reaches: [0.6, 0.7, 0.8]
                    .iter()
                    .map(|&level| {
                        (
                            level,
                            poms.iter().find(|p| p.mean >= level).map(|p| p.examples),
                        )
                    })
                    .collect(),
            }
        })
        .collect()
}

/// ATOG minus a baseline on one domain and metric: per seed, the difference of the two
/// methods' averages over sizes; then its mean, SE and 95 % interval over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedDifference {
    /// The domain.
    pub task: TaskKind,
    /// The baseline ATOG is compared with.
    pub baseline: Method,
    /// The metric.
    pub metric: Metric,
    /// Seeds both methods ran.
    pub seeds: usize,
    /// Mean of ATOG − baseline.
    pub mean: f64,
    /// Its standard error.
    pub se: f64,
    /// The 95 % interval (t with seeds − 1 degrees of freedom).
    pub ci95: [f64; 2],
}

fn seed_average(
    points: &[CurvePoint],
    task: TaskKind,
    method: Method,
    seed: u64,
    metric: Metric,
) -> Option<f64> {
    let values: Vec<f64> = points
        .iter()
        .filter(|p| p.task == task && p.method == method && p.seed == seed)
        .filter_map(|p| metric.of(p))
        .collect();
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// ATOG against each other method present (ATOG Retrained included: ATOG minus it), per
/// domain and metric, paired by seed.
pub fn paired_differences(points: &[CurvePoint]) -> Vec<PairedDifference> {
    let mut out = Vec::new();
    let mut tasks: Vec<TaskKind> = Vec::new();
    for p in points {
        if !tasks.contains(&p.task) {
            tasks.push(p.task);
        }
    }
    for task in tasks {
        let seeds = seeds_of(points, |p| p.task == task);
        for baseline in [Method::PoseNet, Method::PointConv, Method::AtogRetrained] {
            for metric in Metric::ALL {
                let diffs: Vec<f64> = seeds
                    .iter()
                    .filter_map(|&seed| {
                        Some(
                            seed_average(points, task, Method::Atog, seed, metric)?
                                - seed_average(points, task, baseline, seed, metric)?,
                        )
                    })
                    .collect();
                if diffs.is_empty() {
                    continue;
                }
                let (mean, se) = mean_and_stderr(&diffs);
                let half = t95(diffs.len() - 1) * se;
                out.push(PairedDifference {
                    task,
                    baseline,
                    metric,
                    seeds: diffs.len(),
                    mean,
                    se,
                    ci95: [mean - half, mean + half],
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(method: Method, seed: u64, examples: usize, poms: f64) -> CurvePoint {
        CurvePoint {
            task: TaskKind::Door,
            method,
            seed,
            examples,
            positives: 0,
            poms,
            accuracy: poms,
            precision: (examples > 1).then_some(poms),
        }
    }

    #[test]
    fn curves_averages_and_paired_differences_by_hand() {
        // Two seeds, two sizes. ATOG: seed 0 → 0.5, 0.9; seed 1 → 0.7, 0.9.
        // Pose-Net: seed 0 → 0.4, 0.6; seed 1 → 0.6, 0.8.
        let points = vec![
            point(Method::Atog, 0, 1, 0.5),
            point(Method::Atog, 0, 2, 0.9),
            point(Method::Atog, 1, 1, 0.7),
            point(Method::Atog, 1, 2, 0.9),
            point(Method::PoseNet, 0, 1, 0.4),
            point(Method::PoseNet, 0, 2, 0.6),
            point(Method::PoseNet, 1, 1, 0.6),
            point(Method::PoseNet, 1, 2, 0.8),
        ];
        let c = curve(&points, TaskKind::Door, Method::Atog, Metric::Poms);
        assert_eq!(c.len(), 2);
        assert!((c[0].mean - 0.6).abs() < 1e-12);
        // SE of {0.5, 0.7}: sd 0.1414 / √2 = 0.1.
        assert!((c[0].se - 0.1).abs() < 1e-12, "{}", c[0].se);
        // Precision is absent at size 1: its curve starts at 2.
        let p = curve(&points, TaskKind::Door, Method::Atog, Metric::Precision);
        assert_eq!(p[0].examples, 2);
        let s = summarise(&points);
        let atog = s.iter().find(|m| m.method == Method::Atog).unwrap();
        // Average over sizes of the seed means: (0.6 + 0.9) / 2.
        assert!((atog.average[0].1 - 0.75).abs() < 1e-12);
        assert_eq!(
            atog.poms_reaches,
            vec![(0.6, Some(1)), (0.7, Some(2)), (0.8, Some(2))]
        );
        // Per seed: ATOG 0.7 vs 0.5 (+0.2), 0.8 vs 0.7 (+0.1): mean 0.15, SE 0.05, and the
        // interval 0.15 ± t(0.975, 1 df) × 0.05, t with one degree of freedom being the
        // Cauchy distribution's tan(0.475 π) = 12.7062…
        let d = paired_differences(&points);
        let poms = d
            .iter()
            .find(|d| d.baseline == Method::PoseNet && d.metric == Metric::Poms)
            .unwrap();
        assert_eq!(poms.seeds, 2);
        assert!((poms.mean - 0.15).abs() < 1e-12 && (poms.se - 0.05).abs() < 1e-12);
        let t = (0.475 * std::f64::consts::PI).tan();
        assert!((poms.ci95[0] - (0.15 - t * 0.05)).abs() < 1e-9);
    }
}
