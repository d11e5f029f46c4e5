//! `garla mmgpd calibrate`: fits the per-type Platt scaling of a trained detector on the
//! validation part of the run that trained it (`garla_mmgpd::calibration`), writes it for a
//! clutter run's `clutter.calibration`, and reports how far each type was off.

use std::fmt::Write as _;
use std::path::Path;

use garla_mmgpd::calibration::Calibration;
use garla_mmgpd::detector_file::TrainedDetector;
use garla_mmgpd::train::validation_predictions;
use garla_mmgpd::{GraspType, MmgpdConfig};

use crate::error::{Context, Result};

/// Fits `detector`'s calibration on the validation part of `config.train`'s split and seed
/// (they must be the ones it was trained with), writes it to `out` and returns it.
pub fn calibrate(config: &MmgpdConfig, detector: &Path, out: &Path) -> Result<Calibration> {
    let trained = TrainedDetector::load(detector)?;
    let data = super::dataset(config)?.0;
    let predictions = validation_predictions(&trained, &data, &config.train)
        .context("scoring the validation part")?;
    let fitted_on = format!(
        "{} on the validation part of its run (train.split = {:?}, train.seed = {}, \
         validation_share = {})",
        detector.display(),
        config.train.split,
        config.train.seed,
        config.train.validation_share
    );
    let calibration = Calibration::fit(fitted_on, &predictions.probabilities, &predictions.labels);
    calibration.save(out)?;
    Ok(calibration)
}

/// The calibration as a table, a type a line.
pub fn calibration_text(calibration: &Calibration) -> String {
    let mut out = format!("fitted on {}\n", calibration.fitted_on);
    out.push_str(
        "type                 candidates  positive  mean p  calibrated  log loss  calibrated      a       b\n",
    );
    for (t, c) in GraspType::ALL.iter().zip(&calibration.per_type) {
        let _ = writeln!(
            out,
            "{:<20} {:>10}  {:>8.3}  {:>6.3}  {:>10.3}  {:>8.3}  {:>10.3}  {:>5.2}  {:>6.2}",
            t.name(),
            c.candidates,
            c.positive_rate,
            c.mean_probability,
            c.mean_calibrated,
            c.log_loss,
            c.log_loss_calibrated,
            c.scaling.a,
            c.scaling.b
        );
    }
    out
}
