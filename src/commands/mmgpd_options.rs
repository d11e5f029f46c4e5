//! The options of the `garla mmgpd` subcommands (clap); `mmgpd.rs` runs them.

use std::path::PathBuf;

use clap::{Args, Subcommand};

/// A config and a trained detector, the committed one by default.
#[derive(Debug, Args)]
pub struct CommittedDetector {
    /// Chapter-3 config (default: the shipped configs/mmgpd.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The detector file.
    #[arg(
        long,
        default_value = "docs/results/mmgpd/train/combined-random-seed0.detector"
    )]
    pub detector: PathBuf,
}

/// The `garla mmgpd` subcommands and their options.
#[derive(Debug, Subcommand)]
pub enum MmgpdCommand {
    /// Builds (or loads from its cache, resuming a killed build) the labelled attempt
    /// dataset: view pairs of each training object, GEN's candidates, all five grasp types
    /// attempted at each; prints the candidates, attempts and per-type positive rates beside
    /// the seed's.
    Dataset {
        /// Chapter-3 config (default: the shipped configs/mmgpd.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print the report as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Draws each of the five grasp types at a candidate of the built dataset where it held
    /// the object, replayed and drawn once the fingers have closed (the seed's Figure 3.9),
    /// side by side in one PNG; prints each panel's candidate and outcome as JSON.
    Pictures {
        /// Chapter-3 config (default: the shipped configs/mmgpd.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Each panel's width, pixels.
        #[arg(long, default_value_t = 480)]
        width: u32,
        /// Each panel's height, pixels.
        #[arg(long, default_value_t = 360)]
        height: u32,
    },
    /// Trains the detector (the config's [train] table, these options over it) on the dataset
    /// (built first), scoring the validation and test parts after every epoch; prints a JSON
    /// summary with the test scores at the best test epoch and at the validation's choice.
    Train {
        /// Chapter-3 config (default: the shipped configs/mmgpd.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// combined (the seed's MMGPD) or separate.
        #[arg(long)]
        architecture: Option<garla_mmgpd::detector::Architecture>,
        /// random or object.
        #[arg(long)]
        split: Option<garla_mmgpd::train::Split>,
        /// The split's, crops' and weights' seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Passes over the training part.
        #[arg(long)]
        epochs: Option<usize>,
        /// Train on the objects already built (a dataset still being built) instead of
        /// building the rest first.
        #[arg(long)]
        cached_only: bool,
        /// A CSV of the epochs (rewritten after each one).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// A checkpoint written after every epoch; where it holds epochs of this config and
        /// dataset, training goes on from the last of them (a killed run resumes).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Write the detector of the epoch the validation part chose here (for `garla mmgpd
        /// latency` and clutter runs).
        #[arg(long)]
        save: Option<PathBuf>,
    },
    /// Fits a per-type Platt scaling of a trained detector's probabilities on the validation
    /// part of the run that trained it (give that run's --split and --seed), writes it as
    /// JSON for `clutter.calibration`, and prints each type's positive rate, mean
    /// probability and log loss before and after. Not the seed's method: an investigation of
    /// how 5type ranks one type against another.
    Calibrate {
        #[command(flatten)]
        on: CommittedDetector,
        /// The split it was trained on: random or object.
        #[arg(long)]
        split: Option<garla_mmgpd::train::Split>,
        /// The seed it was trained with.
        #[arg(long)]
        seed: Option<u64>,
        /// The calibration file to write.
        #[arg(long)]
        out: PathBuf,
        /// Print the calibration as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Times one grasp decision stage by stage (views, GEN, the five open-hand tests, crops,
    /// detector) on held-out objects: a benchmark that prints medians and ranges.
    Latency {
        /// Chapter-3 config (default: the shipped configs/mmgpd.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// A detector `garla mmgpd train --save` wrote (default: an untrained one of the
        /// config's shape; the time does not depend on the weights).
        #[arg(long)]
        detector: Option<PathBuf>,
        /// Held-out objects to decide on.
        #[arg(long, default_value_t = 3)]
        objects: usize,
        /// Decisions per object, from view pairs spread round it.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Print the report as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Scores a trained detector on singulated held-out objects (shapes it never trained on),
    /// labelled by the dataset's protocol: accuracy, precision, F1, the majority baseline and
    /// each type's mean predicted probability beside its positive rate, as JSON.
    HeldOut {
        #[command(flatten)]
        on: CommittedDetector,
        /// Held-out objects to label.
        #[arg(long, default_value_t = 12)]
        objects: usize,
        /// View pairs per object.
        #[arg(long, default_value_t = 4)]
        view_pairs: usize,
    },
    /// Draws chapter 3's pictures from the committed results: per-type accuracy beside the
    /// seed's Table 3.1, clutter outcomes beside its Table 3.3, 5type's type usage beside its
    /// histogram.
    Figures {
        /// A `garla mmgpd train` report.
        #[arg(
            long,
            default_value = "docs/results/mmgpd/train/combined-random-seed0.json"
        )]
        train: PathBuf,
        /// A `garla mmgpd held-out` report.
        #[arg(long, default_value = "docs/results/mmgpd/held-out-check.json")]
        held_out: PathBuf,
        /// A `garla mmgpd clutter --out` report.
        #[arg(long, default_value = "docs/results/mmgpd/clutter-causes/report.json")]
        clutter: PathBuf,
        /// The folder the PNGs are written to.
        #[arg(long, default_value = "docs/results/mmgpd/figures")]
        out_dir: PathBuf,
    },
    /// Clears cluttered tables (§3.5): each system on the same piles, the arm carrying the
    /// hand, the detector deciding; trials cached as they finish (a stopped run resumes);
    /// prints success rate, attempts and removal rate per system, type usage, failure causes
    /// and the per-pile differences from 5type with 95 % intervals.
    Clutter {
        /// Chapter-3 config (default: the shipped configs/mmgpd.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Piles per system (over [clutter] piles).
        #[arg(long)]
        piles: Option<usize>,
        /// The systems, comma-separated: 5type, 2type, 1type, geometric (5type first).
        #[arg(long, value_delimiter = ',')]
        systems: Option<Vec<String>>,
        /// The detector file (over [clutter] detector).
        #[arg(long)]
        detector: Option<PathBuf>,
        /// Your own objects: a folder of OBJ/STL meshes with an objects.toml of masses (over
        /// [clutter.pile] objects_dir).
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Report the trials already cached, running none (a run still going, so far).
        #[arg(long)]
        cached_only: bool,
        /// Write the whole report (every trial) as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the report as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Tables 3.1 and 3.2 from the finished `garla mmgpd train` reports in a folder: each
    /// split and architecture averaged over its seeds with 95 % intervals, at the best test
    /// epoch (the seed's figure) and at the validation's epoch, beside the seed's.
    Tables {
        /// The folder of train reports (`*.json`).
        #[arg(long, default_value = "docs/results/mmgpd/train")]
        dir: PathBuf,
        /// Epochs a finished run has (fewer: still going, left out).
        #[arg(long, default_value_t = 30)]
        epochs: usize,
        /// Print JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
}
