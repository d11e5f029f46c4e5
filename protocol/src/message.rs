//! The messages of the distributed runtime, each a named struct.

use garla_support::hash::Fnv1a;
use garla_types::Episode;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Everything one role sends another. The envelope's kind tag ([`MessageKind`]) names the
/// variant, so a receiver can route or reject a payload before decoding its body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// A finished episode and the grasp it started from (rollout actor → replay, classifier).
    EpisodeReport(EpisodeReport),
    /// New actor and critic weights (learner → rollout actors, which act with the actor, and
    /// the classifier, which needs both for the flipping-mass reweighting).
    PolicyWeights(PolicyWeights),
    /// New task-oriented grasp classifier weights (classifier → rollout actors).
    ClassifierWeights(ClassifierWeights),
    /// A run-wide command such as stop.
    Control(Control),
    /// A process announcing itself, for example an actor process joining a running experiment.
    Hello(Hello),
    /// The replay's receipts for episodes (replay → rollout actors), so that an actor resends
    /// what a dropped link lost and forgets what arrived.
    EpisodeAcks(EpisodeAcks),
    /// Under the deterministic schedule, the learner's answer to an actor process asking for
    /// an episode to play: the episode's index and the weights it must be played with.
    ScheduleTicket(ScheduleTicket),
}

impl Message {
    /// The kind tag the envelope carries for this message.
    pub fn kind(&self) -> MessageKind {
        match self {
            Message::EpisodeReport(_) => MessageKind::EpisodeReport,
            Message::PolicyWeights(_) => MessageKind::PolicyWeights,
            Message::ClassifierWeights(_) => MessageKind::ClassifierWeights,
            Message::Control(_) => MessageKind::Control,
            Message::Hello(_) => MessageKind::Hello,
            Message::EpisodeAcks(_) => MessageKind::EpisodeAcks,
            Message::ScheduleTicket(_) => MessageKind::ScheduleTicket,
        }
    }
}

/// A finished episode with everything the replay and the classifier need from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeReport {
    /// The episode's transitions, first to last.
    pub episode: Episode,
    /// The grasp the episode started from and whether the task then succeeded.
    pub grasp: GraspOutcome,
    /// Version of the policy the actor ran (staleness = learner version − this).
    pub policy_version: u64,
    /// Version of the grasp classifier the actor's grasp selector used.
    pub classifier_version: u64,
    /// The actor's total environment steps so far, this episode included.
    pub env_steps: u64,
    /// [`RunFingerprint::digest`] of the config the actor played with: the replay refuses an
    /// episode of another task or candidate set.
    pub run_digest: u64,
    /// Under the deterministic schedule, the episode's index in the run (from 0), which
    /// fixes its seeds, the policy that played it and where the replay stores it; `None`
    /// under the asynchronous schedule.
    pub schedule_slot: Option<u64>,
}

/// What processes of one run must agree on beyond the run id and the sizes: the task and
/// the candidate set (grasp ids index it, and the classifier learns over it). Exchanged in
/// every [`Hello`]; its digest travels in every [`EpisodeReport`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunFingerprint {
    /// The task's name (`door`, `switch`).
    pub task: String,
    /// How many feasible grasp candidates the config yields.
    pub candidates: u32,
    /// A digest of the candidates' ids and poses, in order.
    pub candidates_digest: u64,
}

impl RunFingerprint {
    /// A 64-bit FNV-1a digest of the whole fingerprint (stable across builds and machines).
    pub fn digest(&self) -> u64 {
        let mut d = Fnv1a::new();
        d.write(self.task.as_bytes());
        d.write(&[0]);
        d.write(&self.candidates.to_le_bytes());
        d.write(&self.candidates_digest.to_le_bytes());
        d.finish()
    }

    /// What differs between `self` (this process's) and `theirs`, in words; `None` if they
    /// agree.
    pub fn difference(&self, theirs: &RunFingerprint) -> Option<String> {
        let mut parts = Vec::new();
        if self.task != theirs.task {
            parts.push(format!("task {} here, {} there", self.task, theirs.task));
        }
        if self.candidates != theirs.candidates {
            parts.push(format!(
                "{} grasp candidates here, {} there",
                self.candidates, theirs.candidates
            ));
        } else if self.candidates_digest != theirs.candidates_digest {
            parts.push(format!(
                "the same number of grasp candidates ({}) but other ones (digest {:016x} here, \
                 {:016x} there)",
                self.candidates, self.candidates_digest, theirs.candidates_digest
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }
}

/// One labelled grasp for the classifier's dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspOutcome {
    /// Index of the grasp among the task's candidates.
    pub grasp_id: u32,
    /// The post-grasp policy input `observation ++ desired_goal` (length obs_dim + goal_dim).
    pub s_g: Vec<f32>,
    /// Whether the episode started from this grasp succeeded.
    pub label: bool,
}

/// Serialized actor and twin critics (a `garla_learner::Policy`), as the learner publishes them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyWeights {
    /// Monotonic version: the learner's update count or publication count.
    pub version: u64,
    /// Which start of the learner made them: 0 for a fresh run, one more per resume. Versions
    /// are compared within one incarnation; a later incarnation's weights replace an earlier
    /// one's whatever their versions (a resumed learner goes back to its checkpoint's).
    pub incarnation: u64,
    /// The network's parameters in the learner's own record format.
    #[serde(with = "crate::bytes")]
    pub bytes: Vec<u8>,
}

/// Serialized task-oriented grasp classifier, as the classifier role publishes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassifierWeights {
    /// Monotonic version: the number of trainings so far.
    pub version: u64,
    /// Which start of the learner process made them (see [`PolicyWeights::incarnation`]).
    pub incarnation: u64,
    /// The classifier's parameters in its own record format.
    #[serde(with = "crate::bytes")]
    pub bytes: Vec<u8>,
}

/// A run-wide command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Control {
    /// What every process should do.
    pub command: ControlCommand,
}

/// The commands of [`Control`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ControlCommand {
    /// Finish cleanly: actors stop after their current episode, the learner checkpoints and
    /// every process exits.
    Stop,
    /// The learner writes a checkpoint now, without stopping.
    Checkpoint,
    /// The learner has fallen behind the configured samples-per-insert ratio: rollout actors
    /// finish their current episode and wait before starting another.
    Pause,
    /// The learner has caught up: rollout actors may start episodes again.
    Resume,
}

/// A process announcing itself to the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// What the process does.
    pub role: Role,
    /// How many rollout actors the process runs (0 for other roles).
    pub actors: u32,
    /// The process's task and candidate set.
    pub fingerprint: RunFingerprint,
    /// The learner's incarnation (its run's resumes so far; 0 from other roles). An actor
    /// takes weights of a new incarnation only once the learner's hello announces it, so a
    /// captured broadcast republished with a raised incarnation cannot freeze its policy.
    pub incarnation: u64,
}

/// Receipts for episodes, batched: the replay publishes one every few hundred milliseconds
/// while episodes arrive. Every actor process hears every batch and keeps the ones of its own
/// sender id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeAcks {
    /// The receipts, in the order the replay handled the episodes (at most
    /// [`MAX_ACKS_PER_MESSAGE`]).
    pub acks: Vec<EpisodeAck>,
}

/// The learner's answer to an actor process's query on `garla/<run>/schedule` (deterministic
/// schedule): which episode to play and, once published, the policy and classifier of the
/// count that episode is played with. The query's parameters are `sender` (the asker's id),
/// `ticket` (the episode it holds and waits to play, if any) and `held` (the count whose
/// weights it holds: they are then left out).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduleTicket {
    /// The episode to play (its schedule slot); `None` once every episode of the run's target
    /// is handed out.
    pub ticket: Option<u64>,
    /// The count (episodes learned from) whose weights play it.
    pub count: u64,
    /// Those weights; `None` while they are not published yet (ask again) or when the asker
    /// holds them (`held` = `count`).
    pub weights: Option<ScheduledWeights>,
}

/// The weights of one count of the deterministic schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduledWeights {
    /// The policy (with its critics) after the learner learned from `count` episodes.
    pub policy: PolicyWeights,
    /// The classifier after it learned from them; `None` while it has never been trained.
    pub classifier: Option<ClassifierWeights>,
}

/// Most receipts in one [`EpisodeAcks`] (a receiver refuses a bigger batch).
pub const MAX_ACKS_PER_MESSAGE: usize = 4096;

/// The receipt for one episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpisodeAck {
    /// The sender id of the episode's envelope.
    pub sender: String,
    /// The sequence number of the episode's envelope (the same on every resend).
    pub sequence: u64,
    /// What the replay did with it.
    pub outcome: AckOutcome,
}

/// What the replay did with an episode. Every outcome ends the sender's resending: a resend
/// would meet the same answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum AckOutcome {
    /// Stored now, for the first time.
    Stored,
    /// Stored before (an earlier copy's receipt was lost); this copy was not stored again.
    Duplicate,
    /// Refused by the replay (its rewards are not the task's, or the buffer refused it).
    Refused,
    /// The run had closed (its episode target reached, or stopping): not stored.
    Closed,
}

impl AckOutcome {
    /// Every outcome.
    pub const ALL: [AckOutcome; 4] = [
        AckOutcome::Stored,
        AckOutcome::Duplicate,
        AckOutcome::Refused,
        AckOutcome::Closed,
    ];

    /// A stable lowercase name, usable as a metric label.
    pub fn as_str(self) -> &'static str {
        match self {
            AckOutcome::Stored => "stored",
            AckOutcome::Duplicate => "duplicate",
            AckOutcome::Refused => "refused",
            AckOutcome::Closed => "closed",
        }
    }
}

/// The roles of a garla process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Runs rollout actors.
    Rollout,
    /// Holds the replay buffer.
    Replay,
    /// Runs the TD3 learner.
    Learner,
    /// Trains the grasp classifier.
    Classifier,
}

/// The envelope's one-byte kind tag. The numeric values are part of the wire format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum MessageKind {
    /// [`Message::EpisodeReport`].
    EpisodeReport = 1,
    /// [`Message::PolicyWeights`].
    PolicyWeights = 2,
    // Tag 3 is retired (critic weights travel inside [`Message::PolicyWeights`]).
    /// [`Message::ClassifierWeights`].
    ClassifierWeights = 4,
    /// [`Message::Control`].
    Control = 5,
    /// [`Message::Hello`].
    Hello = 6,
    /// [`Message::EpisodeAcks`].
    EpisodeAcks = 7,
    /// [`Message::ScheduleTicket`].
    ScheduleTicket = 8,
}

impl MessageKind {
    /// Every kind, in tag order.
    pub const ALL: [MessageKind; 7] = [
        MessageKind::EpisodeReport,
        MessageKind::PolicyWeights,
        MessageKind::ClassifierWeights,
        MessageKind::Control,
        MessageKind::Hello,
        MessageKind::EpisodeAcks,
        MessageKind::ScheduleTicket,
    ];

    /// The wire tag.
    pub fn tag(self) -> u8 {
        self as u8
    }

    /// The kind with wire tag `tag`, if any.
    pub fn from_tag(tag: u8) -> Option<MessageKind> {
        Self::ALL.into_iter().find(|k| k.tag() == tag)
    }

    /// A stable lowercase name, usable as a metric label.
    pub fn as_str(self) -> &'static str {
        match self {
            MessageKind::EpisodeReport => "episode_report",
            MessageKind::PolicyWeights => "policy_weights",
            MessageKind::ClassifierWeights => "classifier_weights",
            MessageKind::Control => "control",
            MessageKind::Hello => "hello",
            MessageKind::EpisodeAcks => "episode_acks",
            MessageKind::ScheduleTicket => "schedule_ticket",
        }
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kind_tags_round_trip_and_reject_unknown() {
        for kind in MessageKind::ALL {
            assert_eq!(MessageKind::from_tag(kind.tag()), Some(kind));
        }
        assert_eq!(MessageKind::from_tag(0), None);
        assert_eq!(MessageKind::from_tag(9), None);
    }
}
