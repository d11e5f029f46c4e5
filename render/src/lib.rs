//! Headless pictures of garla's MuJoCo scenes: a [`SceneRenderer`] draws a state of a model
//! offscreen through EGL (Mesa's software device where there is no GPU), a [`Frame`] takes a
//! caption and becomes a PNG, a [`GifVideo`] strings frames into an animation, and
//! [`Glyph`]s draw grasp candidates as small grippers in the scene. Playing an episode is not
//! here (`garla_run::render` drives it); this crate only draws.

#![warn(missing_docs)]

mod error;
mod frame;
mod glyph;
mod scene;
mod video;

pub use error::{EGL_PACKAGES, RenderError, Result};
pub use frame::{Frame, PixelRegion};
pub use glyph::{GEOMS_PER_GLYPH, Glyph, success_colour};
pub use scene::{SceneRenderer, View, camera_names};
pub use video::{GifVideo, gif_frame_count};
