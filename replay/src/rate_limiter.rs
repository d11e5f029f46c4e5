//! A samples-per-insert rate limiter, after Reverb's `SampleToInsertRatio`.
//!
//! With `I` transitions inserted and `S` transitions sampled, the limiter keeps
//! `diff = I · samples_per_insert − S` inside
//! `[spi · min_size_to_sample − error_buffer, spi · min_size_to_sample + error_buffer]`:
//! the learner blocks when it has run ahead (`can_sample` false), the actors block when the
//! learner has fallen behind (`can_insert` false). The ratio of samples to inserts is therefore
//! the same whether actors are fast or slow, up to `error_buffer`.

use serde::{Deserialize, Serialize};

use crate::ReplayError;

/// Configuration (TOML table `[replay.rate_limiter]`); a missing key takes its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RateLimiterConfig {
    /// Transitions sampled per transition inserted (updates per insert × batch size).
    pub samples_per_insert: f64,
    /// Inserts needed before the first sample; inserts are never blocked before this.
    pub min_size_to_sample: u64,
    /// Allowed deviation of `diff` from its target, in sampled transitions.
    pub error_buffer: f64,
}

impl Default for RateLimiterConfig {
    fn default() -> Self {
        Self {
            // The seed's ratio (§5.3.2: "both the actor and critic networks are updated at
            // each time step"): one update of batch 256 per inserted transition. Other ratios
            // are departures.
            samples_per_insert: 256.0,
            min_size_to_sample: 1_000,
            // Room for a few batches of slack either way.
            error_buffer: 8.0 * 256.0,
        }
    }
}

impl RateLimiterConfig {
    /// Checks value ranges; the error names the offending key.
    pub fn validate(&self) -> Result<(), ReplayError> {
        if !(self.samples_per_insert.is_finite() && self.samples_per_insert > 0.0) {
            return Err(ReplayError::InvalidConfig {
                key: "rate_limiter.samples_per_insert",
                problem: format!("is {}; it must be > 0", self.samples_per_insert),
            });
        }
        if !(self.error_buffer.is_finite() && self.error_buffer >= 0.0) {
            return Err(ReplayError::InvalidConfig {
                key: "rate_limiter.error_buffer",
                problem: format!(
                    "is {}; it must be ≥ 0 (and ≥ one batch so sampling can proceed)",
                    self.error_buffer
                ),
            });
        }
        Ok(())
    }
}

/// The limiter's counters and its decisions.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleToInsertRatio {
    config: RateLimiterConfig,
    inserts: u64,
    samples: u64,
}

impl SampleToInsertRatio {
    /// A limiter with zero counters.
    pub fn new(config: RateLimiterConfig) -> Result<Self, ReplayError> {
        config.validate()?;
        Ok(Self {
            config,
            inserts: 0,
            samples: 0,
        })
    }

    /// The target of `diff`, which it is kept within `error_buffer` of.
    fn target_diff(&self) -> f64 {
        self.config.samples_per_insert * self.config.min_size_to_sample as f64
    }

    /// Whether `n` more transitions may be inserted now.
    pub fn can_insert(&self, n: u64) -> bool {
        if self.inserts + n <= self.config.min_size_to_sample {
            return true;
        }
        let diff = (self.inserts + n) as f64 * self.config.samples_per_insert - self.samples as f64;
        diff <= self.target_diff() + self.config.error_buffer
    }

    /// Whether `n` more transitions may be sampled now (one update samples `batch` of them).
    pub fn can_sample(&self, n: u64) -> bool {
        if self.inserts < self.config.min_size_to_sample {
            return false;
        }
        let diff = self.inserts as f64 * self.config.samples_per_insert - (self.samples + n) as f64;
        diff >= self.target_diff() - self.config.error_buffer
    }

    /// Records `n` inserted transitions.
    pub fn record_insert(&mut self, n: u64) {
        self.inserts += n;
    }

    /// Records `n` sampled transitions.
    pub fn record_sample(&mut self, n: u64) {
        self.samples += n;
    }

    /// Transitions inserted so far.
    pub fn inserts(&self) -> u64 {
        self.inserts
    }

    /// Transitions sampled so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The limiter's configuration.
    pub fn config(&self) -> &RateLimiterConfig {
        &self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Simulates an actor producing `per_tick` transitions every `period` ticks (when allowed)
    /// and a learner that can do one update of `batch` per tick (when allowed). A chunk of
    /// inserts must fit in the error buffer (`per_tick · spi ≤ error_buffer`), as in Reverb.
    fn updates_per_insert(per_tick: u64, period: u64) -> f64 {
        let batch = 256;
        let mut limiter = SampleToInsertRatio::new(RateLimiterConfig {
            samples_per_insert: 64.0,
            min_size_to_sample: 1000,
            error_buffer: 4.0 * 256.0,
        })
        .expect("valid");
        let mut updates = 0u64;
        for tick in 0..2_000_000u64 {
            if tick % period == 0 && limiter.can_insert(per_tick) {
                limiter.record_insert(per_tick);
            }
            if limiter.can_sample(batch) {
                limiter.record_sample(batch);
                updates += 1;
            }
            if limiter.inserts() > 50_000 {
                break;
            }
        }
        updates as f64 / (limiter.inserts() - 1000) as f64
    }

    #[test]
    fn fast_and_slow_producers_get_the_same_updates_per_insert() {
        // The fast actor could insert 8 per tick, twice what the learner consumes: it is throttled.
        let fast = updates_per_insert(8, 1);
        // The slow one inserts one every 7 ticks: the learner waits for it.
        let slow = updates_per_insert(1, 7);
        // Target: 64 samples per insert / 256 per update = 0.25 updates per transition.
        assert!((fast - 0.25).abs() < 0.01, "fast producer: {fast}");
        assert!((slow - 0.25).abs() < 0.01, "slow producer: {slow}");
        assert!((fast - slow).abs() < 0.01);
    }

    #[test]
    fn nothing_is_sampled_before_min_size() {
        let mut limiter = SampleToInsertRatio::new(RateLimiterConfig::default()).expect("valid");
        assert!(!limiter.can_sample(1));
        limiter.record_insert(999);
        assert!(!limiter.can_sample(1));
        assert!(limiter.can_insert(1));
        limiter.record_insert(1);
        assert!(limiter.can_sample(256));
    }

    #[test]
    fn a_learner_far_behind_blocks_inserts() {
        let config = RateLimiterConfig {
            samples_per_insert: 64.0,
            ..RateLimiterConfig::default()
        };
        let mut limiter = SampleToInsertRatio::new(config).expect("valid");
        limiter.record_insert(1000);
        // diff target is 64 000 ± 2048; each insert adds 64.
        let mut n = 0;
        while limiter.can_insert(1) {
            limiter.record_insert(1);
            n += 1;
        }
        assert_eq!(n, 32);
        limiter.record_sample(256);
        assert!(limiter.can_insert(4));
    }

    #[test]
    fn bad_ratio_names_the_key() {
        let err = SampleToInsertRatio::new(RateLimiterConfig {
            samples_per_insert: 0.0,
            ..RateLimiterConfig::default()
        })
        .expect_err("zero ratio");
        assert!(err.to_string().contains("samples_per_insert"));
    }
}
