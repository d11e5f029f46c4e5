//! MMGPD, the seed's Multi-Modal Grasp Pose Detector (chapter 3), for the three-finger adaptive
//! hand of `garla_envs::adaptive_hand`: its five grasp types, each type's open hand for GEN's
//! pruning, the procedural objects it is trained and tested on, and the labelled attempt
//! dataset, the detector and its decisions.

#![warn(missing_docs)]

pub mod attempt;
pub mod calibration;
pub mod clutter;
pub mod clutter_settings;
pub mod clutter_trial;
pub mod clutter_world;
pub mod config;
pub mod dataset;
pub mod decide;
pub mod detector;
pub mod detector_file;
mod error;
pub mod grasp_type;
pub mod hand_geometry;
pub mod mesh_folder;
pub mod objects;
pub mod pile;
pub mod train;
pub mod views;

pub use config::{MmgpdConfig, Overrides};
pub use error::MmgpdError;
pub use grasp_type::{GraspType, Grip};
pub use hand_geometry::{HandGeometry, Pruned, TypeGeometry};
