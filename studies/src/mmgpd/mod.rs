//! `garla mmgpd`: chapter 3's MMGPD. `dataset` builds (or loads from its cache) the labelled
//! attempt dataset of §3.3.1 and reports its size and per-type positive rates beside the
//! seed's; `train` trains the detector on it and scores it per epoch (§3.4).

use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

use garla_mmgpd::attempt::Outcome;
use garla_mmgpd::dataset::{Dataset, build_dataset, load_cached, type_positive_rates};
use garla_mmgpd::objects::SizeClass;
use garla_mmgpd::train::{EpochRow, Scores, Trained, train_resumable};
use garla_mmgpd::{GraspType, MmgpdConfig};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::error::{Context, Result};

pub mod calibrate;
pub mod clutter;
pub mod figures;
pub mod held_out;
pub mod latency;
pub mod pictures;
pub mod tables;

/// The seed's share of positive labels per type, T1–T5 (§3.3.1).
pub const SEED_POSITIVE_RATES: [f64; 5] = [0.79, 0.43, 0.81, 0.73, 0.58];

/// The config of `--config`, or the shipped `configs/mmgpd.toml`.
pub fn load_config(path: Option<&Path>) -> Result<MmgpdConfig> {
    Ok(match path {
        Some(p) => MmgpdConfig::load(p)?,
        None => MmgpdConfig::parse(
            include_str!("../../../configs/mmgpd.toml"),
            "configs/mmgpd.toml",
        )?,
    })
}

/// One type's line of the dataset report.
#[derive(Debug, Clone, Serialize)]
pub struct TypeSummary {
    /// The type.
    pub grasp_type: GraspType,
    /// Its share of positive labels.
    pub positive_rate: f64,
    /// Its share over the candidates the seed's rule keeps (no type collides when placed).
    pub seed_rule_positive_rate: f64,
    /// The seed's.
    pub seed_positive_rate: f64,
    /// Attempts that held the object.
    pub held: usize,
    /// Attempts that dropped it.
    pub dropped: usize,
    /// Attempts whose open hand went into the object or the table when placed.
    pub collides: usize,
    /// Candidates where this type passed the geometric test on the cloud.
    pub feasible: usize,
}

/// One size class's line of the dataset report.
#[derive(Debug, Clone, Serialize)]
pub struct ClassSummary {
    /// The class.
    pub class: SizeClass,
    /// Its objects.
    pub objects: usize,
    /// Their candidates.
    pub candidates: usize,
    /// Each type's share of positive labels, in the seed's order.
    pub positive_rates: [f64; 5],
    /// Of them, the candidates the seed's rule keeps.
    pub candidates_seed_rule: usize,
    /// Each type's share over those.
    pub seed_rule_positive_rates: [f64; 5],
}

fn class_summaries(data: &Dataset) -> Vec<ClassSummary> {
    [SizeClass::Small, SizeClass::Medium, SizeClass::Large]
        .into_iter()
        .map(|class| {
            let objects: Vec<_> = data
                .objects
                .iter()
                .filter(|o| o.object.class == class)
                .collect();
            let all: Vec<_> = objects.iter().flat_map(|o| &o.examples).collect();
            let kept: Vec<_> = all
                .iter()
                .copied()
                .filter(|e| e.no_type_collides())
                .collect();
            ClassSummary {
                class,
                objects: objects.len(),
                candidates: all.len(),
                positive_rates: type_positive_rates(&all),
                candidates_seed_rule: kept.len(),
                seed_rule_positive_rates: type_positive_rates(&kept),
            }
        })
        .collect()
}

/// What `garla mmgpd dataset` prints.
#[derive(Debug, Clone, Serialize)]
pub struct DatasetReport {
    /// Objects in the dataset.
    pub objects: usize,
    /// Of them, loaded from the cache.
    pub from_cache: usize,
    /// View pairs of cached objects that, taken again, hold another point count than when
    /// built (a cache built on another kind of CPU; its labels still hold for the poses).
    pub differing_pairs: usize,
    /// View pairs over all objects.
    pub view_pairs: usize,
    /// GEN's frames over all pairs.
    pub frames: usize,
    /// Candidates (kept frames).
    pub candidates: usize,
    /// Candidates at which no type collides when placed (the seed's keep rule).
    pub candidates_seed_rule: usize,
    /// Candidates at which every type passes the open-hand test on the cloud.
    pub candidates_all_types_feasible: usize,
    /// Simulated attempts (five per candidate).
    pub attempts: usize,
    /// Per type, in the seed's order.
    pub types: Vec<TypeSummary>,
    /// Per size class: its candidates and each type's positive rate, over all candidates and
    /// over those the seed's rule keeps.
    pub by_class: Vec<ClassSummary>,
    /// Wall seconds of this call.
    pub seconds: f64,
    /// Attempts per wall second, when this call built every object.
    pub attempts_per_second: Option<f64>,
    /// The sum of the objects' own build seconds (cached ones: when they were built).
    pub build_seconds: f64,
}

/// A progress bar of `total` `unit`s on a terminal, a hidden one otherwise (the callers log a
/// line per item instead).
fn progress_bar(total: u64, unit: &str) -> ProgressBar {
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:30}} {{pos}}/{{len}} {unit} | {{msg}} | {{elapsed_precise}} ETA {{eta}}"
        ))
        .expect("valid template"),
    );
    bar
}

/// Builds or loads the dataset with a progress bar on a terminal (a log line per object
/// otherwise), and summarises it.
pub fn dataset(config: &MmgpdConfig) -> Result<(Dataset, DatasetReport)> {
    let started = Instant::now();
    let total = config.dataset.objects as u64;
    let bar = progress_bar(total, "objects");
    let data = build_dataset(&config.dataset, &|index, object, cached| {
        bar.inc(1);
        bar.set_message(format!(
            "{} candidates from {}",
            object.examples.len(),
            object.object.name
        ));
        tracing::info!(
            object = index,
            name = %object.object.name,
            candidates = object.examples.len(),
            cached,
            seconds = object.seconds,
            "mmgpd dataset: object done"
        );
    })
    .context("building the MMGPD dataset")?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let report = report(&data, seconds);
    Ok((data, report))
}

fn report(data: &Dataset, seconds: f64) -> DatasetReport {
    let candidates = data.examples().count();
    let attempts = 5 * candidates;
    let rates = data.positive_rates();
    let seed_rule_rates = data.seed_rule_positive_rates();
    let types = GraspType::ALL
        .into_iter()
        .map(|t| {
            let i = t.index();
            let count = |o: Outcome| data.examples().filter(|e| e.outcomes[i] == o).count();
            TypeSummary {
                grasp_type: t,
                positive_rate: rates[i],
                seed_rule_positive_rate: seed_rule_rates[i],
                seed_positive_rate: SEED_POSITIVE_RATES[i],
                held: count(Outcome::Held),
                dropped: count(Outcome::Dropped),
                collides: count(Outcome::Collides),
                feasible: data.examples().filter(|e| e.feasible[i]).count(),
            }
        })
        .collect();
    DatasetReport {
        objects: data.objects.len(),
        from_cache: data.from_cache,
        differing_pairs: data.differing_pairs,
        view_pairs: data.objects.iter().map(|o| o.pairs.len()).sum(),
        frames: data.objects.iter().map(|o| o.frames).sum(),
        candidates,
        candidates_seed_rule: data.examples().filter(|e| e.no_type_collides()).count(),
        candidates_all_types_feasible: data
            .examples()
            .filter(|e| e.feasible.iter().all(|&f| f))
            .count(),
        attempts,
        types,
        by_class: class_summaries(data),
        seconds,
        attempts_per_second: (data.from_cache == 0 && attempts > 0)
            .then(|| attempts as f64 / seconds),
        build_seconds: data.objects.iter().map(|o| o.seconds).sum(),
    }
}

/// The report as lines for a terminal.
pub fn report_text(r: &DatasetReport) -> String {
    let mut text = format!(
        "{} objects ({} from the cache), {} view pairs, {} GEN frames -> {} candidates, {} of them \
         kept by the seed's rule (no type collides), {} pass every type's open-hand test on the \
         cloud; {} attempts in {:.0} s\n",
        r.objects,
        r.from_cache,
        r.view_pairs,
        r.frames,
        r.candidates,
        r.candidates_seed_rule,
        r.candidates_all_types_feasible,
        r.attempts,
        r.seconds
    );
    if r.differing_pairs > 0 {
        text.push_str(&format!(
            "{} view pairs of cached objects, taken again, hold another point count than when \
             built (a cache from another kind of CPU: the labels stand, the clouds differ \
             slightly)\n",
            r.differing_pairs
        ));
    }
    text.push_str(
        "type              positive  seed's rule  seed   held  dropped  collides  feasible\n",
    );
    for t in &r.types {
        text.push_str(&format!(
            "{:<16}  {:>6.1} %  {:>9.1} %  {:>3.0} %  {:>5}  {:>7}  {:>8}  {:>8}\n",
            t.grasp_type.name(),
            100.0 * t.positive_rate,
            100.0 * t.seed_rule_positive_rate,
            100.0 * t.seed_positive_rate,
            t.held,
            t.dropped,
            t.collides,
            t.feasible
        ));
    }
    text
}

/// What `garla mmgpd train` prints.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    /// The run.
    #[serde(flatten)]
    pub trained: Trained,
    /// Objects the dataset held.
    pub objects: usize,
    /// The test scores at the best test epoch (what the seed reports).
    pub at_best_test_epoch: Scores,
    /// The test scores at the epoch the validation part chose.
    pub at_best_validation_epoch: Scores,
}

/// Trains the detector by `config.train` on the dataset (every object built first, or with
/// `cached_only` the objects already built), rewriting `csv` (if given) after every epoch so a
/// killed run keeps its epochs, resuming from and writing to `checkpoint` (if given) after
/// every epoch, and writing the detector of the validation's epoch to `save`.
pub fn train_detector(
    config: &MmgpdConfig,
    cached_only: bool,
    csv: Option<&Path>,
    checkpoint: Option<&Path>,
    save: Option<&Path>,
) -> Result<TrainReport> {
    let data = if cached_only {
        load_cached(&config.dataset).context("reading the built part of the MMGPD dataset")?
    } else {
        dataset(config)?.0
    };
    if let Some(path) = csv {
        // An unwritable path fails now, not after the training.
        crate::write_csv(path, &Vec::<EpochCsv>::new())?;
    }
    let trained = train_resumable(&data, &config.train, checkpoint, &|rows| {
        let row = rows.last().expect("called after an epoch");
        tracing::info!(
            epoch = row.epoch,
            loss = row.loss,
            validation_accuracy = row.validation.accuracy,
            test_accuracy = row.test.accuracy,
            seconds = row.seconds,
            "mmgpd train: epoch"
        );
        let rows: Vec<EpochCsv> = rows.iter().map(EpochCsv::from).collect();
        if let Some(path) = csv
            && let Err(e) = crate::write_csv(path, &rows)
        {
            tracing::warn!(error = %e, "mmgpd train: the epochs' CSV (written again at the end)");
        }
    })
    .context("training the MMGPD detector")?;
    if let Some(path) = csv {
        let rows: Vec<EpochCsv> = trained.epochs.iter().map(EpochCsv::from).collect();
        crate::write_csv(path, &rows)?;
    }
    if let Some(path) = save {
        trained.chosen.save(path)?;
    }
    let at = |epoch: usize| trained.epochs[epoch - 1].test;
    Ok(TrainReport {
        objects: data.objects.len(),
        at_best_test_epoch: at(trained.best_test_epoch),
        at_best_validation_epoch: at(trained.best_validation_epoch),
        trained,
    })
}

/// One epoch as a CSV row.
#[derive(Debug, Serialize)]
struct EpochCsv {
    epoch: usize,
    loss: f64,
    validation_accuracy: f64,
    test_accuracy: f64,
    test_precision: f64,
    test_f1: f64,
    test_wide_power: f64,
    test_wide_precision: f64,
    test_basic_power: f64,
    test_basic_precision: f64,
    test_pincher: f64,
    seconds: f64,
}

impl From<&EpochRow> for EpochCsv {
    fn from(r: &EpochRow) -> Self {
        let [t1, t2, t3, t4, t5] = r.test.per_type_accuracy;
        EpochCsv {
            epoch: r.epoch,
            loss: r.loss,
            validation_accuracy: r.validation.accuracy,
            test_accuracy: r.test.accuracy,
            test_precision: r.test.precision,
            test_f1: r.test.f1,
            test_wide_power: t1,
            test_wide_precision: t2,
            test_basic_power: t3,
            test_basic_precision: t4,
            test_pincher: t5,
            seconds: r.seconds,
        }
    }
}
