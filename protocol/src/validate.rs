//! What a receiver accepts: the run it serves and its environment's dimensions.

use crate::codec::MAX_MESSAGE_BYTES;
use crate::drop::DropReason;
use crate::keys::{MAX_SENDER_ID_LEN, SENDER_ID_CHARS, is_valid_sender_id};
use crate::message::{
    EpisodeAcks, EpisodeReport, MAX_ACKS_PER_MESSAGE, Message, MessageKind, RunFingerprint,
};
use garla_types::{Transition, TransitionDims, TransitionFault};

/// The receiver's side of the contract: [`crate::decode`] drops anything that does not fit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Expectation {
    /// The run this process serves; messages of other runs are dropped.
    pub run_id: String,
    /// Length of an observation.
    pub obs_dim: usize,
    /// Length of a goal (achieved and desired).
    pub goal_dim: usize,
    /// Length of an action.
    pub action_dim: usize,
    /// The task's step limit: no episode of this run is longer, and one that ends sooner
    /// ends with success.
    pub max_episode_steps: usize,
    /// The run's task and candidate set; when set, a hello or an episode of another is
    /// dropped (`fingerprint`).
    pub fingerprint: Option<RunFingerprint>,
}

/// The envelope, the header and the fixed fields of any message, generously: what a control
/// message or a hello may take, and the slack over an episode's or a receipt batch's
/// transitions or receipts.
pub const SMALL_MESSAGE_BYTES: usize = 4 << 10;

/// The most one receipt takes encoded: the longest sender id and its length, a sequence
/// number and an outcome as varints.
const ACK_BYTES: usize = 1 + MAX_SENDER_ID_LEN + 9 + 5;

impl Expectation {
    /// The largest envelope of `kind` this run can send; a larger one is dropped
    /// (`too_large`) before its body is decoded. Control and hello messages
    /// [`SMALL_MESSAGE_BYTES`], receipts [`MAX_ACKS_PER_MESSAGE`] of them, an episode what the
    /// step limit and the dimensions allow; weights up to [`MAX_MESSAGE_BYTES`] (their shapes
    /// are checked when they load).
    pub fn max_bytes(&self, kind: MessageKind) -> usize {
        let limit = match kind {
            MessageKind::Control | MessageKind::Hello => SMALL_MESSAGE_BYTES,
            MessageKind::EpisodeAcks => SMALL_MESSAGE_BYTES + MAX_ACKS_PER_MESSAGE * ACK_BYTES,
            // The transitions, the grasp's s_g and the fixed fields.
            MessageKind::EpisodeReport => self
                .max_episode_steps
                .saturating_mul(self.max_transition_bytes())
                .saturating_add(4 * (self.obs_dim + self.goal_dim) + 9)
                .saturating_add(SMALL_MESSAGE_BYTES),
            MessageKind::PolicyWeights
            | MessageKind::ClassifierWeights
            | MessageKind::ScheduleTicket => MAX_MESSAGE_BYTES,
        };
        limit.min(MAX_MESSAGE_BYTES)
    }

    /// The most one transition of these dimensions takes encoded: its floats (4 bytes each
    /// in bincode), six vector lengths, the two flags and the policy version as varints.
    fn max_transition_bytes(&self) -> usize {
        let floats = 2 * self.obs_dim + 3 * self.goal_dim + self.action_dim + 1;
        (4 * floats).saturating_add(6 * 9 + 2 + 9)
    }

    /// The expectation of a process serving `run_id` with the given environment dimensions
    /// and step limit.
    pub fn new(
        run_id: impl Into<String>,
        obs_dim: usize,
        goal_dim: usize,
        action_dim: usize,
        max_episode_steps: usize,
    ) -> Self {
        Self {
            run_id: run_id.into(),
            obs_dim,
            goal_dim,
            action_dim,
            max_episode_steps,
            fingerprint: None,
        }
    }

    /// This expectation, also refusing hellos and episodes of another task or candidate set.
    pub fn with_fingerprint(mut self, fingerprint: RunFingerprint) -> Self {
        self.fingerprint = Some(fingerprint);
        self
    }

    /// Length of a grasp outcome's `s_g`, the policy input `observation ++ desired_goal`.
    pub fn policy_input_dim(&self) -> usize {
        self.obs_dim + self.goal_dim
    }
}

/// Checks a message's dimensions and that every float in it is finite. [`crate::decode`]
/// runs this on every message; senders may call it to catch their own bugs before sending.
pub fn validate(message: &Message, expect: &Expectation) -> Result<(), DropReason> {
    match message {
        Message::EpisodeReport(report) => validate_report(report, expect),
        Message::PolicyWeights(w) => non_empty("policy weights", &w.bytes),
        Message::ClassifierWeights(w) => non_empty("classifier weights", &w.bytes),
        Message::Hello(hello) => expect
            .fingerprint
            .as_ref()
            .and_then(|ours| ours.difference(&hello.fingerprint))
            .map_or(Ok(()), |detail| Err(DropReason::Fingerprint { detail })),
        Message::Control(_) => Ok(()),
        Message::EpisodeAcks(batch) => validate_acks(batch),
        Message::ScheduleTicket(t) => match &t.weights {
            None => Ok(()),
            Some(w) => {
                non_empty("scheduled policy weights", &w.policy.bytes)?;
                w.classifier.as_ref().map_or(Ok(()), |c| {
                    non_empty("scheduled classifier weights", &c.bytes)
                })
            }
        },
    }
}

fn validate_acks(batch: &EpisodeAcks) -> Result<(), DropReason> {
    non_empty("episode receipts", &batch.acks)?;
    if batch.acks.len() > MAX_ACKS_PER_MESSAGE {
        return Err(DropReason::Acks {
            detail: format!(
                "{} receipts in one message, more than {MAX_ACKS_PER_MESSAGE}",
                batch.acks.len()
            ),
        });
    }
    match batch.acks.iter().find(|a| !is_valid_sender_id(&a.sender)) {
        Some(bad) => Err(DropReason::Sender {
            found: crate::drop::clip(&bad.sender),
            allowed: SENDER_ID_CHARS,
        }),
        None => Ok(()),
    }
}

fn non_empty<T>(field: &str, values: &[T]) -> Result<(), DropReason> {
    if values.is_empty() {
        return Err(DropReason::Empty {
            field: field.to_owned(),
        });
    }
    Ok(())
}

fn validate_report(report: &EpisodeReport, expect: &Expectation) -> Result<(), DropReason> {
    non_empty("episode", &report.episode.transitions)?;
    for (i, t) in report.episode.transitions.iter().enumerate() {
        validate_transition(i, t, expect)?;
    }
    check_vector(
        || "grasp s_g".to_owned(),
        &report.grasp.s_g,
        expect.policy_input_dim(),
    )?;
    validate_shape(report, expect.max_episode_steps)
        .map_err(|detail| DropReason::EpisodeShape { detail })?;
    // Last: a well-formed episode of this run's sizes, but played with another config.
    if let Some(ours) = &expect.fingerprint
        && report.run_digest != ours.digest()
    {
        return Err(DropReason::Fingerprint {
            detail: format!(
                "an episode played with another task or candidate set (digest {:016x}; this \
                 run's {:016x}, {} with {} candidates): its sender's hello says what differs",
                report.run_digest,
                ours.digest(),
                ours.task,
                ours.candidates
            ),
        });
    }
    Ok(())
}

/// What a rollout actor's episode looks like: at most `limit` steps; every step before the
/// last neither terminated nor truncated; the last terminated (success) or, at exactly the
/// limit, truncated; the grasp's label is the episode's success; every transition of the
/// report's policy version. A sender that breaks this is not playing this run's task (a
/// stream of 1-step episodes would otherwise end a run early).
fn validate_shape(report: &EpisodeReport, limit: usize) -> Result<(), String> {
    let transitions = &report.episode.transitions;
    let len = transitions.len();
    if len > limit {
        return Err(format!(
            "{len} transitions, more than the task's step limit of {limit}"
        ));
    }
    if let Some(i) = transitions[..len - 1]
        .iter()
        .position(|t| t.terminated || t.truncated)
    {
        return Err(format!(
            "transition {i} of {len} ends the episode (terminated or truncated) before its last"
        ));
    }
    let last = &transitions[len - 1];
    match (last.terminated, last.truncated) {
        (true, true) => return Err("the last transition is both terminated and truncated".into()),
        (false, false) => {
            return Err(format!(
                "the last of {len} transitions is neither terminated nor truncated"
            ));
        }
        (false, true) if len != limit => {
            return Err(format!(
                "truncated after {len} transitions, but the task's step limit is {limit}"
            ));
        }
        _ => {}
    }
    if report.grasp.label != last.terminated {
        let word = |yes: bool, then: &'static str, otherwise| if yes { then } else { otherwise };
        return Err(format!(
            "the grasp's label says {} but the episode {}",
            word(report.grasp.label, "success", "failure"),
            word(last.terminated, "succeeded", "failed")
        ));
    }
    if let Some(i) = transitions
        .iter()
        .position(|t| t.policy_version != report.policy_version)
    {
        return Err(format!(
            "transition {i} has policy version {}, the report {}",
            transitions[i].policy_version, report.policy_version
        ));
    }
    Ok(())
}

fn validate_transition(i: usize, t: &Transition, expect: &Expectation) -> Result<(), DropReason> {
    let dims = TransitionDims {
        obs_dim: expect.obs_dim,
        goal_dim: expect.goal_dim,
        action_dim: expect.action_dim,
    };
    t.check(&dims).map_err(|fault| match fault {
        TransitionFault::WrongLength {
            field,
            expected,
            got,
        } => DropReason::Dimension {
            field: format!("transition {i}: {field}"),
            found: got,
            expected,
        },
        TransitionFault::NonFinite {
            field,
            index,
            value,
        } => DropReason::NonFinite {
            field: match index {
                Some(index) => format!("transition {i}: {field}[{index}]"),
                None => format!("transition {i}: {field}"),
            },
            value,
        },
    })?;
    let vectors: [(&str, &[f32]); 6] = [
        ("observation", &t.observation),
        ("achieved_goal", &t.achieved_goal),
        ("desired_goal", &t.desired_goal),
        ("action", &t.action),
        ("next_observation", &t.next_observation),
        ("next_achieved_goal", &t.next_achieved_goal),
    ];
    for (name, values) in vectors {
        check_range(|| format!("transition {i}: {name}"), values)?;
    }
    check_range(|| format!("transition {i}: reward"), &[t.reward])
}

/// The largest magnitude a float of an episode may have (see [`DropReason::OutOfRange`]).
pub const MAX_ABS_VALUE: f32 = 1e6;

/// Refuses a value of `values` beyond ±[`MAX_ABS_VALUE`].
fn check_range(field: impl Fn() -> String, values: &[f32]) -> Result<(), DropReason> {
    match values.iter().position(|v| v.abs() > MAX_ABS_VALUE) {
        Some(index) => Err(DropReason::OutOfRange {
            field: format!("{}[{index}]", field()),
            value: values[index],
            limit: MAX_ABS_VALUE,
        }),
        None => Ok(()),
    }
}

/// Length, then finiteness, then range; `field` is only built when something is wrong.
fn check_vector(
    field: impl Fn() -> String,
    values: &[f32],
    expected: usize,
) -> Result<(), DropReason> {
    if values.len() != expected {
        return Err(DropReason::Dimension {
            field: field(),
            found: values.len(),
            expected,
        });
    }
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(DropReason::NonFinite {
            field: format!("{}[{index}]", field()),
            value,
        });
    }
    check_range(field, values)
}
