//! Label maps as PNG (pure Rust): the cloud in light grey, candidates as coloured discs.
//!
//! View: the cloud's best-fitting plane. Points (and candidate positions) are projected on
//! the two principal axes of the cloud's covariance, the largest to the right and the middle
//! one up, each axis signed so that its largest component is positive; the scale is equal on
//! both axes. A legend with each label's count sits in a band at the top.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::candidate::Candidate;
use crate::cloud::{CloudError, PointCloud};
use crate::font::draw_text;
use crate::normals::sorted_eigen;
use crate::raster::{Canvas, RasterError};

/// What happened when a candidate was tried.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Label {
    /// The grasp held and the task succeeded (green).
    Success,
    /// The grasp or the task failed (red).
    Failure,
    /// The arm cannot reach it (blue).
    Unreachable,
    /// Not tried (grey).
    Unlabelled,
}

impl Label {
    /// Every label, in legend order.
    pub const ALL: [Label; 4] = [
        Label::Success,
        Label::Failure,
        Label::Unreachable,
        Label::Unlabelled,
    ];

    /// The disc colour, RGB.
    pub fn colour(self) -> [u8; 3] {
        match self {
            Label::Success => [0, 170, 0],
            Label::Failure => [220, 20, 20],
            Label::Unreachable => [30, 80, 255],
            Label::Unlabelled => [110, 110, 110],
        }
    }

    fn name(self) -> &'static str {
        match self {
            Label::Success => "SUCCESS",
            Label::Failure => "FAILURE",
            Label::Unreachable => "UNREACHABLE",
            Label::Unlabelled => "UNLABELLED",
        }
    }
}

/// Why a label map could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The cloud is unusable.
    #[error(transparent)]
    Cloud(#[from] CloudError),
    /// `labels` must have one entry per candidate.
    #[error(
        "{labels} labels for {candidates} candidates: pass one label per candidate (Unlabelled for untried ones)"
    )]
    LabelCount {
        /// Candidates given.
        candidates: usize,
        /// Labels given.
        labels: usize,
    },
    /// The image would be too small to show anything.
    #[error("a {width}×{height} image is too small: use at least 32×32")]
    TooSmall {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// Writing the picture failed.
    #[error(transparent)]
    Raster(#[from] RasterError),
}

const CLOUD: [u8; 3] = [205, 205, 205];

/// The cloud's best-fitting plane: (origin, right axis, up axis).
fn view_axes(cloud: &PointCloud) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let mean = cloud.centroid();
    let mut cov = Matrix3::zeros();
    for p in &cloud.points {
        let d = p - mean;
        cov += d * d.transpose();
    }
    let (_, v) = sorted_eigen(&cov);
    (mean, v[2], v[1])
}

/// Draws the label map of `candidates` (coloured by `labels`, one per candidate) over the
/// cloud and writes it to `path` as an RGB PNG of `width` × `height` pixels.
pub fn render_labels(
    cloud: &PointCloud,
    candidates: &[Candidate],
    labels: &[Label],
    path: &Path,
    width: u32,
    height: u32,
) -> Result<(), RenderError> {
    cloud.validate()?;
    if candidates.len() != labels.len() {
        return Err(RenderError::LabelCount {
            candidates: candidates.len(),
            labels: labels.len(),
        });
    }
    if width < 32 || height < 32 {
        return Err(RenderError::TooSmall { width, height });
    }
    let mut canvas = Canvas::new(width, height);
    let scale = if width >= 480 && height >= 240 { 2 } else { 1 };
    let legend_h = if height >= 120 && width >= 160 {
        4 * 7 * scale + 8
    } else {
        0
    };

    let (origin, right, up) = view_axes(cloud);
    let project = |p: &Vector3<f64>| ((p - origin).dot(&right), (p - origin).dot(&up));
    let all: Vec<(f64, f64)> = cloud
        .points
        .iter()
        .chain(candidates.iter().map(|c| &c.position))
        .map(project)
        .collect();
    let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(u, v) in &all {
        (umin, umax, vmin, vmax) = (umin.min(u), umax.max(u), vmin.min(v), vmax.max(v));
    }
    let margin = 0.06 * f64::from(width.min(height));
    let (pw, ph) = (
        f64::from(width) - 2.0 * margin,
        f64::from(height) - legend_h as f64 - 2.0 * margin,
    );
    let span = ((umax - umin) / pw).max((vmax - vmin) / ph).max(1e-9);
    let (cu, cv) = ((umin + umax) / 2.0, (vmin + vmax) / 2.0);
    let to_px = |(u, v): (f64, f64)| {
        (
            f64::from(width) / 2.0 + (u - cu) / span,
            legend_h as f64 + margin + ph / 2.0 - (v - cv) / span,
        )
    };

    let dot = if width.min(height) >= 400 { 1.0 } else { 0.6 };
    for &uv in &all[..cloud.len()] {
        let (x, y) = to_px(uv);
        canvas.disc(x, y, dot, CLOUD);
    }
    let r = (f64::from(width.min(height)) / 110.0).max(2.0);
    for (&uv, label) in all[cloud.len()..].iter().zip(labels) {
        let (x, y) = to_px(uv);
        canvas.disc(x, y, r, label.colour());
    }

    if legend_h > 0 {
        for (row, label) in Label::ALL.iter().enumerate() {
            let y = 4 + row as i64 * 7 * scale;
            let n = labels.iter().filter(|l| *l == label).count();
            canvas.rect(4, y, 5 * scale, 5 * scale, label.colour());
            let text = format!("{} {n}", label.name());
            let mut lit = Vec::new();
            draw_text(&text, 4 + 7 * scale, y, scale, |x, y| lit.push((x, y)));
            lit.into_iter()
                .for_each(|(x, y)| canvas.put(x, y, [0, 0, 0]));
        }
    }
    Ok(canvas.write_png(path)?)
}

#[cfg(test)]
#[path = "render_tests.rs"]
mod tests;
