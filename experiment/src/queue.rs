//! An experiment's runs as separate `garla train` processes, placed by a [`Placement`]
//! backend: a crash or an out-of-memory kill of one run never takes another down. A run whose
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
use std::time::Duration;

use crate::error::{Context, Result, bail};
use garla_run::{GarlaConfig, METRICS_ENDPOINT_FILE};

use crate::placement::process::unix_now;
use crate::placement::{Launch, Placement};
use crate::state::{ExperimentState, RUN_LOG, RunStatus, finished, last_error};
use crate::targets::PrometheusTargets;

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

/// The `/metrics` endpoint a run's live process wrote into its folder, once it serves.
fn read_endpoint(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(METRICS_ENDPOINT_FILE)).ok()?;
    let endpoint = text.trim();
    (!endpoint.is_empty() && text.ends_with('\n')).then(|| endpoint.to_string())
}

/// The `garla` command line of one attempt of `job`: `train --resume` from its checkpoint, or
/// afresh (its stale folder cleared) with its config written to `configs/<name>.toml` of the
/// experiment.
fn attempt_args(job: &RunJob, out: &Path, options: &JobOptions) -> Result<Vec<String>> {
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
        garla_support::fs::write_atomic(&file, config.to_toml()?.as_bytes())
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
        format!("{}:0", options.metrics.address),
        "--no-progress".into(),
        "--json".into(),
    ]);
    if options.metrics.insecure {
        args.push("--insecure-metrics".into());
    }
    std::fs::create_dir_all(&job.dir)
        .with_context(|| format!("cannot create {}", job.dir.display()))?;
    // An endpoint left by a killed process is stale: this attempt writes its own.
    let _ = std::fs::remove_file(job.dir.join(METRICS_ENDPOINT_FILE));
    Ok(args)
}

/// How an experiment's runs are started.
#[derive(Debug, Clone)]
pub struct JobOptions {
    /// The program of every run (the garla binary).
    pub program: PathBuf,
    /// Processes started per run before it is reported failed.
    pub max_attempts: u32,
    /// Where each run serves `/metrics`.
    pub metrics: MetricsBind,
}

/// Where every run of an experiment serves `/metrics` (a free port each).
#[derive(Debug, Clone)]
pub struct MetricsBind {
    /// The address: `127.0.0.1` for a Prometheus on this machine, `0.0.0.0` for one
    /// elsewhere (which needs the config's `[scrape]` HTTPS and login, or `insecure`).
    pub address: String,
    /// Let the runs serve plain HTTP without a login where other machines reach them
    /// (`--insecure-metrics`, forwarded to every run).
    pub insecure: bool,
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
pub type Unblock<'a> = dyn FnMut(&str, &mut [RunJob]) -> Result<()> + 'a;

/// Runs `jobs` to completion in the slots `placer` gives, recording their states in
/// `out/experiment-state.json`. `unblock` is called after each run that ends done, to give
/// waiting jobs their configs.
pub fn run_jobs<P: Placement>(
    out: &Path,
    mut jobs: Vec<RunJob>,
    placer: P,
    options: &JobOptions,
    unblock: &mut Unblock<'_>,
) -> Result<JobsOutcome> {
    if options.max_attempts == 0 {
        bail!("experiment.max_attempts is 0: it must be ≥ 1");
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    runtime.block_on(schedule(out, &mut jobs, placer, options, unblock))
}

async fn schedule<P: Placement>(
    out: &Path,
    jobs: &mut [RunJob],
    mut placer: P,
    options: &JobOptions,
    unblock: &mut Unblock<'_>,
) -> Result<JobsOutcome> {
    let mut state = ExperimentState::read(out)?;
    let names: Vec<String> = jobs.iter().map(|j| j.name.clone()).collect();
    state.runs.retain(|name, _| names.contains(name));
    let mut queue: Vec<usize> = Vec::new();
    let mut finished_before = Vec::new();
    for (i, job) in jobs.iter().enumerate() {
        let record = state.runs.entry(job.name.clone()).or_default();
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
    let mut running: BTreeMap<usize, P::Process> = BTreeMap::new();
    let mut outcome = JobsOutcome {
        done: finished_before,
        failed: Vec::new(),
        interrupted: false,
    };
    let mut targets = PrometheusTargets::create(out)?;
    let mut ctrl_c = Box::pin(tokio::signal::ctrl_c());
    let mut poll = tokio::time::interval(Duration::from_millis(200));
    loop {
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
            let record = state.runs.get_mut(&jobs[i].name).expect("record");
            record.attempts += 1;
            let args = attempt_args(&jobs[i], out, options)?;
            let log = jobs[i].dir.join(RUN_LOG);
            let launch = Launch {
                task: i,
                cpus: jobs[i].actors,
                program: &options.program,
                args: &args,
                dir: &jobs[i].dir,
                log: &log,
                attempt: record.attempts,
            };
            let child = placer
                .start(slot, &launch)
                .with_context(|| format!("cannot start the process of run {}", jobs[i].name))?;
            record.status = RunStatus::Running;
            record.host = Some(placer.host_name(slot));
            record.pid = placer.pid(&child);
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
                    "never placed: every host of the hostfile stopped answering ssh"
                } else {
                    "never started: the run it waits for (the oracle's source) did not finish"
                };
                let record = state.runs.get_mut(&name).expect("record");
                if outcome.interrupted {
                    record.status = RunStatus::Interrupted;
                } else {
                    record.status = RunStatus::Failed;
                    record.error = Some(reason.to_string());
                    outcome.failed.push((name, reason.to_string()));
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
            let pid = placer.pid(process);
            if (record.pid.is_none() && pid.is_some())
                || record.host.as_deref() != Some(host.as_str())
            {
                record.pid = pid;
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
            let host_note = placer.ended(&job.name, process, &end);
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
