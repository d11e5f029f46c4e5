//! A headless MuJoCo renderer of one model: a camera, its own copy of the state to draw,
//! and spare geoms for grasp glyphs.

#[cfg(test)]
use std::path::Path;
use std::sync::Arc;

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::{MjRenderer, RendererError};
use mujoco_rs::wrappers::mj_model::traits::ModelType;

use crate::error::{RenderError, Result};
use crate::frame::Frame;
use crate::glyph::{GEOMS_PER_GLYPH, Glyph};

/// What a renderer draws: the picture's size and the camera.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct View {
    /// Width in pixels (at most the model's `offwidth`).
    pub width: u32,
    /// Height in pixels (at most the model's `offheight`).
    pub height: u32,
    /// A camera of the model by name; `None`: MuJoCo's free camera over the whole scene.
    pub camera: Option<String>,
    /// Grasp glyphs a picture can hold at most (each [`GEOMS_PER_GLYPH`] geoms).
    pub max_glyphs: usize,
    /// Draw shadows. Off by default: on Mesa's software device they took 80 of a frame's
    /// 90 ms at 480x360 (docs/benchmarks.md, "Rendering").
    pub shadows: bool,
}

impl View {
    /// A `width` × `height` view from the named camera, without glyphs.
    pub fn camera(name: &str, width: u32, height: u32) -> Self {
        View {
            width,
            height,
            camera: Some(name.to_owned()),
            max_glyphs: 0,
            shadows: false,
        }
    }
}

/// Draws states of one MuJoCo model offscreen (EGL; Mesa's software device on a machine
/// without a GPU). It holds an OpenGL context current on the thread that built it: build and
/// use it on one thread.
pub struct SceneRenderer {
    renderer: MjRenderer,
    data: MjData<Arc<MjModel>>,
    view: View,
    glyphs: usize,
}

impl std::fmt::Debug for SceneRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneRenderer")
            .field("view", &self.view)
            .field("glyphs", &self.glyphs)
            .finish_non_exhaustive()
    }
}

impl SceneRenderer {
    /// Opens the headless context and the renderer of `model` for `view`. Fails with
    /// [`RenderError::NoContext`] on a machine without EGL, before MuJoCo is asked for a
    /// context (which would end the process).
    pub fn new(model: Arc<MjModel>, view: View) -> Result<Self> {
        let global = &model.vis().global;
        let (max_width, max_height) = (global.offwidth as u32, global.offheight as u32);
        if view.width < 16 || view.height < 16 || view.width > max_width || view.height > max_height
        {
            return Err(RenderError::Size {
                width: view.width,
                height: view.height,
                max_width,
                max_height,
            });
        }
        let camera = match &view.camera {
            None => MjvCamera::new_free(&model),
            Some(name) => {
                let id = model
                    .name_to_id(MjtObjBase::mjOBJ_CAMERA, name)
                    .ok_or_else(|| RenderError::NoCamera {
                        name: name.clone(),
                        available: camera_names(&model).join(", "),
                    })?;
                MjvCamera::new_fixed(id)
            }
        };
        // Shadows are a property of the rendering context, which MuJoCo makes from the
        // model's visual settings: without them the renderer draws a copy of the model with
        // no shadow map (the same layout, so the states of `model` still copy into it).
        let model = if view.shadows {
            model
        } else {
            let mut copy = (*model).clone();
            copy.vis_mut().quality.shadowsize = 0;
            Arc::new(copy)
        };
        let renderer = MjRenderer::builder()
            .width(view.width)
            .height(view.height)
            .num_visual_user_geom((view.max_glyphs * GEOMS_PER_GLYPH) as u32)
            .camera(camera)
            .build(&model)
            .map_err(|e| match e {
                RendererError::GlutinError(inner) => RenderError::NoContext {
                    detail: inner.to_string(),
                },
                other => RenderError::Draw(format!("{other:?}")),
            })?;
        let data = MjData::new(model);
        Ok(SceneRenderer {
            renderer,
            data,
            view,
            glyphs: 0,
        })
    }

    /// The view it was built for.
    pub fn view(&self) -> &View {
        &self.view
    }

    /// Replaces the glyphs drawn in every later frame (none: `&[]`).
    pub fn set_glyphs(&mut self, glyphs: &[Glyph]) -> Result<()> {
        if glyphs.len() > self.view.max_glyphs {
            return Err(RenderError::TooManyGlyphs {
                wanted: glyphs.len() * GEOMS_PER_GLYPH,
                capacity: self.view.max_glyphs * GEOMS_PER_GLYPH,
            });
        }
        let scene = self.renderer.user_scene_mut();
        scene.clear_geom();
        for glyph in glyphs {
            glyph.add_to(scene);
        }
        self.glyphs = glyphs.len();
        Ok(())
    }

    /// Draws `state` (a state of the renderer's model; copied, not changed).
    pub fn frame<M: ModelType>(&mut self, state: &MjData<M>) -> Result<Frame> {
        state
            .copy_visual_to(&mut self.data)
            .map_err(|_| RenderError::OtherModel)?;
        let draw = |e: RendererError| RenderError::Draw(format!("{e:?}"));
        self.renderer.sync_data(&mut self.data).map_err(draw)?;
        self.renderer.render().map_err(draw)?;
        let rgb = self
            .renderer
            .rgb_flat()
            .ok_or_else(|| RenderError::Draw("RGB rendering is off".into()))?
            .to_vec();
        Ok(Frame {
            width: self.view.width,
            height: self.view.height,
            rgb,
        })
    }
}

/// The names of `model`'s cameras, in id order (unnamed ones as `#id`).
pub fn camera_names(model: &MjModel) -> Vec<String> {
    (0..model.ffi().ncam as usize)
        .map(|id| {
            model
                .id_to_name(MjtObjBase::mjOBJ_CAMERA, id)
                .map_or_else(|| format!("#{id}"), str::to_owned)
        })
        .collect()
}

#[cfg(test)]
#[path = "scene_tests.rs"]
mod tests;
