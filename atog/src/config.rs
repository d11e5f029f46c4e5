//! The chapter-4 config file: the stability dataset, the branch's pre-training and the §4.5
//! comparison, read from TOML (`configs/atog.toml`), every key defaulted, validated in one
//! place.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::compare::CompareConfig;
use crate::{AtogError, PretrainConfig, StabilityDatasetConfig};

/// A chapter-4 config: `[dataset]`, `[pretrain]` and `[compare]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AtogConfig {
    /// How the stability dataset is made.
    pub dataset: StabilityDatasetConfig,
    /// How the branch is pre-trained on it.
    pub pretrain: PretrainConfig,
    /// The §4.5 comparison of ATOG with its baselines on the task domains.
    pub compare: CompareConfig,
}

impl AtogConfig {
    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, AtogError> {
        let config: AtogConfig = toml::from_str(text).map_err(|e| AtogError::Config {
            key: origin.to_string(),
            problem: e.to_string(),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<Self, AtogError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| AtogError::file(path)(format!("cannot be read: {e}")))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Checks every table.
    pub fn validate(&self) -> Result<(), AtogError> {
        self.dataset.validate()?;
        self.pretrain.validate()?;
        self.compare.validate()?;
        if let Some(&bad) = self
            .pretrain
            .held_out
            .iter()
            .find(|&&c| c >= self.dataset.cylinders.len())
        {
            return Err(AtogError::Config {
                key: "pretrain.held_out".into(),
                problem: format!(
                    "cylinder {bad} does not exist: dataset.cylinders has {}",
                    self.dataset.cylinders.len()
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
    fn the_shipped_file_parses_and_a_bad_key_is_named() {
        let shipped =
            AtogConfig::parse(include_str!("../../configs/atog.toml"), "atog.toml").unwrap();
        // The file spells out the defaults: a config naming only [pretrain] keys (the result
        // presets in docs/results/atog) reads the same cached dataset.
        assert_eq!(shipped, AtogConfig::default());
        let err = AtogConfig::parse("[pretrain]\nepoch = 3\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("epoch"), "{err}");
        let err = AtogConfig::parse("[pretrain]\nheld_out = [12]\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("cylinder 12"), "{err}");
        let err = AtogConfig::parse("[compare]\ndoor_slip_limit = -0.1\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("compare.door_slip_limit"), "{err}");
    }
}
