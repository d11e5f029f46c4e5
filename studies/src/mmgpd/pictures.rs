//! `garla mmgpd pictures`: each of the five grasp types executed at a candidate of the dataset
//! where it held the object (the seed's Figure 3.9), replayed in its object's scene and drawn
//! once the fingers have closed, side by side in one PNG.

use std::path::Path;

use garla_mmgpd::attempt::Outcome;
use garla_mmgpd::dataset::{Example, load_cached, object_scene};
use garla_mmgpd::{GraspType, MmgpdConfig};
use garla_render::{Frame, SceneRenderer, View};
use serde::Serialize;

use crate::error::{Result, bail};

/// One panel of the picture.
#[derive(Debug, Clone, Serialize)]
pub struct Panel {
    /// The type.
    pub grasp_type: GraspType,
    /// The object it grasped.
    pub object: String,
    /// The candidate's index in the object's examples.
    pub candidate: usize,
    /// What the replayed attempt did once the table was gone.
    pub outcome: Outcome,
}

/// Draws the five types to `out` (panels of `width` × `height` pixels from the hand scene's
/// `side` camera), each at the first candidate of the built dataset where the type held its
/// object (or, where none did, its first candidate), and returns the panels.
pub fn pictures(config: &MmgpdConfig, out: &Path, width: u32, height: u32) -> Result<Vec<Panel>> {
    let data = load_cached(&config.dataset)?;
    if data.objects.is_empty() {
        bail!(
            "no object of the dataset is built yet ({}): run `garla mmgpd dataset` with this \
             config first",
            config.dataset.cache_dir.display()
        );
    }
    let specs = config.dataset.object_specs();
    let mut frames: Vec<Frame> = Vec::with_capacity(5);
    let mut panels = Vec::with_capacity(5);
    for t in GraspType::ALL {
        let i = t.index();
        let pick = |held: bool| {
            data.objects.iter().find_map(|o| {
                o.examples
                    .iter()
                    .position(|e| !held || e.outcomes[i] == Outcome::Held)
                    .map(|k| (o, k))
            })
        };
        let Some((object, k)) = pick(true).or_else(|| pick(false)) else {
            bail!("the built dataset holds no candidate");
        };
        let Some(index) = specs.iter().position(|s| s.name == object.object.name) else {
            bail!("{} is not an object of this config", object.object.name);
        };
        let scene = object_scene(&config.dataset, index, &object.object)?;
        let e: &Example = &object.examples[k];
        let (c, rotation) = (e.point(), e.rotation());
        let mut renderer =
            SceneRenderer::new(scene.model().clone(), View::camera("side", width, height))?;
        let mut closed = None;
        let outcome = scene.attempt_observed(t, &c, &rotation, &config.dataset.attempt, |d| {
            closed = Some(renderer.frame(d));
        });
        let mut frame = match closed {
            Some(frame) => frame?,
            None => renderer.frame(&scene.parked_data())?,
        };
        frame.caption(&[
            t.name().to_string(),
            format!("{}, candidate {k}", object.object.name),
            format!("{outcome:?} once the table was gone"),
        ])?;
        frames.push(frame);
        panels.push(Panel {
            grasp_type: t,
            object: object.object.name.clone(),
            candidate: k,
            outcome,
        });
    }
    let row_bytes = 3 * width as usize;
    let mut rgb = Vec::with_capacity(frames.len() * row_bytes * height as usize);
    for row in 0..height as usize {
        for f in &frames {
            rgb.extend_from_slice(&f.rgb[row * row_bytes..(row + 1) * row_bytes]);
        }
    }
    garla_plots::write_png(out, width * frames.len() as u32, height, &rgb)?;
    Ok(panels)
}
