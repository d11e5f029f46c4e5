//! The errors of an experiment: its files, its placement and its runs. Every message says
//! what was wrong and what to do; [`ExperimentError::Context`] says where it happened (the
//! experiment file, the hostfile, the run) around the error that says what.

use thiserror::Error;

/// Errors of `garla-experiment`.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// An experiment file, hostfile, option or folder cannot work; the message names the key
    /// or option and what to do.
    #[error("{0}")]
    Invalid(String),
    /// An operating-system call failed (a file, a process, the current folder).
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A CSV file could not be read or written.
    #[error(transparent)]
    Csv(#[from] csv::Error),
    /// A JSON file could not be read or written.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A config could not be written as TOML.
    #[error(transparent)]
    TomlWrite(#[from] toml::ser::Error),
    /// A run's config or folder.
    #[error(transparent)]
    Run(#[from] garla_run::RunError),
    /// A run folder's files.
    #[error(transparent)]
    Runtime(#[from] garla_actors::RuntimeError),
    /// A picture could not be drawn.
    #[error(transparent)]
    Plot(#[from] garla_plots::PlotError),
    /// Where `source` happened (the file, the host, the run).
    #[error("{context}")]
    Context {
        /// Where, or doing what.
        context: String,
        /// What went wrong there.
        #[source]
        source: Box<ExperimentError>,
    },
}

/// `Result` with an [`ExperimentError`].
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;

garla_support::error_context!(ExperimentError);

/// Reads the JSON file `path`; the error says which file could not be read or is malformed.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is malformed", path.display()))
}

/// An [`ExperimentError::Invalid`] made like `format!`.
macro_rules! invalid {
    ($($arg:tt)*) => {
        $crate::error::ExperimentError::Invalid(format!($($arg)*))
    };
}
pub(crate) use invalid;

/// Returns an [`ExperimentError::Invalid`] made like `format!`.
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::error::invalid!($($arg)*))
    };
}
pub(crate) use bail;
