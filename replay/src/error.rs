//! Errors of the replay buffer and its configuration.

use thiserror::Error;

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
}
