//! `garla mmgpd clutter` (issue 25 item 7): runs the benchmark of `garla_mmgpd::clutter` with
//! a progress bar, writes the whole report, and sets the figures beside the seed's Table 3.3.

use std::path::Path;

use garla_mmgpd::MmgpdConfig;
use garla_mmgpd::clutter::{ClutterReport, PairedDifference, SystemSummary, run_clutter};
use serde::Serialize;

use crate::error::{Context, Result};

/// The seed's Table 3.3 (real robot, 10 trials): system, grasp success rate, attempts,
/// object removal rate.
pub const SEED_TABLE_3_3: [(&str, f64, usize, f64); 3] = [
    ("5type", 0.808, 125, 0.808),
    ("2type", 0.692, 120, 0.654),
    ("1type", 0.825, 114, 0.723),
];

/// The seed's 5Type type usage, T1–T5 (§3.5).
pub const SEED_TYPE_USAGE: [usize; 5] = [3, 33, 6, 38, 45];

/// The report without its trials, for `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct ClutterSummary<'a> {
    /// Piles per system.
    pub piles: usize,
    /// The detector used.
    pub detector: &'a str,
    /// Per system.
    pub systems: &'a [SystemSummary],
    /// 5type − each other system, per pile.
    pub paired: &'a [PairedDifference],
    /// Trials loaded from the cache.
    pub from_cache: usize,
    /// Wall seconds.
    pub seconds: f64,
}

/// The summary of `report`.
pub fn summary(report: &ClutterReport) -> ClutterSummary<'_> {
    ClutterSummary {
        piles: report.piles,
        detector: &report.detector,
        systems: &report.systems,
        paired: &report.paired,
        from_cache: report.from_cache,
        seconds: report.seconds,
    }
}

/// Runs the benchmark of `config.clutter` (with `cached_only`, reports the trials cached so
/// far) and writes the whole report to `out`, if given.
pub fn clutter(
    config: &MmgpdConfig,
    cached_only: bool,
    out: Option<&Path>,
) -> Result<ClutterReport> {
    let c = &config.clutter;
    let total = (c.piles * c.systems.len()) as u64;
    let bar = super::progress_bar(total, "trials");
    let report = run_clutter(c, &config.dataset.generator, cached_only, &|row, cached| {
        let r = &row.result;
        let line = format!(
            "{} pile {}: {} attempts, removal {:.2}{}",
            row.system.name(),
            row.pile,
            r.attempts.len(),
            r.removal_rate(),
            if cached { " (cached)" } else { "" }
        );
        if bar.is_hidden() {
            tracing::info!("{line} in {:.0} s", row.seconds);
        }
        bar.set_message(line);
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    if let Some(path) = out {
        let text = serde_json::to_string_pretty(&report)?;
        garla_support::fs::write_atomic(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(report)
}

/// The report as a table beside the seed's Table 3.3.
pub fn clutter_text(r: &ClutterReport) -> String {
    let mut text = format!(
        "{} piles per system ({} trials from the cache), detector {}, {:.0} s\n\
         system     success  attempts/pile  removal   seed: success  attempts/10  removal\n",
        r.piles, r.from_cache, r.detector, r.seconds
    );
    for s in &r.systems {
        let seed = SEED_TABLE_3_3
            .iter()
            .find(|(name, ..)| *name == s.system.name())
            .map(|(_, sr, a, rr)| format!("{sr:>12.3}  {a:>11}  {rr:>7.3}"))
            .unwrap_or_else(|| format!("{:>12}  {:>11}  {:>7}", "-", "-", "-"));
        text.push_str(&format!(
            "{:<9}  {:>7.3}  {:>13.1}  {:>7.3}   {seed}\n",
            s.system.name(),
            s.success_rate,
            s.attempts_per_pile,
            s.removal_rate
        ));
    }
    for s in &r.systems {
        text.push_str(&format!(
            "{} type usage (wide power, wide precision, basic power, basic precision, pincher): \
             {:?} (the seed's 5type: {SEED_TYPE_USAGE:?}), of them successful {:?}; failures {:?}; \
             stops {:?}\n",
            s.system.name(),
            s.type_usage,
            s.successes_by_type,
            s.failures,
            s.stops
        ));
    }
    for p in &r.paired {
        text.push_str(&format!(
            "{} − {} {} per pile: {:+.3} [{:+.3}, {:+.3}] over {} piles\n",
            p.reference.name(),
            p.other.name(),
            p.metric,
            p.mean,
            p.low,
            p.high,
            p.piles
        ));
    }
    text
}
