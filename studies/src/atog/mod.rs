//! `garla atog`: chapter 4's ATOG. `dataset` builds (or loads) the stability dataset of
//! grasp-and-lift attempts on the cylinders; `pretrain` trains the stability branch on it,
//! scoring held-out cylinders after every epoch, and writes the branch's checkpoint and a
//! CSV of the epochs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::{Context, Result};
use garla_atog::{AtogConfig, StabilityDataset, build_dataset, pretrain, save_branch};
use garla_envs::FreeObjectConfig;
use serde::Serialize;

pub mod compare;
pub mod domain;

/// The config of `--config`, or the shipped `configs/atog.toml`.
pub fn load_config(path: Option<&Path>) -> Result<AtogConfig> {
    Ok(match path {
        Some(p) => AtogConfig::load(p)?,
        None => AtogConfig::parse(
            include_str!("../../../configs/atog.toml"),
            "configs/atog.toml",
        )?,
    })
}

/// One cylinder's line of the dataset summary.
#[derive(Debug, Clone, Serialize)]
pub struct CylinderSummary {
    /// Index in `dataset.cylinders`.
    pub cylinder: usize,
    /// The object (radius, height, mass, friction; its top only for a capsule's dome).
    #[serde(flatten)]
    pub object: FreeObjectConfig,
    /// GEN candidates after geometric pruning.
    pub generated: usize,
    /// Feasible (attempted) candidates.
    pub feasible: usize,
    /// Labelled attempts.
    pub labelled: usize,
    /// Of them, lifted.
    pub lifted: usize,
    /// Feasible candidates whose crop held too few points.
    pub too_few_points: usize,
    /// Seconds the cylinder took when it was built.
    pub seconds: f64,
}

/// What `garla atog dataset` prints.
#[derive(Debug, Clone, Serialize)]
pub struct DatasetReport {
    /// Per cylinder.
    pub cylinders: Vec<CylinderSummary>,
    /// Labelled attempts in all.
    pub labelled: usize,
    /// Fraction lifted (the class balance).
    pub lifted_fraction: f64,
    /// Cylinders loaded from the cache.
    pub from_cache: usize,
    /// Wall seconds of this call.
    pub seconds: f64,
    /// Labelled attempts per wall second, when this call built every cylinder.
    pub attempts_per_second: Option<f64>,
}

/// Builds or loads the dataset, logging each cylinder as it finishes.
pub fn dataset(config: &AtogConfig) -> Result<(StabilityDataset, DatasetReport)> {
    let started = Instant::now();
    let data = build_dataset(&config.dataset, &|index, c, cached| {
        tracing::info!(
            cylinder = index,
            labelled = c.examples.len(),
            lifted = c.positives(),
            cached,
            seconds = c.seconds,
            "stability dataset: cylinder done"
        );
    })
    .context("building the stability dataset")?;
    let seconds = started.elapsed().as_secs_f64();
    let cylinders: Vec<CylinderSummary> = data
        .cylinders
        .iter()
        .enumerate()
        .map(|(cylinder, c)| CylinderSummary {
            cylinder,
            object: c.object.clone(),
            generated: c.generated,
            feasible: c.feasible,
            labelled: c.examples.len(),
            lifted: c.positives(),
            too_few_points: c.too_few_points,
            seconds: c.seconds,
        })
        .collect();
    let report = DatasetReport {
        labelled: data.len(),
        lifted_fraction: data.positive_fraction(),
        from_cache: data.from_cache,
        seconds,
        // A rate only when this call built every cylinder: cached ones take no time.
        attempts_per_second: (data.from_cache == 0 && !data.is_empty())
            .then(|| data.len() as f64 / seconds),
        cylinders,
    };
    Ok((data, report))
}

/// What `garla atog pretrain` prints.
#[derive(Debug, Clone, Serialize)]
pub struct PretrainReport {
    /// The checkpoint written.
    pub checkpoint: String,
    /// Training examples.
    pub train_examples: usize,
    /// Held-out examples (whole cylinders).
    pub held_out_examples: usize,
    /// The held-out majority-class rate.
    pub held_out_chance: f64,
    /// The last epoch's held-out accuracy.
    pub held_out_accuracy: f64,
    /// The last epoch's held-out precision.
    pub held_out_precision: f64,
    /// The last epoch's held-out ROC AUC.
    pub held_out_auc: f64,
    /// Mean training seconds per epoch.
    pub seconds_per_epoch: f64,
    /// Training examples per second.
    pub examples_per_second: f64,
}

/// Pre-trains the branch on the dataset of `config` (built first if need be), writing the
/// checkpoint to `out` and the epochs to `csv`.
pub fn pretrain_branch(
    config: &AtogConfig,
    out: &Path,
    csv: Option<&PathBuf>,
) -> Result<PretrainReport> {
    let (data, report) = dataset(config)?;
    tracing::info!(
        labelled = report.labelled,
        lifted_fraction = report.lifted_fraction,
        "stability dataset ready"
    );
    let trained = pretrain(&data, &config.pretrain, &|row| {
        tracing::info!(
            epoch = row.epoch,
            loss = row.loss,
            train_accuracy = row.train_accuracy,
            held_out_accuracy = row.held_out_accuracy,
            held_out_auc = row.held_out_auc,
            seconds = row.seconds,
            "pre-training"
        );
    })
    .context("pre-training the stability branch")?;
    let crop = &config.dataset.crop;
    save_branch(out, &trained.net, &config.pretrain.branch, crop)?;
    if let Some(csv) = csv {
        crate::write_csv(csv, &trained.epochs)?;
    }
    let last = trained.epochs.last().expect("at least one epoch");
    let seconds: f64 = trained.epochs.iter().map(|r| r.seconds).sum();
    let per_epoch = seconds / trained.epochs.len() as f64;
    Ok(PretrainReport {
        checkpoint: out.display().to_string(),
        train_examples: trained.train_examples,
        held_out_examples: trained.held_out_examples,
        held_out_chance: trained.held_out_chance,
        held_out_accuracy: last.held_out_accuracy,
        held_out_precision: last.held_out_precision,
        held_out_auc: last.held_out_auc,
        seconds_per_epoch: per_epoch,
        examples_per_second: trained.train_examples as f64 / per_epoch,
    })
}
