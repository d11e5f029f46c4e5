//! Why a message was dropped, and the per-reason accounting of drops.

use crate::message::MessageKind;
use std::collections::{BTreeMap, HashMap};
use std::sync::{Mutex, MutexGuard};

/// Longest sender id or run id kept in logs and in the sender map; longer ones are cut.
const MAX_ID_CHARS: usize = 64;

/// Sender key used when a message was dropped before its header could be read.
const UNKNOWN_SENDER: &str = "<unknown>";

/// Default bound of [`DropCounter`]'s sender map.
pub const DEFAULT_MAX_SENDERS: usize = 1024;

/// Why a received message was not accepted. [`DropReason::as_str`] is the stable metric
/// label; the `Display` text says what was wrong and what to check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DropReason {
    /// The bytes are not a well-formed envelope or body (garbage, truncated, trailing bytes).
    #[error(
        "undecodable message: {detail} (the sender is not a garla process of this version, or the payload was cut)"
    )]
    Decode {
        /// What the decoder found wrong.
        detail: String,
    },
    /// The payload is larger than its kind allows ([`crate::Expectation::max_bytes`]; at
    /// most [`crate::MAX_MESSAGE_BYTES`]).
    #[error(
        "message of {bytes} bytes exceeds its kind's limit of {limit} bytes (control and hello messages take a few KiB, an episode what the run's step limit and dimensions allow, weights up to MAX_MESSAGE_BYTES: is the sender a garla process of this run's config?)"
    )]
    TooLarge {
        /// Size of the payload.
        bytes: usize,
        /// The limit.
        limit: usize,
    },
    /// The payload does not start with [`crate::MAGIC`].
    #[error(
        "magic bytes {found:02x?} are not garla's {expected:02x?} (something other than garla publishes on this key)"
    )]
    Magic {
        /// The first bytes of the payload.
        found: Vec<u8>,
        /// [`crate::MAGIC`].
        expected: Vec<u8>,
    },
    /// The envelope has another [`crate::SCHEMA_VERSION`].
    #[error(
        "schema version {found}, this process speaks {expected} (run the same garla version on every machine)"
    )]
    Schema {
        /// The sender's schema version.
        found: u16,
        /// This process's schema version.
        expected: u16,
    },
    /// The envelope belongs to another run.
    #[error(
        "run id `{found}`, this process serves `{expected}` (two runs share a zenoh network: give each its own run id)"
    )]
    RunId {
        /// The sender's run id (cut to 64 characters).
        found: String,
        /// This process's run id.
        expected: String,
    },
    /// The header's kind tag disagrees with the body, or the kind does not belong on this key.
    #[error(
        "message kind `{found}` where `{expected}` was expected (publish each kind on its own key from `Keys`)"
    )]
    Kind {
        /// The kind that was required (by the header tag or by the key).
        expected: MessageKind,
        /// The kind that arrived.
        found: MessageKind,
    },
    /// A vector has the wrong length for this run's environment.
    #[error(
        "{field} has {found} values, expected {expected} (the sender runs another task or config: start every role with the same config)"
    )]
    Dimension {
        /// Which vector, for example `transition 3: observation`.
        field: String,
        /// Its length.
        found: usize,
        /// The length this run expects.
        expected: usize,
    },
    /// A float is NaN or infinite.
    #[error("{field} is {value} (the sender's simulation or network diverged: check its logs)")]
    NonFinite {
        /// Which value, for example `transition 3: action[2]` or `transition 0: reward`.
        field: String,
        /// The offending value.
        value: f32,
    },
    /// A payload that must not be empty is.
    #[error("{field} is empty (the sender published before it had anything to send)")]
    Empty {
        /// Which payload, for example `episode` or `policy weights`.
        field: String,
    },
    /// An episode that no rollout actor of this run can have played: longer than the task's
    /// step limit, ended before it without success, a label that disagrees with its end, or
    /// transitions of another policy version than the report's.
    #[error(
        "episode refused: {detail} (the sender is not a rollout actor of this run's task and config)"
    )]
    EpisodeShape {
        /// What is wrong, for example `3 transitions, ended before the step limit of 200 without success`.
        detail: String,
    },
    /// The header's sender id is empty, too long or has characters outside
    /// [`crate::SENDER_ID_CHARS`].
    #[error(
        "sender id {found:?} refused: an id is 1 to 64 of the characters {allowed:?} (set --id, or the process name, to such a name)"
    )]
    Sender {
        /// The id (cut to 64 characters, escaped by `Debug`).
        found: String,
        /// [`crate::SENDER_ID_CHARS`], described.
        allowed: &'static str,
    },
    /// A finite float beyond ±[`crate::MAX_ABS_VALUE`]: no observation, goal, action or
    /// reward of the tasks comes near it, and one such value squared in a loss overflows.
    #[error(
        "{field} is {value:e}, beyond ±{limit:e} (the sender's simulation diverged, or it is not a rollout actor of this run)"
    )]
    OutOfRange {
        /// Which value.
        field: String,
        /// The offending value.
        value: f32,
        /// The bound.
        limit: f32,
    },
    /// A hello or an episode of another task or candidate set than this run's (a process
    /// started with another config file).
    #[error("refused: {detail} (start every process of a run with the same config file)")]
    Fingerprint {
        /// What differs.
        detail: String,
    },
    /// A batch of episode receipts no garla replay sends: too many in one message.
    #[error(
        "episode receipts refused: {detail} (the sender is not this run's replay, or speaks another garla version)"
    )]
    Acks {
        /// What is wrong.
        detail: String,
    },
}

impl DropReason {
    /// Every label [`DropReason::as_str`] can return, in a fixed order.
    pub const LABELS: [&'static str; 14] = [
        "decode",
        "too_large",
        "magic",
        "schema",
        "run_id",
        "kind",
        "dimension",
        "non_finite",
        "empty",
        "episode_shape",
        "sender",
        "fingerprint",
        "out_of_range",
        "acks",
    ];

    /// The stable lowercase label for `garla_messages_dropped_total{reason}`.
    pub fn as_str(&self) -> &'static str {
        Self::LABELS[self.index()]
    }

    fn index(&self) -> usize {
        match self {
            DropReason::Decode { .. } => 0,
            DropReason::TooLarge { .. } => 1,
            DropReason::Magic { .. } => 2,
            DropReason::Schema { .. } => 3,
            DropReason::RunId { .. } => 4,
            DropReason::Kind { .. } => 5,
            DropReason::Dimension { .. } => 6,
            DropReason::NonFinite { .. } => 7,
            DropReason::Empty { .. } => 8,
            DropReason::EpisodeShape { .. } => 9,
            DropReason::Sender { .. } => 10,
            DropReason::Fingerprint { .. } => 11,
            DropReason::OutOfRange { .. } => 12,
            DropReason::Acks { .. } => 13,
        }
    }
}

/// Cuts an untrusted id to [`MAX_ID_CHARS`] characters so it cannot flood logs or memory.
pub(crate) fn clip(id: &str) -> String {
    match id.char_indices().nth(MAX_ID_CHARS) {
        Some((end, _)) => format!("{}…", &id[..end]),
        None => id.to_owned(),
    }
}

/// Counts dropped messages per reason and warns once per (sender, reason).
///
/// The first drop of each reason from each sender is logged with `tracing::warn!`; later ones
/// are only counted. At most `max_senders` senders are remembered: once the map is full, new
/// senders share one overflow slot (warned once per reason), so garbage sender ids cannot
/// grow memory without limit. Shareable between threads (`&self` methods).
#[derive(Debug)]
pub struct DropCounter {
    inner: Mutex<Inner>,
    max_senders: usize,
}

#[derive(Debug, Default)]
struct Inner {
    counts: [u64; DropReason::LABELS.len()],
    /// Per sender, a bit per reason index already warned about.
    seen: HashMap<String, u16>,
    /// Reasons already warned about for senders that did not fit in `seen`.
    overflow_seen: u16,
}

impl Default for DropCounter {
    fn default() -> Self {
        Self::new()
    }
}

impl DropCounter {
    /// A counter remembering up to [`DEFAULT_MAX_SENDERS`] senders.
    pub fn new() -> Self {
        Self::with_max_senders(DEFAULT_MAX_SENDERS)
    }

    /// A counter remembering up to `max_senders` senders.
    pub fn with_max_senders(max_senders: usize) -> Self {
        Self {
            inner: Mutex::new(Inner::default()),
            max_senders,
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // Counting cannot leave the state inconsistent, so a poisoned lock is still usable.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Counts one drop; `sender` is `None` when the header could not be read. Returns whether
    /// this (sender, reason) pair is new, in which case a warning was logged.
    pub fn record(&self, sender: Option<&str>, reason: &DropReason) -> bool {
        let index = reason.index();
        let bit = 1u16 << index;
        let sender = clip(sender.unwrap_or(UNKNOWN_SENDER));
        let mut inner = self.lock();
        inner.counts[index] += 1;
        let overflow = !inner.seen.contains_key(&sender) && inner.seen.len() >= self.max_senders;
        let seen = if overflow {
            &mut inner.overflow_seen
        } else {
            inner.seen.entry(sender.clone()).or_insert(0)
        };
        let newly_seen = *seen & bit == 0;
        *seen |= bit;
        drop(inner);
        if newly_seen {
            let label = reason.as_str();
            if overflow {
                tracing::warn!(sender = %sender, reason = label, "dropped message: {reason} (sender map full: further new senders are not named)");
            } else {
                tracing::warn!(sender = %sender, reason = label, "dropped message: {reason} (further drops of this reason from this sender are only counted)");
            }
        }
        newly_seen
    }

    /// Counts a [`crate::Dropped`] from [`crate::decode`]; see [`DropCounter::record`].
    pub fn record_dropped(&self, dropped: &crate::Dropped) -> bool {
        self.record(dropped.sender.as_deref(), &dropped.reason)
    }

    /// Drops so far per reason label, every label present (0 if none).
    pub fn counts(&self) -> BTreeMap<&'static str, u64> {
        let inner = self.lock();
        DropReason::LABELS.into_iter().zip(inner.counts).collect()
    }

    /// Drops so far, all reasons together.
    pub fn total(&self) -> u64 {
        self.lock().counts.iter().sum()
    }

    /// How many distinct senders are remembered (at most the configured bound).
    pub fn senders(&self) -> usize {
        self.lock().seen.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_fit_the_seen_bitmask() {
        assert!(DropReason::LABELS.len() <= u16::BITS as usize);
    }

    #[test]
    fn clip_cuts_long_ids_on_a_char_boundary() {
        assert_eq!(clip("actor-1"), "actor-1");
        let long = "é".repeat(100);
        let cut = clip(&long);
        assert_eq!(cut.chars().count(), MAX_ID_CHARS + 1);
        assert!(cut.ends_with('…'));
    }
}
