//! Per-type Platt scaling of a trained detector's probabilities, fitted on its own run's
//! validation part: an investigation option, not the seed's method (issue 25 item 7).
//!
//! 5Type picks the most probable (candidate, type) pair across all five types, so it trusts
//! that 0.8 means the same for a pincher as for a basic precision grasp. The second clutter
//! run found it does not (basic precision scored 0.83 on average and held 36 % of the time,
//! the pincher 0.72 and 48 %). Platt scaling, `p' = σ(a·logit(p) + b)` with `(a, b)` per type
//! fitted by maximum likelihood, is the standard correction; it keeps each type's order, so
//! it changes only how types are ranked against each other (1Type's choices stay the same).
//! It is fitted on the validation part of the detector's training run (never on clutter
//! piles or the test part), and a clutter run uses it only when `clutter.calibration` names
//! the file `garla mmgpd calibrate` wrote.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::detector::TYPES;

/// One type's scaling: `p' = σ(a·logit(p) + b)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlattScaling {
    /// The slope on the logit (1: unchanged).
    pub a: f64,
    /// The offset (0: unchanged).
    pub b: f64,
}

impl PlattScaling {
    /// No change.
    pub const IDENTITY: PlattScaling = PlattScaling { a: 1.0, b: 0.0 };

    /// The scaled probability of `p`.
    pub fn apply(&self, p: f32) -> f32 {
        sigmoid(self.a * logit(f64::from(p)) + self.b) as f32
    }

    /// The maximum-likelihood scaling of `probabilities` to `labels`, by Newton's method on
    /// the mean log loss (a tiny ridge keeps it finite where the labels are all one way).
    pub fn fit(probabilities: &[f32], labels: &[bool]) -> PlattScaling {
        let x: Vec<f64> = probabilities.iter().map(|&p| logit(f64::from(p))).collect();
        let n = x.len().max(1) as f64;
        let ridge = 1e-6;
        let (mut a, mut b) = (1.0, 0.0);
        for _ in 0..100 {
            let (mut ga, mut gb, mut haa, mut hab, mut hbb) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (&xi, &yi) in x.iter().zip(labels) {
                let p = sigmoid(a * xi + b);
                let r = p - f64::from(u8::from(yi));
                let w = p * (1.0 - p);
                ga += r * xi;
                gb += r;
                haa += w * xi * xi;
                hab += w * xi;
                hbb += w;
            }
            let (ga, gb) = (ga / n + ridge * (a - 1.0), gb / n + ridge * b);
            let (haa, hab, hbb) = (haa / n + ridge, hab / n, hbb / n + ridge);
            let det = haa * hbb - hab * hab;
            if det <= 0.0 {
                break;
            }
            let da = (hbb * ga - hab * gb) / det;
            let db = (haa * gb - hab * ga) / det;
            a -= da;
            b -= db;
            if da.abs().max(db.abs()) < 1e-10 {
                break;
            }
        }
        PlattScaling { a, b }
    }
}

/// One type's fit, with how the validation part looks before and after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeCalibration {
    /// The scaling.
    pub scaling: PlattScaling,
    /// Validation candidates scored (every candidate was attempted with every type).
    pub candidates: usize,
    /// The share that held.
    pub positive_rate: f64,
    /// The mean predicted probability before scaling.
    pub mean_probability: f64,
    /// The mean after.
    pub mean_calibrated: f64,
    /// The mean log loss before scaling.
    pub log_loss: f64,
    /// The mean log loss after.
    pub log_loss_calibrated: f64,
}

/// A detector's five scalings, with what they were fitted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// What the fit saw, for a reader (e.g. the detector's file, split and seed).
    pub fitted_on: String,
    /// Per type, in the seed's T1–T5 order.
    pub per_type: Vec<TypeCalibration>,
}

impl Calibration {
    /// Fits each type's scaling on `probabilities` and `labels` (one row per candidate).
    pub fn fit(
        fitted_on: impl Into<String>,
        probabilities: &[[f32; TYPES]],
        labels: &[[bool; TYPES]],
    ) -> Calibration {
        let per_type = (0..TYPES)
            .map(|t| {
                let p: Vec<f32> = probabilities.iter().map(|row| row[t]).collect();
                let y: Vec<bool> = labels.iter().map(|row| row[t]).collect();
                let scaling = PlattScaling::fit(&p, &y);
                let after: Vec<f32> = p.iter().map(|&v| scaling.apply(v)).collect();
                let n = p.len().max(1) as f64;
                let mean = |v: &[f32]| v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
                TypeCalibration {
                    scaling,
                    candidates: p.len(),
                    positive_rate: y.iter().filter(|&&l| l).count() as f64 / n,
                    mean_probability: mean(&p),
                    mean_calibrated: mean(&after),
                    log_loss: log_loss(&p, &y),
                    log_loss_calibrated: log_loss(&after, &y),
                }
            })
            .collect();
        Calibration {
            fitted_on: fitted_on.into(),
            per_type,
        }
    }

    /// The scaled probabilities of one candidate.
    pub fn apply(&self, p: [f32; TYPES]) -> [f32; TYPES] {
        std::array::from_fn(|t| self.per_type[t].scaling.apply(p[t]))
    }

    /// Writes the calibration as JSON.
    pub fn save(&self, path: &Path) -> Result<(), MmgpdError> {
        let text = serde_json::to_string_pretty(self).expect("a calibration serialises");
        std::fs::write(path, text).map_err(|e| MmgpdError::File {
            path: path.to_path_buf(),
            problem: format!("cannot be written: {e}"),
        })
    }

    /// Reads what [`Calibration::save`] wrote; another file, or one of another type count,
    /// is an error naming it.
    pub fn load(path: &Path) -> Result<Calibration, MmgpdError> {
        let fail = |problem: String| MmgpdError::File {
            path: path.to_path_buf(),
            problem,
        };
        let text = std::fs::read_to_string(path).map_err(|e| {
            fail(format!(
                "cannot be read ({e}); write one with `garla mmgpd calibrate --out FILE`"
            ))
        })?;
        let calibration: Calibration = serde_json::from_str(&text).map_err(|e| {
            fail(format!(
                "is not a calibration `garla mmgpd calibrate` wrote: {e}"
            ))
        })?;
        let bad = calibration.per_type.len() != TYPES
            || calibration
                .per_type
                .iter()
                .any(|t| !(t.scaling.a.is_finite() && t.scaling.b.is_finite()));
        if bad {
            return Err(fail(format!(
                "must hold {TYPES} finite scalings (it holds {}); calibrate again",
                calibration.per_type.len()
            )));
        }
        Ok(calibration)
    }
}

fn logit(p: f64) -> f64 {
    let p = p.clamp(1e-6, 1.0 - 1e-6);
    (p / (1.0 - p)).ln()
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

fn log_loss(p: &[f32], y: &[bool]) -> f64 {
    let n = p.len().max(1) as f64;
    p.iter()
        .zip(y)
        .map(|(&p, &y)| {
            let p = f64::from(p).clamp(1e-6, 1.0 - 1e-6);
            -if y { p.ln() } else { (1.0 - p).ln() }
        })
        .sum::<f64>()
        / n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Probabilities spread over (0, 1) and labels whose true rate at each is
    /// `σ(a·logit(p) + b)`, drawn without randomness: at each of 99 probabilities, 200
    /// labels with the true rate's share positive.
    fn labelled(a: f64, b: f64) -> (Vec<f32>, Vec<bool>) {
        let (mut p, mut y) = (Vec::new(), Vec::new());
        for i in 1..100 {
            let q = i as f64 / 100.0;
            let positives = (200.0 * sigmoid(a * logit(q) + b)).round() as usize;
            for k in 0..200 {
                p.push(q as f32);
                y.push(k < positives);
            }
        }
        (p, y)
    }

    #[test]
    fn the_fit_recovers_a_known_scaling_and_leaves_a_calibrated_detector_alone() {
        let (p, y) = labelled(0.6, -0.8);
        let fit = PlattScaling::fit(&p, &y);
        assert!(
            (fit.a - 0.6).abs() < 0.02 && (fit.b + 0.8).abs() < 0.02,
            "{fit:?}"
        );
        let (p, y) = labelled(1.0, 0.0);
        let fit = PlattScaling::fit(&p, &y);
        assert!((fit.a - 1.0).abs() < 0.02 && fit.b.abs() < 0.02, "{fit:?}");
        // By hand: a = 2, b = 0 maps 0.75 (logit ln 3) to 9 / 10.
        let doubled = PlattScaling { a: 2.0, b: 0.0 };
        assert!((doubled.apply(0.75) - 0.9).abs() < 1e-6);
        assert_eq!(PlattScaling::IDENTITY.apply(0.3), 0.3);
    }

    #[test]
    fn an_over_confident_type_is_brought_down_and_its_loss_falls() {
        // Type 3 (basic precision) says 0.8 where a third hold; the others are calibrated.
        let mut probabilities = Vec::new();
        let mut labels = Vec::new();
        for k in 0..300 {
            let p = [0.5, 0.5, 0.5, 0.8, 0.5];
            probabilities.push(p);
            labels.push([k % 2 == 0, k % 2 == 0, k % 2 == 0, k % 3 == 0, k % 2 == 0]);
        }
        let c = Calibration::fit("by hand", &probabilities, &labels);
        let basic_precision = &c.per_type[3];
        assert!((basic_precision.mean_calibrated - 1.0 / 3.0).abs() < 0.01);
        assert!(basic_precision.log_loss_calibrated < basic_precision.log_loss);
        assert!(c.apply([0.8; TYPES])[3] < c.apply([0.5; TYPES])[0]);
    }

    #[test]
    fn a_file_of_another_kind_or_type_count_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let missing = Calibration::load(&dir.path().join("none.json")).unwrap_err();
        assert!(
            missing.to_string().contains("garla mmgpd calibrate"),
            "{missing}"
        );
        let four = dir.path().join("four.json");
        let c = Calibration::fit("x", &[[0.5; TYPES]], &[[true; TYPES]]);
        let mut shorter = c.clone();
        shorter.per_type.pop();
        shorter.save(&four).unwrap();
        let error = Calibration::load(&four).unwrap_err().to_string();
        assert!(
            error.contains("must hold 5") && error.contains("four.json"),
            "{error}"
        );
        let saved = dir.path().join("c.json");
        c.save(&saved).unwrap();
        assert_eq!(Calibration::load(&saved).unwrap(), c);
    }
}
