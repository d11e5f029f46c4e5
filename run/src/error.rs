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
    runtime_with_nice(0)
}

/// [`runtime`] whose threads (the roles' tasks, the rollout actors' episodes, the transport)
/// run `nice` steps below the learner's compute threads (`run.rollout_nice`): rayon's pool,
/// which the TD3 update's shards run on, is made first, at the process's own priority, so
/// it does not inherit the lower one. Linux only (a thread's nice value is its own there);
/// elsewhere `nice` is ignored with a warning.
pub(crate) fn runtime_with_nice(nice: u8) -> Result<tokio::runtime::Runtime> {
    let mut builder = tokio::runtime::Builder::new_multi_thread();
    builder.enable_all();
    if nice > 0 {
        // Starts rayon's global pool now, on this thread, at its priority.
        let threads = rayon::current_num_threads();
        tracing::debug!(
            threads,
            nice,
            "learner threads first: the others run at a lower priority"
        );
        // Absolute, from this thread's value: a runtime thread started by another inherits
        // its lowered value, and adding to that would lower it twice.
        let target = thread_nice() + i32::from(nice);
        builder.on_thread_start(move || set_thread_nice(target));
    }
    builder.build().context("cannot start the tokio runtime")
}

/// The calling thread's nice value (0 where it cannot be read).
fn thread_nice() -> i32 {
    #[cfg(target_os = "linux")]
    // SAFETY: getpriority of the calling thread (who = 0: on Linux a thread's own value)
    // reads one integer; errno is cleared first because -1 is also a valid answer.
    unsafe {
        *libc::__errno_location() = 0;
        let now = libc::getpriority(libc::PRIO_PROCESS, 0);
        if *libc::__errno_location() == 0 {
            now
        } else {
            0
        }
    }
    #[cfg(not(target_os = "linux"))]
    0
}

/// Sets the calling thread's nice value to `target` (at most 19).
fn set_thread_nice(target: i32) {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority of the calling thread (who = 0) writes one integer of the kernel's.
    unsafe {
        if libc::setpriority(libc::PRIO_PROCESS, 0, target.min(19)) != 0 {
            tracing::warn!("cannot set a runtime thread's nice value to {target}");
        }
    }
    #[cfg(not(target_os = "linux"))]
    tracing::warn!("run.rollout_nice is ignored on this system (Linux only): nice {target}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn runtime_threads_run_below_the_learner_pool() {
        let base = thread_nice();
        assert!(
            base + 3 <= 19,
            "the tests run at nice {base}: at most 16 leaves room to lower a thread by 3"
        );
        let rt = runtime_with_nice(3).unwrap();
        let worker = rt.block_on(async { tokio::spawn(async { thread_nice() }).await.unwrap() });
        let blocking =
            rt.block_on(async { tokio::task::spawn_blocking(thread_nice).await.unwrap() });
        // A thread the pool starts from a lowered thread is lowered once, not twice.
        let nested = rt.block_on(async {
            tokio::spawn(async { tokio::task::spawn_blocking(thread_nice).await.unwrap() })
                .await
                .unwrap()
        });
        let (tx, rx) = std::sync::mpsc::channel();
        rayon::spawn(move || tx.send(thread_nice()).unwrap());
        let learner = rx.recv().unwrap();
        assert_eq!((worker, blocking, nested), (base + 3, base + 3, base + 3));
        assert_eq!(learner, base, "rayon's pool keeps the process's priority");
    }
}
