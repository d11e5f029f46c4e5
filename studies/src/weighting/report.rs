//! The weighting study's report: `summary.md` (each variant's scores, and the paired
//! differences of every variant from `unweighted` with 95 % confidence intervals over the
//! classifier seeds) and `study.svg` (each score against the checkpoint's episode, one line
//! per variant with its standard-error band over classifier seeds).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use crate::error::{Context, Result};
use plotters::prelude::*;

use super::{StudyOptions, StudyRow};
use garla_support::stats::{mean_and_stderr, paired_interval};

/// How to read one score from a row (`None`: undefined there).
type ScoreOf = fn(&StudyRow) -> Option<f64>;

/// The scores, with how to read each from a row.
const SCORES: [(&str, ScoreOf); 4] = [
    ("accuracy", |r| Some(r.accuracy)),
    ("precision", |r| r.precision),
    ("PoMS", |r| Some(r.poms)),
    ("expected success", |r| Some(r.expected_success)),
];

/// Rows of one variant at one episode, by classifier seed.
fn by_seed<'a>(rows: &'a [StudyRow], variant: &str, episode: u64) -> BTreeMap<u64, &'a StudyRow> {
    rows.iter()
        .filter(|r| r.variant == variant && r.episode == episode)
        .map(|r| (r.classifier_seed, r))
        .collect()
}

/// Writes `summary.md` and `study.svg`; the summary's path.
pub fn write(
    options: &StudyOptions,
    rows: &[StudyRow],
    skipped: &[String],
    candidates: usize,
) -> Result<PathBuf> {
    let mut episodes: Vec<u64> = rows.iter().map(|r| r.episode).collect();
    episodes.dedup();
    let names: Vec<&str> = options.variants.iter().map(|v| v.name.as_str()).collect();
    let mut md = format!(
        "# Weighting study of {}\n\nCommand: `garla weighting-study --run {} --out {} --seeds {} \
         --repeats {} --epochs {} --variants {}{}`\n\nEach classifier is trained from scratch on \
         the run's classifier dataset as it stood at the checkpoint ({} epochs, the run's TOGC \
         settings), seeded by the classifier seed (the same initial weights for every variant), \
         and scored over all {} candidates against the success rate of that checkpoint's policy \
         with its training noise ({} episodes per grasp). A grasp is truly positive at a rate \
         ≥ 0.5; PoMS uses m = 3, ε = 1 cm, top grasps ≥ 4 cm apart.\n\n",
        options.run.display(),
        options.run.display(),
        options.out.display(),
        options.seeds,
        options.repeats,
        options.epochs,
        names.join(","),
        options
            .checkpoints
            .as_ref()
            .map_or(String::new(), |c| format!(
                " --checkpoints {}",
                c.iter().map(u64::to_string).collect::<Vec<_>>().join(",")
            )),
        options.epochs,
        candidates,
        options.repeats,
    );
    for s in skipped {
        writeln!(md, "- skipped: {s}")?;
    }
    md.push_str("\n## Scores (mean ± standard error over classifier seeds)\n\n");
    md.push_str("| episode | dataset (positives) | variant | mean weight | accuracy | precision | PoMS | expected success |\n|---|---|---|---|---|---|---|---|\n");
    for &e in &episodes {
        for name in &names {
            let of = by_seed(rows, name, e);
            let Some(first) = of.values().next() else {
                continue;
            };
            let cell = |f: ScoreOf| {
                let v: Vec<f64> = of.values().filter_map(|r| f(r)).collect();
                if v.is_empty() {
                    return "–".to_string();
                }
                let (m, se) = mean_and_stderr(&v);
                format!("{m:.3} ± {se:.3}")
            };
            let cells: Vec<String> = SCORES.iter().map(|&(_, f)| cell(f)).collect();
            writeln!(
                md,
                "| {e} | {} ({}) | {name} | {:.2} | {} |",
                first.dataset,
                first.positives,
                first.weight_mean,
                cells.join(" | ")
            )?;
        }
    }
    if names.contains(&"unweighted") {
        md.push_str(
            "\n## Paired differences from `unweighted` (variant − unweighted, same classifier \
             seed; mean and 95 % t-interval over seeds)\n\n| episode | variant | accuracy | \
             precision | PoMS | expected success |\n|---|---|---|---|---|---|\n",
        );
        for name in names.iter().filter(|n| **n != "unweighted") {
            for e in episodes.iter().copied().map(Some).chain([None]) {
                let cells: Vec<String> = SCORES
                    .iter()
                    .map(|(_, f)| {
                        let diffs = paired_diffs(rows, name, e, &episodes, *f);
                        if diffs.len() < 2 {
                            return "–".to_string();
                        }
                        let (m, h) = paired_interval(&diffs);
                        format!("{m:+.3} [{:+.3}, {:+.3}]", m - h, m + h)
                    })
                    .collect();
                let at = e.map_or("all (seed means)".to_string(), |e| e.to_string());
                writeln!(md, "| {at} | {name} | {} |", cells.join(" | "))?;
            }
        }
    }
    let summary = options.out.join("summary.md");
    std::fs::write(&summary, md).with_context(|| format!("cannot write {}", summary.display()))?;
    plot(options, rows, &episodes, &names)
        .with_context(|| format!("cannot draw {}", options.out.join("study.svg").display()))?;
    Ok(summary)
}

/// Per classifier seed, `variant − unweighted` of score `f`: at `episode`, or (for `None`)
/// of each seed's mean over the episodes where both are defined.
fn paired_diffs(
    rows: &[StudyRow],
    variant: &str,
    episode: Option<u64>,
    episodes: &[u64],
    f: ScoreOf,
) -> Vec<f64> {
    let at = |e: u64| -> BTreeMap<u64, f64> {
        let (v, u) = (by_seed(rows, variant, e), by_seed(rows, "unweighted", e));
        v.iter()
            .filter_map(|(s, r)| Some((*s, f(r)? - f(u.get(s)?)?)))
            .collect()
    };
    match episode {
        Some(e) => at(e).into_values().collect(),
        None => {
            let mut per_seed: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
            for &e in episodes {
                for (s, d) in at(e) {
                    per_seed.entry(s).or_default().push(d);
                }
            }
            per_seed
                .into_values()
                .map(|d| d.iter().sum::<f64>() / d.len() as f64)
                .collect()
        }
    }
}

fn plot(options: &StudyOptions, rows: &[StudyRow], episodes: &[u64], names: &[&str]) -> Result<()> {
    let path = options.out.join("study.svg");
    garla_plots::register_font();
    let root = SVGBackend::new(&path, (1100, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let (lo, hi) = match (episodes.first(), episodes.last()) {
        (Some(&a), Some(&b)) if a < b => (a as f64, b as f64),
        (Some(&a), _) => (a as f64 - 1.0, a as f64 + 1.0),
        _ => (0.0, 1.0),
    };
    let pad = 0.05 * (hi - lo);
    for (panel, (title, f)) in root.split_evenly((2, 2)).iter().zip(SCORES) {
        let mut chart = ChartBuilder::on(panel)
            .caption(title, (garla_plots::FONT, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo - pad..hi + pad, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("episode of the checkpoint")
            .y_desc(title)
            .draw()?;
        for (i, name) in names.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            let points: Vec<(f64, f64, f64)> = episodes
                .iter()
                .filter_map(|&e| {
                    let v: Vec<f64> = by_seed(rows, name, e)
                        .values()
                        .filter_map(|r| f(r))
                        .collect();
                    (!v.is_empty()).then(|| {
                        let (m, se) = mean_and_stderr(&v);
                        (e as f64, m, se)
                    })
                })
                .collect();
            let band: Vec<(f64, f64)> = points
                .iter()
                .map(|&(x, m, se)| (x, m + se))
                .chain(points.iter().rev().map(|&(x, m, se)| (x, m - se)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.2))))?;
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|&(x, m, _)| (x, m)),
                    colour.stroke_width(2),
                ))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
            chart.draw_series(
                points
                    .iter()
                    .map(|&(x, m, _)| Circle::new((x, m), 3, colour.filled())),
            )?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
