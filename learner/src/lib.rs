//! The learning core of garla: TD3 (+ HER through `garla-replay`), the task-oriented grasp
//! classifier (TOGC), WeightGrasp's flipping-mass weights, the grasp selectors, checkpoints,
//! and the learner throughput benchmark.
//!
//! Everything trains with burn's autodiff on a CPU device (`burn::tensor::Device::flex()` by
//! default; see docs/benchmarks for why). [`NativeTd3`] is the same TD3 update written by
//! hand on gemm, tested equal to burn's and measured beside it (`garla bench learner`).

#![warn(missing_docs)]

#[cfg(feature = "bench")]
pub mod bench;
mod codec;
mod error;
mod export;
#[cfg(feature = "bench")]
pub mod flops;
pub mod native;
mod policy;
mod shard;
pub mod td3;

#[cfg(feature = "bench")]
pub use bench::{BenchReport, bench_config_updates, bench_updates};
pub use burn::tensor::Device;
pub use error::LearnerError;
pub use export::PolicySnapshot;
pub use native::NativeTd3;
pub use policy::{MAX_LAYER_WIDTH, Policy, PolicyShape};
pub use td3::{Engine, Losses, Td3, Td3Config};
pub mod togc;
pub mod weight_grasp;
pub use togc::{
    GraspExample, StabilityInput, Togc, TogcConfig, TogcInput, TrainingGate, canonical_pose,
};
pub use weight_grasp::{
    GraspWeights, QValues, WeightGraspConfig, Weighting, flipping_weights, weigh_grasps,
};
pub mod checkpoint;
pub mod selector;
pub use checkpoint::{
    Restored, classifier_bytes, load_checkpoint, restore_classifier_bytes, save_checkpoint,
};
pub use selector::{GraspSelector, Selector};
pub mod config;
pub use config::LearnerConfig;
