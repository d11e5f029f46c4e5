//! One garla run as a library: the whole config file ([`GarlaConfig`]: one table per role,
//! each validated by its role's crate), what every run process sets up the same way (the
//! task's candidates, the zenoh session, the metrics: [`setup`]), and the processes of a run:
//! the learner half with or without embedded rollout actors ([`train`]: `garla train`,
//! `garla learner`) and an actor process ([`actor`]: `garla actor`, `garla stop`). The
//! binary parses the command line and calls these; the experiment and studies libraries read
//! run folders and configs through them.

#![warn(missing_docs)]

pub mod actor;
mod config;
mod error;
pub mod profile;
pub mod render;
pub mod setup;
pub mod train;

pub use config::GarlaConfig;
pub use error::{Result, RunError};
pub use train::{METRICS_ENDPOINT_FILE, Summary, TrainOptions};
