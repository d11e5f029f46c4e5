//! `garla experiment status DIR`: every run's state (queued, running on a host, done,
//! interrupted, failed with its error), episodes done of its target, success over its last
//! 200 episodes and its ETA, and the experiment's ETA, from `experiment-state.json` and the
//! runs' `episodes.csv` (a live experiment's folder can be read at any time).

use std::fmt::Write as _;

use crate::error::{Result, bail};
use std::path::Path;

use serde::Serialize;

use garla_actors::logs::{EpisodeRow, read_episodes};
use garla_actors::metrics::SUCCESS_WINDOW;

use crate::state::{ExperimentState, RunStatus, STATE_FILE};

/// One run's line of the status.
#[derive(Debug, Clone, Serialize)]
pub struct RunProgress {
    /// Its name.
    pub run: String,
    /// Its state.
    pub status: RunStatus,
    /// Its current or last host.
    pub host: Option<String>,
    /// Processes started for it.
    pub attempts: u32,
    /// Episodes stored.
    pub episodes: u64,
    /// Its episode target.
    pub target: u64,
    /// Success over its last 200 episodes.
    pub success_last_200: f64,
    /// Episodes per second over its last 200 episodes (of its current process).
    pub episodes_per_second: Option<f64>,
    /// Seconds until it reaches its target at that rate (running runs only).
    pub eta_seconds: Option<f64>,
    /// The last error of a failed run.
    pub error: Option<String>,
}

/// The whole status.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentProgress {
    /// Every run.
    pub runs: Vec<RunProgress>,
    /// Runs done.
    pub done: usize,
    /// Seconds until every run is done, at the running runs' summed rate (`None` when nothing
    /// runs).
    pub eta_seconds: Option<f64>,
}

/// Episodes per second over the last `window` rows of one process (rows carry the seconds
/// since the run started; a resumed run's rows restart their clock, so only rows after the
/// last drop in time count).
fn recent_rate(rows: &[EpisodeRow], window: usize) -> Option<f64> {
    let wall = |i: usize| rows[i].wall_seconds;
    let last_window = rows.len().saturating_sub(window);
    let start = (last_window + 1..rows.len())
        .rev()
        .find(|&i| wall(i) < wall(i - 1))
        .unwrap_or(last_window);
    let span = rows.last()?.wall_seconds - wall(start);
    let episodes = (rows.len() - 1 - start) as f64;
    (span > 0.0 && episodes > 0.0).then(|| episodes / span)
}

/// Reads the status of the experiment folder `dir`.
pub fn progress(dir: &Path) -> Result<ExperimentProgress> {
    if !dir.join(STATE_FILE).exists() {
        bail!(
            "{} has no {STATE_FILE}: it is not an experiment folder, or its experiment has not \
             started (garla experiment --config FILE --out {})",
            dir.display(),
            dir.display()
        );
    }
    let state = ExperimentState::read(dir)?;
    let mut runs = Vec::new();
    for (name, record) in &state.runs {
        let run_dir = dir.join("runs").join(name);
        let rows = read_episodes(&run_dir).unwrap_or_default();
        let recent = &rows[rows.len().saturating_sub(SUCCESS_WINDOW)..];
        let success_last_200 = if recent.is_empty() {
            0.0
        } else {
            recent.iter().filter(|r| r.success).count() as f64 / recent.len() as f64
        };
        let rate = recent_rate(&rows, SUCCESS_WINDOW);
        let target = record.target;
        let episodes = rows.len() as u64;
        let eta_seconds = rate
            .filter(|_| record.status == RunStatus::Running)
            .map(|r| target.saturating_sub(episodes) as f64 / r);
        runs.push(RunProgress {
            run: name.clone(),
            status: record.status.clone(),
            host: record.host.clone(),
            attempts: record.attempts,
            episodes,
            target,
            success_last_200,
            episodes_per_second: rate,
            eta_seconds,
            error: record.error.clone(),
        });
    }
    let done = runs.iter().filter(|r| r.status == RunStatus::Done).count();
    let running_rate: f64 = runs
        .iter()
        .filter(|r| r.status == RunStatus::Running)
        .filter_map(|r| r.episodes_per_second)
        .sum();
    let remaining: u64 = runs
        .iter()
        .filter(|r| matches!(r.status, RunStatus::Running | RunStatus::Queued))
        .map(|r| r.target.saturating_sub(r.episodes))
        .sum();
    let eta_seconds = (running_rate > 0.0).then(|| remaining as f64 / running_rate);
    Ok(ExperimentProgress {
        runs,
        done,
        eta_seconds,
    })
}

/// Seconds as `1 h 05 min`, `12 min` or `40 s`.
pub fn duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min", s / 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

/// The status as a table for a terminal.
pub fn table(p: &ExperimentProgress) -> String {
    let mut text = format!(
        "{:<16} {:<12} {:<12} {:>8} {:>13} {:>16} {:>10}\n",
        "run", "state", "host", "attempts", "episodes", "success (200)", "ETA"
    );
    for r in &p.runs {
        let status = format!("{:?}", r.status).to_lowercase();
        let _ = writeln!(
            text,
            "{:<16} {:<12} {:<12} {:>8} {:>13} {:>15.1}% {:>10}",
            r.run,
            status,
            r.host.as_deref().unwrap_or("-"),
            r.attempts,
            format!("{}/{}", r.episodes, r.target),
            100.0 * r.success_last_200,
            r.eta_seconds.map_or("-".into(), duration)
        );
        if let Some(error) = &r.error {
            let first = error.lines().next().unwrap_or_default();
            let _ = writeln!(text, "    error: {first}");
        }
    }
    let _ = writeln!(
        text,
        "\n{} of {} runs done; experiment ETA {}",
        p.done,
        p.runs.len(),
        p.eta_seconds
            .map_or("unknown (nothing is running)".into(), duration)
    );
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows stored at these wall-clock seconds.
    fn rows(wall: &[f64]) -> Vec<EpisodeRow> {
        wall.iter()
            .enumerate()
            .map(|(i, &wall_seconds)| EpisodeRow {
                episode: i as u64 + 1,
                sender: "actor-1".into(),
                grasp_id: 0,
                success: false,
                steps: 1,
                policy_version: 0,
                classifier_version: 0,
                staleness: 0,
                wall_seconds,
            })
            .collect()
    }

    #[test]
    fn the_rate_counts_only_the_current_process_and_the_last_window() {
        // One process: 5 episodes in 10 s.
        let one = rows(&[0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(recent_rate(&one, 200), Some(0.5));
        // Resumed after episode 3 (its clock restarts): 2 episodes in 2 s.
        let resumed = rows(&[0.0, 2.0, 4.0, 1.0, 2.0, 3.0]);
        assert_eq!(recent_rate(&resumed, 200), Some(1.0));
        // The last 3 rows only: 2 episodes in 4 s.
        let late = rows(&[0.0, 1.0, 2.0, 6.0, 8.0, 10.0]);
        assert_eq!(recent_rate(&late, 3), Some(0.5));
        assert_eq!(recent_rate(&rows(&[3.0]), 200), None);
        assert_eq!(duration(42.0), "42 s");
        assert_eq!(duration(750.0), "12 min");
        assert_eq!(duration(3900.0), "1 h 05 min");
    }
}
