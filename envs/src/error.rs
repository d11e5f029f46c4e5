//! Errors of the environments crate. Each message says what was wrong and how to fix it.

use std::path::PathBuf;

/// Everything that can go wrong building or stepping a task environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// A config file is not valid TOML for this schema (unknown key, wrong type, ...).
    #[error("invalid config {origin}: {message}")]
    ConfigParse {
        /// The file or other origin of the text.
        origin: String,
        /// toml's message, which names the key and the line.
        message: String,
    },
    /// A config value is outside its allowed range.
    #[error("config key `{key}` = {value} is out of range: {expected}")]
    ConfigOutOfRange {
        /// The dotted key, e.g. `env.frame_skip`.
        key: &'static str,
        /// The value found.
        value: String,
        /// What would be accepted.
        expected: &'static str,
    },
    /// MuJoCo refused the model file.
    #[error("MuJoCo could not load model {path}: {message}")]
    ModelLoad {
        /// The MJCF file (or the embedded asset's name).
        path: PathBuf,
        /// MuJoCo's own error text.
        message: String,
    },
    /// The model lacks an element garla needs (a joint, site, sensor or actuator of the arm).
    #[error("model {model} has no {kind} named `{name}`: the robot and task MJCF must define it")]
    MissingElement {
        /// Model name.
        model: String,
        /// Kind of element (joint, site, ...).
        kind: &'static str,
        /// The expected name.
        name: String,
    },
    /// An action has a NaN or infinite entry.
    #[error("action[{index}] is {value}: actions must be finite; the policy produced a NaN or inf")]
    NonFiniteAction {
        /// Index into the action vector.
        index: usize,
        /// The offending value.
        value: f32,
    },
    /// A vector has the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    WrongLength {
        /// What the vector is.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The simulation became numerically unstable (MuJoCo reset the state).
    #[error(
        "simulation became unstable at step {step} (MuJoCo warning: {warning}); lower the controller gains or the timestep"
    )]
    Unstable {
        /// Control step of the episode.
        step: usize,
        /// Which MuJoCo warning fired.
        warning: &'static str,
    },
    /// Inverse kinematics found no joint configuration for a pose.
    #[error(
        "inverse kinematics did not reach the pose (position error {position_error:.4} m, orientation error {orientation_error:.4} rad)"
    )]
    IkFailed {
        /// Remaining position error.
        position_error: f64,
        /// Remaining orientation error.
        orientation_error: f64,
    },
    /// The model has no geom in the graspable group, so there is nothing to grasp.
    #[error(
        "no geom is in the graspable group {group}: put the handle or lever geoms in that group (MJCF group=\"{group}\") or set grasps.perception.graspable_group"
    )]
    NoGraspablePart {
        /// The configured group.
        group: usize,
    },
    /// A depth camera's rays hit no graspable geom.
    #[error(
        "depth camera {camera} sees nothing of graspable group {group}: move it (grasps.perception.cameras[{camera}].offset) or widen its field of view"
    )]
    CameraSeesNothing {
        /// Camera index in the config.
        camera: usize,
        /// The graspable group.
        group: usize,
    },
    /// A `[grasps]` config value is out of its range.
    #[error("config key `{key}` {reason}")]
    CandidateConfig {
        /// The dotted key, e.g. `grasps.generator.num_centroids`.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// GEN or the candidate cache refused the cloud or the file (its message says which).
    #[error("grasp candidates: {0}")]
    Candidates(String),
    /// A command that must see a run's own candidates found no cache.
    #[error(
        "the candidate cache {path} of this config is missing: run from the folder the run was \
         started in (grasps.cache_dir = {cache_dir:?} is relative to it), or rebuild it with \
         `garla grasps --config <the run's config.toml>` (same config, same candidates)"
    )]
    CandidateCacheMissing {
        /// The cache file looked for.
        path: PathBuf,
        /// The config's cache folder.
        cache_dir: String,
    },
    /// The cache folder cannot be made.
    #[error("cannot create the cache folder {path}: {source}")]
    CacheFolder {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Every candidate was pruned.
    #[error(
        "no feasible grasp candidate for the {task} task ({generated} generated): check the \
         cameras and the gripper model"
    )]
    NoFeasibleCandidate {
        /// The task.
        task: &'static str,
        /// Candidates GEN proposed before reachability pruning.
        generated: usize,
    },
    /// `step` was called after the episode ended, or before a reset.
    #[error("step called on a finished episode: call reset first")]
    EpisodeOver,
}

/// `Ok` when `ok`, else the error for config key `key` holding `value` where `expected` was
/// required.
pub(crate) fn check(
    ok: bool,
    key: &'static str,
    value: impl ToString,
    expected: &'static str,
) -> Result<(), EnvError> {
    ok.then_some(()).ok_or_else(|| EnvError::ConfigOutOfRange {
        key,
        value: value.to_string(),
        expected,
    })
}
