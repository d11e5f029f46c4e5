//! ATOG, the seed's Augmented Task-Oriented Grasp Detection Network (chapter 4): a frozen,
//! pre-trained grasp-stability branch (PointConv on the grasp-centred cloud) whose success
//! probability, with the grasp's pose in the object frame, feeds a small tail that learns from
//! a few labelled attempts which grasps let a policy complete a task; its baselines (Pose-Net,
//! the tail without the stability input; PointConv, the branch fine-tuned on the task), and
//! the grasp-frame crop the branch reads. Its metric, PoMS (§4.4.4), with accuracy and
//! precision, is `garla_nets::scores`, shared with GARLA's classifier studies.

#![warn(missing_docs)]

mod atog;
mod attempt;
pub mod branch;
pub mod compare;
pub mod compare_summary;
pub mod config;
pub mod crop;
pub mod domain_data;
mod error;
pub mod pointconv;
pub mod pretrain;
pub mod prior;
pub mod stability_data;
pub mod tail;

pub use atog::{Atog, AtogExample};
pub use branch::{BranchConfig, StabilityNet};
pub use config::AtogConfig;
pub use crop::{CropConfig, crop_for_grasp, to_grasp_frame};
pub use domain_data::{DomainData, DomainExample, DomainSpec, build_domain};
pub use error::AtogError;
pub use pretrain::{
    PretrainConfig, Pretrained, load_branch, load_frozen_branch, pretrain, save_branch,
};
pub use prior::stability_priors;
pub use stability_data::{
    StabilityDataset, StabilityDatasetConfig, StabilityExample, build_dataset,
};
pub use tail::{Tail, TailConfig, TailExample};
