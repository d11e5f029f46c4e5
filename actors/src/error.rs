//! The runtime's error type: every failure of an actor or of the run folder, saying what to do.

use thiserror::Error;

use crate::TransportError;

/// Errors of the distributed runtime.
#[derive(Debug, Error)]
pub enum RuntimeError {
    /// A `[run]` config value is out of range.
    #[error("config key `run.{key}` {problem}")]
    InvalidConfig {
        /// The key, without the `run.` prefix.
        key: &'static str,
        /// What is wrong and what is allowed.
        problem: String,
    },
    /// A zenoh transport failure.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A learner, TOGC or checkpoint failure.
    #[error(transparent)]
    Learner(#[from] garla_learner::LearnerError),
    /// A replay buffer failure.
    #[error(transparent)]
    Replay(#[from] garla_replay::ReplayError),
    /// An environment failure.
    #[error(transparent)]
    Env(#[from] garla_envs::EnvError),
    /// A file of the run folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV log of the run folder could not be read or written.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: String,
        /// The csv crate's error (I/O, or a record it cannot parse).
        #[source]
        source: csv::Error,
    },
    /// A row of a CSV log is not what garla wrote.
    #[error("{path} line {line}: {problem}")]
    Malformed {
        /// The file.
        path: String,
        /// Its 1-based line.
        line: usize,
        /// What is wrong with the row.
        problem: String,
    },
    /// A run folder or checkpoint is not what garla wrote.
    #[error("{path}: {problem}")]
    BadRunFolder {
        /// The file or folder.
        path: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// An actor could not be started, or stopped answering.
    #[error("actor `{actor}`: {problem}")]
    Actor {
        /// Which actor.
        actor: &'static str,
        /// What happened.
        problem: String,
    },
}

impl RuntimeError {
    /// A constructor for [`RuntimeError::Io`] naming `path`.
    pub fn io(path: impl AsRef<std::path::Path>) -> impl FnOnce(std::io::Error) -> RuntimeError {
        let path = path.as_ref().display().to_string();
        move |source| RuntimeError::Io { path, source }
    }

    /// A constructor for [`RuntimeError::Csv`] naming `path`.
    pub fn csv(path: impl AsRef<std::path::Path>) -> impl Fn(csv::Error) -> RuntimeError {
        let path = path.as_ref().display().to_string();
        move |source| RuntimeError::Csv {
            path: path.clone(),
            source,
        }
    }

    /// A constructor for [`RuntimeError::Actor`] from any displayable error.
    pub fn actor<E: std::fmt::Display>(actor: &'static str) -> impl FnOnce(E) -> RuntimeError {
        move |e| RuntimeError::Actor {
            actor,
            problem: e.to_string(),
        }
    }
}
