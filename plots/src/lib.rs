//! Pictures for garla's reports, drawn with plotters into an RGB buffer and written as PNG:
//! learning curves ([`draw_curves`]), grasp label maps ([`draw_label_map`]), grids of
//! metric panels against the training-set size ([`draw_panels`]) and grouped bar charts
//! ([`draw_bars`]).

#![warn(missing_docs)]

mod bars;
mod curves;
mod label_map;
mod panels;

use std::path::{Path, PathBuf};
use std::sync::Once;

pub use bars::{BarChart, BarSeries, draw_bars};
pub use curves::{Curve, draw_curves};
pub use label_map::{draw_label_map, label_colour};
pub use panels::{Panel, PanelLine, PanelPoint, draw_panels};

/// Why a picture could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw.
    #[error("nothing to plot: {0}")]
    Empty(String),
    /// The inputs do not fit together.
    #[error("{0}")]
    Mismatch(String),
    /// The image would be too small to show anything.
    #[error("a {width}×{height} image is too small: use at least {min}×{min}")]
    TooSmall {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
        /// The smallest side allowed.
        min: u32,
    },
    /// plotters failed while drawing.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The PNG could not be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// The font family every picture's text uses (DejaVu Sans, registered once).
pub const FONT: &str = "sans-serif";

/// Makes [`FONT`] (DejaVu Sans) known to plotters. Every function here calls it; call it
/// before drawing text with plotters elsewhere (plotters measures text with the fonts
/// registered here, whichever its backend). Idempotent.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        plotters::style::register_font(
            FONT,
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        )
        .unwrap_or_else(|_| panic!("the dejavu crate's DejaVu Sans is a valid font"));
    });
}

fn draw_error<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// Draws a chart's grid, axis names and whole-number tick labels in the crate's style (the
/// learning curves' and the panels').
fn draw_grid(
    chart: &mut plotters::chart::ChartContext<
        '_,
        plotters::backend::BitMapBackend<'_>,
        plotters::coord::cartesian::Cartesian2d<
            plotters::coord::types::RangedCoordf64,
            plotters::coord::types::RangedCoordf64,
        >,
    >,
    x_desc: &str,
    y_desc: &str,
    label_size: u32,
    desc_size: u32,
) -> Result<(), PlotError> {
    use plotters::style::RGBColor;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, label_size))
        .axis_desc_style((FONT, desc_size))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(draw_error)
}

/// Writes an RGB buffer of `width` × `height` as a PNG file (its folder created): every
/// picture of this crate, and `garla-render`'s frames.
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), PlotError> {
    let fail = |message: String| PlotError::Write {
        path: path.to_path_buf(),
        message,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| fail(e.to_string()))?;
    }
    let file = std::fs::File::create(path).map_err(|e| fail(e.to_string()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| fail(e.to_string()))?;
    writer
        .write_image_data(rgb)
        .map_err(|e| fail(e.to_string()))?;
    writer.finish().map_err(|e| fail(e.to_string()))
}

#[cfg(test)]
mod test_support {
    use std::path::Path;

    /// Decodes a PNG written by this crate: (width, height, RGB bytes).
    pub fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// Pixels of exactly colour `c`.
    pub fn count(rgb: &[u8], c: [u8; 3]) -> usize {
        rgb.chunks_exact(3).filter(|p| *p == c).count()
    }

    /// Dark pixels (text, axes) in the rows `rows` of an image `width` wide.
    pub fn dark_in_rows(rgb: &[u8], width: u32, rows: std::ops::Range<u32>) -> usize {
        rgb.chunks_exact(3)
            .enumerate()
            .filter(|(i, p)| {
                let y = (*i as u32) / width;
                rows.contains(&y) && p.iter().all(|&v| v < 90)
            })
            .count()
    }
}
