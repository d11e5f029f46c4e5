//! `configs/mmgpd.toml`: chapter 3's settings, every table with defaults, validated in one
//! place.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::clutter::ClutterConfig;
use crate::dataset::DatasetConfig;
use crate::train::TrainConfig;

/// Chapter 3's settings.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MmgpdConfig {
    /// The labelled attempt dataset.
    pub dataset: DatasetConfig,
    /// The detector's training.
    pub train: TrainConfig,
    /// The clutter-clearing benchmark.
    pub clutter: ClutterConfig,
}

impl MmgpdConfig {
    /// Parses and validates TOML `text`; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, MmgpdError> {
        let config: MmgpdConfig =
            toml::from_str(text).map_err(|e| MmgpdError::config(origin, e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<Self, MmgpdError> {
        let text = std::fs::read_to_string(path).map_err(|e| MmgpdError::File {
            path: path.to_path_buf(),
            problem: format!("cannot be read: {e}"),
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Checks every table.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        self.dataset.validate()?;
        self.train.validate()?;
        self.clutter.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_values_are_the_defaults_so_a_partial_config_shares_the_dataset() {
        let shipped =
            MmgpdConfig::parse(include_str!("../../configs/mmgpd.toml"), "mmgpd.toml").unwrap();
        assert_eq!(shipped, MmgpdConfig::default());
        let seed_shape = MmgpdConfig::parse(
            include_str!("../../configs/mmgpd-seed-shape.toml"),
            "mmgpd-seed-shape.toml",
        )
        .unwrap();
        assert_eq!(seed_shape.dataset, shipped.dataset);
        assert_eq!(seed_shape.train.crop.points, 1024);
        assert_eq!(seed_shape.train.branch.layers.len(), 4);
        assert_eq!(seed_shape.train.branch.layers[0].centroids, Some(512));
        assert_eq!(
            seed_shape.train.branch.head.len() + 1,
            5,
            "five dense layers"
        );
    }

    #[test]
    fn the_shipped_config_parses_and_an_unknown_key_is_named() {
        let shipped = include_str!("../../configs/mmgpd.toml");
        let config = MmgpdConfig::parse(shipped, "configs/mmgpd.toml").unwrap();
        assert_eq!(config.dataset.objects, 60);
        let err = MmgpdConfig::parse("[dataset]\nobject = 3\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("x.toml") && err.contains("object"), "{err}");
    }
}
