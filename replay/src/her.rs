//! Replay configuration and hindsight-experience-replay goal strategies.

use serde::{Deserialize, Serialize};

use crate::ReplayError;

/// How HER chooses substitute goals (Andrychowicz et al. 2017, §4.5).
///
/// Relabeling happens when a batch is sampled, not when an episode is stored: every sampled
/// transition keeps its true goal with probability `1 / (1 + copies)` and otherwise gets a
/// substitute goal. For [`GoalStrategy::Final`] this is exactly uniform sampling from a buffer
/// that stores each transition once with its true goal and once with the final achieved goal
/// (the seed's §5.3.2), at half the memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(tag = "strategy", rename_all = "snake_case", deny_unknown_fields)]
pub enum GoalStrategy {
    /// No relabeling: plain experience replay (the "TD3 without HER" baseline).
    None,
    /// One copy per transition whose goal is the achieved goal of the episode's final state.
    #[default]
    Final,
    /// `k` copies per transition, each with the achieved goal of a uniformly drawn later state
    /// of the same episode (after the transition, up to and including the final state).
    Future {
        /// Relabeled copies per true transition (HER's `replay_k`; 4 in the HER paper).
        k: u32,
    },
}

impl GoalStrategy {
    /// Probability that a sampled transition is a relabeled copy.
    pub fn relabel_probability(&self) -> f64 {
        match self {
            GoalStrategy::None => 0.0,
            GoalStrategy::Final => 0.5,
            GoalStrategy::Future { k } => f64::from(*k) / (1.0 + f64::from(*k)),
        }
    }
}

/// Configuration of a [`crate::ReplayBuffer`] (TOML table `[replay]`); a missing key takes
/// its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayConfig {
    /// Rows of storage. An episode of `T` steps takes `T + 1` rows (its states `s_0..s_T`);
    /// the oldest whole episodes are evicted to make room.
    pub capacity: usize,
    /// HER goal strategy.
    pub her: GoalStrategy,
    /// Seed of the sampling RNG (ChaCha8).
    pub seed: u64,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        Self {
            capacity: 1_000_000,
            her: GoalStrategy::default(),
            seed: 0,
        }
    }
}

impl ReplayConfig {
    /// Checks value ranges; the error names the offending key.
    pub fn validate(&self) -> Result<(), ReplayError> {
        if self.capacity < 2 || self.capacity > u32::MAX as usize {
            return Err(ReplayError::InvalidConfig {
                key: "capacity",
                problem: format!("is {}; it must be in 2..=4294967295", self.capacity),
            });
        }
        if let GoalStrategy::Future { k } = self.her
            && k == 0
        {
            return Err(ReplayError::InvalidConfig {
                key: "her.k",
                problem: "is 0; use at least 1, or `strategy = \"none\"` for no relabeling".into(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strategies_parse_from_toml() {
        let c: ReplayConfig = toml::from_str("capacity = 10\n[her]\nstrategy = \"future\"\nk = 4")
            .expect("valid config");
        assert_eq!(c.her, GoalStrategy::Future { k: 4 });
        let c: ReplayConfig = toml::from_str("").expect("defaults");
        assert_eq!(c.her, GoalStrategy::Final);
        assert!(toml::from_str::<ReplayConfig>("capacty = 3").is_err());
    }

    #[test]
    fn validate_names_the_key() {
        let c = ReplayConfig {
            her: GoalStrategy::Future { k: 0 },
            ..ReplayConfig::default()
        };
        let err = c.validate().expect_err("k = 0 is invalid");
        assert!(err.to_string().contains("her.k"));
    }
}
