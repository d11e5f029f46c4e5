//! The errors of a run's config, set-up and processes; each message says what to do.

use thiserror::Error;

/// Errors of `garla-run`.
#[derive(Debug, Error)]
pub enum RunError {
    /// A config, a command-line option or a run's files cannot work together; the message
    /// names the key or option and what to do.
    #[error("{0}")]
    Invalid(String),
    /// A role of the run stopped for good before its target; the message says what stopped
    /// and how to continue the run.
    #[error("{0}")]
    Stopped(String),
    /// An operating-system call failed (a config file, a run file, the async runtime).
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The task's stability prior could not be computed.
    #[error(transparent)]
    Atog(#[from] garla_atog::AtogError),
    /// The run's learning curve could not be drawn.
    #[error(transparent)]
    Plot(#[from] garla_plots::PlotError),
    /// A picture or video could not be rendered.
    #[error(transparent)]
    Render(#[from] garla_render::RenderError),
    /// The config could not be written as TOML.
    #[error("cannot write the config as TOML: {0}")]
    Toml(#[from] toml::ser::Error),
    /// An `[env]` or `[grasps]` problem.
    #[error(transparent)]
    Env(#[from] garla_envs::EnvError),
    /// A `[learner.*]` problem, or a checkpoint's.
    #[error(transparent)]
    Learner(#[from] garla_learner::LearnerError),
    /// A runtime problem: a `[run]` key, an actor, the run folder.
    #[error(transparent)]
    Runtime(#[from] garla_actors::RuntimeError),
    /// The zenoh session.
    #[error(transparent)]
    Transport(#[from] garla_actors::TransportError),
    /// A `[transport]` problem.
    #[error(transparent)]
    Security(#[from] garla_actors::SecurityError),
    /// A `[scrape]` problem.
    #[error(transparent)]
    Scrape(#[from] garla_actors::ScrapeSecurityError),
    /// The `/metrics` endpoint.
    #[error(transparent)]
    Metrics(#[from] garla_actors::MetricsError),
    /// Where `source` happened (the config file, the run file, what was starting).
    #[error("{context}")]
    Context {
        /// Where, or doing what.
        context: String,
        /// What went wrong there.
        #[source]
        source: Box<RunError>,
    },
}

/// `Result` with a [`RunError`].
pub type Result<T, E = RunError> = std::result::Result<T, E>;

garla_support::error_context!(RunError);

/// A multi-threaded tokio runtime for one of a run's processes.
pub(crate) fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")
}
