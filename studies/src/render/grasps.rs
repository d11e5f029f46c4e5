//! `garla render-grasps`: a run's grasp candidates drawn in the task's scene as small
//! grippers (the seed's Figures 3.4 and 4.7), coloured by what is known of them at a
//! checkpoint — the policy's ground truth (`--truth`, `garla truth`'s CSV) or the run's
//! classifier's predicted success — with the top k, the grasps the selector would pick
//! first, in blue.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use garla_envs::osc::Pose;
use garla_envs::{ArmStart, CacheUse, EnvConfig, ManipulationEnv};
use garla_render::{Glyph, SceneRenderer, View, success_colour};
use garla_run::render::classifier_ranking;
use garla_run::setup::task_setup_with;
use serde::Serialize;

use crate::error::{Result, bail};
use crate::truth::{OpenedCheckpoint, open_checkpoint, read_rows};

/// The colour of the top-k glyphs.
pub const TOP_COLOUR: [f32; 4] = [0.1, 0.35, 1.0, 1.0];
/// The colour of every glyph while nothing is known of the grasps (an untrained classifier
/// and no `--truth`).
pub const UNKNOWN_COLOUR: [f32; 4] = [0.6, 0.6, 0.6, 1.0];

/// The options of `garla render-grasps`.
#[derive(Debug, Clone, clap::Args)]
pub struct GraspsPictureOptions {
    /// The run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// A checkpoint folder of that run (default: its newest).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Colour by this ground truth (`garla truth`'s CSV) instead of the classifier.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// How many of the best-rated grasps to draw in blue (0: none).
    #[arg(long, default_value_t = 10)]
    pub top: usize,
    /// Draw at most this many glyphs (0: all): the top k and an even spread over the rest by
    /// rating, so that every level shows without hiding the part.
    #[arg(long, default_value_t = 200)]
    pub max_glyphs: usize,
    /// A camera of the task's MJCF.
    #[arg(long, default_value = "grasp")]
    pub camera: String,
    /// Draw shadows (about 8x slower on a software renderer).
    #[arg(long)]
    pub shadows: bool,
    /// Width, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Height, pixels.
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// The PNG to write (default: RUN/render/grasps.png).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One grasp's place in the picture.
#[derive(Debug, Clone, Serialize)]
pub struct RatedGrasp {
    /// The candidate's id.
    pub grasp_id: u32,
    /// Its score in [0, 1] (the truth's deterministic success rate or the classifier's
    /// prediction), `None` while nothing is known.
    pub score: Option<f64>,
}

/// What `garla render-grasps` prints.
#[derive(Debug, Clone, Serialize)]
pub struct GraspsPictureReport {
    /// The checkpoint read.
    pub checkpoint: String,
    /// What the colours say.
    pub coloured_by: String,
    /// Feasible candidates.
    pub grasps: usize,
    /// Glyphs drawn (one per candidate drawn).
    pub glyphs: usize,
    /// The top grasps, best first.
    pub top: Vec<RatedGrasp>,
    /// The PNG written.
    pub picture: String,
}

/// Runs `garla render-grasps`.
pub fn run(options: &GraspsPictureOptions) -> Result<GraspsPictureReport> {
    let OpenedCheckpoint {
        config, dir, files, ..
    } = open_checkpoint(&options.run, options.checkpoint.as_deref())?;
    let task = task_setup_with(&config, CacheUse::MustExist)?;
    let table = &task.table;
    let (scores, coloured_by): (Option<HashMap<u32, f64>>, String) = match &options.truth {
        Some(path) => {
            let rows = read_rows(path)?;
            let scores: HashMap<u32, f64> = rows
                .iter()
                .map(|r| (r.grasp_id, r.deterministic_rate))
                .collect();
            if let Some(id) = table
                .ids()
                .iter()
                .find(|&&id| !scores.contains_key(&(id as u32)))
            {
                bail!(
                    "{} has no row for grasp {id} of the run's candidates: pass the ground \
                     truth of this run (`garla truth --run {}`)",
                    path.display(),
                    options.run.display()
                );
            }
            let by = format!("deterministic success in {}", path.display());
            (Some(scores), by)
        }
        None => match classifier_ranking(&files.classifier, table)? {
            Some(ranked) => (
                Some(
                    ranked
                        .into_iter()
                        .map(|(id, p)| (id, f64::from(p)))
                        .collect(),
                ),
                "the classifier's predicted success".into(),
            ),
            None => (
                None,
                "nothing (the classifier is untrained at this checkpoint)".into(),
            ),
        },
    };
    let mut rated: Vec<RatedGrasp> = table
        .ids()
        .iter()
        .map(|&id| RatedGrasp {
            grasp_id: id as u32,
            score: scores.as_ref().map(|s| s[&(id as u32)]),
        })
        .collect();
    rated.sort_by(|a, b| {
        b.score
            .unwrap_or(0.0)
            .total_cmp(&a.score.unwrap_or(0.0))
            .then(a.grasp_id.cmp(&b.grasp_id))
    });
    let top = if scores.is_some() {
        options.top.min(rated.len())
    } else {
        0
    };
    let drawn = spread(rated.len(), top, options.max_glyphs);
    // Worst first, so that the best glyphs (and the top k, last) are drawn over the others.
    let glyphs: Vec<Glyph> = drawn
        .iter()
        .rev()
        .map(|&rank| {
            let r = &rated[rank];
            let pose = table
                .get(u64::from(r.grasp_id))
                .expect("ids from the table")
                .world_pose;
            let rgba = match r.score {
                _ if rank < top => TOP_COLOUR,
                Some(p) => success_colour(p),
                None => UNKNOWN_COLOUR,
            };
            glyph_at(&pose, rgba)
        })
        .collect();
    let mut caption = vec![
        format!(
            "{} · {} of {} grasps · colour: {}",
            config.env.task.name(),
            glyphs.len(),
            rated.len(),
            coloured_by
        ),
        "red 0 → yellow → green 1".to_owned(),
    ];
    if top > 0 {
        caption[1].push_str(&format!(" · blue: the {top} rated best"));
    }
    let out = options
        .out
        .clone()
        .unwrap_or_else(|| options.run.join("render").join("grasps.png"));
    let view = View {
        shadows: options.shadows,
        ..View::camera(&options.camera, options.width, options.height)
    };
    draw_glyph_scene(&config.env, &glyphs, view, &caption, &out)?;
    Ok(GraspsPictureReport {
        checkpoint: dir.display().to_string(),
        coloured_by,
        grasps: rated.len(),
        glyphs: glyphs.len(),
        top: rated.into_iter().take(top).collect(),
        picture: out.display().to_string(),
    })
}

/// A glyph for the grasp at `pose` (world frame: hand x closing, z approach).
pub fn glyph_at(pose: &Pose, rgba: [f32; 4]) -> Glyph {
    let axes = pose.rotation.matrix();
    Glyph {
        centre: pose.position,
        closing: axes.column(0).into_owned(),
        approach: axes.column(2).into_owned(),
        rgba,
    }
}

/// Draws `glyphs` in the scene of the task `env` with the arm at home, from `view` (its
/// `max_glyphs` is set here), with `caption`, into the PNG `out`: `garla render-grasps` and
/// `garla grasps --scene`.
pub fn draw_glyph_scene(
    env: &EnvConfig,
    glyphs: &[Glyph],
    view: View,
    caption: &[String],
    out: &Path,
) -> Result<()> {
    let mut env = ManipulationEnv::new(env.clone())?;
    env.reset_to(&ArmStart::home(-1.0), 0)?;
    let view = View {
        max_glyphs: glyphs.len(),
        ..view
    };
    let mut renderer = SceneRenderer::new(env.shared_model(), view)?;
    renderer.set_glyphs(glyphs)?;
    let mut frame = renderer.frame(env.data())?;
    frame.caption(caption)?;
    frame.save_png(out)?;
    Ok(())
}

/// The ranks (0 = best) to draw of `n`: the first `top`, then the rest evenly spread so that
/// at most `max` are drawn in all (`max` 0: all).
pub fn spread(n: usize, top: usize, max: usize) -> Vec<usize> {
    if max == 0 || n <= max {
        return (0..n).collect();
    }
    let top = top.min(max);
    let rest = max - top;
    let mut ranks: Vec<usize> = (0..top).collect();
    let span = n - top;
    ranks.extend((0..rest).map(|i| top + i * span / rest));
    ranks
}

#[cfg(test)]
mod tests {
    use super::spread;

    #[test]
    fn the_spread_keeps_the_top_and_samples_the_rest_evenly() {
        assert_eq!(spread(5, 2, 0), [0, 1, 2, 3, 4]);
        assert_eq!(spread(5, 2, 9), [0, 1, 2, 3, 4]);
        assert_eq!(spread(100, 2, 6), [0, 1, 2, 26, 51, 75]);
        let many = spread(1228, 10, 200);
        assert_eq!(many.len(), 200);
        assert!(
            many.windows(2).all(|w| w[0] < w[1]),
            "distinct, in rank order"
        );
        assert!(
            *many.last().unwrap() > 1200,
            "the worst-rated are drawn too"
        );
    }
}
