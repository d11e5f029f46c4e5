//! The learner actor: TD3 updates on batches from the replay actor (at the rate its limiter
//! allows), policy broadcasts with a version every few updates, and run checkpoints that
//! gather the learner, the classifier and the replay buffer.

use std::sync::Arc;
use std::time::Duration;

use garla_learner::Td3;
use garla_learner::checkpoint::checkpoint_bytes;
use garla_protocol::{Message, MessageKind};
use ractor::{Actor, ActorProcessingErr, ActorRef, RpcReplyPort};

use crate::classifier::ClassifierMsg;
use crate::exporter::PolicyExporter;
use crate::feeds::VersionedBytes;
use crate::logs::{LearnerLog, LearnerRow, LossWindow};
use crate::replay_actor::{Advanced, ReplayMsg};
use crate::run_folder::{CheckpointFiles, RunCounters, RunFolder};
use crate::schedule::{DeterministicSchedule, ScheduleCheckpoint};
use crate::system::{ask_actor, call_within, reply_within};
use crate::{LatestValue, Metrics, RuntimeError, Transport};

/// How long the learner waits before asking again when the replay has no batch for it.
const NO_BATCH_RETRY: Duration = Duration::from_millis(5);
/// How long a checkpoint may wait for the replay and classifier actors.
const SNAPSHOT_TIMEOUT: Duration = Duration::from_secs(120);

/// Everything the learner actor is built from.
pub struct LearnerArgs {
    /// TD3 (fresh or restored).
    pub td3: Td3,
    /// Where batches come from.
    pub replay: ActorRef<ReplayMsg>,
    /// Whose state goes into checkpoints.
    pub classifier: ActorRef<ClassifierMsg>,
    /// The process's zenoh session.
    pub transport: Arc<Transport>,
    /// The run's metrics.
    pub metrics: Metrics,
    /// Publish the policy every this many updates.
    pub publish_every_updates: u64,
    /// Checkpoint every this many updates (0: only when asked).
    pub checkpoint_every_updates: u64,
    /// Keep a checkpoint (without the replay buffer) every this many stored episodes.
    pub keep_checkpoint_every_episodes: u64,
    /// `learner.csv` and its period in updates (`None`: no learner log).
    pub learner_log: Option<(LearnerLog, u64)>,
    /// Where checkpoints go.
    pub folder: RunFolder,
    /// Counters carried over from a resumed run (resumes, wall time so far).
    pub carried: RunCounters,
    /// When this process started training.
    pub started: std::time::Instant,
    /// The deterministic schedule, when the run uses it: the learner then stores the
    /// episodes itself, one at a time in slot order, makes all of each one's updates, and
    /// publishes the policy after every episode (not every `publish_every_updates`).
    pub schedule: Option<Arc<DeterministicSchedule>>,
    /// Under the deterministic schedule, what a resumed run's checkpoint kept of it (the
    /// schedule's weights are restored already).
    pub resumed_schedule: Option<ScheduleCheckpoint>,
}

/// What a checkpoint saved.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointInfo {
    /// The counters written to `state.json`.
    pub counters: RunCounters,
    /// Bytes written over the four files.
    pub bytes: usize,
}

/// The learner actor's messages.
#[derive(Debug)]
pub enum LearnerMsg {
    /// Do one update if a batch is available (the actor sends this to itself).
    Step,
    /// Write a checkpoint now.
    Checkpoint(RpcReplyPort<Result<CheckpointInfo, String>>),
    /// Stop updating (before the final checkpoint).
    Pause(RpcReplyPort<u64>),
}

/// The learner actor.
#[derive(Debug, Default, Clone, Copy)]
pub struct LearnerActor;

/// The learner actor's state.
pub struct LearnerState {
    args: LearnerArgs,
    latest: Arc<LatestValue>,
    /// Asynchronous schedule: publishes the policy off the learner's thread.
    exporter: Option<PolicyExporter>,
    /// Asynchronous schedule: the batch asked for while the last update ran.
    prefetched: Option<ractor::concurrency::OneshotReceiver<Option<garla_replay::Batch>>>,
    paused: bool,
    /// Stored episodes at which the next kept checkpoint is due.
    next_kept: u64,
    /// Losses since the last `learner.csv` row.
    losses: LossWindow,
    /// Under the deterministic schedule: the episode stored last, whose updates are being
    /// made; its policy and outcome go out once the limiter allows no more.
    learning_from: Option<Advanced>,
    /// Open while the learner waits for the rate limiter to allow its next batch.
    idle: Option<tracing::Span>,
}

impl LearnerState {
    /// The next batch: the one asked for during the last update, or asked for now; `None`
    /// when the rate limiter allows none yet.
    async fn next_batch(&mut self) -> Result<Option<garla_replay::Batch>, RuntimeError> {
        let _span = crate::role_span!("batch_wait");
        let reply = match self.prefetched.take() {
            Some(reply) => reply,
            None => ask_actor(&self.args.replay, ReplayMsg::Sample, "replay")?,
        };
        reply_within(reply, "replay", SNAPSHOT_TIMEOUT).await
    }

    /// Asynchronous schedule: asks the replay for the batch after this one, so that it is
    /// sampled while this update runs (waiting for it took 5 % of a learner-bound run).
    /// Not before a checkpoint's update: the checkpoint then holds no batch sampled ahead.
    /// The deterministic schedule asks only when it needs one, so that a batch is drawn at
    /// the same point of the replay's history whatever the timing.
    fn prefetch_next_batch(&mut self) -> Result<(), RuntimeError> {
        let every = self.args.checkpoint_every_updates;
        let next = self.args.td3.updates() + 1;
        if self.args.schedule.is_some() || (every > 0 && next.is_multiple_of(every)) {
            return Ok(());
        }
        self.prefetched = Some(ask_actor(&self.args.replay, ReplayMsg::Sample, "replay")?);
        Ok(())
    }

    /// Publishes the current policy on the run's policy key; the weights sent.
    async fn publish_policy(&mut self) -> Result<Arc<VersionedBytes>, RuntimeError> {
        let _span = crate::role_span!("policy_export");
        let version = self.args.td3.policy_version();
        let bytes = tokio::task::block_in_place(|| self.args.td3.export_policy())?;
        let weights = VersionedBytes {
            version,
            incarnation: self.args.carried.resumes,
            bytes,
        };
        let message = Message::PolicyWeights(weights.policy_weights());
        self.latest.publish(&self.args.transport, &message).await?;
        let m = &self.args.metrics;
        m.policy_version.set(version as i64);
        m.policy_incarnation.set(self.args.carried.resumes as i64);
        Ok(Arc::new(weights))
    }

    /// Under the deterministic schedule, when no update is due: publishes the policy and
    /// hands the classifier the outcome of the episode just learned from (each at the count
    /// that episode completes), then stores the next episode if it has arrived. Whether
    /// there is more to do at once.
    async fn next_scheduled_episode(
        &mut self,
        schedule: &DeterministicSchedule,
    ) -> Result<bool, RuntimeError> {
        if let Some(done) = self.learning_from.take() {
            let count = done.episode;
            let policy = self.publish_policy().await?;
            schedule.publish_policy(count, Arc::clone(&policy));
            self.args
                .classifier
                .cast(ClassifierMsg::Scheduled {
                    outcome: done.outcome,
                    episode: done.episode,
                    count,
                    policy,
                })
                .map_err(RuntimeError::actor("classifier"))?;
        }
        let next = call_within(
            &self.args.replay,
            ReplayMsg::Advance,
            "replay",
            SNAPSHOT_TIMEOUT,
        )
        .await?
        .map_err(RuntimeError::actor("replay"))?;
        self.learning_from = next;
        Ok(self.learning_from.is_some())
    }

    async fn checkpoint(&mut self) -> Result<CheckpointInfo, RuntimeError> {
        let _span = crate::role_span!("checkpoint");
        // One cut of replay, counters and classifier; the learner itself does not move while
        // this handler runs.
        let cut = snapshot_of(&self.args.replay, ReplayMsg::Snapshot, "replay").await?;
        let mut counters = cut.counters;
        let td3 = &self.args.td3;
        counters.updates = td3.updates();
        counters.policy_version = td3.policy_version();
        counters.classifier_version = cut.classifier_version;
        counters.grasp_dataset = self.args.metrics.grasp_dataset_size.get().max(0) as u64;
        counters.resumes = self.args.carried.resumes;
        counters.wall_seconds =
            self.args.carried.wall_seconds + self.args.started.elapsed().as_secs_f64();
        let learner = tokio::task::block_in_place(|| {
            checkpoint_bytes(td3, None, &std::collections::BTreeMap::new())
        })?;
        // Read after the cut: the classifier has answered it, so it has published every
        // count the learner handed it (the learner does not move while this handler runs).
        let schedule = match &self.args.schedule {
            Some(schedule) => {
                let (policies, classifiers) = schedule.held_weights();
                ScheduleCheckpoint {
                    policies,
                    classifiers,
                    learning_from: self.learning_from.clone(),
                    losses: self.losses,
                }
                .to_bytes()
            }
            None => Vec::new(),
        };
        let files = CheckpointFiles {
            learner,
            classifier: cut.classifier,
            replay: cut.replay,
            counters: counters.clone(),
            schedule,
        };
        let bytes = files.learner.len() + files.classifier.len() + files.replay.len();
        tokio::task::block_in_place(|| self.args.folder.write_checkpoint(&files))?;
        tracing::info!(
            updates = counters.updates,
            episodes = counters.episodes,
            replay = counters.replay_transitions,
            dataset = counters.grasp_dataset,
            bytes,
            "checkpoint written"
        );
        Ok(CheckpointInfo { counters, bytes })
    }

    /// Appends the loss window to `learner.csv` when the update count reaches its period.
    fn log_losses_if_due(&mut self) -> Result<(), RuntimeError> {
        let td3 = &self.args.td3;
        let Some((log, every)) = &mut self.args.learner_log else {
            return Ok(());
        };
        if !td3.updates().is_multiple_of(*every) {
            return Ok(());
        }
        let (critic_loss, actor_loss) = self.losses.take();
        log.append(&LearnerRow {
            updates: td3.updates(),
            episode: self.args.metrics.episodes_total(),
            policy_version: td3.policy_version(),
            critic_loss,
            actor_loss,
            wall_seconds: self.args.carried.wall_seconds
                + self.args.started.elapsed().as_secs_f64(),
        })
    }

    /// Keeps a checkpoint of the policy, critics and classifier in `checkpoints/` once the
    /// run has stored `next_kept` episodes.
    async fn keep_checkpoint_if_due(&mut self) -> Result<(), RuntimeError> {
        let every = self.args.keep_checkpoint_every_episodes;
        let episodes = self.args.metrics.episodes_total();
        if every == 0 || episodes < self.next_kept {
            return Ok(());
        }
        let _span = crate::role_span!("checkpoint");
        let (classifier, classifier_version) =
            snapshot_of(&self.args.classifier, ClassifierMsg::Snapshot, "classifier").await?;
        let td3 = &self.args.td3;
        let counters = RunCounters {
            episodes,
            updates: td3.updates(),
            policy_version: td3.policy_version(),
            classifier_version,
            grasp_dataset: self.args.metrics.grasp_dataset_size.get().max(0) as u64,
            ..RunCounters::default()
        };
        let learner = tokio::task::block_in_place(|| {
            checkpoint_bytes(td3, None, &std::collections::BTreeMap::new())
        })?;
        let files = CheckpointFiles {
            learner,
            classifier,
            replay: Vec::new(),
            counters,
            schedule: Vec::new(),
        };
        let dir = tokio::task::block_in_place(|| self.args.folder.keep_checkpoint(&files))?;
        tracing::info!(episodes, dir = %dir.display(), "checkpoint kept");
        self.next_kept = next_multiple(episodes, every);
        Ok(())
    }
}

/// The first multiple of `every` above `episodes`.
fn next_multiple(episodes: u64, every: u64) -> u64 {
    (episodes / every + 1) * every
}

/// Asks actor `name` for its checkpoint part; a refusal (its `Err` text) becomes an error
/// naming it, like a timeout or a stopped actor.
async fn snapshot_of<M, T>(
    actor: &ActorRef<M>,
    build: impl FnOnce(RpcReplyPort<Result<T, String>>) -> M,
    name: &'static str,
) -> Result<T, RuntimeError>
where
    M: ractor::Message,
    T: Send + 'static,
{
    call_within(actor, build, name, SNAPSHOT_TIMEOUT)
        .await?
        .map_err(RuntimeError::actor(name))
}

impl Actor for LearnerActor {
    type Msg = LearnerMsg;
    type State = LearnerState;
    type Arguments = LearnerArgs;

    async fn pre_start(
        &self,
        myself: ActorRef<Self::Msg>,
        args: LearnerArgs,
    ) -> Result<Self::State, ActorProcessingErr> {
        let latest = Arc::new(
            args.transport
                .serve_latest(MessageKind::PolicyWeights)
                .await?,
        );
        let exporter = args.schedule.is_none().then(|| {
            PolicyExporter::start(
                latest.clone(),
                args.transport.clone(),
                args.metrics.clone(),
                args.carried.resumes,
            )
        });
        let next_kept = next_multiple(
            args.carried.episodes,
            args.keep_checkpoint_every_episodes.max(1),
        );
        let mut args = args;
        let resumed = args.resumed_schedule.take();
        let mut state = LearnerState {
            losses: resumed.as_ref().map(|r| r.losses).unwrap_or_default(),
            learning_from: resumed.as_ref().and_then(|r| r.learning_from.clone()),
            args,
            latest,
            exporter,
            prefetched: None,
            paused: false,
            next_kept,
            idle: None,
        };
        // Rollout actors act only with a published policy: publish the current one at once.
        let policy = state.publish_policy().await?;
        if let Some(schedule) = &state.args.schedule
            && resumed.is_none()
        {
            // A fresh run's count 0 (a resumed one's counts came back with its checkpoint:
            // the current policy may be part-way through an episode's updates).
            schedule.publish_policy(state.args.carried.episodes, policy);
        }
        myself.cast(LearnerMsg::Step)?;
        Ok(state)
    }

    async fn handle(
        &self,
        myself: ActorRef<Self::Msg>,
        message: Self::Msg,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        match message {
            LearnerMsg::Step => {
                state.idle = None;
                if state.paused {
                    return Ok(());
                }
                state.keep_checkpoint_if_due().await?;
                let Some(batch) = state.next_batch().await? else {
                    state.idle = Some(crate::role_span!("rate_limit_idle"));
                    if let Some(schedule) = state.args.schedule.clone()
                        && state.next_scheduled_episode(&schedule).await?
                    {
                        myself.cast(LearnerMsg::Step)?;
                    } else {
                        myself.send_after(NO_BATCH_RETRY, || LearnerMsg::Step);
                    }
                    return Ok(());
                };
                state.prefetch_next_batch()?;
                let td3 = &mut state.args.td3;
                crate::role_span!("td3_update")
                    .in_scope(|| tokio::task::block_in_place(|| td3.update(&batch)))?;
                let m = &state.args.metrics;
                m.learner_updates.inc();
                let updates = td3.updates();
                if let Some(losses) = td3.last_losses() {
                    td3.check_losses(&losses)?;
                    m.critic_loss.set(f64::from(losses.qf_loss));
                    m.actor_loss.set(f64::from(losses.actor_loss));
                    // The actor loss is the previous actor step's on critic-only updates:
                    // count it once, on the update that made it.
                    let actor_loss = if updates.is_multiple_of(td3.config().policy_delay) {
                        losses.actor_loss
                    } else {
                        f32::NAN
                    };
                    state.losses.add(losses.qf_loss, actor_loss);
                }
                state.log_losses_if_due()?;
                if let Some(exporter) = &state.exporter
                    && updates % state.args.publish_every_updates == 0
                {
                    exporter.offer(state.args.td3.policy_snapshot())?;
                }
                let every = state.args.checkpoint_every_updates;
                if every > 0 && updates % every == 0 {
                    state.checkpoint().await?;
                }
                myself.cast(LearnerMsg::Step)?;
            }
            LearnerMsg::Checkpoint(reply) => {
                let result = state.checkpoint().await.map_err(|e| e.to_string());
                let _ = reply.send(result);
            }
            LearnerMsg::Pause(reply) => {
                // A kept checkpoint due at the run's last episodes is taken before the end,
                // whether or not another update came after them.
                state.keep_checkpoint_if_due().await?;
                state.paused = true;
                let _ = reply.send(state.args.td3.updates());
            }
        }
        Ok(())
    }
}
