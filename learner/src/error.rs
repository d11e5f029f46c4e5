//! Errors of the learner crate.

use thiserror::Error;

/// What can go wrong in the learners, their configs and their checkpoints.
#[derive(Debug, Error)]
pub enum LearnerError {
    /// A configuration value is out of range.
    #[error("learner config: `{key}` {problem}")]
    InvalidConfig {
        /// The TOML key.
        key: &'static str,
        /// What is wrong and the allowed range.
        problem: String,
    },
    /// An input vector or batch has the wrong width.
    #[error("`{what}` has length {got}, the network expects {expected}: {hint}")]
    Dimension {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Found length.
        got: usize,
        /// How to fix it.
        hint: &'static str,
    },
    /// A grasp's classifier input does not fit the configured TOGC (a missing or unexpected
    /// stability prior, a value that is not finite).
    #[error("classifier {which}: {problem}")]
    ClassifierInput {
        /// Which input (`grasp 17`, `input 3`).
        which: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// The TOGC was asked to train before its dataset was ready.
    #[error(
        "TOGC dataset holds {positives} positives and {negatives} negatives; training needs \
         at least {min} of each: keep collecting episodes (check `ready()` first)"
    )]
    NotReady {
        /// Positive examples held.
        positives: usize,
        /// Negative examples held.
        negatives: usize,
        /// Minimum of each.
        min: usize,
    },
    /// [`crate::NativeTd3::from_fresh`] was given a learner that had already been updated.
    #[error(
        "a native TD3 can only start from a learner that has not been updated; this one has \
         made {updates} updates, and its Adam moments are not copied: build it from a fresh Td3"
    )]
    NotFresh {
        /// Updates the learner had made.
        updates: u64,
    },
    /// The grasp selector has no candidate to choose from.
    #[error("grasp selector: {0}")]
    Selector(String),
    /// A loss or a parameter became NaN or infinite: the networks are lost from here on.
    #[error(
        "the learner diverged at update {update}: {what}; nothing from this update on was published. Lower the learning rates or check the rewards and observations, then resume from the last checkpoint"
    )]
    Diverged {
        /// The TD3 update count when it was found.
        update: u64,
        /// What was not finite.
        what: String,
    },
    /// burn could not encode or decode a record.
    #[error("weights record: {0} (were the weights written by the same network sizes?)")]
    Record(String),
    /// Reading or writing a checkpoint file failed.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A checkpoint file is not one this version wrote.
    #[error("checkpoint {path}: {problem}; it was not written by this garla version's learner")]
    BadCheckpoint {
        /// The file.
        path: String,
        /// What is wrong.
        problem: String,
    },
}
