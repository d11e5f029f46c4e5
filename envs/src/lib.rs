//! MuJoCo environments of garla: a Kinova-Jaco-like arm with a 3-finger gripper, driven in
//! end-effector space by an operational-space controller, on the door and switch tasks of
//! the dissertation's chapter 5 and the free-object tasks of its chapter 4 (mug, pitcher, and
//! the cylinders of the stability dataset). Every task implements [`garla_types::GoalEnv`]. A task's
//! fixed grasp candidate set (depth views, GEN, reachability, cache) is [`candidates`].

pub mod adaptive_hand;
pub mod arm_hand;
pub mod bench;
pub mod candidates;
mod config;
mod env;
mod error;
pub mod free_object;
pub mod grasp;
pub mod ik;
pub mod model;
pub mod osc;
pub mod perception;
pub mod scripted;
mod task;

pub use candidates::{
    CacheUse, CandidateLabels, GraspsConfig, TaskCandidates, label_candidates, task_candidates,
    world_pose,
};
pub use config::{
    ControllerConfig, DoorGoalRule, EnvConfig, FreeObjectConfig, ObjectTop, TaskKind,
};
pub use env::{
    ACTION_DIM, ArmStart, HOME_ARM_QPOS, ManipulationEnv, OPEN_FINGER_QPOS, PhysicsInputLog,
};
pub use error::EnvError;
pub use task::{GoalRule, Latch, TaskObjects, desired_goal};
