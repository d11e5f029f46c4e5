//! The subcommands of the `garla` binary that are more than one library call: each parses
//! its options into a library call and prints the result.

pub mod bench_env;
pub mod bench_learner;
pub mod bench_run;
pub mod bench_transport;
pub mod env_check;
pub mod grasps;
pub mod mmgpd;
pub mod mmgpd_options;
pub mod torch_reference;
