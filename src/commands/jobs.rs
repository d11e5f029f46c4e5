//! An experiment's runs as separate `garla train` processes, `jobs` at a time on this
//! machine: a crash or an out-of-memory kill of one run never takes another down. A run whose
//! process fails is retried from its last checkpoint (afresh when it has none) up to
//! `max_attempts` times, then reported failed with its last error while the others go on.
//! SIGINT (Ctrl-C) is passed to every running process, which checkpoints and exits; started
//! again, the experiment resumes each unfinished run and keeps the finished ones.
//!
//! Every run folder gets `garla.log` (each attempt's command, stdout and stderr, appended);
//! the experiment folder gets `experiment-state.json` (each run's state, attempts, host,
//! start and end times, last error), rewritten at each change, and `experiment.lock` while a
//! `garla experiment` process works on it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::commands::placement::{Placer, Running, Slots};
use crate::commands::prometheus_targets::PrometheusTargets;
use crate::commands::train::METRICS_ENDPOINT_FILE;
use crate::config::GarlaConfig;

/// The experiment folder's record of its runs.
pub const STATE_FILE: &str = "experiment-state.json";
/// Held by the `garla experiment` process working on the folder (its pid inside).
pub const LOCK_FILE: &str = "experiment.lock";
/// Each run folder's log of its processes.
pub const RUN_LOG: &str = "garla.log";

/// One run to take to its episode target.
#[derive(Debug, Clone)]
pub struct RunJob {
    /// Its name in the experiment (`garla-seed0`, `oracle-source`, …); also its folder's.
    pub name: String,
    /// Its run folder.
    pub dir: PathBuf,
    /// Its config; `None` until it can be written (the oracle's runs wait for their grasps).
    pub config: Option<GarlaConfig>,
    /// Episodes the run must reach.
    pub episodes: u64,
    /// Rollout actors in its process.
    pub actors: usize,
    /// Why it can never start (set instead of a config when what it waits for failed).
    pub blocked: Option<String>,
}

/// Where a run stands.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Waiting for a free slot (or for its config).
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    #[serde(default)]
    pub metrics: Option<String>,
}

impl RunRecord {
    fn queued(target: u64) -> Self {
        Self {
            status: RunStatus::Queued,
            attempts: 0,
            target,
            host: None,
            pid: None,
            started_unix: None,
            finished_unix: None,
            error: None,
            retries: Vec::new(),
            metrics: None,
        }
    }
}

/// `experiment-state.json`: every run's record, by name.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ExperimentState {
    /// The runs.
    pub runs: BTreeMap<String, RunRecord>,
}

impl ExperimentState {
    /// Reads `dir/experiment-state.json` (empty when the folder has none yet).
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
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

    /// Writes it to `dir/experiment-state.json` whole (temporary file, then rename).
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let path = dir.join(STATE_FILE);
        let tmp = dir.join(format!("{STATE_FILE}.tmp"));
        std::fs::write(&tmp, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))
    }
}

/// The lock of an experiment folder: created with this process's pid, removed when dropped.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

impl FolderLock {
    /// Takes `dir/experiment.lock`, refusing when a live process holds it.
    pub fn take(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(LOCK_FILE);
        if let Ok(text) = std::fs::read_to_string(&path)
            && let Ok(pid) = text.trim().parse::<u32>()
            && pid != std::process::id()
            && Path::new(&format!("/proc/{pid}")).exists()
        {
            anyhow::bail!(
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
    std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<EndOfRun>(&text).ok())
        .is_some_and(|end| end.ended_by == "episodes" && end.episodes >= episodes)
}

pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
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

/// The `/metrics` endpoint a run's live process wrote into its folder, once it serves.
fn read_endpoint(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(METRICS_ENDPOINT_FILE)).ok()?;
    let endpoint = text.trim();
    (!endpoint.is_empty() && text.ends_with('\n')).then(|| endpoint.to_string())
}

/// The `garla` command line of one attempt of `job`: `train --resume` from its checkpoint, or
/// afresh (its stale folder cleared) with its config written to `configs/<name>.toml` of the
/// experiment.
fn attempt_args(job: &RunJob, out: &Path, options: &JobOptions) -> anyhow::Result<Vec<String>> {
    let path = |p: &Path| p.display().to_string();
    let mut args = vec!["train".to_string()];
    // A folder `RunFolder::open` accepts holds a whole checkpoint to resume from.
    if garla_actors::RunFolder::open(&job.dir).is_ok() {
        args.extend(["--resume".into(), path(&job.dir)]);
    } else {
        let config = job.config.as_ref().expect("only jobs with a config start");
        if job.dir.exists() {
            std::fs::remove_dir_all(&job.dir)
                .with_context(|| format!("cannot clear {}", job.dir.display()))?;
        }
        let configs = out.join("configs");
        std::fs::create_dir_all(&configs)
            .with_context(|| format!("cannot create {}", configs.display()))?;
        let file = configs.join(format!("{}.toml", job.name));
        std::fs::write(&file, config.to_toml()?)
            .with_context(|| format!("cannot write {}", file.display()))?;
        args.extend([
            "--config".into(),
            path(&file),
            "--run-dir".into(),
            path(&job.dir),
        ]);
    }
    args.extend([
        "--episodes".into(),
        job.episodes.to_string(),
        "--actors".into(),
        job.actors.to_string(),
        "--metrics".into(),
        format!("{}:0", options.metrics_bind),
        "--no-progress".into(),
        "--json".into(),
    ]);
    std::fs::create_dir_all(&job.dir)
        .with_context(|| format!("cannot create {}", job.dir.display()))?;
    // An endpoint left by a killed process is stale: this attempt writes its own.
    let _ = std::fs::remove_file(job.dir.join(METRICS_ENDPOINT_FILE));
    Ok(args)
}

/// How an experiment's runs are placed.
#[derive(Debug, Clone)]
pub struct JobOptions {
    /// Where runs go: `--jobs` slots here, or a hostfile's hosts.
    pub slots: Slots,
    /// Processes started per run before it is reported failed.
    pub max_attempts: u32,
    /// The address each run's `/metrics` binds to (on a free port): `127.0.0.1` for a
    /// Prometheus on this machine, `0.0.0.0` for one elsewhere.
    pub metrics_bind: String,
}

/// What became of the runs.
#[derive(Debug, Clone)]
pub struct JobsOutcome {
    /// Names of the runs that reached their targets.
    pub done: Vec<String>,
    /// Runs that failed every attempt, with the last error.
    pub failed: Vec<(String, String)>,
    /// Whether an interrupt stopped the experiment before every run ended.
    pub interrupted: bool,
}

/// Called with the name of each run that ends done: gives waiting jobs their configs (the
/// oracle's runs once the oracle's source run is done), or marks them `blocked` with a
/// reason.
pub type Unblock<'a> = dyn FnMut(&str, &mut [RunJob]) -> anyhow::Result<()> + 'a;

/// Runs `jobs` to completion, `options.jobs` processes at a time, recording their states in
/// `out/experiment-state.json`. `unblock` is called after each run that ends done, to give
/// waiting jobs their configs.
pub fn run_jobs(
    out: &Path,
    mut jobs: Vec<RunJob>,
    options: &JobOptions,
    unblock: &mut Unblock<'_>,
) -> anyhow::Result<JobsOutcome> {
    if matches!(options.slots, Slots::Local(0)) || options.max_attempts == 0 {
        anyhow::bail!(
            "--jobs is {:?} and experiment.max_attempts is {}: both must be ≥ 1",
            options.slots,
            options.max_attempts
        );
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    runtime.block_on(schedule(out, &mut jobs, options, unblock))
}

async fn schedule(
    out: &Path,
    jobs: &mut [RunJob],
    options: &JobOptions,
    unblock: &mut Unblock<'_>,
) -> anyhow::Result<JobsOutcome> {
    let mut state = ExperimentState::read(out)?;
    let names: Vec<String> = jobs.iter().map(|j| j.name.clone()).collect();
    state.runs.retain(|name, _| names.contains(name));
    let mut queue: Vec<usize> = Vec::new();
    let mut finished_before = Vec::new();
    for (i, job) in jobs.iter().enumerate() {
        let record = state
            .runs
            .entry(job.name.clone())
            .or_insert_with(|| RunRecord::queued(job.episodes));
        record.target = job.episodes;
        if finished(&job.dir, job.episodes) {
            record.status = RunStatus::Done;
            finished_before.push(job.name.clone());
        } else {
            // A run failed by an earlier invocation gets its attempts afresh.
            record.status = RunStatus::Queued;
            record.attempts = 0;
            record.error = None;
            record.started_unix = None;
            record.finished_unix = None;
            queue.push(i);
        }
    }
    state.write(out)?;
    for name in &finished_before {
        eprintln!("{name}: done before, kept");
        unblock(name, jobs)?;
    }
    let mut running: BTreeMap<usize, Running> = BTreeMap::new();
    let mut outcome = JobsOutcome {
        done: finished_before,
        failed: Vec::new(),
        interrupted: false,
    };
    let mut targets = PrometheusTargets::create(out)?;
    let mut placer = Placer::new(options.slots.clone());
    let mut ctrl_c = Box::pin(tokio::signal::ctrl_c());
    let mut poll = tokio::time::interval(Duration::from_millis(200));
    loop {
        // Fill the free slots with jobs whose configs are known.
        // Jobs that can never start are failed with their reason.
        for pos in (0..queue.len()).rev() {
            let i = queue[pos];
            if let Some(reason) = jobs[i].blocked.clone() {
                queue.remove(pos);
                let record = state.runs.get_mut(&jobs[i].name).expect("record");
                record.status = RunStatus::Failed;
                record.error = Some(reason.clone());
                eprintln!("{}: {reason}", jobs[i].name);
                outcome.failed.push((jobs[i].name.clone(), reason));
                state.write(out)?;
            }
        }
        // Fill the free slots, in queue order, with jobs whose configs are known.
        while let Some((pos, slot)) = (!outcome.interrupted)
            .then(|| {
                queue.iter().enumerate().find_map(|(pos, &i)| {
                    jobs[i].config.as_ref()?;
                    placer.slot_for(&jobs[i].name).map(|slot| (pos, slot))
                })
            })
            .flatten()
        {
            let i = queue.remove(pos);
            let record = state
                .runs
                .get_mut(&jobs[i].name)
                .expect("every job has a record");
            record.attempts += 1;
            let args = attempt_args(&jobs[i], out, options)?;
            let child = placer
                .start(
                    slot,
                    i,
                    jobs[i].actors,
                    &jobs[i].dir,
                    &args,
                    &jobs[i].dir.join(RUN_LOG),
                    record.attempts,
                )
                .with_context(|| format!("cannot start the process of run {}", jobs[i].name))?;
            record.status = RunStatus::Running;
            record.host = Some(placer.host_name(slot));
            record.pid = child.pid();
            record.started_unix.get_or_insert_with(unix_now);
            eprintln!(
                "{}: attempt {} of {} on {}, log {}",
                jobs[i].name,
                record.attempts,
                options.max_attempts,
                placer.host_name(slot),
                jobs[i].dir.join(RUN_LOG).display()
            );
            running.insert(i, child);
            state.write(out)?;
        }
        placer.flush(out)?;
        if running.is_empty() {
            // Nothing runs and nothing can start: jobs still queued wait for a config that
            // never came (their source failed), or every host is down.
            for i in queue.drain(..) {
                let name = jobs[i].name.clone();
                let reason = if placer.exhausted() {
                    "never placed: every host of the hostfile stopped answering ssh".to_string()
                } else {
                    "never started: the run it waits for (the oracle's source) did not finish"
                        .to_string()
                };
                let record = state.runs.get_mut(&name).expect("record");
                if outcome.interrupted {
                    record.status = RunStatus::Interrupted;
                } else {
                    record.status = RunStatus::Failed;
                    record.error = Some(reason.clone());
                    outcome.failed.push((name, reason));
                }
            }
            state.write(out)?;
            return Ok(outcome);
        }
        tokio::select! {
            _ = &mut ctrl_c, if !outcome.interrupted => {
                eprintln!("interrupted: asking {} running runs to checkpoint and stop", running.len());
                outcome.interrupted = true;
                for child in running.values() {
                    placer.interrupt(child);
                }
            }
            _ = poll.tick() => {}
        }
        let mut ended = Vec::new();
        placer.refresh()?;
        for (&i, process) in running.iter_mut() {
            if let Some(end) = placer.try_wait(process)? {
                ended.push((i, end));
                continue;
            }
            let record = state.runs.get_mut(&jobs[i].name).expect("record");
            let host = placer.host_of(process);
            if (record.pid.is_none() && process.pid().is_some())
                || record.host.as_deref() != Some(host.as_str())
            {
                record.pid = process.pid();
                record.host = Some(host);
                state.write(out)?;
            }
            if !targets.contains(&jobs[i].name)
                && let Some(endpoint) = read_endpoint(&jobs[i].dir)
            {
                targets.set(&jobs[i].name, &endpoint)?;
                let record = state.runs.get_mut(&jobs[i].name).expect("record");
                record.metrics = Some(endpoint);
                state.write(out)?;
            }
        }
        for (i, end) in ended {
            let process = running.remove(&i).expect("an ended run was running");
            let job = &jobs[i];
            let host_note = placer.ended(&job.name, &process, &end);
            drop(process);
            targets.remove(&job.name)?;
            let record = state.runs.get_mut(&job.name).expect("record");
            record.metrics = None;
            if finished(&job.dir, job.episodes) {
                record.status = RunStatus::Done;
                record.finished_unix = Some(unix_now());
                record.error = None;
                eprintln!("{}: done", job.name);
                outcome.done.push(job.name.clone());
                let name = job.name.clone();
                state.write(out)?;
                unblock(&name, jobs)?;
                continue;
            }
            if outcome.interrupted {
                record.status = RunStatus::Interrupted;
                state.write(out)?;
                continue;
            }
            let host = record.host.clone().unwrap_or_default();
            let error = format!(
                "attempt {} on {host} ({}): {}{}",
                record.attempts,
                end.description,
                last_error(&job.dir.join(RUN_LOG)),
                host_note.map(|n| format!("\n{n}")).unwrap_or_default()
            );
            eprintln!("{}: {error}", job.name);
            if record.attempts < options.max_attempts {
                record.retries.push(error);
                record.status = RunStatus::Queued;
                queue.insert(0, i);
            } else {
                record.status = RunStatus::Failed;
                record.finished_unix = Some(unix_now());
                record.error = Some(error.clone());
                outcome.failed.push((job.name.clone(), error));
            }
            state.write(out)?;
        }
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
