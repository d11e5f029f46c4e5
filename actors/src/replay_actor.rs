//! The replay actor: ingests every episode that arrives on the run's episodes key into the
//! replay buffer (HER relabels at sampling time), keeps the run's episode counters and CSV,
//! hands each grasp outcome to the classifier, serves batches to the learner under the
//! samples-per-insert rate limiter, and pauses the rollout actors when the learner falls
//! behind (Acme's "adder" write path apart from the sampling read path).

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use garla_envs::GoalRule;
use garla_protocol::{
    AckOutcome, Control, ControlCommand, DropCounter, EpisodeAck, EpisodeAcks, EpisodeReport,
    Expectation, GraspOutcome, MAX_ACKS_PER_MESSAGE, Message, MessageKind, Role,
};
use garla_replay::{Batch, ReplayBuffer, SampleToInsertRatio};
use garla_types::GoalReward;
use ractor::{Actor, ActorProcessingErr, ActorRef, RpcReplyPort};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::classifier::ClassifierMsg;
use crate::connected::{ConnectedActors, HelloOutcome};
use crate::delivery::{RECEIPTS_EVERY, StoredEpisodes};
use crate::feeds::PAUSE_RENEW_EVERY;
use crate::logs::{EpisodeLog, EpisodeRow};
use crate::run_folder::RunCounters;
use crate::{Metrics, Transport};

/// Under the deterministic schedule, how far past the next episode to store an arriving one
/// may be and still be held (a slot further on cannot come from this run's tickets).
const MAX_SLOTS_AHEAD: u64 = 4096;

/// A new actor process is told the pause state at most this often (a flood of hellos from
/// made-up senders must not make the learner publish once per sender).
const JOINER_REPUBLISH_EVERY: Duration = Duration::from_secs(1);

/// Everything the replay actor is built from.
pub struct ReplayArgs {
    /// The buffer (empty, or restored from a checkpoint).
    pub buffer: ReplayBuffer,
    /// The samples-per-insert limiter (fresh or restored).
    pub limiter: SampleToInsertRatio,
    /// The task's pure reward, for HER relabeling.
    pub reward: GoalRule,
    /// The learner's batch size.
    pub batch_size: usize,
    /// The process's zenoh session.
    pub transport: Arc<Transport>,
    /// Dimensions and run id every incoming message must match.
    pub expect: Expectation,
    /// Drops, counted and logged once per sender and reason.
    pub drops: Arc<DropCounter>,
    /// The whole run's metrics.
    pub metrics: Metrics,
    /// Where grasp outcomes go.
    pub classifier: ActorRef<ClassifierMsg>,
    /// `episodes.csv`.
    pub log: EpisodeLog,
    /// The counters so far (zero, or from the checkpoint).
    pub counters: RunCounters,
    /// End the run after this many episodes (0: never).
    pub episodes_target: u64,
    /// Set to true when the target is reached.
    pub done: watch::Sender<bool>,
    /// When the run (this process) started.
    pub started: Instant,
    /// Under the deterministic schedule, episodes are held as they arrive and stored in slot
    /// order when the learner asks ([`ReplayMsg::Advance`]); the rollout actors are never
    /// paused (the schedule's lag bounds them).
    pub deterministic: bool,
}

/// An episode the deterministic schedule stored, for the learner to hand to the classifier
/// once it has made the episode's updates.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Advanced {
    /// Its grasp outcome.
    pub outcome: GraspOutcome,
    /// Its number in the run (1-based: the episodes stored so far).
    pub episode: u64,
}

/// One consistent cut of a run's data, for a checkpoint: the replay buffer, the counters and
/// the classifier (with its grasp dataset) as of the same episode.
#[derive(Debug, Clone)]
pub struct DataCut {
    /// The replay buffer's snapshot.
    pub replay: Vec<u8>,
    /// The run's counters at the cut.
    pub counters: RunCounters,
    /// The classifier's snapshot (weights and dataset).
    pub classifier: Vec<u8>,
    /// The classifier's version at the cut.
    pub classifier_version: u64,
}

/// Longest wait for the classifier's part of a cut (it may be in a training); under the
/// learner's own 120 s wait for the whole cut, so a slow classifier is named as such.
const CLASSIFIER_SNAPSHOT_TIMEOUT: Duration = Duration::from_secs(100);

/// The replay actor's messages.
#[derive(Debug)]
pub enum ReplayMsg {
    /// An episode from a rollout actor (already decoded and validated).
    Ingest {
        /// The report.
        report: Box<EpisodeReport>,
        /// The sending process.
        sender: String,
        /// The envelope's sequence number (the same on every resend).
        sequence: u64,
        /// Answered once the episode is handled: the forwarder waits for it, so episodes
        /// wait in the subscription's bounded queue, not in this actor's unbounded mailbox.
        handled: RpcReplyPort<()>,
    },
    /// A process's hello (heartbeat).
    Hello {
        /// The sending process.
        sender: String,
        /// Its rollout actors.
        actors: u32,
        /// Answered once the hello is handled (as for [`ReplayMsg::Ingest`]).
        handled: RpcReplyPort<()>,
    },
    /// The learner asks for a batch; `None` when the buffer is too small or the rate limiter
    /// says the learner is ahead.
    Sample(RpcReplyPort<Option<Batch>>),
    /// The buffer's snapshot, the counters and the classifier's snapshot of the same moment,
    /// for a checkpoint.
    Snapshot(RpcReplyPort<Result<DataCut, String>>),
    /// Timer: republish the pause state (a Pause, so it does not lapse
    /// ([`crate::feeds::PAUSE_LEASE`]); a Resume, so an actor that missed one on a dropped
    /// link is released within a tick), and recount the connected actors, so that actors
    /// that went silent stop counting even when no process says hello any more.
    Tick,
    /// Timer: publish the receipts gathered since the last batch.
    SendReceipts,
    /// Stop taking episodes (before the final checkpoint, so the checkpoint, the counters and
    /// `episodes.csv` agree).
    Close(RpcReplyPort<()>),
    /// Under the deterministic schedule: store the next episode in slot order if it has
    /// arrived (`None` if not yet); an error if it was refused, since the run cannot go on
    /// without it.
    Advance(RpcReplyPort<Result<Option<Advanced>, String>>),
}

/// The replay actor.
#[derive(Debug, Default, Clone, Copy)]
pub struct ReplayActor;

/// The replay actor's state.
pub struct ReplayState {
    args: ReplayArgs,
    paused: bool,
    connected: ConnectedActors,
    /// When a new process was last told the pause state.
    joiner_told: Option<Instant>,
    /// (sender, reason) pairs whose drop was logged; later ones are only counted.
    logged_drops: std::collections::HashSet<(String, &'static str)>,
    forwarders: Vec<JoinHandle<()>>,
    policy_version: u64,
    closed: bool,
    /// What was stored, so that a resent copy is not stored twice.
    stored: StoredEpisodes,
    /// Receipts not yet published.
    receipts: Vec<EpisodeAck>,
    /// Under the deterministic schedule: episodes that arrived before their turn, by slot.
    pending: BTreeMap<u64, (EpisodeReport, String)>,
}

impl ReplayState {
    /// Under the deterministic schedule, the slot stored next: slots are stored in order
    /// from 0, one per stored episode.
    fn next_slot(&self) -> u64 {
        self.args.counters.episodes
    }

    /// Counts a dropped episode; whether it is the first drop of `reason` from `sender`, to be
    /// logged (at most 1,024 pairs are remembered, so forged sender names cannot grow it).
    fn count_drop(&mut self, sender: &str, reason: &'static str) -> bool {
        self.args.metrics.record_drop(reason);
        // Past 1,024 pairs nothing more is logged (only counted): forged sender names must
        // not flood the log either.
        self.logged_drops.len() < 1024 && self.logged_drops.insert((sender.to_string(), reason))
    }

    /// Handles one copy of `sender`'s episode `sequence` and queues its receipt.
    fn receive(
        &mut self,
        report: EpisodeReport,
        sender: String,
        sequence: u64,
    ) -> Result<(), ActorProcessingErr> {
        let outcome = if self.closed {
            tracing::debug!(%sender, "an episode arrived after the run closed; not stored");
            AckOutcome::Closed
        } else if self.stored.seen(&sender, sequence) {
            // CRUCIAL: acknowledged again (the first receipt was lost) but not stored again.
            self.args.metrics.record_drop("duplicate");
            AckOutcome::Duplicate
        } else if self.args.deterministic {
            self.hold(report, &sender, sequence)
        } else {
            self.stored.record(&sender, sequence);
            self.ingest(report, sender.clone(), true)?
        };
        self.receipts.push(EpisodeAck {
            sender,
            sequence,
            outcome,
        });
        Ok(())
    }

    /// Under the deterministic schedule: keeps an episode until its slot's turn.
    fn hold(&mut self, report: EpisodeReport, sender: &str, sequence: u64) -> AckOutcome {
        let Some(slot) = report.schedule_slot else {
            if self.count_drop(sender, "schedule") {
                tracing::warn!(%sender, "episode without a schedule slot in a run of the deterministic schedule; dropped: every process of a run must use the same run.schedule");
            }
            return AckOutcome::Refused;
        };
        let next = self.next_slot();
        if slot < next || self.pending.contains_key(&slot) {
            self.args.metrics.record_drop("duplicate");
            return AckOutcome::Duplicate;
        }
        if slot > next + MAX_SLOTS_AHEAD {
            if self.count_drop(sender, "schedule") {
                tracing::warn!(%sender, slot, next, "episode of a schedule slot no ticket of this run reached yet; dropped");
            }
            return AckOutcome::Refused;
        }
        self.stored.record(sender, sequence);
        self.pending.insert(slot, (report, sender.to_string()));
        AckOutcome::Stored
    }

    /// Under the deterministic schedule: stores the next slot's episode if it is here.
    fn advance(&mut self) -> Result<Option<Advanced>, String> {
        if self.closed {
            return Ok(None);
        }
        let slot = self.next_slot();
        let Some((report, sender)) = self.pending.remove(&slot) else {
            return Ok(None);
        };
        let outcome = report.grasp.clone();
        match self.ingest(report, sender, false) {
            Ok(AckOutcome::Stored) => Ok(Some(Advanced {
                outcome,
                episode: self.args.counters.episodes,
            })),
            Ok(refused) => Err(format!(
                "episode {slot} of the deterministic schedule was not stored ({refused:?}; the \
                 log says why): the run cannot go on without it"
            )),
            Err(e) => Err(e.to_string()),
        }
    }

    /// Publishes the queued receipts (in batches of at most [`MAX_ACKS_PER_MESSAGE`]).
    async fn send_receipts(&mut self) {
        while !self.receipts.is_empty() {
            let n = self.receipts.len().min(MAX_ACKS_PER_MESSAGE);
            let acks: Vec<EpisodeAck> = self.receipts.drain(..n).collect();
            let message = Message::EpisodeAcks(EpisodeAcks { acks });
            if let Err(e) = self.args.transport.publish(&message).await {
                // The senders resend, and the copies are acknowledged again.
                tracing::warn!(error = %e, "could not publish episode receipts");
            }
        }
    }

    /// Stores an episode: the buffer, the limiter, the counters, `episodes.csv`, and (with
    /// `to_classifier`) its grasp outcome cast to the classifier.
    fn ingest(
        &mut self,
        report: EpisodeReport,
        sender: String,
        to_classifier: bool,
    ) -> Result<AckOutcome, ActorProcessingErr> {
        let steps = report.episode.len() as u64;
        if let Err(problem) = check_rewards(&report.episode, &self.args.reward) {
            if self.count_drop(&sender, "reward") {
                tracing::warn!(%sender, %problem, "episode whose rewards are not the task's; dropped (further ones from this sender are only counted)");
            }
            return Ok(AckOutcome::Refused);
        }
        if let Err(e) = self.args.buffer.insert_episode(&report.episode) {
            if self.count_drop(&sender, "dimension") {
                tracing::warn!(%sender, error = %e, "episode refused by the replay buffer; dropped (further ones from this sender are only counted)");
            }
            return Ok(AckOutcome::Refused);
        }
        if self.connected.delivered(&sender, Instant::now()) {
            self.count_connected();
        }
        let a = &mut self.args;
        a.limiter.record_insert(steps);
        let success = report.episode.succeeded();
        let c = &mut a.counters;
        c.episodes += 1;
        c.successes += u64::from(success);
        c.env_steps += steps;
        c.replay_transitions = a.buffer.len() as u64;
        self.policy_version = a.metrics.policy_version.get().max(0) as u64;
        a.metrics
            .record_episode(success, steps, report.policy_version);
        a.metrics.replay_transitions.set(a.buffer.len() as i64);
        a.log.append(&EpisodeRow {
            episode: c.episodes,
            sender,
            grasp_id: report.grasp.grasp_id,
            success,
            steps,
            policy_version: report.policy_version,
            classifier_version: report.classifier_version,
            staleness: self.policy_version.saturating_sub(report.policy_version),
            wall_seconds: c.wall_seconds + a.started.elapsed().as_secs_f64(),
        })?;
        if to_classifier {
            a.classifier.cast(ClassifierMsg::Outcome {
                outcome: report.grasp,
                episode: c.episodes,
            })?;
        }
        if a.episodes_target > 0 && c.episodes >= a.episodes_target {
            // The run has its episodes: later ones (from actors still finishing theirs) are
            // not stored, so a run of E episodes holds exactly E.
            a.done.send_replace(true);
            self.closed = true;
        }
        Ok(AckOutcome::Stored)
    }

    /// The replay's and the classifier's snapshots of one moment.
    async fn cut(&mut self) -> Result<DataCut, String> {
        let mut replay = Vec::new();
        self.args
            .buffer
            .write_snapshot(&mut replay)
            .map_err(|e| e.to_string())?;
        let counters = self.counters();
        // CRUCIAL: asked from inside this handler, so no episode is ingested in between, and
        // the classifier handles the outcomes the replay cast it in order: its snapshot holds
        // exactly the outcomes of the episodes in this buffer (asking it separately, as the
        // learner did, let episodes arrive between the two snapshots).
        let answer = self
            .args
            .classifier
            .call(ClassifierMsg::Snapshot, Some(CLASSIFIER_SNAPSHOT_TIMEOUT))
            .await
            .map_err(|e| format!("classifier: {e}"))?;
        let (classifier, classifier_version) = match answer {
            ractor::rpc::CallResult::Success(part) => part,
            ractor::rpc::CallResult::Timeout => Err(format!(
                "the classifier did not answer within {CLASSIFIER_SNAPSHOT_TIMEOUT:?}"
            )),
            ractor::rpc::CallResult::SenderError => {
                Err("the classifier stopped before answering".into())
            }
        }?;
        Ok(DataCut {
            replay,
            counters,
            classifier,
            classifier_version,
        })
    }

    /// The limiter refuses even one more transition: the learner is behind. (Actors already
    /// in an episode still finish it, so the ratio overshoots by at most one episode per
    /// actor; the learner then samples it back down.) Never under the deterministic
    /// schedule, whose lag bounds the actors instead.
    fn learner_behind(&self) -> bool {
        !self.args.deterministic && !self.args.limiter.can_insert(1)
    }

    async fn set_paused(&mut self, paused: bool) {
        self.paused = paused;
        self.args.metrics.pause_ordered.set(i64::from(paused));
        let command = if paused {
            ControlCommand::Pause
        } else {
            ControlCommand::Resume
        };
        if let Err(e) = self
            .args
            .transport
            .publish(&Message::Control(Control { command }))
            .await
        {
            tracing::warn!(error = %e, "could not publish {command:?}");
        }
    }

    fn counters(&self) -> RunCounters {
        let mut c = self.args.counters.clone();
        c.replay_transitions = self.args.buffer.len() as u64;
        c.limiter = self.args.limiter.counters();
        c.recent_successes = self.args.metrics.recent_outcomes();
        c.stored_episodes = self.stored.remembered();
        c
    }

    /// Sets `garla_connected_actors` from the book of hellos ([`ConnectedActors`]).
    fn count_connected(&mut self) {
        let n = self.connected.count(Instant::now());
        self.args.metrics.connected_actors.set(n);
    }
}

/// The replay does not trust a sender's rewards: each transition's reward must be the task's
/// own `compute_reward(next_achieved_goal, desired_goal)` (bit for bit: the actors compute it
/// with the same function), and a transition ends the episode as terminated exactly when
/// that reward is a success.
fn check_rewards(episode: &garla_types::Episode, rule: &GoalRule) -> Result<(), String> {
    for (i, t) in episode.transitions.iter().enumerate() {
        let reward = rule.compute_reward(&t.next_achieved_goal, &t.desired_goal);
        if reward.to_bits() != t.reward.to_bits() {
            return Err(format!(
                "transition {i} reports reward {} where its goals give {reward}",
                t.reward
            ));
        }
        if t.terminated != (reward > 0.5) {
            return Err(format!(
                "transition {i} is {}terminated but its goals say the task is {}met",
                if t.terminated { "" } else { "not " },
                if reward > 0.5 { "" } else { "not " }
            ));
        }
    }
    Ok(())
}

async fn forward_episodes(
    transport: &Arc<Transport>,
    expect: Expectation,
    drops: Arc<DropCounter>,
    metrics: Metrics,
    myself: ActorRef<ReplayMsg>,
) -> Result<Vec<JoinHandle<()>>, ActorProcessingErr> {
    let episodes = transport
        .subscribe(
            MessageKind::EpisodeReport,
            expect.clone(),
            Arc::clone(&drops),
            Some(metrics.clone()),
        )
        .await?;
    let hellos = transport
        .subscribe(MessageKind::Hello, expect, drops, Some(metrics))
        .await?;
    let me = myself.clone();
    let episodes = tokio::spawn(async move {
        while let Ok(decoded) = episodes.recv().await {
            if let Message::EpisodeReport(report) = decoded.message {
                let report = Box::new(report);
                let (sender, sequence) = (decoded.header.sender, decoded.header.sequence);
                let msg = |handled| ReplayMsg::Ingest {
                    report,
                    sender,
                    sequence,
                    handled,
                };
                // One at a time: the rest wait in the bounded queue.
                if me.call(msg, None).await.is_err() {
                    break;
                }
            }
        }
    });
    let hellos = tokio::spawn(async move {
        while let Ok(decoded) = hellos.recv().await {
            if let Message::Hello(hello) = decoded.message
                && hello.role == Role::Rollout
            {
                let (sender, actors) = (decoded.header.sender, hello.actors);
                let msg = |handled| ReplayMsg::Hello {
                    sender,
                    actors,
                    handled,
                };
                if myself.call(msg, None).await.is_err() {
                    break;
                }
            }
        }
    });
    Ok(vec![episodes, hellos])
}

impl Actor for ReplayActor {
    type Msg = ReplayMsg;
    type State = ReplayState;
    type Arguments = ReplayArgs;

    async fn pre_start(
        &self,
        myself: ActorRef<Self::Msg>,
        args: ReplayArgs,
    ) -> Result<Self::State, ActorProcessingErr> {
        let forwarders = forward_episodes(
            &args.transport,
            args.expect.clone(),
            Arc::clone(&args.drops),
            args.metrics.clone(),
            myself,
        )
        .await?;
        args.metrics
            .replay_transitions
            .set(args.buffer.len() as i64);
        // What the checkpoint's replay had stored (empty on a fresh run).
        let stored = StoredEpisodes::restore(&args.counters.stored_episodes);
        Ok(ReplayState {
            args,
            paused: false,
            connected: ConnectedActors::default(),
            joiner_told: None,
            logged_drops: Default::default(),
            forwarders,
            policy_version: 0,
            closed: false,
            stored,
            receipts: Vec::new(),
            pending: BTreeMap::new(),
        })
    }

    async fn post_start(
        &self,
        myself: ActorRef<Self::Msg>,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        // Actors still paused by a learner that died are released by the one that resumes.
        let behind = state.learner_behind();
        state.set_paused(behind).await;
        myself.send_interval(PAUSE_RENEW_EVERY, || ReplayMsg::Tick);
        myself.send_interval(RECEIPTS_EVERY, || ReplayMsg::SendReceipts);
        Ok(())
    }

    async fn post_stop(
        &self,
        _myself: ActorRef<Self::Msg>,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        for task in &state.forwarders {
            task.abort();
        }
        Ok(())
    }

    async fn handle(
        &self,
        _myself: ActorRef<Self::Msg>,
        message: Self::Msg,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        match message {
            ReplayMsg::Ingest {
                report,
                sender,
                sequence,
                handled,
            } => {
                let was_closed = state.closed;
                crate::role_span!("store_episode")
                    .in_scope(|| state.receive(*report, sender, sequence))?;
                // Republished while the learner stays behind, so late joiners hear it too.
                if !was_closed && state.learner_behind() {
                    state.set_paused(true).await;
                }
                // The forwarder may be gone (the run stopping): nothing then waits for this.
                let _ = handled.send(());
            }
            ReplayMsg::SendReceipts => state.send_receipts().await,
            ReplayMsg::Hello {
                sender,
                actors,
                handled,
            } => {
                let now = Instant::now();
                let outcome = state.connected.hello(sender, actors, now);
                let told_lately = state
                    .joiner_told
                    .is_some_and(|t| now.duration_since(t) < JOINER_REPUBLISH_EVERY);
                if outcome == HelloOutcome::New && !told_lately {
                    // A process that joins (or reconnects to a resumed learner) may hold a
                    // pause from before: tell it the current state (once a second at most;
                    // a Pause is renewed on every tick anyway, and one lapses on its own).
                    state.joiner_told = Some(now);
                    let behind = state.learner_behind();
                    state.set_paused(behind).await;
                }
                state.count_connected();
                let _ = handled.send(());
            }
            ReplayMsg::Sample(reply) => {
                let a = &mut state.args;
                let n = a.batch_size as u64;
                let batch = if a.buffer.len() >= a.batch_size && a.limiter.can_sample(n) {
                    let _span = crate::role_span!("sample_batch");
                    let batch = a.buffer.sample(a.batch_size, &a.reward)?;
                    a.limiter.record_sample(n);
                    Some(batch)
                } else {
                    None
                };
                let _ = reply.send(batch);
                if state.paused && !state.learner_behind() {
                    state.set_paused(false).await;
                }
            }
            ReplayMsg::Snapshot(reply) => {
                let _ = reply.send(state.cut().await);
            }
            ReplayMsg::Tick => {
                if !state.closed {
                    // CRUCIAL: the state, whichever it is, until the run closes: a Resume
                    // lost on a dropped link must not hold actors until the lease lapses.
                    state.set_paused(state.paused).await;
                }
                state.count_connected();
            }
            ReplayMsg::Advance(reply) => {
                let _ = reply.send(state.advance());
            }
            ReplayMsg::Close(reply) => {
                // Episodes still arriving are acknowledged as `closed`, so their senders
                // stop resending them; none is stored.
                state.closed = true;
                state.send_receipts().await;
                let _ = reply.send(());
            }
        }
        Ok(())
    }
}
