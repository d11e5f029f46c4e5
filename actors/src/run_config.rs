//! The `[run]` table of a garla config: how a training run is shaped (rollout actors,
//! episodes, seeds, broadcast and checkpoint periods, where run folders go).

use serde::{Deserialize, Serialize};

use crate::RuntimeError;

/// The `[run]` table. Every key has a default; unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// The run id: every process of a run uses the zenoh keys `garla/<id>/…`, so processes of
    /// different runs on one network never mix. Letters, digits, `-` and `_`.
    pub id: String,
    /// Rollout actors (each with its own MuJoCo instance) in `garla train`, and the default of
    /// `garla actor --actors`.
    pub actors: usize,
    /// The run ends after this many episodes reached the replay buffer (0: never, until a stop).
    pub episodes: u64,
    /// Root seed: every rollout actor's episode, exploration and grasp-selection seeds are
    /// split from it by actor index.
    pub seed: u64,
    /// Folder under which `garla train` / `garla learner` create run folders.
    pub runs_dir: String,
    /// The learner publishes its policy every this many TD3 updates.
    pub publish_every_updates: u64,
    /// The learner checkpoints the run every this many TD3 updates (0: only at the end).
    pub checkpoint_every_updates: u64,
    /// Keep a checkpoint of the policy, critics and classifier dataset (no replay buffer) in
    /// `checkpoints/episode-N/` each time the run has stored another this many episodes
    /// (0: keep none). What `garla weighting-study` and `garla truth --checkpoint` read.
    pub keep_checkpoint_every_episodes: u64,
    /// The learner appends a row of its mean losses to `learner.csv` every this many TD3
    /// updates (0: no learner log).
    pub learner_log_every_updates: u64,
    /// Rollout actors a process may restart after failures (a panic, an unstable simulation)
    /// before it stops with the last error: a fault that repeats ends the run instead of
    /// looping.
    pub restart_budget: u32,
    /// Wait before a failed rollout actor's first restart, seconds; doubles per failure of the
    /// same actor.
    pub restart_backoff_seconds: f64,
    /// Longest wait before a restart, seconds.
    pub restart_backoff_max_seconds: f64,
    /// What decides which policy plays each episode and how many updates come between
    /// episodes: timing (`asynchronous`, the fastest) or the seed and the episode index alone
    /// (`deterministic`: a config and seed give the same run every time). See
    /// [`Schedule`].
    pub schedule: Schedule,
    /// Under the deterministic schedule, how many episodes the acting policy trails: episode
    /// `i` (from 0) plays the policy and classifier as they were once the learner had learned
    /// from episodes `0 .. i − lag` (all of its updates made, its classifier trained). 0 makes
    /// every episode wait for the one before; each step of lag lets one more rollout actor
    /// play at the same time. The run's outcome depends on it, not on the number of actors.
    pub deterministic_lag: u64,
    /// When the run ends, draw one successful and one failed episode of the final policy
    /// (when both are found) into `episode-success.gif` and `episode-failure.gif` in the run
    /// folder (`garla_run::render::final_videos`; needs the EGL packages of
    /// `scripts/setup.sh`). Off by default: it adds seconds to a run's end.
    pub final_videos: bool,
    /// How many nice steps (0–19) below the learner's compute threads the rest of a `garla
    /// train` process runs (its rollout actors' episodes, the replay, the transport): with
    /// embedded actors sharing the cores of a learner of several threads, the update's
    /// shards then have the cores first and an env step fills the gaps between them
    /// (docs/benchmarks.md, "Where a run's time goes"). 0 leaves every thread alike.
    pub rollout_nice: u8,
}

/// How a run orders its episodes and updates (`run.schedule`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// Actors play with the newest policy they hold, the replay stores episodes as they
    /// arrive, the learner updates whenever the rate limiter allows: as fast as the machines
    /// go, but two runs of one seed differ.
    #[default]
    Asynchronous,
    /// Episode `i` is played with the policy and classifier after episode `i − 1 −
    /// run.deterministic_lag`, from seeds split from the run seed by `i`; the replay stores
    /// episodes in index order and the learner makes exactly the updates the rate limiter
    /// allows after each one. Two runs of one config and seed on one CPU kind write the same
    /// files (but for the clock and the sender's name).
    Deterministic,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            id: "garla".into(),
            actors: 2,
            episodes: 1000,
            seed: 0,
            runs_dir: "runs".into(),
            publish_every_updates: 20,
            checkpoint_every_updates: 5000,
            keep_checkpoint_every_episodes: 0,
            learner_log_every_updates: 1000,
            restart_budget: 10,
            restart_backoff_seconds: 1.0,
            restart_backoff_max_seconds: 60.0,
            schedule: Schedule::Asynchronous,
            deterministic_lag: 2,
            final_videos: false,
            rollout_nice: 0,
        }
    }
}

impl RunConfig {
    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), RuntimeError> {
        let bad = |key, problem: String| Err(RuntimeError::InvalidConfig { key, problem });
        if let Err(e) = garla_protocol::validate_run_id(&self.id) {
            return bad("id", format!("= {:?} is not a valid run id: {e}", self.id));
        }
        if self.actors == 0 || self.actors > 256 {
            return bad(
                "actors",
                format!("= {} must be between 1 and 256", self.actors),
            );
        }
        if self.rollout_nice > 19 {
            return bad(
                "rollout_nice",
                format!(
                    "= {} is past the lowest priority: give 0 (off) to 19",
                    self.rollout_nice
                ),
            );
        }
        if self.runs_dir.is_empty() {
            return bad("runs_dir", "is empty: name a folder for run folders".into());
        }
        if self.publish_every_updates == 0 {
            return bad(
                "publish_every_updates",
                "= 0: the policy must be published at least every N updates (N ≥ 1)".into(),
            );
        }
        if !(self.restart_backoff_seconds.is_finite() && self.restart_backoff_seconds > 0.0) {
            return bad(
                "restart_backoff_seconds",
                format!(
                    "= {} must be a positive number of seconds",
                    self.restart_backoff_seconds
                ),
            );
        }
        if !(self.restart_backoff_max_seconds.is_finite()
            && self.restart_backoff_max_seconds >= self.restart_backoff_seconds)
        {
            return bad(
                "restart_backoff_max_seconds",
                format!(
                    "= {} must be at least run.restart_backoff_seconds = {}",
                    self.restart_backoff_max_seconds, self.restart_backoff_seconds
                ),
            );
        }
        if self.schedule == Schedule::Deterministic && self.deterministic_lag > 64 {
            return bad(
                "deterministic_lag",
                format!(
                    "= {} episodes: at most 64 (each step of lag keeps one more policy in memory)",
                    self.deterministic_lag
                ),
            );
        }
        Ok(())
    }

    /// The rollout supervisor's restart policy from these settings.
    pub fn restart_policy(&self) -> crate::supervisor::RestartPolicy {
        crate::supervisor::RestartPolicy {
            budget: self.restart_budget,
            backoff: std::time::Duration::from_secs_f64(self.restart_backoff_seconds),
            max_backoff: std::time::Duration::from_secs_f64(self.restart_backoff_max_seconds),
        }
    }
}

/// The seed of rollout actor `index` of a process whose base seed is `base` (SplitMix64 of
/// both, so neighbouring indices and bases give unrelated streams).
pub fn actor_seed(base: u64, index: u64) -> u64 {
    let mut z = base
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index.wrapping_add(1).wrapping_mul(0xBF58_476D_1CE4_E5B9));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        RunConfig::default().validate().expect("defaults");
        let err = RunConfig {
            actors: 0,
            ..RunConfig::default()
        }
        .validate()
        .expect_err("no actors");
        assert!(err.to_string().contains("run.actors"), "{err}");
        let err = RunConfig {
            id: "a/b".into(),
            ..RunConfig::default()
        }
        .validate()
        .expect_err("slash");
        assert!(err.to_string().contains("run.id"), "{err}");
        let err = RunConfig {
            rollout_nice: 20,
            ..RunConfig::default()
        }
        .validate()
        .expect_err("past 19");
        assert!(err.to_string().contains("run.rollout_nice"), "{err}");
        let err = toml::from_str::<RunConfig>("actorz = 3").expect_err("typo");
        assert!(err.to_string().contains("actorz"), "{err}");
    }

    #[test]
    fn actor_seeds_differ_by_index_and_base() {
        let seeds: std::collections::HashSet<u64> = (0..4)
            .flat_map(|base| (0..64).map(move |i| actor_seed(base, i)))
            .collect();
        assert_eq!(seeds.len(), 256);
        assert_eq!(actor_seed(7, 3), actor_seed(7, 3));
    }
}
