//! Frames written as an animated GIF (the `gif` crate: pure Rust, no system codec), each
//! shown for the control period, looping. After the first, a frame stores only the pixels
//! that changed: the others are transparent over the frame before (kept, not disposed).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::error::{RenderError, Result};
use crate::frame::Frame;

/// NeuQuant's sampling factor for each frame's 256-colour palette (1 best, 30 fastest); 10 is
/// the `gif` crate's own default.
const QUANTIZE_SPEED: i32 = 10;

/// An animated GIF being written.
pub struct GifVideo {
    path: PathBuf,
    encoder: gif::Encoder<BufWriter<File>>,
    width: u32,
    height: u32,
    delay_centiseconds: u16,
    frames: usize,
    /// The RGB of the frame before, to find the pixels that did not change.
    previous: Option<Vec<u8>>,
}

impl std::fmt::Debug for GifVideo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GifVideo")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl GifVideo {
    /// Starts `path` (its folder created) for frames of `width` × `height`, each shown for
    /// `frame_seconds` (GIF counts in hundredths of a second: rounded, at least 1).
    pub fn create(path: &Path, width: u32, height: u32, frame_seconds: f64) -> Result<Self> {
        let fail = |message: String| RenderError::Write {
            path: path.to_path_buf(),
            message,
        };
        let (w, h) = (
            u16::try_from(width)
                .map_err(|_| fail(format!("a GIF is at most 65535 wide, not {width}")))?,
            u16::try_from(height)
                .map_err(|_| fail(format!("a GIF is at most 65535 high, not {height}")))?,
        );
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| fail(e.to_string()))?;
        }
        let file = File::create(path).map_err(|e| fail(e.to_string()))?;
        let mut encoder =
            gif::Encoder::new(BufWriter::new(file), w, h, &[]).map_err(|e| fail(e.to_string()))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| fail(e.to_string()))?;
        Ok(GifVideo {
            path: path.to_path_buf(),
            encoder,
            width,
            height,
            delay_centiseconds: (frame_seconds * 100.0).round().clamp(1.0, 65535.0) as u16,
            frames: 0,
            previous: None,
        })
    }

    /// Appends one frame (of the video's size).
    pub fn push(&mut self, frame: &Frame) -> Result<()> {
        if frame.width != self.width || frame.height != self.height {
            return Err(RenderError::FrameSize {
                index: self.frames,
                got_width: frame.width,
                got_height: frame.height,
                width: self.width,
                height: self.height,
            });
        }
        // Unchanged pixels transparent (alpha 0): the encoder gives them one palette entry,
        // whose long runs LZW packs into little.
        let mut rgba: Vec<u8> = Vec::with_capacity(frame.rgb.len() / 3 * 4);
        match &self.previous {
            Some(before) => {
                for (now, was) in frame.rgb.chunks_exact(3).zip(before.chunks_exact(3)) {
                    let alpha = if now == was { 0 } else { 0xFF };
                    rgba.extend_from_slice(&[now[0], now[1], now[2], alpha]);
                }
            }
            None => {
                for now in frame.rgb.chunks_exact(3) {
                    rgba.extend_from_slice(&[now[0], now[1], now[2], 0xFF]);
                }
            }
        }
        let mut gif_frame = gif::Frame::from_rgba_speed(
            self.width as u16,
            self.height as u16,
            &mut rgba,
            QUANTIZE_SPEED,
        );
        gif_frame.delay = self.delay_centiseconds;
        gif_frame.dispose = gif::DisposalMethod::Keep;
        self.encoder
            .write_frame(&gif_frame)
            .map_err(|e| RenderError::Write {
                path: self.path.clone(),
                message: e.to_string(),
            })?;
        self.frames += 1;
        self.previous = Some(frame.rgb.clone());
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Finishes the file: the number of frames it holds.
    pub fn finish(self) -> Result<usize> {
        let frames = self.frames;
        let path = self.path.clone();
        let fail = |message: String| RenderError::Write {
            path: path.clone(),
            message,
        };
        let mut writer = self.encoder.into_inner().map_err(|e| fail(e.to_string()))?;
        std::io::Write::flush(&mut writer).map_err(|e| fail(e.to_string()))?;
        Ok(frames)
    }
}

/// The number of frames in the GIF at `path` and its size (for tests and checks).
pub fn gif_frame_count(path: &Path) -> Result<(usize, u32, u32)> {
    let fail = |message: String| RenderError::Write {
        path: path.to_path_buf(),
        message: format!("cannot read it back: {message}"),
    };
    let file = File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options.read_info(file).map_err(|e| fail(e.to_string()))?;
    let (width, height) = (u32::from(decoder.width()), u32::from(decoder.height()));
    let mut frames = 0;
    while decoder
        .read_next_frame()
        .map_err(|e| fail(e.to_string()))?
        .is_some()
    {
        frames += 1;
    }
    Ok((frames, width, height))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_video_reads_back_with_its_frames_and_size() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.gif");
        let mut video = GifVideo::create(&path, 32, 24, 0.05).unwrap();
        for shade in [0u8, 128, 255] {
            video
                .push(&Frame {
                    width: 32,
                    height: 24,
                    rgb: vec![shade; 32 * 24 * 3],
                })
                .unwrap();
        }
        assert_eq!(video.finish().unwrap(), 3);
        assert_eq!(gif_frame_count(&path).unwrap(), (3, 32, 24));
    }

    #[test]
    fn a_frame_that_changes_a_few_pixels_reads_back_as_the_whole_picture() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.gif");
        let mut first = vec![0u8; 32 * 24 * 3];
        for (i, v) in first.iter_mut().enumerate() {
            *v = (i % 7 * 30) as u8;
        }
        let mut second = first.clone();
        second[..6].copy_from_slice(&[255, 0, 0, 255, 0, 0]);
        let mut video = GifVideo::create(&path, 32, 24, 0.02).unwrap();
        for rgb in [&first, &second] {
            video
                .push(&Frame {
                    width: 32,
                    height: 24,
                    rgb: rgb.clone(),
                })
                .unwrap();
        }
        video.finish().unwrap();
        // Decode and composite as a viewer does.
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options.read_info(File::open(&path).unwrap()).unwrap();
        let mut canvas = vec![0u8; 32 * 24 * 4];
        let mut pictures = Vec::new();
        while let Some(f) = decoder.read_next_frame().unwrap() {
            assert_eq!((f.left, f.top, f.width, f.height), (0, 0, 32, 24));
            for (c, p) in canvas.chunks_exact_mut(4).zip(f.buffer.chunks_exact(4)) {
                if p[3] != 0 {
                    c.copy_from_slice(p);
                }
            }
            let rgb: Vec<u8> = canvas
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect();
            pictures.push(rgb);
        }
        // At most 256 colours per frame: these pictures have 7 grey levels and red, exact.
        assert_eq!(pictures, [first, second]);
    }

    #[test]
    fn a_frame_of_another_size_is_refused_with_both_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let mut video = GifVideo::create(&dir.path().join("v.gif"), 32, 24, 0.05).unwrap();
        let err = video
            .push(&Frame {
                width: 16,
                height: 16,
                rgb: vec![0; 16 * 16 * 3],
            })
            .unwrap_err();
        assert!(err.to_string().contains("16x16") && err.to_string().contains("32x24"));
    }

    #[test]
    fn an_unwritable_path_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("file");
        std::fs::write(&blocker, b"x").unwrap();
        let err = GifVideo::create(&blocker.join("v.gif"), 32, 24, 0.05).unwrap_err();
        assert!(err.to_string().contains("v.gif"), "{err}");
    }
}
