//! `garla mmgpd figures` (issue 25 item 9): chapter 3's pictures from the committed results:
//! per-type accuracy beside the seed's Table 3.1, the clutter outcomes beside its Table 3.3,
//! and 5type's type usage beside the seed's histogram.

use std::path::{Path, PathBuf};

use garla_plots::{BarChart, BarSeries, draw_bars};
use garla_support::stats::paired_interval;
use serde_json::Value;

use super::clutter::{SEED_TABLE_3_3, SEED_TYPE_USAGE};
use crate::error::{Context, Result, StudyError, bail};

/// The seed's COMBINED per-type test accuracy, random split (Table 3.1), T1–T5.
pub const SEED_PER_TYPE_ACCURACY: [f64; 5] = [0.913, 0.802, 0.908, 0.824, 0.886];

const TYPES: [&str; 5] = [
    "wide power",
    "wide precision",
    "basic power",
    "basic precision",
    "pincher",
];

fn read_json(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))
}

fn five(v: &Value, what: &str) -> Result<Vec<f64>> {
    let Some(a) = v.as_array().filter(|a| a.len() == 5) else {
        bail!("{what} is not a list of five numbers");
    };
    a.iter()
        .map(|x| {
            x.as_f64()
                .ok_or_else(|| StudyError::Invalid(format!("{what} holds a non-number")))
        })
        .collect()
}

/// One system's per-pile rates from a clutter report's trials: (mean, low, high) of the
/// success rate and of the removal rate.
fn per_pile(trials: &[Value], system: &str) -> Option<[(f64, f64, f64); 2]> {
    let rows: Vec<&Value> = trials.iter().filter(|t| t["system"] == system).collect();
    if rows.is_empty() {
        return None;
    }
    let rate = |t: &Value| -> [f64; 2] {
        let attempts = t["result"]["attempts"].as_array().map_or(&[][..], |a| a);
        let ok = attempts
            .iter()
            .filter(|a| a["result"].get("Success").is_some())
            .count();
        let initial = t["result"]["initial_objects"]
            .as_f64()
            .unwrap_or(0.0)
            .max(1.0);
        [
            ok as f64 / attempts.len().max(1) as f64,
            t["result"]["objects_removed"].as_f64().unwrap_or(0.0) / initial,
        ]
    };
    let values: Vec<[f64; 2]> = rows.iter().map(|t| rate(t)).collect();
    Some(std::array::from_fn(|k| {
        let v: Vec<f64> = values.iter().map(|r| r[k]).collect();
        let (mean, half) = paired_interval(&v);
        let half = if half.is_finite() { half } else { 0.0 };
        (mean, mean - half, mean + half)
    }))
}

/// Draws the pictures into `out_dir` from the training report `train`, the held-out check
/// `held_out` and the clutter report `clutter` (any that is missing is skipped, and said so);
/// returns the files written.
pub fn figures(
    train: &Path,
    held_out: &Path,
    clutter: &Path,
    out_dir: &Path,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let mut written = Vec::new();
    let categories: Vec<String> = TYPES.iter().map(|s| s.to_string()).collect();

    let mut series = Vec::new();
    if train.exists() {
        let t = read_json(train)?;
        let acc = five(
            &t["at_best_test_epoch"]["per_type_accuracy"],
            "the training report's per-type accuracy",
        )?;
        series.push(BarSeries {
            name: "garla, test part (random split, seed 0)".into(),
            values: acc.into_iter().map(Some).collect(),
            intervals: Vec::new(),
        });
    }
    if held_out.exists() {
        let h = read_json(held_out)?;
        let acc = five(
            &h["check"]["scores"]["per_type_accuracy"],
            "the held-out check's per-type accuracy",
        )?;
        series.push(BarSeries {
            name: "garla, held-out shapes".into(),
            values: acc.into_iter().map(Some).collect(),
            intervals: Vec::new(),
        });
        let positive = five(
            &h["check"]["positive_rate"],
            "the held-out check's positive rates",
        )?;
        series.push(BarSeries {
            name: "majority label, held-out shapes".into(),
            values: positive.into_iter().map(|p| Some(p.max(1.0 - p))).collect(),
            intervals: Vec::new(),
        });
    }
    series.push(BarSeries {
        name: "the seed (Table 3.1, COMBINED)".into(),
        values: SEED_PER_TYPE_ACCURACY.iter().map(|&v| Some(v)).collect(),
        intervals: Vec::new(),
    });
    let path = out_dir.join("per-type-accuracy.png");
    draw_bars(
        &BarChart {
            title: "Detector accuracy per grasp type".into(),
            y_label: "accuracy".into(),
            y_max: 1.3,
            categories: categories.clone(),
            series,
        },
        820,
        420,
        &path,
    )?;
    written.push(path);

    if clutter.exists() {
        let report = read_json(clutter)?;
        let trials = report["trials"].as_array().cloned().unwrap_or_default();
        let systems = ["5type", "2type", "1type", "geometric"];
        let figures: Vec<Option<[(f64, f64, f64); 2]>> =
            systems.iter().map(|s| per_pile(&trials, s)).collect();
        let seed = |s: &str, k: usize| {
            SEED_TABLE_3_3
                .iter()
                .find(|row| row.0 == s)
                .map(|row| if k == 0 { row.1 } else { row.3 })
        };
        let ours = |k: usize, name: &str| BarSeries {
            name: name.into(),
            values: figures.iter().map(|f| f.map(|f| f[k].0)).collect(),
            intervals: figures
                .iter()
                .map(|f| f.map(|f| (f[k].1, f[k].2)))
                .collect(),
        };
        let path = out_dir.join("clutter-outcomes.png");
        draw_bars(
            &BarChart {
                title: format!(
                    "Clutter clearing: per-pile means with 95 % intervals ({} piles)",
                    report["piles"].as_u64().unwrap_or(0)
                ),
                y_label: "rate".into(),
                y_max: 1.3,
                categories: systems.iter().map(|s| s.to_string()).collect(),
                series: vec![
                    ours(0, "garla, grasp success"),
                    BarSeries {
                        name: "the seed, grasp success".into(),
                        values: systems.iter().map(|s| seed(s, 0)).collect(),
                        intervals: Vec::new(),
                    },
                    ours(1, "garla, removal"),
                    BarSeries {
                        name: "the seed, removal".into(),
                        values: systems.iter().map(|s| seed(s, 1)).collect(),
                        intervals: Vec::new(),
                    },
                ],
            },
            900,
            440,
            &path,
        )?;
        written.push(path);

        let usage = report["systems"]
            .as_array()
            .and_then(|a| a.iter().find(|s| s["system"] == "5type"))
            .map(|s| five(&s["type_usage"], "5type's type usage"))
            .transpose()?;
        if let Some(usage) = usage {
            let total: f64 = usage.iter().sum::<f64>().max(1.0);
            let seed_total: usize = SEED_TYPE_USAGE.iter().sum();
            let path = out_dir.join("clutter-type-usage.png");
            draw_bars(
                &BarChart {
                    title: "5type's grasps by type (share of its attempts)".into(),
                    y_label: "share".into(),
                    y_max: 1.0,
                    categories,
                    series: vec![
                        BarSeries {
                            name: format!("garla ({total} grasps)"),
                            values: usage.iter().map(|u| Some(u / total)).collect(),
                            intervals: Vec::new(),
                        },
                        BarSeries {
                            name: format!("the seed ({seed_total} grasps)"),
                            values: SEED_TYPE_USAGE
                                .iter()
                                .map(|&u| Some(u as f64 / seed_total as f64))
                                .collect(),
                            intervals: Vec::new(),
                        },
                    ],
                },
                820,
                420,
                &path,
            )?;
            written.push(path);
        }
    } else {
        tracing::warn!("{} does not exist: no clutter figures", clutter.display());
    }
    Ok(written)
}
