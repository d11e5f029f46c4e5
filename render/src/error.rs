//! What can go wrong while rendering, each message saying how to fix it.

use std::path::PathBuf;

/// The Debian packages of a headless OpenGL context (EGL with Mesa's software device).
pub const EGL_PACKAGES: &str = "libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1";

/// An error of `garla-render`.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No headless OpenGL context could be opened.
    #[error(
        "cannot open a headless OpenGL context through EGL ({detail}): install the EGL and \
         Mesa packages ({EGL_PACKAGES} on Debian; `bash scripts/setup.sh` installs them), or \
         check that LD_LIBRARY_PATH does not hide them"
    )]
    NoContext {
        /// What EGL or glutin answered.
        detail: String,
    },
    /// The model has no camera of that name.
    #[error("the scene has no camera named {name:?}; its cameras are: {available}")]
    NoCamera {
        /// The name asked for.
        name: String,
        /// The model's camera names, comma-separated.
        available: String,
    },
    /// A width or height of zero, or larger than the model's offscreen buffer.
    #[error(
        "a frame of {width}x{height} does not fit: both sides must be ≥ 16 and at most the \
         model's offscreen buffer ({max_width}x{max_height}, <visual><global offwidth \
         offheight>)"
    )]
    Size {
        /// The width asked for.
        width: u32,
        /// The height asked for.
        height: u32,
        /// The model's offscreen width.
        max_width: u32,
        /// The model's offscreen height.
        max_height: u32,
    },
    /// The state to draw belongs to another model.
    #[error("the state to draw belongs to another MuJoCo model than the renderer's")]
    OtherModel,
    /// Too many glyphs for the scene's spare geoms.
    #[error("{wanted} glyph geoms asked for, but the renderer has room for {capacity}")]
    TooManyGlyphs {
        /// Geoms the glyphs need.
        wanted: usize,
        /// Geoms the renderer was built with.
        capacity: usize,
    },
    /// MuJoCo's renderer failed while drawing.
    #[error("MuJoCo's renderer failed: {0}")]
    Draw(String),
    /// A frame of another size than the video's first.
    #[error("frame {index} is {got_width}x{got_height}, but the video is {width}x{height}")]
    FrameSize {
        /// The frame's index in the video.
        index: usize,
        /// Its width.
        got_width: u32,
        /// Its height.
        got_height: u32,
        /// The video's width.
        width: u32,
        /// The video's height.
        height: u32,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {message} (check that its folder exists and is writable)")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// `Result` with a [`RenderError`].
pub type Result<T, E = RenderError> = std::result::Result<T, E>;
