//! The crate's errors.

/// What went wrong in MMGPD's hand, objects, dataset or detector.
#[derive(Debug, thiserror::Error)]
pub enum MmgpdError {
    /// The hand's model cannot be loaded or lacks a part the crate needs.
    #[error("the adaptive hand's model: {0}")]
    Hand(String),
    /// A config key is out of its range.
    #[error("config key `mmgpd.{key}`: {problem}")]
    Config {
        /// The key under `[mmgpd]`.
        key: String,
        /// The allowed range and how to fix it.
        problem: String,
    },
    /// An object cannot be built or simulated.
    #[error("object `{object}`: {problem}")]
    Object {
        /// The object's name.
        object: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// A file cannot be read or written.
    #[error("{path}: {problem}")]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong and what to do.
        problem: String,
    },
}

impl MmgpdError {
    /// An error about `object`.
    pub fn object(object: impl Into<String>, problem: impl Into<String>) -> Self {
        MmgpdError::Object {
            object: object.into(),
            problem: problem.into(),
        }
    }

    /// An error about config key `key`.
    pub fn config(key: impl Into<String>, problem: impl Into<String>) -> Self {
        MmgpdError::Config {
            key: key.into(),
            problem: problem.into(),
        }
    }
}

impl From<garla_support::cache_file::CacheFileError> for MmgpdError {
    fn from(e: garla_support::cache_file::CacheFileError) -> Self {
        MmgpdError::File {
            path: e.path,
            problem: e.problem,
        }
    }
}
