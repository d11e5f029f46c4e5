//! `configs/mmgpd.toml`: chapter 3's settings, every table with defaults, validated in one
//! place.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::clutter::ClutterConfig;
use crate::dataset::DatasetConfig;
use crate::detector::Architecture;
use crate::train::{Split, TrainConfig};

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

    /// This config with a command line's `overrides` set over it, validated again.
    pub fn overridden(mut self, overrides: Overrides) -> Result<Self, MmgpdError> {
        let Overrides {
            architecture,
            split,
            seed,
            epochs,
            piles,
            systems,
            detector,
            objects,
        } = overrides;
        if let Some(a) = architecture {
            self.train.architecture = a;
        }
        if let Some(s) = split {
            self.train.split = s;
        }
        if let Some(s) = seed {
            // A run's seed draws its split and its networks' first weights alike.
            self.train.seed = s;
            self.train.branch.seed = s;
        }
        if let Some(e) = epochs {
            self.train.epochs = e;
        }
        if let Some(p) = piles {
            self.clutter.piles = p;
        }
        if let Some(s) = systems {
            self.clutter.systems = s;
        }
        if let Some(d) = detector {
            self.clutter.detector = d.display().to_string();
        }
        if let Some(o) = objects {
            self.clutter.pile.objects_dir = o.display().to_string();
        }
        self.validate()?;
        Ok(self)
    }
}

/// The settings `garla mmgpd`'s options may set over a config file's (unset: the file's).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `train.architecture`.
    pub architecture: Option<Architecture>,
    /// `train.split`.
    pub split: Option<Split>,
    /// `train.seed` and `train.branch.seed`, the two a run draws from.
    pub seed: Option<u64>,
    /// `train.epochs`.
    pub epochs: Option<usize>,
    /// `clutter.piles`.
    pub piles: Option<usize>,
    /// `clutter.systems`, by name.
    pub systems: Option<Vec<String>>,
    /// `clutter.detector`.
    pub detector: Option<PathBuf>,
    /// `clutter.pile.objects_dir`.
    pub objects: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_overridden_seed_draws_the_split_and_the_weights_and_a_bad_value_is_refused() {
        let shipped = MmgpdConfig::default();
        let seeded = shipped
            .clone()
            .overridden(Overrides {
                seed: Some(7),
                ..Overrides::default()
            })
            .unwrap();
        assert_eq!((seeded.train.seed, seeded.train.branch.seed), (7, 7));
        assert_eq!(seeded.clutter, shipped.clutter);
        let error = shipped
            .overridden(Overrides {
                piles: Some(0),
                ..Overrides::default()
            })
            .unwrap_err();
        assert!(error.to_string().contains("piles"), "{error}");
    }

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
