//! The errors of the offline studies. Every message says what was wrong and what to do;
//! [`StudyError::Context`] says where it happened (the run folder, the file, the domain)
//! around the error that says what.

use thiserror::Error;

/// Errors of `garla-studies`.
#[derive(Debug, Error)]
pub enum StudyError {
    /// An option, a run folder or a checkpoint cannot serve the study (the message says
    /// which and what to do), or a picture drawn here with plotters could not be drawn.
    #[error("{0}")]
    Invalid(String),
    /// An operating-system call failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A CSV file could not be read or written.
    #[error(transparent)]
    Csv(#[from] csv::Error),
    /// A JSON file could not be read or written.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A run's config or set-up.
    #[error(transparent)]
    Run(#[from] garla_run::RunError),
    /// A run folder, a checkpoint or an episode.
    #[error(transparent)]
    Runtime(#[from] garla_actors::RuntimeError),
    /// A policy, a classifier or a checkpoint's networks.
    #[error(transparent)]
    Learner(#[from] garla_learner::LearnerError),
    /// A run's replay buffer.
    #[error(transparent)]
    Replay(#[from] garla_replay::ReplayError),
    /// A task's environment or candidates.
    #[error(transparent)]
    Env(#[from] garla_envs::EnvError),
    /// Chapter 4's data or networks.
    #[error(transparent)]
    Atog(#[from] garla_atog::AtogError),
    /// Chapter 3's data or networks.
    #[error(transparent)]
    Mmgpd(#[from] garla_mmgpd::MmgpdError),
    /// A picture could not be drawn.
    #[error(transparent)]
    Plot(#[from] garla_plots::PlotError),
    /// A frame or video could not be rendered.
    #[error(transparent)]
    Render(#[from] garla_render::RenderError),
    /// A report's text could not be formatted.
    #[error("cannot format the report: {0}")]
    Fmt(#[from] std::fmt::Error),
    /// Where `source` happened.
    #[error("{context}")]
    Context {
        /// Where, or doing what.
        context: String,
        /// What went wrong there.
        #[source]
        source: Box<StudyError>,
    },
}

impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>>
    for StudyError
{
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> Self {
        StudyError::Invalid(e.to_string())
    }
}

/// `Result` with a [`StudyError`].
pub type Result<T, E = StudyError> = std::result::Result<T, E>;

garla_support::error_context!(StudyError);

/// Returns a [`StudyError::Invalid`] made like `format!`.
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::error::StudyError::Invalid(format!($($arg)*)))
    };
}
pub(crate) use bail;
