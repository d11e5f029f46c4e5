//! The crate's errors.

/// What went wrong in ATOG's data, networks or metrics.
#[derive(Debug, thiserror::Error)]
pub enum AtogError {
    /// A config key is out of its range.
    #[error("config key `atog.{key}`: {problem}")]
    Config {
        /// The key under `[atog]`.
        key: String,
        /// The allowed range.
        problem: String,
    },
    /// A grasp's crop holds too few cloud points to encode.
    #[error(
        "grasp {grasp}: only {found} cloud points inside the crop box, {needed} needed; the \
         candidate is not on the cloud's graspable part, or atog.crop.min_points is too high"
    )]
    TooFewPoints {
        /// The grasp's id.
        grasp: u32,
        /// Points inside the box.
        found: usize,
        /// The least allowed.
        needed: usize,
    },
    /// An input is malformed (empty, non-finite, wrong size).
    #[error("{0}")]
    Invalid(String),
    /// A dataset cache or checkpoint file cannot be used.
    #[error("{path}: {problem}")]
    Cache {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong and what to do.
        problem: String,
    },
    /// The simulation of a stability-dataset cylinder failed.
    #[error("stability dataset, cylinder {cylinder}: {message}")]
    Env {
        /// Index of the cylinder in `dataset.cylinders`.
        cylinder: usize,
        /// The environment's error.
        message: String,
    },
    /// The simulation of a task domain's attempts failed.
    #[error("domain {task}: {message}")]
    Domain {
        /// The task's name.
        task: String,
        /// The environment's error.
        message: String,
    },
}

impl AtogError {
    /// [`AtogError::Cache`] of the file `path`, for the problem it is given.
    pub(crate) fn file(path: &std::path::Path) -> impl Fn(String) -> AtogError + '_ {
        |problem| AtogError::Cache {
            path: path.to_path_buf(),
            problem,
        }
    }

    pub(crate) fn config(key: &str, problem: &str) -> Self {
        AtogError::Config {
            key: key.to_string(),
            problem: problem.to_string(),
        }
    }
}

impl From<garla_support::cache_file::CacheFileError> for AtogError {
    fn from(e: garla_support::cache_file::CacheFileError) -> Self {
        AtogError::Cache {
            path: e.path,
            problem: e.problem,
        }
    }
}
