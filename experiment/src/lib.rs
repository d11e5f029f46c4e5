//! garla's experiments: everything that plans, places, watches and reports the runs of an
//! experiment (the agents of the seed's §5.4 on one task, S seeds each, every run its own
//! `garla train` process). The binary's `garla experiment`, `garla experiment status` and
//! `garla plot` are shells over [`run`], [`status::progress`] and
//! [`curves::write_curves_png`].
//!
//! The modules, each depending only on those above it in this list:
//!
//! | module | what it is |
//! |---|---|
//! | [`config`] | the experiment file, the agents, each run's seed and config, the queue order |
//! | [`state`] | `experiment-state.json`, the folder lock, what a run folder says of its run |
//! | [`targets`] | `prometheus-targets.json`, the live runs' `/metrics` for Prometheus |
//! | [`placement`] | the [`placement::Placement`] interface and its local, ssh-host and Slurm backends |
//! | [`queue`] | runs the jobs through a placement: attempts, retries, interrupts, state |
//! | [`curves`] | `curves.csv` and `curves.png` |
//! | [`report`] | `episodes.csv`, `curves.csv`, `summary.md` with the paired comparisons |
//! | [`status`] | every run's state, progress and ETA |
//! | [`runner`] | an experiment file run into its folder, the oracle's runs after its source |

#![warn(missing_docs)]

pub mod config;
pub mod curves;
mod error;
pub mod placement;
pub mod queue;
pub mod report;
pub mod runner;
pub mod state;
pub mod status;
pub mod targets;

pub use error::{Context, ExperimentError, Result};
pub use queue::MetricsBind;
pub use runner::{Where, run};
