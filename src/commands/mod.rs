//! The subcommands of the `garla` binary, one module each.

pub mod actor;
pub mod atog;
pub mod atog_compare;
pub mod atog_domain;
pub mod bench_env;
pub mod bench_learner;
pub mod bench_transport;
pub mod certs;
pub mod env_check;
pub mod experiment;
pub mod experiment_report;
pub mod experiment_status;
pub mod grasps;
pub mod hosts;
pub mod jobs;
pub mod placement;
pub mod plot;
pub mod prometheus_targets;
pub mod run_setup;
pub mod slurm;
pub mod study_report;
pub mod train;
pub mod truth;
pub mod weighting_study;
