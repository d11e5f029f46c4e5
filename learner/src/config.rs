//! The learner's whole configuration: the `[learner.*]` tables of a garla config file
//! (see `configs/door.toml`).

use garla_replay::{RateLimiterConfig, ReplayConfig};
use serde::{Deserialize, Serialize};

use crate::{GraspSelector, LearnerError, Td3Config, TogcConfig, WeightGraspConfig};

/// Every learning setting; each table and key has a default, unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// `[td3]`.
    pub td3: Td3Config,
    /// `[replay]` (with `[replay.her]`).
    pub replay: ReplayConfig,
    /// `[rate_limiter]`.
    pub rate_limiter: RateLimiterConfig,
    /// `[togc]`.
    pub togc: TogcConfig,
    /// `[weight_grasp]`.
    pub weight_grasp: WeightGraspConfig,
    /// `[selector]`.
    pub selector: GraspSelector,
}

impl LearnerConfig {
    /// Parses a TOML document; errors name the offending key.
    pub fn from_toml(text: &str) -> Result<Self, LearnerError> {
        let config: Self = toml::from_str(text).map_err(|e| LearnerError::InvalidConfig {
            key: "(toml)",
            problem: e.to_string(),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every table's value ranges.
    pub fn validate(&self) -> Result<(), LearnerError> {
        self.td3.validate()?;
        self.togc.validate()?;
        self.weight_grasp.validate()?;
        let replay = |e: garla_replay::ReplayError| LearnerError::InvalidConfig {
            key: "replay",
            problem: e.to_string(),
        };
        self.replay.validate().map_err(replay)?;
        self.rate_limiter.validate().map_err(replay)?;
        // Inserting needs diff + samples_per_insert ≤ target + error_buffer, sampling a batch
        // needs diff − batch ≥ target − error_buffer; when 2·error_buffer is smaller than
        // samples_per_insert + batch, some diff allows neither and the run stalls for good.
        let spi = self.rate_limiter.samples_per_insert;
        let batch = self.td3.batch_size as f64;
        let needed = (spi + batch) / 2.0;
        if self.rate_limiter.error_buffer < needed {
            return Err(LearnerError::InvalidConfig {
                key: "rate_limiter.error_buffer",
                problem: format!(
                    "= {} can deadlock the run: with samples_per_insert = {spi} and td3.batch_size = {batch} \
                     neither an insert nor a sample is allowed at some point; use at least {needed}",
                    self.rate_limiter.error_buffer
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn explicit_defaults_parse_to_the_defaults() {
        let text = "[td3]\nactor_lr = 3e-5\nbatch_size = 256\n[replay.her]\nstrategy = \"final\"\n\
                    [rate_limiter]\nsamples_per_insert = 256.0\n[togc]\nepochs = 10\n\
                    [weight_grasp]\nc = 0.1\n[selector]\nkind = \"togc\"\n";
        let config = LearnerConfig::from_toml(text).expect("valid");
        assert_eq!(config, LearnerConfig::default());
    }

    #[test]
    fn a_rate_limiter_that_can_deadlock_is_refused_at_load() {
        let text = "[td3]\nbatch_size = 256\n[rate_limiter]\nsamples_per_insert = 256.0\nerror_buffer = 200.0\n";
        let err = LearnerConfig::from_toml(text).expect_err("2 × 200 < 256 + 256");
        assert!(
            err.to_string().contains("rate_limiter.error_buffer")
                && err.to_string().contains("at least 256"),
            "{err}"
        );
        let text = "[td3]\nbatch_size = 256\n[rate_limiter]\nsamples_per_insert = 256.0\nerror_buffer = 256.0\n";
        LearnerConfig::from_toml(text).expect("the smallest safe buffer");
    }

    #[test]
    fn unknown_keys_are_refused_by_name() {
        let err = LearnerConfig::from_toml("[td3]\nactor_rl = 1e-3").expect_err("typo");
        assert!(err.to_string().contains("actor_rl"), "{err}");
        let err = LearnerConfig::from_toml("[td3]\ngamma = 2.0").expect_err("range");
        assert!(err.to_string().contains("td3.gamma"), "{err}");
    }
}
