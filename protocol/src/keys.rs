//! Key expressions of a run: everything lives under `garla/<run>/`.

use crate::message::MessageKind;

/// Longest accepted run id.
pub const MAX_RUN_ID_LEN: usize = 64;

/// Why a run id cannot be used in key expressions.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RunIdError {
    /// The run id is empty.
    #[error("run id is empty: give the run a name made of letters, digits, `_` and `-`")]
    Empty,
    /// The run id is too long.
    #[error("run id has {len} characters, at most {max} are allowed: choose a shorter name")]
    TooLong {
        /// Its length in characters.
        len: usize,
        /// [`MAX_RUN_ID_LEN`].
        max: usize,
    },
    /// The run id holds a character that is not a letter, digit, `_` or `-`.
    #[error(
        "run id `{run_id}` has {ch:?} at position {position}: only letters, digits, `_` and `-` are allowed (no `/`, `*`, `$`, which are special in key expressions)"
    )]
    BadChar {
        /// The run id (cut to [`MAX_RUN_ID_LEN`] characters).
        run_id: String,
        /// The offending character.
        ch: char,
        /// Its position, in characters.
        position: usize,
    },
}

/// The characters a sender id may hold, besides ASCII letters and digits. Host names, user
/// names and pids fit; a comma, quote, newline or control character (which could forge a row
/// of a run's CSVs or a log line) does not.
pub const SENDER_ID_CHARS: &str = "ASCII letters, digits and - _ . : @";

/// Longest sender id, in bytes.
pub const MAX_SENDER_ID_LEN: usize = 64;

/// Whether `sender` is a well-formed sender id: 1 to [`MAX_SENDER_ID_LEN`] characters among
/// [`SENDER_ID_CHARS`]. Receivers drop messages from any other id; [`crate::decode`] checks it.
pub fn is_valid_sender_id(sender: &str) -> bool {
    !sender.is_empty()
        && sender.len() <= MAX_SENDER_ID_LEN
        && sender
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.:@".contains(&b))
}

/// Checks that `run_id` is non-empty, at most [`MAX_RUN_ID_LEN`] long and only
/// `[A-Za-z0-9_-]`, so it is one literal chunk of a key expression.
pub fn validate_run_id(run_id: &str) -> Result<(), RunIdError> {
    if run_id.is_empty() {
        return Err(RunIdError::Empty);
    }
    let len = run_id.chars().count();
    if len > MAX_RUN_ID_LEN {
        return Err(RunIdError::TooLong {
            len,
            max: MAX_RUN_ID_LEN,
        });
    }
    let bad = run_id
        .chars()
        .enumerate()
        .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'));
    match bad {
        Some((position, ch)) => Err(RunIdError::BadChar {
            run_id: run_id.to_owned(),
            ch,
            position,
        }),
        None => Ok(()),
    }
}

/// The key expressions of one run.
///
/// Episode reports carry their grasp outcome, so the replay and the classifier both
/// subscribe to [`Keys::episodes`]; there is no separate grasp-outcome key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    run_id: String,
    episodes: String,
    policy_weights: String,
    classifier_weights: String,
    control: String,
    hello: String,
    acks: String,
    schedule: String,
    all: String,
}

impl Keys {
    /// The keys of run `run_id`, after [`validate_run_id`].
    pub fn new(run_id: &str) -> Result<Self, RunIdError> {
        validate_run_id(run_id)?;
        let key = |suffix: &str| format!("garla/{run_id}/{suffix}");
        Ok(Self {
            run_id: run_id.to_owned(),
            episodes: key("episodes"),
            policy_weights: key("weights/policy"),
            classifier_weights: key("weights/classifier"),
            control: key("control"),
            hello: key("hello"),
            acks: key("acks"),
            schedule: key("schedule"),
            all: key("**"),
        })
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// `garla/<run>/episodes`: [`crate::EpisodeReport`]s from rollout actors.
    pub fn episodes(&self) -> &str {
        &self.episodes
    }

    /// `garla/<run>/weights/policy`: [`crate::PolicyWeights`] from the learner.
    pub fn policy_weights(&self) -> &str {
        &self.policy_weights
    }

    /// `garla/<run>/weights/classifier`: [`crate::ClassifierWeights`] from the classifier.
    pub fn classifier_weights(&self) -> &str {
        &self.classifier_weights
    }

    /// `garla/<run>/control`: [`crate::Control`] commands such as stop.
    pub fn control(&self) -> &str {
        &self.control
    }

    /// `garla/<run>/hello`: [`crate::Hello`] announcements of joining processes.
    pub fn hello(&self) -> &str {
        &self.hello
    }

    /// `garla/<run>/acks`: [`crate::EpisodeAcks`] from the replay.
    pub fn acks(&self) -> &str {
        &self.acks
    }

    /// `garla/<run>/schedule`: queried by actor processes for [`crate::ScheduleTicket`]s
    /// (deterministic schedule), answered by the learner.
    pub fn schedule(&self) -> &str {
        &self.schedule
    }

    /// `garla/<run>/**`: every key of the run (for a test or a monitor subscribing to all).
    pub fn all(&self) -> &str {
        &self.all
    }

    /// The key on which messages of `kind` are published.
    pub fn for_kind(&self, kind: MessageKind) -> &str {
        match kind {
            MessageKind::EpisodeReport => self.episodes(),
            MessageKind::PolicyWeights => self.policy_weights(),
            MessageKind::ClassifierWeights => self.classifier_weights(),
            MessageKind::Control => self.control(),
            MessageKind::Hello => self.hello(),
            MessageKind::EpisodeAcks => self.acks(),
            MessageKind::ScheduleTicket => self.schedule(),
        }
    }

    /// The kind published on `key`, if `key` is one of this run's keys (for checking a
    /// received sample with [`crate::decode_kind`]).
    pub fn kind_of(&self, key: &str) -> Option<MessageKind> {
        MessageKind::ALL
            .into_iter()
            .find(|&k| self.for_kind(k) == key)
    }
}

#[cfg(test)]
mod sender_id_tests {
    use super::*;

    #[test]
    fn sender_ids_are_bounded_and_plain() {
        for good in ["train-18614", "actor@lab-3.cs:2", "a"] {
            assert!(is_valid_sender_id(good), "{good}");
        }
        let long = "a".repeat(MAX_SENDER_ID_LEN + 1);
        for bad in ["", "a,b", "a\nb", "x\"y", "é", long.as_str()] {
            assert!(!is_valid_sender_id(bad), "{bad:?}");
        }
    }
}
