//! A small RGB raster for the project's pictures (label maps here, learning curves in the
//! binary): clipped pixels, discs, rectangles, thick lines, translucent fills, block-font
//! text and PNG output. No drawing library: the pictures need only these.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RasterError {
    /// Writing the file failed.
    #[error("cannot write the picture {}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("cannot encode the picture {}: {source}", .path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        source: png::EncodingError,
    },
}

/// White.
pub const WHITE: [u8; 3] = [255, 255, 255];
/// Black.
pub const BLACK: [u8; 3] = [0, 0, 0];

/// An RGB raster with clipped drawing, white to start with.
#[derive(Debug, Clone)]
pub struct Canvas {
    width: i64,
    height: i64,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A white `width` × `height` canvas.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width: i64::from(width),
            height: i64::from(height),
            rgb: WHITE.repeat(width as usize * height as usize),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> i64 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> i64 {
        self.height
    }

    /// The pixels, row-major RGB.
    pub fn rgb(&self) -> &[u8] {
        &self.rgb
    }

    /// Sets one pixel (outside the canvas: nothing).
    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if (0..self.width).contains(&x) && (0..self.height).contains(&y) {
            let i = 3 * (y * self.width + x) as usize;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Mixes `c` into one pixel with weight `alpha` in [0, 1].
    pub fn blend(&mut self, x: i64, y: i64, c: [u8; 3], alpha: f64) {
        if (0..self.width).contains(&x) && (0..self.height).contains(&y) {
            let i = 3 * (y * self.width + x) as usize;
            for (px, &ck) in self.rgb[i..i + 3].iter_mut().zip(&c) {
                let old = f64::from(*px);
                *px = (old + alpha * (f64::from(ck) - old)).round() as u8;
            }
        }
    }

    /// A filled disc of radius `r` centred at (`cx`, `cy`).
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
        let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
        let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// A filled rectangle.
    pub fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        (y..y + h).for_each(|yy| (x..x + w).for_each(|xx| self.put(xx, yy, c)));
    }

    /// A line `width` pixels thick from (`x0`, `y0`) to (`x1`, `y1`).
    pub fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), width: f64, c: [u8; 3]) {
        let steps = ((x1 - x0).abs().max((y1 - y0).abs()) * 2.0).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            self.disc(x0 + t * (x1 - x0), y0 + t * (y1 - y0), width / 2.0, c);
        }
    }

    /// Fills the column span between `top` and `bottom` at `x` with `c` at `alpha`.
    pub fn fill_span(&mut self, x: i64, top: f64, bottom: f64, c: [u8; 3], alpha: f64) {
        let (a, b) = if top <= bottom {
            (top, bottom)
        } else {
            (bottom, top)
        };
        for y in a.round() as i64..=b.round() as i64 {
            self.blend(x, y, c, alpha);
        }
    }

    /// `text` in the block font at (`x`, `y`), each font pixel `scale` pixels; its width.
    pub fn text(&mut self, text: &str, x: i64, y: i64, scale: i64, c: [u8; 3]) -> i64 {
        let mut lit = Vec::new();
        let w = crate::font::draw_text(text, x, y, scale, |px, py| lit.push((px, py)));
        for (px, py) in lit {
            self.put(px, py, c);
        }
        w
    }

    /// Writes the canvas as an 8-bit RGB PNG (creating the folder).
    pub fn write_png(&self, path: &Path) -> Result<(), RasterError> {
        let io = |source| RasterError::Io {
            path: path.to_path_buf(),
            source,
        };
        let enc = |source| RasterError::Encode {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = File::create(path).map_err(io)?;
        let mut encoder =
            png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(enc)?;
        writer.write_image_data(&self.rgb).map_err(enc)?;
        writer.finish().map_err(enc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawing_is_clipped_and_blending_mixes() {
        let mut c = Canvas::new(10, 5);
        c.put(-1, 0, BLACK);
        c.put(10, 4, BLACK);
        c.rect(8, 3, 5, 5, BLACK);
        assert_eq!(c.rgb().iter().filter(|&&v| v == 0).count(), 3 * 4);
        c.blend(0, 0, BLACK, 0.5);
        assert_eq!(&c.rgb()[..3], &[128, 128, 128]);
        c.line((0.0, 2.0), (9.0, 2.0), 1.0, [255, 0, 0]);
        assert_eq!(&c.rgb()[3 * (2 * 10 + 5)..3 * (2 * 10 + 6)], &[255, 0, 0]);
        assert!(c.text("AZ09.%", 0, 0, 1, BLACK) > 0);
    }
}
