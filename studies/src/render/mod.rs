//! `garla render`: one episode of a run's policy, at a checkpoint, drawn headless as a GIF
//! (and PNG frames): from a grasp the user names, the one the run's classifier rates best,
//! or the best or worst grasp by the policy's ground truth (`garla truth`'s CSV); and
//! `garla render-grasps` ([`grasps`]), the candidates drawn in the scene.

pub mod grasps;

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;

use garla_actors::run_config::actor_seed;
use garla_render::{SceneRenderer, View};
use garla_run::render::{
    DEFAULT_HEIGHT, DEFAULT_WIDTH, EpisodeChoice, EpisodePlayer, RenderedEpisode,
    classifier_ranking, default_video_path, episode_view,
};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::{Result, StudyError, bail};
use crate::truth::{OpenedCheckpoint, open_policy_checkpoint, read_rows};

/// Which grasp `garla render` plays from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspPick {
    /// A candidate id of the run's grasp table.
    Id(u32),
    /// The grasp the run's classifier rates best at the checkpoint (a seeded uniform choice
    /// while it is untrained, as the selector would make).
    Selector,
    /// The grasp with the highest deterministic success rate in `--truth`.
    Best,
    /// The grasp with the lowest deterministic success rate in `--truth`.
    Worst,
}

impl FromStr for GraspPick {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "selector" => Ok(GraspPick::Selector),
            "best" => Ok(GraspPick::Best),
            "worst" => Ok(GraspPick::Worst),
            id => id.parse().map(GraspPick::Id).map_err(|_| {
                format!("{id:?} is neither a grasp id nor one of selector, best, worst")
            }),
        }
    }
}

/// The options of `garla render`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderOptions {
    /// The run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// A checkpoint folder of that run (default: its newest, `RUN/checkpoint`).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// The grasp: a candidate id, `selector` (the classifier's best at the checkpoint),
    /// `best` or `worst` (by the ground truth in --truth).
    #[arg(long, default_value = "selector")]
    pub grasp: GraspPick,
    /// `garla truth`'s CSV for this checkpoint (for --grasp best or worst).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Act with the training's exploration noise instead of deterministically.
    #[arg(long)]
    pub explore: bool,
    /// Seed of the episode (the grasp's execution and the noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A camera of the task's MJCF (`task`, `grasp`; the error lists them all).
    #[arg(long)]
    pub camera: Option<String>,
    /// Width of the video, pixels.
    #[arg(long, default_value_t = DEFAULT_WIDTH)]
    pub width: u32,
    /// Height of the video, pixels.
    #[arg(long, default_value_t = DEFAULT_HEIGHT)]
    pub height: u32,
    /// The GIF to write (default: RUN/render/episode-grasp<ID>.gif).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Draw shadows (about 8x slower on a software renderer).
    #[arg(long)]
    pub shadows: bool,
    /// Also write every frame as a PNG into this folder.
    #[arg(long)]
    pub frames: Option<PathBuf>,
}

/// What `garla render` prints.
#[derive(Debug, Clone, Serialize)]
pub struct RenderReport {
    /// The checkpoint read.
    pub checkpoint: String,
    /// Its policy version.
    pub policy_version: u64,
    /// How the grasp was chosen.
    pub picked_by: String,
    /// The episode and its video.
    pub rendered: RenderedEpisode,
}

/// Runs `garla render`.
pub fn run(options: &RenderOptions) -> Result<RenderReport> {
    let (
        OpenedCheckpoint {
            config,
            dir,
            files,
            restored,
            ..
        },
        task,
    ) = open_policy_checkpoint(&options.run, options.checkpoint.as_deref())?;
    let table = task.table.clone();
    let (grasp_id, picked_by) = match options.grasp {
        GraspPick::Id(id) => (id, "named".to_owned()),
        GraspPick::Selector => match classifier_ranking(&files.classifier, &table)? {
            Some(ranked) => (
                ranked[0].0,
                format!("classifier's best (predicted {:.3})", ranked[0].1),
            ),
            None => {
                let ids = table.ids();
                let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
                let id = ids[rng.random_range(0..ids.len())] as u32;
                (
                    id,
                    "uniform (the classifier is untrained at this checkpoint)".into(),
                )
            }
        },
        GraspPick::Best | GraspPick::Worst => truth_pick(options)?,
    };
    let mut player =
        EpisodePlayer::new(&config, Arc::clone(&table), &restored.td3.export_policy()?)?;
    let view = View {
        shadows: options.shadows,
        ..episode_view(options.camera.as_deref(), options.width, options.height)
    };
    let mut renderer = SceneRenderer::new(player.env().shared_model(), view)?;
    let out = options
        .out
        .clone()
        .unwrap_or_else(|| default_video_path(&options.run, grasp_id));
    let choice = EpisodeChoice {
        grasp_id,
        explore: options.explore,
        seed: actor_seed(options.seed, u64::from(grasp_id)),
    };
    let rendered = player.render(choice, &mut renderer, &out, options.frames.as_deref())?;
    Ok(RenderReport {
        checkpoint: dir.display().to_string(),
        policy_version: restored.td3.policy_version(),
        picked_by,
        rendered,
    })
}

/// The best or worst grasp by `--truth`'s deterministic success rate (ties: the critics'
/// value, then the lower id).
fn truth_pick(options: &RenderOptions) -> Result<(u32, String)> {
    let Some(path) = &options.truth else {
        bail!(
            "--grasp best and --grasp worst read a policy's ground truth: pass --truth FILE, \
             written by `garla truth --run {} --out FILE`",
            options.run.display()
        );
    };
    let rows = read_rows(path)?;
    let key = |r: &crate::truth::GraspTruth| (r.deterministic_rate, r.q_value);
    let best = options.grasp == GraspPick::Best;
    let pick = rows
        .iter()
        .max_by(|a, b| {
            let order = key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal);
            let order = if best { order } else { order.reverse() };
            order.then(b.grasp_id.cmp(&a.grasp_id))
        })
        .ok_or_else(|| no_rows(path))?;
    Ok((
        pick.grasp_id,
        format!(
            "{} by {} (deterministic success {:.2})",
            if best { "best" } else { "worst" },
            path.display(),
            pick.deterministic_rate
        ),
    ))
}

fn no_rows(path: &Path) -> StudyError {
    StudyError::Invalid(format!("{} holds no grasps", path.display()))
}
