//! `garla mmgpd tables` (issue 25 item 6): the §3.4 runs' test scores averaged over their
//! seeds, as the seed's Tables 3.1 and 3.2 (one row per split and architecture), each figure
//! with its 95 % Student-t interval over the seeds and the seed's own beside it. Every row is
//! given twice: at the epoch the seed reports (the best test epoch; for SEPARATE each type at
//! its own best test epoch) and at the epoch the validation part chose, with the gap between
//! the two.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use garla_mmgpd::detector::Architecture;
use garla_mmgpd::train::{Scores, Split};
use garla_support::stats::{mean_and_stderr, t95};
use serde::{Deserialize, Serialize};

use crate::error::{Context, Result, bail};

/// One row of the seed's Tables 3.1 and 3.2 (each figure averaged over three seeds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeedRow {
    /// The split.
    pub split: Split,
    /// The architecture.
    pub architecture: Architecture,
    /// Its parameter count as the seed gives it.
    pub parameters: &'static str,
    /// Test accuracy, precision and F1 (Table 3.1).
    pub scores: [f64; 3],
    /// Test accuracy per type, T1–T5 (Table 3.2).
    pub per_type_accuracy: [f64; 5],
}

/// The seed's Tables 3.1 and 3.2.
pub const SEED_TABLES_3_1_3_2: [SeedRow; 4] = [
    SeedRow {
        split: Split::Random,
        architecture: Architecture::Combined,
        parameters: "10.4M",
        scores: [0.867, 0.879, 0.897],
        per_type_accuracy: [0.913, 0.802, 0.908, 0.824, 0.886],
    },
    SeedRow {
        split: Split::Random,
        architecture: Architecture::Separate,
        parameters: "51.9M",
        scores: [0.871, 0.878, 0.900],
        per_type_accuracy: [0.922, 0.804, 0.908, 0.833, 0.886],
    },
    SeedRow {
        split: Split::Object,
        architecture: Architecture::Combined,
        parameters: "10.4M",
        scores: [0.829, 0.869, 0.881],
        per_type_accuracy: [0.841, 0.805, 0.847, 0.820, 0.835],
    },
    SeedRow {
        split: Split::Object,
        architecture: Architecture::Separate,
        parameters: "51.9M",
        scores: [0.859, 0.876, 0.902],
        per_type_accuracy: [0.915, 0.818, 0.854, 0.838, 0.869],
    },
];

/// The fields of a `garla mmgpd train` report that the tables read.
#[derive(Debug, Clone, Deserialize)]
struct RunReport {
    architecture: Architecture,
    split: Split,
    parameters: usize,
    epochs: Vec<serde_json::Value>,
    best_test_epoch: usize,
    best_validation_epoch: usize,
    at_best_test_epoch: Scores,
    at_best_validation_epoch: Scores,
    per_type_epochs: Option<PerTypeScores>,
}

#[derive(Debug, Clone, Deserialize)]
struct PerTypeScores {
    at_best_test_epochs: Scores,
    at_best_validation_epochs: Scores,
}

/// A figure's mean over the seeds and its 95 % half-width (0 for one seed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OverSeeds {
    /// Mean over the runs.
    pub mean: f64,
    /// Student-t 95 % half-width over the runs (0 for a single run).
    pub half_width: f64,
}

fn over_seeds(values: &[f64]) -> OverSeeds {
    let (mean, se) = mean_and_stderr(values);
    let half_width = if values.len() < 2 {
        0.0
    } else {
        t95(values.len() - 1) * se
    };
    OverSeeds { mean, half_width }
}

/// Accuracy, precision, F1 and T1–T5 accuracy over the seeds, at one choice of epoch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoresOverSeeds {
    /// Test accuracy.
    pub accuracy: OverSeeds,
    /// Test precision.
    pub precision: OverSeeds,
    /// Test F1.
    pub f1: OverSeeds,
    /// Test accuracy per type, the seed's order.
    pub per_type_accuracy: [OverSeeds; 5],
}

fn scores_over_seeds(scores: &[Scores]) -> ScoresOverSeeds {
    let of = |f: &dyn Fn(&Scores) -> f64| over_seeds(&scores.iter().map(f).collect::<Vec<_>>());
    ScoresOverSeeds {
        accuracy: of(&|s| s.accuracy),
        precision: of(&|s| s.precision),
        f1: of(&|s| s.f1),
        per_type_accuracy: std::array::from_fn(|t| of(&|s| s.per_type_accuracy[t])),
    }
}

/// One row of the tables: a split and an architecture over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableRow {
    /// The split.
    pub split: Split,
    /// The architecture.
    pub architecture: Architecture,
    /// Learnable parameters of one run (the runs of a row share their shape).
    pub parameters: usize,
    /// The report files averaged.
    pub runs: Vec<PathBuf>,
    /// At the seed's choice: the best test epoch (SEPARATE: each type at its own).
    pub at_best_test_epoch: ScoresOverSeeds,
    /// At the validation part's choice.
    pub at_validation_epoch: ScoresOverSeeds,
    /// Mean over the runs of (best test epoch's accuracy − the validation epoch's).
    pub accuracy_gap: OverSeeds,
    /// Mean over the runs of |best test epoch − validation epoch| (COMBINED's one epoch).
    pub epoch_gap: f64,
    /// The seed's figures for this row.
    pub seed: Option<SeedRow>,
}

/// Reads every `*.json` train report under `dir` (files that are not one are named) and
/// averages them by split and architecture. Reports of runs still going (fewer epochs than
/// `epochs`) are left out and listed in `unfinished`.
pub fn tables(dir: &Path, epochs: usize) -> Result<Tables> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        bail!(
            "{} holds no train reports (*.json from `garla mmgpd train`)",
            dir.display()
        );
    }
    let mut groups: BTreeMap<(u8, u8), Vec<(PathBuf, RunReport)>> = BTreeMap::new();
    let mut unfinished = Vec::new();
    for path in paths {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let report: RunReport = serde_json::from_str(&text).with_context(|| {
            format!(
                "{} is not a `garla mmgpd train` report (its JSON output)",
                path.display()
            )
        })?;
        if report.epochs.len() < epochs {
            unfinished.push(path);
            continue;
        }
        let key = (report.split as u8, report.architecture as u8);
        groups.entry(key).or_default().push((path, report));
    }
    let rows = groups.into_values().map(|runs| row(&runs)).collect();
    Ok(Tables { rows, unfinished })
}

fn row(runs: &[(PathBuf, RunReport)]) -> TableRow {
    let first = &runs[0].1;
    let separate = first.architecture == Architecture::Separate;
    let pick = |r: &RunReport, test: bool| match (&r.per_type_epochs, separate) {
        (Some(p), true) if test => p.at_best_test_epochs,
        (Some(p), true) => p.at_best_validation_epochs,
        _ if test => r.at_best_test_epoch,
        _ => r.at_best_validation_epoch,
    };
    let best: Vec<Scores> = runs.iter().map(|(_, r)| pick(r, true)).collect();
    let chosen: Vec<Scores> = runs.iter().map(|(_, r)| pick(r, false)).collect();
    let gaps: Vec<f64> = best
        .iter()
        .zip(&chosen)
        .map(|(b, c)| b.accuracy - c.accuracy)
        .collect();
    let epoch_gap = runs
        .iter()
        .map(|(_, r)| r.best_test_epoch.abs_diff(r.best_validation_epoch) as f64)
        .sum::<f64>()
        / runs.len() as f64;
    TableRow {
        split: first.split,
        architecture: first.architecture,
        parameters: first.parameters,
        runs: runs.iter().map(|(p, _)| p.clone()).collect(),
        at_best_test_epoch: scores_over_seeds(&best),
        at_validation_epoch: scores_over_seeds(&chosen),
        accuracy_gap: over_seeds(&gaps),
        epoch_gap,
        seed: SEED_TABLES_3_1_3_2
            .iter()
            .find(|s| s.split == first.split && s.architecture == first.architecture)
            .copied(),
    }
}

/// What `garla mmgpd tables` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tables {
    /// One per split and architecture that has finished runs.
    pub rows: Vec<TableRow>,
    /// Reports with fewer epochs than asked for (runs still going), left out.
    pub unfinished: Vec<PathBuf>,
}

fn cell(v: OverSeeds) -> String {
    if v.half_width > 0.0 {
        format!("{:.3} ± {:.3}", v.mean, v.half_width)
    } else {
        format!("{:.3}", v.mean)
    }
}

/// The tables as Markdown: garla's rows at both choices of epoch beside the seed's.
pub fn tables_text(t: &Tables) -> String {
    let mut out = String::from(
        "| split | architecture | seeds | parameters | epoch | accuracy | precision | F1 | T1 | T2 | T3 | T4 | T5 |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &t.rows {
        let name = |x: &dyn std::fmt::Debug| format!("{x:?}").to_lowercase();
        for (label, s) in [
            ("best test", &r.at_best_test_epoch),
            ("validation's", &r.at_validation_epoch),
        ] {
            let types: Vec<String> = s.per_type_accuracy.iter().map(|&v| cell(v)).collect();
            out.push_str(&format!(
                "| {} | {} | {} | {} | {label} | {} | {} | {} | {} |\n",
                name(&r.split),
                name(&r.architecture),
                r.runs.len(),
                r.parameters,
                cell(s.accuracy),
                cell(s.precision),
                cell(s.f1),
                types.join(" | ")
            ));
        }
        if let Some(seed) = r.seed {
            let (a, types) = (seed.scores, seed.per_type_accuracy);
            let types: Vec<String> = types.iter().map(|v| format!("{v:.3}")).collect();
            out.push_str(&format!(
                "| {} | {} (the seed) | 3 | | best test | {:.3} | {:.3} | {:.3} | {} |\n",
                name(&r.split),
                name(&r.architecture),
                a[0],
                a[1],
                a[2],
                types.join(" | ")
            ));
        }
    }
    out.push('\n');
    for r in &t.rows {
        out.push_str(&format!(
            "{} {}: best test epoch − validation's epoch, accuracy {} (epochs {:.1} apart on average)\n",
            format!("{:?}", r.split).to_lowercase(),
            format!("{:?}", r.architecture).to_lowercase(),
            cell(r.accuracy_gap),
            r.epoch_gap
        ));
    }
    for p in &t.unfinished {
        out.push_str(&format!("still running (left out): {}\n", p.display()));
    }
    out
}

#[cfg(test)]
#[path = "tables_tests.rs"]
mod tests;
