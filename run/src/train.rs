//! `garla train` (every role in one process) and `garla learner` (the replay, learner and
//! classifier of a cluster run): the learner half of a run, with or without rollout actors
//! beside it, a progress bar, the run folder and the final summary.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use garla_actors::run_config::Schedule;
use garla_actors::run_folder::RunCounters;
use garla_actors::schedule::DeterministicSchedule;
use garla_actors::system::{LearnerSideConfig, expectation, start_learner_side};
use garla_actors::{RunFolder, TransportConfig};
use garla_protocol::{Control, ControlCommand, Message};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::GarlaConfig;
use crate::error::{Context, Result, RunError, runtime_with_nice};
use crate::setup::{
    agent_name, check_exposure, metric_labels, open_io, rollout_config, sender_id, task_setup,
};

/// The file of a live run folder that names its process's `/metrics` endpoint (`host:port`).
pub const METRICS_ENDPOINT_FILE: &str = "metrics-endpoint";

/// A Checkpoint command writes the whole replay buffer: one is served at most this often.
const CHECKPOINT_COMMAND_EVERY: Duration = Duration::from_secs(30);

/// Serves Checkpoint commands at most once per `every`: the first at once, the ones that come
/// sooner together when `every` has passed, so that a flood of them (replayed by anyone who
/// reaches the control key) costs one checkpoint per period instead of one each.
#[derive(Debug)]
struct CommandedCheckpoints {
    every: Duration,
    last: Option<Instant>,
    pending: bool,
}

impl CommandedCheckpoints {
    fn new(every: Duration) -> Self {
        Self {
            every,
            last: None,
            pending: false,
        }
    }

    /// A Checkpoint command arrived.
    fn request(&mut self) {
        self.pending = true;
    }

    /// Whether a checkpoint is to be written at `now` (it then counts as written).
    fn take_due(&mut self, now: Instant) -> bool {
        let due = self.pending
            && self
                .last
                .is_none_or(|last| now.saturating_duration_since(last) >= self.every);
        if due {
            self.pending = false;
            self.last = Some(now);
        } else if self.pending {
            tracing::debug!("a Checkpoint command waits for its period");
        }
        due
    }
}

/// Removes a file when dropped (however the function that holds it returns).
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Options of `garla train` and `garla learner`.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The config (for a resumed run: the run folder's, with command-line overrides).
    pub config: GarlaConfig,
    /// `Some(dir)`: continue the run in `dir` from its checkpoint.
    pub resume: Option<PathBuf>,
    /// The run folder to create (default: under `run.runs_dir`).
    pub run_dir: Option<PathBuf>,
    /// Rollout actors in this process (`None`: the cluster learner, actors join over zenoh).
    pub embedded_actors: Option<usize>,
    /// The zenoh session.
    pub transport: TransportConfig,
    /// Serve `/metrics` here.
    pub metrics: Option<String>,
    /// Serve `/metrics` in plain text where other machines reach it (`--insecure-metrics`).
    pub insecure_metrics: bool,
    /// Draw a progress bar (when stderr is a terminal).
    pub progress: bool,
}

/// What the run ends with (`summary.json`, and printed).
#[derive(Debug, Serialize)]
pub struct Summary {
    /// The run folder.
    pub run_dir: String,
    /// The task.
    pub task: &'static str,
    /// Why the run ended.
    pub ended_by: &'static str,
    /// Episodes that reached the replay buffer (over every resume).
    pub episodes: u64,
    /// Successful episodes.
    pub successes: u64,
    /// Success over the last 200 episodes.
    pub success_rate_last_200: f64,
    /// Environment control steps.
    pub env_steps: u64,
    /// TD3 updates.
    pub updates: u64,
    /// The final policy version.
    pub policy_version: u64,
    /// Classifier trainings.
    pub classifier_trainings: u64,
    /// Grasps in the classifier's dataset.
    pub grasp_dataset: u64,
    /// Transitions in the replay buffer.
    pub replay_transitions: u64,
    /// Rollout actors in this process (0 for the cluster learner).
    pub embedded_actors: usize,
    /// Seconds this process trained.
    pub wall_seconds: f64,
    /// Environment steps per second of this process's run (not counting earlier resumes).
    pub env_steps_per_second: f64,
    /// Episodes per second, likewise.
    pub episodes_per_second: f64,
    /// Times the run was resumed.
    pub resumes: u64,
    /// Size of the final checkpoint, bytes.
    pub checkpoint_bytes: usize,
    /// The run's learning curve (success over the last 200 episodes against episodes), drawn
    /// from its `episodes.csv` at the end; `None` when it could not be drawn (logged).
    pub curves_png: Option<String>,
    /// With `run.final_videos`: the GIFs of a successful and a failed episode of the final
    /// policy (either may be missing when the search found none), next to `curves.png`.
    pub videos: Vec<String>,
    /// Why `run.final_videos` drew nothing, when it failed (the run's files are unharmed).
    pub videos_error: Option<String>,
}

/// Draws the run folder's `curves.png` from its `episodes.csv`: success over the last 200
/// episodes against episodes (the seed's Figure 5.3 for one run).
pub fn draw_run_curve(dir: &std::path::Path, agent: &str) -> Result<PathBuf> {
    let rows = garla_actors::logs::read_episodes(dir)?;
    let successes: Vec<bool> = rows.iter().map(|r| r.success).collect();
    let points = garla_support::stats::smoothed(&successes, garla_actors::metrics::SUCCESS_WINDOW)
        .into_iter()
        .map(|mean| (mean, 0.0))
        .collect();
    let path = dir.join("curves.png");
    let curve = garla_plots::Curve {
        name: agent.to_string(),
        points,
    };
    garla_plots::draw_curves(&[curve], &path)
        .with_context(|| format!("cannot draw {}", path.display()))?;
    Ok(path)
}

fn success_rate(recent: &[bool]) -> f64 {
    if recent.is_empty() {
        0.0
    } else {
        recent.iter().filter(|&&s| s).count() as f64 / recent.len() as f64
    }
}

fn progress_bar(enabled: bool, target: u64, done: u64) -> ProgressBar {
    if !enabled || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = if target > 0 {
        ProgressBar::new(target)
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} episodes | {msg} | {elapsed_precise} ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_position(done);
    bar
}

/// The run's deterministic schedule, if its config asks for one: its embedded rollout
/// actors take tickets from it directly, `garla actor` processes over zenoh
/// ([`garla_actors::tickets`]).
pub fn deterministic_schedule(config: &GarlaConfig) -> Option<Arc<DeterministicSchedule>> {
    let run = &config.run;
    match run.schedule {
        Schedule::Asynchronous => None,
        Schedule::Deterministic => Some(DeterministicSchedule::new(
            run.seed,
            run.deterministic_lag,
            run.episodes,
        )),
    }
}

/// Runs the learner half (and the embedded rollout actors) until the episode target, a stop
/// message or Ctrl-C; writes the final checkpoint and `summary.json`.
pub fn run(options: TrainOptions) -> Result<Summary> {
    let nice = options.config.run.rollout_nice;
    runtime_with_nice(nice)?.block_on(run_async(options))
}

async fn run_async(options: TrainOptions) -> Result<Summary> {
    let config = options.config;
    let metrics = options.metrics.as_deref();
    check_exposure(
        &options.transport,
        metrics,
        options.insecure_metrics,
        &config,
    )?;
    let schedule = deterministic_schedule(&config);
    let folder = match (&options.resume, &options.run_dir) {
        (Some(dir), _) => RunFolder::open(dir)?,
        (None, Some(dir)) => RunFolder::create(dir, &config.to_toml()?)?,
        (None, None) => RunFolder::create_under(
            &PathBuf::from(&config.run.runs_dir),
            &config.run.id,
            &config.to_toml()?,
        )?,
    };
    eprintln!("run folder: {}", folder.dir().display());
    let task = tokio::task::block_in_place(|| task_setup(&config))?;
    let role = if options.embedded_actors.is_some() {
        "train"
    } else {
        "learner"
    };
    // The `run` label: a cluster's processes share the run id (it names their zenoh keys, so
    // no two live runs share it), and the learner labels its series with it as its actors do,
    // so a dashboard can join them; one process's run is told apart by its folder instead
    // (an experiment's runs share a run id).
    let run_name = match options.embedded_actors {
        None => config.run.id.clone(),
        Some(_) => folder
            .dir()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| config.run.id.clone()),
    };
    let labels = metric_labels(&config, &run_name, config.run.seed);
    let mut io = open_io(
        &options.transport,
        &config.run.id,
        &sender_id(role, None),
        &labels,
    )
    .await?;
    let expect = expectation(&config.run.id, task.dims, config.env.max_episode_steps);
    let (control, control_tx, _control_task) = io.follow_control(expect).await?;
    let side = start_learner_side(
        io.transport.clone(),
        io.metrics.clone(),
        io.drops.clone(),
        LearnerSideConfig {
            env: config.env.clone(),
            learner: config.learner.clone(),
            table: task.table.clone(),
            dims: task.dims,
            folder: folder.clone(),
            resume: options.resume.is_some(),
            episodes_target: config.run.episodes,
            publish_every_updates: config.run.publish_every_updates,
            checkpoint_every_updates: config.run.checkpoint_every_updates,
            keep_checkpoint_every_episodes: config.run.keep_checkpoint_every_episodes,
            learner_log_every_updates: config.run.learner_log_every_updates,
            schedule: schedule.clone(),
        },
    )
    .await?;
    let resumed_from: RunCounters = side.resumed_from.clone();
    // Tickets for actor processes, from the schedule as the checkpoint restored it.
    let _tickets = match &schedule {
        Some(schedule) => {
            Some(garla_actors::tickets::serve_tickets(&io.transport, Arc::clone(schedule)).await?)
        }
        None => None,
    };
    // A live run folder names its /metrics endpoint, for `garla experiment`'s Prometheus
    // targets file; removed when the process ends.
    let endpoint_file = folder.dir().join(METRICS_ENDPOINT_FILE);
    let _endpoint_file = match io
        .serve_metrics(
            options.metrics.as_deref(),
            options.insecure_metrics,
            garla_actors::Role::Learner,
            &config,
        )
        .await?
    {
        Some(endpoint) => {
            // Whole or not at all: the experiment's Prometheus targets read it while it runs.
            garla_support::fs::write_atomic(&endpoint_file, format!("{endpoint}\n").as_bytes())
                .with_context(|| format!("cannot write {}", endpoint_file.display()))?;
            Some(RemoveOnDrop(endpoint_file))
        }
        None => None,
    };
    let rollouts = match options.embedded_actors {
        Some(actors) => {
            let seed =
                garla_actors::run_config::actor_seed(config.run.seed, 1_000 * resumed_from.resumes);
            let mut rollouts = rollout_config(&config, &task, actors, seed, control.clone(), None);
            rollouts.schedule = schedule
                .clone()
                .map(garla_actors::tickets::TicketSource::Local);
            Some(io.start_rollouts(rollouts).await?)
        }
        None => None,
    };
    eprintln!(
        "training {} with {} (run id {}); {} episodes{}",
        config.env.task.name(),
        match options.embedded_actors {
            Some(n) => format!("{n} embedded rollout actors"),
            None => format!("rollout actors joining at {:?}", options.transport.listen),
        },
        config.run.id,
        config.run.episodes,
        if resumed_from.episodes > 0 {
            format!(", resuming at episode {}", resumed_from.episodes)
        } else {
            String::new()
        }
    );
    let started = Instant::now();
    let bar = progress_bar(options.progress, config.run.episodes, resumed_from.episodes);
    let mut done = side.done.clone();
    let mut failure = side.failure.clone();
    // The embedded rollout side's supervisor reports here when its restart budget is spent
    // (without embedded actors, nothing ever does).
    let (_no_rollouts, idle_rollout_failure) = tokio::sync::watch::channel(None::<String>);
    let mut rollout_failure = rollouts
        .as_ref()
        .map_or(idle_rollout_failure, |r| r.failure.clone());
    let mut control_rx = control.clone();
    let mut checkpoints_seen = 0;
    let mut commanded = CommandedCheckpoints::new(CHECKPOINT_COMMAND_EVERY);
    let mut tick = tokio::time::interval(Duration::from_millis(500));
    let mut last_log = Instant::now();
    let m = io.metrics.clone();
    let mut terminate = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .context("cannot listen for SIGTERM")?;
    let ended_by = loop {
        tokio::select! {
            _ = done.changed() => if *done.borrow() { break "episodes" },
            changed = control_rx.changed() => {
                if changed.is_err() { break "control closed" }
                let c = *control_rx.borrow();
                if c.stopped { break "stop message" }
                if c.checkpoint_requests > checkpoints_seen {
                    checkpoints_seen = c.checkpoint_requests;
                    commanded.request();
                }
                if commanded.take_due(Instant::now()) {
                    side.checkpoint().await?;
                }
            }
            _ = tokio::signal::ctrl_c() => break "interrupted",
            // What Slurm's scancel, a preemption or a time limit sends: checkpoint and stop
            // like Ctrl-C, so the run resumes from here.
            _ = terminate.recv() => break "terminated",
            _ = failure.changed() => {
                let problem = failure.borrow().clone().unwrap_or_default();
                // Stop the actors of the run; the last checkpoint is where it resumes.
                let _ = io.transport.publish(&Message::Control(Control { command: ControlCommand::Stop })).await;
                return Err(RunError::Stopped(format!(
                    "{problem}\nthe run stopped; continue it from its last checkpoint with --resume {}",
                    folder.dir().display()
                )));
            }
            _ = rollout_failure.changed() => {
                let problem = rollout_failure.borrow().clone().unwrap_or_default();
                let _ = io.transport.publish(&Message::Control(Control { command: ControlCommand::Stop })).await;
                side.checkpoint().await?;
                return Err(RunError::Stopped(format!(
                    "the rollout actors stopped for good: {problem}\nthe run was checkpointed; once the cause is fixed, continue it with --resume {}",
                    folder.dir().display()
                )));
            }
            _ = tick.tick() => {
                if commanded.take_due(Instant::now()) {
                    side.checkpoint().await?;
                }
                let episodes = m.episodes.with_label_values(&["success"]).get()
                    + m.episodes.with_label_values(&["failure"]).get();
                let steps = m.env_steps.get().saturating_sub(resumed_from.env_steps);
                let rate = steps as f64 / started.elapsed().as_secs_f64().max(1e-9);
                let message = format!(
                    "success {:.1}% | {:.0} env steps/s | {} updates | policy v{}",
                    100.0 * m.success_rate.get(),
                    rate,
                    m.learner_updates.get(),
                    m.policy_version.get()
                );
                bar.set_position(episodes);
                bar.set_message(message.clone());
                if bar.is_hidden() && last_log.elapsed() >= Duration::from_secs(10) {
                    last_log = Instant::now();
                    tracing::info!(episodes, "{message}");
                }
            }
        }
    };
    bar.finish_and_clear();
    eprintln!("stopping ({ended_by}); writing the final checkpoint");
    // Every process of the run ends: the embedded actors and any actor process.
    control_tx.send_modify(|c| c.stopped = true);
    io.transport
        .publish(&Message::Control(Control {
            command: ControlCommand::Stop,
        }))
        .await?;
    // Republished until this process exits: an actor whose link was down when the first
    // Stop went out hears a later one.
    let stop_again = {
        let transport = Arc::clone(&io.transport);
        tokio::spawn(async move {
            let mut every = tokio::time::interval(STOP_REPUBLISH_EVERY);
            every.tick().await;
            loop {
                every.tick().await;
                let stop = Message::Control(Control {
                    command: ControlCommand::Stop,
                });
                if transport.publish(&stop).await.is_err() {
                    break;
                }
            }
        })
    };
    let _stop_again = AbortOnDrop(stop_again);
    if let Some(rollouts) = rollouts {
        rollouts.join(Duration::from_secs(30)).await;
    }
    let info = side.finish().await?;
    let curves_png = match draw_run_curve(folder.dir(), agent_name(&config)) {
        Ok(path) => Some(path.display().to_string()),
        Err(e) => {
            tracing::warn!("no curves.png for this run: {e:#}");
            None
        }
    };
    let (videos, videos_error) = if config.run.final_videos {
        let drawn = tokio::task::block_in_place(|| {
            crate::render::final_videos(&config, folder.dir(), task.table.clone())
        });
        match drawn {
            Ok(found) => (found.paths(), None),
            Err(e) => {
                tracing::warn!("run.final_videos drew nothing: {e:#}");
                (Vec::new(), Some(format!("{e:#}")))
            }
        }
    } else {
        (Vec::new(), None)
    };
    let c = &info.counters;
    let wall = started.elapsed().as_secs_f64();
    let summary = Summary {
        run_dir: folder.dir().display().to_string(),
        task: config.env.task.name(),
        ended_by,
        episodes: c.episodes,
        successes: c.successes,
        success_rate_last_200: success_rate(&c.recent_successes),
        env_steps: c.env_steps,
        updates: c.updates,
        policy_version: c.policy_version,
        classifier_trainings: c.classifier_version,
        grasp_dataset: c.grasp_dataset,
        replay_transitions: c.replay_transitions,
        embedded_actors: options.embedded_actors.unwrap_or(0),
        wall_seconds: wall,
        env_steps_per_second: c.env_steps.saturating_sub(resumed_from.env_steps) as f64 / wall,
        episodes_per_second: c.episodes.saturating_sub(resumed_from.episodes) as f64 / wall,
        resumes: c.resumes,
        checkpoint_bytes: info.bytes,
        curves_png,
        videos,
        videos_error,
    };
    folder.write_summary(&summary)?;
    drop(io);
    Ok(summary)
}

/// How often a stopping learner process repeats its Stop, until it exits.
const STOP_REPUBLISH_EVERY: Duration = Duration::from_secs(1);

/// Aborts its task when dropped, on every way out of a function.
struct AbortOnDrop(tokio::task::JoinHandle<()>);

impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_commands_are_served_at_most_once_per_period() {
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        let mut c = CommandedCheckpoints::new(Duration::from_secs(30));
        assert!(!c.take_due(at(0)), "nothing asked");
        c.request();
        assert!(c.take_due(at(0)), "the first is served at once");
        assert!(!c.take_due(at(1)), "and only once");
        // A flood within the period: one checkpoint when it has passed, not one each.
        for s in 1..29 {
            c.request();
            assert!(!c.take_due(at(s)), "second {s}");
        }
        assert!(!c.take_due(at(29)));
        assert!(c.take_due(at(30)));
        assert!(!c.take_due(at(31)));
        assert!(!c.take_due(at(100)), "no request, no checkpoint");
        c.request();
        assert!(
            c.take_due(at(100)),
            "a request after a quiet period is served at once"
        );
    }
}
