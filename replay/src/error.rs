//! Errors of the replay buffer and its configuration.

use std::sync::Arc;

use thiserror::Error;

/// A [`std::io::Error`] behind an [`Arc`], so that [`ReplayError`] stays `Clone` and
/// `PartialEq`.
///
/// It displays as the I/O error it holds and forwards that error's source; [`Self::get`] gives
/// the [`std::io::Error`] itself. Two compare equal when their [`std::io::ErrorKind`]s and
/// messages are equal.
#[derive(Debug, Clone, Error)]
#[error(transparent)]
pub struct SharedIoError(Arc<std::io::Error>);

impl SharedIoError {
    /// The I/O error.
    pub fn get(&self) -> &std::io::Error {
        &self.0
    }
}

impl From<std::io::Error> for SharedIoError {
    fn from(e: std::io::Error) -> Self {
        Self(Arc::new(e))
    }
}

impl PartialEq for SharedIoError {
    fn eq(&self, other: &Self) -> bool {
        self.0.kind() == other.0.kind() && self.0.to_string() == other.0.to_string()
    }
}

/// What can go wrong when storing into or sampling from the replay buffer.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ReplayError {
    /// A sample was asked for before the buffer held enough transitions.
    #[error(
        "replay holds {held} transitions but a batch of {batch} was asked for: \
         insert more episodes first (or lower the batch size / raise `min_size_to_sample`)"
    )]
    NotEnoughTransitions {
        /// Transitions currently held.
        held: usize,
        /// Requested batch size.
        batch: usize,
    },
    /// A vector of an episode has a different length than the buffer was built for.
    #[error(
        "episode step {step}: field `{field}` has length {got}, the buffer stores {expected}: \
         build the buffer with the environment's dimensions"
    )]
    DimensionMismatch {
        /// Name of the offending field of [`garla_types::Transition`].
        field: &'static str,
        /// Index of the step in the episode.
        step: usize,
        /// Length the buffer expects.
        expected: usize,
        /// Length found.
        got: usize,
    },
    /// A value was NaN or infinite.
    #[error(
        "episode step {step}: field `{field}` holds a non-finite value (NaN or inf): \
         fix the environment or the policy that produced it"
    )]
    NonFinite {
        /// Name of the offending field.
        field: &'static str,
        /// Index of the step in the episode.
        step: usize,
    },
    /// `next_observation` of a step differs from `observation` of the next step.
    #[error(
        "episode step {step}: `next_observation`/`next_achieved_goal` differ from step {}'s \
         `observation`/`achieved_goal`: an episode must be one unbroken trajectory",
        step + 1
    )]
    Discontinuous {
        /// Index of the step whose successor does not continue it.
        step: usize,
    },
    /// A step other than the last one ends the episode, or the episode is empty.
    #[error(
        "episode of {len} steps is malformed at step {step}: only the last step may be \
         `terminated` or `truncated`, and an episode needs at least one step"
    )]
    MalformedEpisode {
        /// Number of steps in the episode.
        len: usize,
        /// The offending step.
        step: usize,
    },
    /// The episode is longer than the whole buffer.
    #[error(
        "an episode of {len} steps needs {} rows but the buffer has {capacity}: raise `capacity`",
        len + 1
    )]
    EpisodeTooLong {
        /// Number of steps in the episode.
        len: usize,
        /// Buffer capacity in rows.
        capacity: usize,
    },
    /// A configuration value is out of range.
    #[error("replay config: `{key}` {problem}")]
    InvalidConfig {
        /// The TOML key.
        key: &'static str,
        /// What is wrong with it and the allowed range.
        problem: String,
    },
    /// The data does not start with the replay snapshot magic (`GARLARB1`).
    #[error(
        "not a replay snapshot: the data starts with \"{found}\" where a replay snapshot starts \
         with \"GARLARB1\": pass a file written by `ReplayBuffer::write_snapshot` (not another \
         checkpoint file; `GARLARB` with another last byte is another snapshot format version)"
    )]
    NotASnapshot {
        /// The first bytes found, ASCII-escaped.
        found: String,
    },
    /// The snapshot ends before one of its sections is complete.
    #[error(
        "replay snapshot truncated in section `{section}`: expected {expected} bytes, got {got}: \
         its writer was interrupted or the disk filled up; restore an older, complete snapshot \
         (and write snapshots to a temporary file, sync it, then rename it into place)"
    )]
    SnapshotTruncated {
        /// The incomplete section (`magic`, `header`, `episodes`, or an array such as
        /// `observation`).
        section: &'static str,
        /// Bytes the section should hold according to the header.
        expected: u64,
        /// Bytes of the section actually read.
        got: u64,
    },
    /// The snapshot's header and contents contradict each other (dims, config, ring positions,
    /// episode index, counters or stored values).
    #[error(
        "replay snapshot is inconsistent: {problem}: the file is corrupt or was not written by \
         `ReplayBuffer::write_snapshot` of this snapshot format; restore another snapshot"
    )]
    SnapshotInconsistent {
        /// What contradicts what.
        problem: String,
    },
    /// A whole, consistent snapshot of another buffer than the one the run's config describes:
    /// its capacity, HER strategy or dimensions differ. Refused before its arrays are
    /// allocated, so a header cannot size the memory a resumed run takes.
    #[error(
        "the replay snapshot holds a buffer with {what} {snapshot}, the run's config says \
         {expected}: resume with the run folder's own config.toml (the one the snapshot was \
         written with), or start a new run"
    )]
    SnapshotMismatch {
        /// What differs: `capacity`, `HER strategy` or `dimensions`.
        what: &'static str,
        /// The snapshot's value.
        snapshot: String,
        /// The config's value.
        expected: String,
    },
    /// Memory for the restored buffer could not be allocated.
    #[error(
        "restoring the replay snapshot needs {bytes} bytes for `{section}` and that allocation \
         failed: free memory or restore on a larger machine (if the snapshot's capacity or dims \
         are implausible, the snapshot is corrupt)"
    )]
    SnapshotTooLarge {
        /// The array that could not be allocated.
        section: &'static str,
        /// Bytes it needs at the buffer's full capacity.
        bytes: u128,
    },
    /// Reading or writing a snapshot failed.
    #[error(
        "replay snapshot: I/O error while {action} section `{section}`: {source} (check the \
         path, its permissions and the free disk space)"
    )]
    SnapshotIo {
        /// `reading` or `writing`.
        action: &'static str,
        /// The section being read or written.
        section: &'static str,
        /// The I/O error.
        #[source]
        source: SharedIoError,
    },
}
