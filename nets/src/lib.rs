//! The building blocks of garla's small networks, one of each, shared by the learner (TD3's
//! actor and twin critics, the task-oriented grasp classifier) and chapter 4's ATOG (the
//! PointConv stability branch and the tail):
//!
//! - [`dense`]: the dense layer with PyTorch's `nn.Linear` initialisation, and a stack of
//!   them with a ReLU after each;
//! - [`mlp3`]: the three-layer MLP and its ensemble (the twin critics, one batched matmul);
//! - [`loss`]: the weighted cross-entropy the classifiers train on;
//! - [`scores`]: accuracy, precision, PoMS and the expected success of a classifier's
//!   predictions against a ground truth.
//!
//! Everything runs on burn's CPU device (`Device::flex()`), with autodiff where it trains.

#![warn(missing_docs)]

pub mod dense;
pub mod loss;
pub mod mlp3;
pub mod scores;

pub use dense::{Dense, ReluMlp, matrix, to_vec};
pub use loss::weighted_cross_entropy;
pub use mlp3::{EnsembleMlp3, Mlp3, NamedTensor, ThreeLayers};
