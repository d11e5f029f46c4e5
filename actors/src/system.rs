//! Builders of the two halves of a run, shared by the embedded `garla train` (both halves in
//! one process, one zenoh session) and the cluster commands (`garla learner`, `garla actor`):
//! the same actors and the same zenoh keys either way.

use std::sync::Arc;
use std::time::{Duration, Instant};

use garla_envs::grasp::GraspControllerConfig;
use garla_envs::{EnvConfig, GoalRule};
use garla_learner::checkpoint::restore_bytes;
use garla_learner::{
    Device, GraspSelector, LearnerConfig, Td3, Togc, TogcConfig, restore_classifier_bytes,
};
use garla_protocol::{DropCounter, Expectation, Hello, Message, MessageKind, Role};
use garla_replay::{ReplayBuffer, ReplayDims, SampleToInsertRatio};
use ractor::{Actor, ActorRef};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::classifier::{ClassifierActor, ClassifierArgs, ClassifierMsg};
use crate::delivery::{DeliveryTally, Outbox};
use crate::feeds::{ControlWatch, WeightsCheck, follow_weights};
use crate::learner_actor::{CheckpointInfo, LearnerActor, LearnerArgs, LearnerMsg};
use crate::replay_actor::{ReplayActor, ReplayArgs, ReplayMsg};
use crate::rollout::{RolloutActor, RolloutArgs};
use crate::run_config::actor_seed;
use crate::run_folder::{RunCounters, RunFolder};
use crate::schedule::{DeterministicSchedule, ScheduleCheckpoint};
use crate::supervisor::{
    Escalate, FailureWatch, RestartPolicy, Supervisor, SupervisorArgs, SupervisorMsg,
};
use crate::{GraspTable, Metrics, RuntimeError, Transport};

/// How often a rollout process says hello (the learner counts connected actors from it).
pub const HEARTBEAT: Duration = Duration::from_secs(1);
const CALL_TIMEOUT: Duration = Duration::from_secs(300);

/// What the learner half needs.
pub struct LearnerSideConfig {
    /// The task (for the reward HER relabels with and the step limit).
    pub env: EnvConfig,
    /// TD3, replay, rate limiter, TOGC and WeightGrasp settings.
    pub learner: LearnerConfig,
    /// The candidate set.
    pub table: Arc<GraspTable>,
    /// Observation, goal and action sizes.
    pub dims: ReplayDims,
    /// Where the run's files go.
    pub folder: RunFolder,
    /// Continue from the folder's checkpoint.
    pub resume: bool,
    /// Stop after this many episodes (0: never).
    pub episodes_target: u64,
    /// Policy broadcast period, updates.
    pub publish_every_updates: u64,
    /// Checkpoint period, updates (0: only at the end).
    pub checkpoint_every_updates: u64,
    /// Keep a checkpoint every this many stored episodes (0: none).
    pub keep_checkpoint_every_episodes: u64,
    /// A `learner.csv` row every this many updates (0: none).
    pub learner_log_every_updates: u64,
    /// The deterministic schedule shared with the rollout half of this process (`None`:
    /// the asynchronous schedule).
    pub schedule: Option<Arc<DeterministicSchedule>>,
}

/// The running learner half: replay, learner and classifier actors.
pub struct LearnerSide {
    replay: ActorRef<ReplayMsg>,
    learner: ActorRef<LearnerMsg>,
    classifier: ActorRef<ClassifierMsg>,
    handles: Vec<ractor::concurrency::JoinHandle<()>>,
    tasks: Vec<JoinHandle<()>>,
    /// Becomes true when the episode target is reached.
    pub done: watch::Receiver<bool>,
    /// The counters the run started from (zero unless resumed).
    pub resumed_from: RunCounters,
    /// The first failure of the replay, learner or classifier actor, if any.
    pub failure: FailureWatch,
    escalate: ActorRef<()>,
    /// The learner's hello, answered while the side lives.
    _hello: crate::LatestValue,
}

/// The expectation every message of a run must meet.
pub fn expectation(run_id: &str, dims: ReplayDims, max_episode_steps: usize) -> Expectation {
    Expectation::new(
        run_id,
        dims.obs_dim,
        dims.goal_dim,
        dims.action_dim,
        max_episode_steps,
    )
}

/// The check of policy weights: their declared shape is the run's (input, action and hidden
/// widths) before any tensor is built, and every parameter is finite.
pub fn policy_check(dims: ReplayDims, hidden: [usize; 2]) -> WeightsCheck {
    let device = Device::flex();
    let shape = garla_learner::PolicyShape {
        obs_dim: dims.policy_input_dim(),
        action_dim: dims.action_dim,
        hidden,
    };
    Arc::new(move |bytes| {
        garla_learner::Policy::from_bytes_expecting(bytes, &device, &shape)
            .map(|_| ())
            .map_err(|e| e.to_string())
    })
}

/// The check of classifier weights: about as many bytes as a TOGC of the configured shape
/// takes (checked before burn decodes them, so bytes of another shape are never decoded),
/// then they load into one.
pub fn classifier_check(config: TogcConfig) -> WeightsCheck {
    let device = Device::flex();
    let expected_len = Togc::new(config.clone(), &device)
        .and_then(|togc| togc.weights_bytes())
        .map(|bytes| bytes.len());
    Arc::new(move |bytes| {
        if let Ok(expected) = expected_len {
            check_weights_len(bytes.len(), expected)?;
        }
        let mut togc = Togc::new(config.clone(), &device).map_err(|e| e.to_string())?;
        togc.load_weights(bytes).map_err(|e| e.to_string())
    })
}

/// Refuses `found` bytes of classifier weights far from the `expected` length of this run's
/// shape. The slack covers what varies between two records of one shape (burn's parameter
/// ids are variable-length integers); another layer width changes the length by at least
/// one float per input, far more than that for any real change.
fn check_weights_len(found: usize, expected: usize) -> Result<(), String> {
    let slack = 256 + expected / 100;
    if found.abs_diff(expected) > slack {
        return Err(format!(
            "{found} bytes of classifier weights; a classifier of this run's shape takes              {expected} (± {slack}): the sender's `togc.hidden` or `togc.stability_branch`              differs"
        ));
    }
    Ok(())
}

/// A resumed run's schedule state: under the deterministic schedule, its checkpoint's
/// `schedule.bin`, whose weights go back into the schedule (its tickets then continue from
/// the checkpoint's episodes); a checkpoint of the other schedule is refused.
fn resume_schedule(
    config: &LearnerSideConfig,
    files: &crate::run_folder::CheckpointFiles,
) -> Result<Option<ScheduleCheckpoint>, RuntimeError> {
    let written_deterministic = !files.schedule.is_empty();
    let Some(schedule) = &config.schedule else {
        if written_deterministic {
            return Err(RuntimeError::InvalidConfig {
                key: "schedule",
                problem: "= \"asynchronous\" cannot resume this run: its checkpoint was \
                          written under the deterministic schedule. Resume it with \
                          schedule = \"deterministic\" (as its config.toml says)"
                    .into(),
            });
        }
        return Ok(None);
    };
    if !written_deterministic {
        return Err(RuntimeError::InvalidConfig {
            key: "schedule",
            problem: "= \"deterministic\" cannot resume this run: its checkpoint holds no \
                      schedule.bin, so it was written under the asynchronous schedule (whose \
                      continuation depends on timing) or by a garla older than the \
                      deterministic resume. Resume it with schedule = \"asynchronous\", or \
                      start the run again"
                .into(),
        });
    }
    let path = config.folder.dir().join("checkpoint").join("schedule.bin");
    let state = ScheduleCheckpoint::from_bytes(&files.schedule, &path.display().to_string())?;
    schedule.restore(files.counters.episodes, &state);
    Ok(Some(state))
}

/// Starts the classifier, replay and learner actors (fresh, or from the folder's checkpoint).
pub async fn start_learner_side(
    transport: Arc<Transport>,
    metrics: Metrics,
    drops: Arc<DropCounter>,
    config: LearnerSideConfig,
) -> Result<LearnerSide, RuntimeError> {
    let device = Device::flex();
    let lc = &config.learner;
    let dims = config.dims;
    let fingerprint = config.table.fingerprint(config.env.task.name());
    let expect = expectation(
        transport.keys().run_id(),
        dims,
        config.env.max_episode_steps,
    )
    .with_fingerprint(fingerprint.clone());
    let mut resumed_schedule = None;
    let (td3, togc, buffer, limiter, counters) = if config.resume {
        let (files, buffer) =
            tokio::task::block_in_place(|| config.folder.resume_checkpoint(&lc.replay, dims))?;
        resumed_schedule = resume_schedule(&config, &files)?;
        let restored = restore_bytes(&files.learner, &device)?;
        let togc =
            restore_classifier_bytes(&files.classifier, &device, "checkpoint/classifier.ckpt")?;
        let limiter =
            SampleToInsertRatio::restore(lc.rate_limiter.clone(), files.counters.limiter)?;
        metrics.continue_from(&files.counters);
        let mut counters = files.counters;
        counters.resumes += 1;
        tracing::info!(
            updates = counters.updates,
            episodes = counters.episodes,
            replay = counters.replay_transitions,
            dataset = counters.grasp_dataset,
            "resumed from checkpoint"
        );
        (restored.td3, togc, buffer, limiter, counters)
    } else {
        let td3 = Td3::new(
            lc.td3.clone(),
            dims.policy_input_dim(),
            dims.action_dim,
            &device,
        )?;
        let togc = Togc::new(lc.togc.clone(), &device)?;
        let buffer = ReplayBuffer::new(lc.replay.clone(), dims)?;
        let limiter = SampleToInsertRatio::new(lc.rate_limiter.clone())?;
        (td3, togc, buffer, limiter, RunCounters::default())
    };
    // The learner's own hello, answered to every actor process that asks as it starts, so
    // that one started with another config is told what differs, and to an actor that hears
    // weights of a new incarnation, which it takes only once this hello announces it.
    let hello = transport.serve_latest(MessageKind::Hello).await?;
    hello
        .publish(
            &transport,
            &Message::Hello(Hello {
                role: Role::Learner,
                actors: 0,
                fingerprint,
                incarnation: counters.resumes,
            }),
        )
        .await?;
    let resumed_from = counters.clone();
    // On resume, the logs are cut back to the checkpoint's counters.
    let keep_episodes = config.resume.then_some(counters.episodes);
    // A deterministic checkpoint taken while an episode's updates were under way holds the
    // classifier before that episode's outcome: a row of its training written after the
    // checkpoint goes too (it is written again).
    let learning = resumed_schedule
        .as_ref()
        .is_some_and(|s| s.learning_from.is_some());
    let weights_kept = keep_episodes.map(|kept| kept - u64::from(learning));
    let started = Instant::now();
    let (failure_tx, failure) = watch::channel(None);
    let (escalate, _) = Actor::spawn(None, Escalate, failure_tx)
        .await
        .map_err(RuntimeError::actor("learner-side supervisor"))?;
    let (policy_watch, policy_task) = follow_weights(
        &transport,
        MessageKind::PolicyWeights,
        expect.clone(),
        Arc::clone(&drops),
        Some(metrics.clone()),
        policy_check(dims, lc.td3.hidden),
    )
    .await?;
    let (classifier, classifier_handle) = Actor::spawn_linked(
        Some("classifier".into()),
        ClassifierActor,
        ClassifierArgs {
            togc,
            version: counters.classifier_version,
            weighting: lc.weight_grasp.clone(),
            table: Arc::clone(&config.table),
            policy: policy_watch,
            transport: Arc::clone(&transport),
            metrics: metrics.clone(),
            log: config.folder.weights_log(weights_kept)?,
            episodes: counters.episodes,
            incarnation: counters.resumes,
            schedule: config.schedule.clone(),
        },
        escalate.get_cell(),
    )
    .await
    .map_err(RuntimeError::actor("classifier"))?;
    let (done_tx, done) = watch::channel(false);
    let log = config.folder.episode_log(keep_episodes)?;
    let (replay, replay_handle) = Actor::spawn_linked(
        Some("replay".into()),
        ReplayActor,
        ReplayArgs {
            buffer,
            limiter,
            reward: GoalRule::for_config(&config.env),
            batch_size: lc.td3.batch_size,
            transport: Arc::clone(&transport),
            expect,
            drops,
            metrics: metrics.clone(),
            classifier: classifier.clone(),
            log,
            counters: counters.clone(),
            episodes_target: config.episodes_target,
            done: done_tx,
            started,
            deterministic: config.schedule.is_some(),
        },
        escalate.get_cell(),
    )
    .await
    .map_err(RuntimeError::actor("replay"))?;
    let (learner, learner_handle) = Actor::spawn_linked(
        Some("learner".into()),
        LearnerActor,
        LearnerArgs {
            td3,
            replay: replay.clone(),
            classifier: classifier.clone(),
            transport,
            metrics,
            publish_every_updates: config.publish_every_updates,
            checkpoint_every_updates: config.checkpoint_every_updates,
            keep_checkpoint_every_episodes: config.keep_checkpoint_every_episodes,
            learner_log: match config.learner_log_every_updates {
                0 => None,
                every => {
                    let keep = config.resume.then_some(counters.updates);
                    Some((config.folder.learner_log(keep)?, every))
                }
            },
            folder: config.folder,
            carried: counters,
            started,
            schedule: config.schedule.clone(),
            resumed_schedule,
        },
        escalate.get_cell(),
    )
    .await
    .map_err(RuntimeError::actor("learner"))?;
    // Under the deterministic schedule the run is done once its last episode is learned
    // from (its updates made, its classifier trained), not when it is stored: the final
    // checkpoint must not depend on how far the learner got in between.
    let done = match &config.schedule {
        Some(schedule) => schedule.finished(),
        None => done,
    };
    Ok(LearnerSide {
        replay,
        learner,
        classifier,
        handles: vec![classifier_handle, replay_handle, learner_handle],
        tasks: vec![policy_task],
        done,
        resumed_from,
        failure,
        escalate,
        _hello: hello,
    })
}

impl LearnerSide {
    /// Writes a checkpoint now.
    pub async fn checkpoint(&self) -> Result<CheckpointInfo, RuntimeError> {
        call(&self.learner, LearnerMsg::Checkpoint, "learner")
            .await?
            .map_err(RuntimeError::actor("learner"))
    }

    /// Stops updating, writes the final checkpoint, and stops every actor of this half.
    pub async fn finish(self) -> Result<CheckpointInfo, RuntimeError> {
        call(&self.learner, LearnerMsg::Pause, "learner").await?;
        call(&self.replay, ReplayMsg::Close, "replay").await?;
        let info = self.checkpoint().await?;
        self.learner.stop(None);
        self.replay.stop(None);
        self.classifier.stop(None);
        for handle in self.handles {
            let _ = handle.await;
        }
        for task in self.tasks {
            task.abort();
        }
        self.escalate.stop(None);
        Ok(info)
    }
}

/// [`call_within`] with the control calls' timeout, [`CALL_TIMEOUT`].
async fn call<M, T>(
    actor: &ActorRef<M>,
    build: impl FnOnce(ractor::RpcReplyPort<T>) -> M,
    name: &'static str,
) -> Result<T, RuntimeError>
where
    M: ractor::Message,
    T: Send + 'static,
{
    call_within(actor, build, name, CALL_TIMEOUT).await
}

/// Asks actor `name` and waits up to `timeout` for the answer; a stopped actor or a timeout
/// is an error that names it.
pub(crate) async fn call_within<M, T>(
    actor: &ActorRef<M>,
    build: impl FnOnce(ractor::RpcReplyPort<T>) -> M,
    name: &'static str,
    timeout: Duration,
) -> Result<T, RuntimeError>
where
    M: ractor::Message,
    T: Send + 'static,
{
    reply_within(ask_actor(actor, build, name)?, name, timeout).await
}

/// Asks actor `name` without waiting: the receiver of its answer (for [`reply_within`]).
pub(crate) fn ask_actor<M, T>(
    actor: &ActorRef<M>,
    build: impl FnOnce(ractor::RpcReplyPort<T>) -> M,
    name: &'static str,
) -> Result<ractor::concurrency::OneshotReceiver<T>, RuntimeError>
where
    M: ractor::Message,
{
    let (tx, rx) = ractor::concurrency::oneshot();
    actor
        .cast(build(tx.into()))
        .map_err(RuntimeError::actor(name))?;
    Ok(rx)
}

/// Waits up to `timeout` for actor `name`'s answer on `reply`; a stopped actor or a timeout
/// is an error that names it.
pub(crate) async fn reply_within<T>(
    reply: ractor::concurrency::OneshotReceiver<T>,
    name: &'static str,
    timeout: Duration,
) -> Result<T, RuntimeError> {
    match tokio::time::timeout(timeout, reply).await {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(_)) => Err(RuntimeError::actor(name)("stopped before answering")),
        Err(_) => Err(RuntimeError::actor(name)(format!(
            "did not answer within {} s",
            timeout.as_secs()
        ))),
    }
}

/// What the rollout half needs.
pub struct RolloutSideConfig {
    /// The task.
    pub env: EnvConfig,
    /// The grasp controller.
    pub controller: GraspControllerConfig,
    /// The candidate set.
    pub table: Arc<GraspTable>,
    /// How grasps are chosen.
    pub selector: GraspSelector,
    /// The classifier's shape.
    pub togc: TogcConfig,
    /// Rollout actors in this process.
    pub actors: usize,
    /// Base seed of this process (actor `i` gets `actor_seed(base, i)`).
    pub seed: u64,
    /// Observation, goal and action sizes.
    pub dims: ReplayDims,
    /// Stop and pause.
    pub control: ControlWatch,
    /// This process's own episode metrics (`None` when the learner half in the same
    /// process counts them).
    pub local_metrics: Option<Metrics>,
    /// Backoff and budget of rollout actor restarts.
    pub restarts: RestartPolicy,
    /// The run's TD3 hidden widths: policy weights of another shape are refused unread.
    pub policy_hidden: [usize; 2],
    /// Where the rollout actors take their tickets under the deterministic schedule: the
    /// learner half's in this process, or the learner's over zenoh (`None`: the asynchronous
    /// schedule).
    pub schedule: Option<crate::tickets::TicketSource>,
}

/// The running rollout half: a supervisor of the rollout actors plus the heartbeat.
pub struct RolloutSide {
    supervisor: ActorRef<SupervisorMsg>,
    /// Why the rollout supervisor gave up (its restart budget spent), once it has: the
    /// process must then stop with this error.
    pub failure: FailureWatch,
    /// `None` once the supervisor has been seen to stop.
    handle: Option<ractor::concurrency::JoinHandle<()>>,
    outbox: Arc<Outbox>,
    tasks: Vec<JoinHandle<()>>,
}

/// Starts `actors` rollout actors under a supervisor; they wait for the first policy.
pub async fn start_rollouts(
    transport: Arc<Transport>,
    metrics: Metrics,
    drops: Arc<DropCounter>,
    config: RolloutSideConfig,
) -> Result<RolloutSide, RuntimeError> {
    let fingerprint = config.table.fingerprint(config.env.task.name());
    let run_digest = fingerprint.digest();
    let expect = expectation(
        transport.keys().run_id(),
        config.dims,
        config.env.max_episode_steps,
    )
    .with_fingerprint(fingerprint.clone());
    let (policy, policy_task) = follow_weights(
        &transport,
        MessageKind::PolicyWeights,
        expect.clone(),
        Arc::clone(&drops),
        Some(metrics.clone()),
        policy_check(config.dims, config.policy_hidden),
    )
    .await?;
    let (classifier, classifier_task) = follow_weights(
        &transport,
        MessageKind::ClassifierWeights,
        expect.clone(),
        Arc::clone(&drops),
        Some(metrics.clone()),
        classifier_check(config.togc.clone()),
    )
    .await?;
    let (outbox, outbox_task) =
        Outbox::start(Arc::clone(&transport), metrics.clone(), expect, drops).await?;
    if let Some(w) = policy.borrow().as_ref() {
        tracing::info!(version = w.version, "current policy received");
    }
    let children = (0..config.actors)
        .map(|index| RolloutArgs {
            index,
            env: config.env.clone(),
            controller: config.controller.clone(),
            table: Arc::clone(&config.table),
            selector: config.selector.clone(),
            togc: config.togc.clone(),
            seed: actor_seed(config.seed, index as u64),
            outbox: Arc::clone(&outbox),
            policy: policy.clone(),
            classifier: classifier.clone(),
            control: config.control.clone(),
            metrics: config.local_metrics.clone(),
            run_digest,
            schedule: config.schedule.clone(),
        })
        .collect();
    let (gave_up, failure) = watch::channel(None);
    let (supervisor, handle) = Actor::spawn(
        None,
        Supervisor::<RolloutActor>::default(),
        SupervisorArgs {
            children,
            metrics,
            policy: config.restarts,
            gave_up,
        },
    )
    .await
    .map_err(RuntimeError::actor("rollout supervisor"))?;
    let actors = config.actors as u32;
    let heartbeat = tokio::spawn(async move {
        let mut interval = tokio::time::interval(HEARTBEAT);
        loop {
            interval.tick().await;
            let hello = Message::Hello(Hello {
                role: Role::Rollout,
                actors,
                fingerprint: fingerprint.clone(),
                incarnation: 0,
            });
            if let Err(e) = transport.publish(&hello).await {
                tracing::debug!(error = %e, "hello not sent");
            }
        }
    });
    Ok(RolloutSide {
        supervisor,
        failure,
        handle: Some(handle),
        outbox,
        tasks: vec![policy_task, classifier_task, outbox_task, heartbeat],
    })
}

impl RolloutSide {
    /// Completes when the supervisor has stopped (every rollout actor stopped, or the
    /// supervisor itself failed).
    pub async fn stopped(&mut self) {
        if let Some(handle) = &mut self.handle {
            let _ = handle.await;
            self.handle = None;
        }
    }

    /// What became of the episodes sent so far.
    pub fn delivery(&self) -> DeliveryTally {
        self.outbox.tally()
    }

    /// Waits until every rollout actor has stopped (after a stop on the control key), at
    /// most `timeout`; then stops whatever is left, and waits at most [`DRAIN_TIMEOUT`] for
    /// the receipts of the episodes still unacknowledged. Returns what became of every
    /// episode sent.
    pub async fn join(self, timeout: Duration) -> DeliveryTally {
        if let Some(mut handle) = self.handle
            && tokio::time::timeout(timeout, &mut handle).await.is_err()
        {
            tracing::warn!("rollout actors still running after {timeout:?}; stopping them");
            self.supervisor.stop_children(None);
            self.supervisor.stop(None);
            let _ = handle.await;
        }
        let tally = self.outbox.drain(DRAIN_TIMEOUT).await;
        if tally.unacknowledged > 0 {
            tracing::warn!(%tally, "episodes without a receipt from the replay at the end");
        } else {
            tracing::info!(%tally, "episode delivery");
        }
        for task in self.tasks {
            task.abort();
        }
        tally
    }
}

/// Longest wait, once the rollout actors have stopped, for the receipts of their last
/// episodes.
pub const DRAIN_TIMEOUT: Duration = Duration::from_secs(10);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classifier_weights_of_another_shape_are_refused_by_their_length() {
        let device = Device::flex();
        let ours = TogcConfig::default();
        let check = classifier_check(ours.clone());
        let own = Togc::new(ours.clone(), &device).unwrap();
        check(&own.weights_bytes().unwrap()).expect("this run's shape loads");
        let other = TogcConfig {
            hidden: [64, 48],
            ..ours
        };
        let theirs = Togc::new(other, &device).unwrap().weights_bytes().unwrap();
        let refused = check(&theirs).unwrap_err();
        assert!(refused.contains("bytes of classifier weights"), "{refused}");
        assert!(refused.contains("togc.hidden"), "{refused}");
    }
}
