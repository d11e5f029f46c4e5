//! Pure-geometry grasp perception for garla: GEN (ten Pas & Platt) on point clouds.
//!
//! Given a [`PointCloud`] of the graspable part in the object frame (from any source: the
//! MuJoCo ray-cast views in `garla-envs`, or the synthetic shapes in [`synthetic`]),
//! [`generate_candidates`] samples centroids, estimates normals and curvature by PCA over a
//! [`KdTree`] neighbourhood, builds a Darboux frame at each (approach = −normal, closing
//! around the principal curvature axis), adds the frame turned 90° about the approach, and
//! prunes candidates whose open [`GripperModel`] collides with the cloud or whose closing
//! region is empty. The result is a stable, id-numbered [`CandidateSet`] that can be cached
//! ([`save_cache`], [`load_cache`]) and labelled by trial ([`Label`]; `garla-plots` draws
//! the label map).
//!
//! Hand frame (the `ee` site of `envs/assets/jaco_like.xml`): z = approach, x = closing
//! (thumb on −x), y = finger spread. A candidate's rotation has the hand x, y, z axes as
//! columns, object frame. No MuJoCo here: reachability (IK) is checked by the caller.
//!
//! ```
//! use garla_grasps::{GenConfig, cache_key, generate_candidates, synthetic::noisy_cylinder};
//!
//! let (cloud, _) = noisy_cylinder(0.012, 0.13, 2000, 0.0005, 1);
//! let config = GenConfig { num_centroids: 50, ..GenConfig::default() };
//! let mut set = generate_candidates(&cloud, &config, 7).unwrap();
//! set.retain(|c| c.position.y > -0.05); // e.g. what IK can reach
//! let key = cache_key(&config, &cloud, 7, b"env config bytes");
//! assert!(set.stats.feasible > 0 && key.0 != 0);
//! let input: [f32; 7] = set.candidates[0].togc_input(); // px py pz qw qx qy qz
//! assert!(input[3] >= 0.0);
//! ```

#![warn(missing_docs)]

mod cache;
mod candidate;
mod cloud;
mod config;
mod generate;
mod gripper;
mod kdtree;
mod label;
mod normals;
mod parry_convert;
pub mod synthetic;

pub use cache::{CacheError, CacheKey, cache_key, load_cache, save_cache};
pub use candidate::{Candidate, CandidateSet, PruneStats};
pub use cloud::{CloudError, PointCloud};
pub use config::{ConfigError, GenConfig};
pub use generate::{
    CandidateFrame, GenError, candidate_frames, darboux_frame, generate_candidates,
};
pub use gripper::{GripperBox, GripperConfig, GripperModel, PruneReason};
pub use kdtree::{Coordinate, KdTree};
pub use label::Label;
pub use normals::{SurfacePatch, estimate_normal};
