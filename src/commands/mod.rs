//! The subcommands of the `garla` binary, one module each.

pub mod bench_env;
pub mod bench_learner;
pub mod env_check;
pub mod grasps;
