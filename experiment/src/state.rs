//! An experiment folder's record of its runs: `experiment-state.json` (each run's state,
//! attempts, host, start and end times, last error; rewritten whole at each change),
//! `experiment.lock` while a `garla experiment` process works on the folder, and what a run
//! folder says of its run (finished or not, the end of its log).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Context, Result, bail, read_json};
use serde::{Deserialize, Serialize};

/// The experiment folder's record of its runs.
pub const STATE_FILE: &str = "experiment-state.json";
/// Held by the `garla experiment` process working on the folder (its pid inside).
pub const LOCK_FILE: &str = "experiment.lock";
/// Each run folder's log of its processes.
pub const RUN_LOG: &str = "garla.log";

/// Where a run stands.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Waiting for a free slot (or for its config).
    #[default]
    Queued,
    /// A process is training it.
    Running,
    /// It reached its episode target.
    Done,
    /// Stopped by an interrupt of the experiment; resumes when it is started again.
    Interrupted,
    /// Every attempt failed; `error` says how the last one ended.
    Failed,
}

/// One run's entry in `experiment-state.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Where it stands.
    pub status: RunStatus,
    /// Processes started for it by this `garla experiment` invocation.
    pub attempts: u32,
    /// Its episode target.
    #[serde(default)]
    pub target: u64,
    /// The host of its current or last process.
    pub host: Option<String>,
    /// The pid of its current or last process.
    pub pid: Option<u32>,
    /// Unix seconds when its first process of this invocation started.
    pub started_unix: Option<f64>,
    /// Unix seconds when it finished (done or failed).
    pub finished_unix: Option<f64>,
    /// How the last failed attempt ended (the end of its log).
    pub error: Option<String>,
    /// Why earlier attempts were retried, oldest first.
    pub retries: Vec<String>,
    /// `host:port` of its current process's `/metrics` (while it runs).
    pub metrics: Option<String>,
}

/// `experiment-state.json`: every run's record, by name.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ExperimentState {
    /// The runs.
    pub runs: BTreeMap<String, RunRecord>,
}

impl ExperimentState {
    /// Reads `dir/experiment-state.json` (empty when the folder has none yet).
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(STATE_FILE);
        if !path.exists() {
            return Ok(Self::default());
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| {
            format!(
                "{} is malformed: delete it to start the record afresh (no run is lost)",
                path.display()
            )
        })
    }

    /// Writes it to `dir/experiment-state.json` whole ([`garla_support::fs::write_atomic`]).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(STATE_FILE);
        let text = serde_json::to_string_pretty(self)? + "\n";
        garla_support::fs::write_atomic(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }
}

/// The lock of an experiment folder: created with this process's pid, removed when dropped.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

impl FolderLock {
    /// Takes `dir/experiment.lock`, refusing when a live process holds it.
    pub fn take(dir: &Path) -> Result<Self> {
        let path = dir.join(LOCK_FILE);
        if let Ok(text) = std::fs::read_to_string(&path)
            && let Ok(pid) = text.trim().parse::<u32>()
            && pid != std::process::id()
            && Path::new(&format!("/proc/{pid}")).exists()
        {
            bail!(
                "{} is in use by another `garla experiment` (pid {pid}, see {}): wait for it \
                 to end, stop it with Ctrl-C or `kill -INT {pid}`, or choose another --out",
                dir.display(),
                path.display()
            );
        }
        std::fs::write(&path, format!("{}\n", std::process::id()))
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Self { path })
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// What `summary.json` says of how a run's process ended.
#[derive(Debug, Deserialize)]
struct EndOfRun {
    ended_by: String,
    episodes: u64,
}

/// Whether the run in `dir` reached `episodes` (its `summary.json` says it ended by its
/// episode target with at least that many episodes; an interrupted run's summary does not
/// count).
pub fn finished(dir: &Path, episodes: u64) -> bool {
    read_json::<EndOfRun>(&dir.join("summary.json"))
        .is_ok_and(|end| end.ended_by == "episodes" && end.episodes >= episodes)
}

/// The end of a failed attempt's log: from its last `Error:` line (anyhow's report) on, or
/// its last lines.
pub fn last_error(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let from = lines
        .iter()
        .rposition(|l| l.starts_with("Error:"))
        .unwrap_or(lines.len().saturating_sub(5));
    let tail: Vec<&str> = lines[from..].iter().take(20).copied().collect();
    if tail.is_empty() {
        "the process ended without a message".into()
    } else {
        tail.join("\n")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_counts_as_finished_only_when_its_summary_says_it_reached_its_target() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        assert!(!finished(d, 10), "no summary");
        let summary = |ended_by: &str, episodes: u64| {
            std::fs::write(
                d.join("summary.json"),
                format!(r#"{{"ended_by": "{ended_by}", "episodes": {episodes}}}"#),
            )
            .unwrap();
        };
        summary("interrupted", 12);
        assert!(!finished(d, 10), "an interrupted run is not done");
        summary("episodes", 8);
        assert!(!finished(d, 10), "fewer episodes than the target");
        summary("episodes", 10);
        assert!(finished(d, 10));
    }

    #[test]
    fn the_last_error_is_the_end_of_the_log_from_its_last_error_line() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join(RUN_LOG);
        std::fs::write(
            &log,
            "== attempt 1\nError: first\n== attempt 2\nstarting\nError: bad config\n\nCaused by:\n    key x\n",
        )
        .unwrap();
        assert_eq!(last_error(&log), "Error: bad config\nCaused by:\n    key x");
        std::fs::write(&log, "a\nb\n").unwrap();
        assert_eq!(last_error(&log), "a\nb");
        assert_eq!(
            last_error(&dir.path().join("none")),
            "the process ended without a message"
        );
    }

    #[test]
    fn a_folder_lock_refuses_a_second_holder_while_its_process_lives() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(LOCK_FILE);
        drop(FolderLock::take(dir.path()).unwrap());
        assert!(!path.exists(), "removed when dropped");
        // Another live process (pid 1 always exists) holding it: refused, naming the pid.
        std::fs::write(&path, "1\n").unwrap();
        let err = FolderLock::take(dir.path()).unwrap_err().to_string();
        assert!(err.contains("pid 1") && err.contains("--out"), "{err}");
        // A stale lock (no such process) is taken over.
        std::fs::write(&path, "4194303999\n").unwrap();
        let again = FolderLock::take(dir.path()).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap().trim(),
            std::process::id().to_string()
        );
        drop(again);
    }
}
