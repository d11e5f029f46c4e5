//! One rendered picture: RGB bytes, a caption drawn over its top, PNG output.

use std::path::Path;

use plotters::prelude::*;

use crate::error::{RenderError, Result};

/// An RGB picture, rows top to bottom, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height · 3` bytes.
    pub rgb: Vec<u8>,
}

impl Frame {
    /// Draws `lines` of text in white on a dark band across the top of the picture (one
    /// line per row, DejaVu Sans, sized to the picture's height).
    pub fn caption(&mut self, lines: &[String]) -> Result<()> {
        if lines.is_empty() {
            return Ok(());
        }
        garla_plots::register_font();
        let size = (self.height / 26).max(11);
        let band = (lines.len() as u32 * (size + 4) + 6).min(self.height);
        let (width, height) = (self.width, self.height);
        let root = BitMapBackend::with_buffer(&mut self.rgb, (width, height)).into_drawing_area();
        let draw = |e: DrawingAreaErrorKind<_>| RenderError::Draw(format!("caption: {e:?}"));
        root.draw(&Rectangle::new(
            [(0, 0), (width as i32, band as i32)],
            BLACK.mix(0.55).filled(),
        ))
        .map_err(draw)?;
        for (i, line) in lines.iter().enumerate() {
            let y = 4 + i as i32 * (size as i32 + 4);
            root.draw(&Text::new(
                line.as_str(),
                (6, y),
                (garla_plots::FONT, size).into_font().color(&WHITE),
            ))
            .map_err(draw)?;
        }
        root.present().map_err(draw)?;
        Ok(())
    }

    /// Writes the picture as a PNG file (its folder created).
    pub fn save_png(&self, path: &Path) -> Result<()> {
        garla_plots::write_png(path, self.width, self.height, &self.rgb).map_err(|e| {
            RenderError::Write {
                path: path.to_path_buf(),
                message: e.to_string(),
            }
        })
    }

    /// The variance of the pixels' grey levels (0 for a blank picture): what a test checks
    /// to know that something was drawn.
    pub fn grey_variance(&self) -> f64 {
        let greys: Vec<f64> = self
            .rgb
            .chunks_exact(3)
            .map(|p| (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0)
            .collect();
        let n = greys.len().max(1) as f64;
        let mean = greys.iter().sum::<f64>() / n;
        greys.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / n
    }

    /// The share of pixels, in the rectangle `[x0, x1) × [y0, y1)`, whose colour differs
    /// from `other`'s by more than `threshold` in some channel.
    pub fn changed_share(&self, other: &Frame, region: PixelRegion, threshold: u8) -> f64 {
        let mut changed = 0usize;
        let mut total = 0usize;
        for y in region.y0..region.y1.min(self.height).min(other.height) {
            for x in region.x0..region.x1.min(self.width).min(other.width) {
                let i = ((y * self.width + x) * 3) as usize;
                let j = ((y * other.width + x) * 3) as usize;
                total += 1;
                let differs =
                    (0..3).any(|c| self.rgb[i + c].abs_diff(other.rgb[j + c]) > threshold);
                changed += usize::from(differs);
            }
        }
        changed as f64 / total.max(1) as f64
    }
}

/// A rectangle of pixels, `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRegion {
    /// First column.
    pub x0: u32,
    /// One past the last column.
    pub x1: u32,
    /// First row.
    pub y0: u32,
    /// One past the last row.
    pub y1: u32,
}

impl PixelRegion {
    /// The square of half-side `radius` around pixel `(x, y)`, clipped at 0.
    pub fn around(x: u32, y: u32, radius: u32) -> Self {
        PixelRegion {
            x0: x.saturating_sub(radius),
            x1: x + radius + 1,
            y0: y.saturating_sub(radius),
            y1: y + radius + 1,
        }
    }
}
