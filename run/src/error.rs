//! The errors of a run's config, set-up and processes; each message says what to do.

use thiserror::Error;

/// Errors of `garla-run`.
#[derive(Debug, Error)]
pub enum RunError {
    /// A config file cannot be read.
    #[error("cannot read config file {path}")]
    ReadConfig {
        /// The file.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The `base` of a config file is broken (its own error follows).
    #[error("in the base of {path}")]
    Base {
        /// The file whose `base` it is.
        path: String,
        /// What is wrong with the base.
        #[source]
        source: Box<RunError>,
    },
    /// A config, a command-line option or a run's files cannot work together; the message
    /// names the key or option and what to do.
    #[error("{0}")]
    Invalid(String),
    /// A role of the run stopped for good before its target; the message says what stopped
    /// and how to continue the run.
    #[error("{0}")]
    Stopped(String),
    /// A file of the run could not be written.
    #[error("cannot write {path}")]
    Write {
        /// The file.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The process could not start what it runs on (the async runtime, a signal handler).
    #[error("cannot {what}")]
    System {
        /// What could not be started.
        what: &'static str,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The stability prior of the task's candidates could not be computed.
    #[error(
        "config key `learner.togc.stability_branch`: the stability prior of the task's \
         candidates from {branch}"
    )]
    StabilityPrior {
        /// The branch checkpoint.
        branch: String,
        /// Why.
        #[source]
        source: garla_atog::AtogError,
    },
    /// The run's learning curve could not be drawn.
    #[error("cannot draw {path}")]
    Plot {
        /// The picture.
        path: String,
        /// Why.
        #[source]
        source: garla_plots::PlotError,
    },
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
}

impl RunError {
    /// A constructor for [`RunError::Write`] naming `path`.
    pub fn write(path: impl AsRef<std::path::Path>) -> impl FnOnce(std::io::Error) -> RunError {
        let path = path.as_ref().display().to_string();
        move |source| RunError::Write { path, source }
    }
}

/// `Result` with a [`RunError`].
pub type Result<T, E = RunError> = std::result::Result<T, E>;

/// A multi-threaded tokio runtime for one of a run's processes.
pub(crate) fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|source| RunError::System {
            what: "start the tokio runtime",
            source,
        })
}
