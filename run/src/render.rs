//! A policy's episodes drawn frame by frame: the grasp controller executes a candidate, the
//! policy plays from it (`garla_actors::rollout::play_observed`, the rollout actor's own
//! loop), and a [`SceneRenderer`] draws the scene after every control step, with a caption,
//! into a GIF at the control rate (and PNG frames on request). `garla render` and the end
//! of a run with `run.final_videos` use it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use garla_actors::rollout::play_observed;
use garla_actors::run_config::actor_seed;
use garla_actors::{GraspTable, RunFolder};
use garla_envs::ManipulationEnv;
use garla_envs::grasp::{self, GraspPlan};
use garla_learner::checkpoint::{restore_bytes, restore_classifier_bytes};
use garla_learner::{Device, Policy};
use garla_render::{Frame, GifVideo, SceneRenderer, View};
use garla_types::{GoalEnv, Transition};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::GarlaConfig;
use crate::error::{Result, RunError};

/// The camera a video is drawn from unless one is named (every task's MJCF has it).
pub const DEFAULT_CAMERA: &str = "task";
/// A video's default width, pixels.
pub const DEFAULT_WIDTH: u32 = 480;
/// A video's default height, pixels.
pub const DEFAULT_HEIGHT: u32 = 360;
/// Episodes [`final_videos`] plays (without drawing) to find a success and a failure.
pub const FINAL_VIDEO_SEARCH: usize = 40;

/// One episode to play: from which grasp, with or without the training's exploration noise,
/// from which seed (the grasp's execution and the noise are drawn from it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct EpisodeChoice {
    /// The candidate's id in the run's grasp table.
    pub grasp_id: u32,
    /// Act with the training's exploration noise (else deterministically).
    pub explore: bool,
    /// Seed of the episode.
    pub seed: u64,
}

/// What an episode did, drawn or not.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlayedEpisode {
    /// What was played.
    pub choice: EpisodeChoice,
    /// Enough fingers touched the part after the grasp.
    pub held: bool,
    /// Control steps of the policy.
    pub steps: usize,
    /// The task was completed.
    pub success: bool,
    /// `‖achieved − desired goal‖` at the end (radians for the switch and the door).
    pub final_goal_distance: f64,
}

/// An episode written as a video.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RenderedEpisode {
    /// The episode.
    pub episode: PlayedEpisode,
    /// The GIF written.
    pub video: String,
    /// Frames in it (one per control step).
    pub frames: usize,
    /// The folder of PNG frames, when asked for.
    pub frames_dir: Option<String>,
    /// Frames drawn (and encoded) per wall second, the episode's physics and policy included.
    pub frames_per_second: f64,
    /// Seconds MuJoCo's renderer took to draw the frames (state copy, scene, read-back).
    pub draw_seconds: f64,
    /// Seconds the captions, the GIF's colour quantization and encoding (and the PNG
    /// frames) took.
    pub encode_seconds: f64,
}

/// Plays a run's policy from its grasp candidates in a MuJoCo instance of its own.
pub struct EpisodePlayer {
    config: GarlaConfig,
    table: Arc<GraspTable>,
    env: ManipulationEnv,
    policy: Policy,
    plans: HashMap<u32, GraspPlan>,
}

impl std::fmt::Debug for EpisodePlayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EpisodePlayer")
            .field("task", &self.config.env.task.name())
            .field("policy_version", &self.policy.version())
            .finish_non_exhaustive()
    }
}

impl EpisodePlayer {
    /// A player of the policy `policy_bytes` (a [`Policy`] export) in the task of `config`,
    /// grasping the candidates of `table`.
    pub fn new(config: &GarlaConfig, table: Arc<GraspTable>, policy_bytes: &[u8]) -> Result<Self> {
        Ok(EpisodePlayer {
            env: ManipulationEnv::new(config.env.clone())?,
            policy: Policy::from_bytes(policy_bytes, &Device::flex())?,
            config: config.clone(),
            table,
            plans: HashMap::new(),
        })
    }

    /// The environment (its model is what a renderer of these episodes draws).
    pub fn env(&self) -> &ManipulationEnv {
        &self.env
    }

    /// The grasp table.
    pub fn table(&self) -> &GraspTable {
        &self.table
    }

    /// Plays `choice` without drawing.
    pub fn play(&mut self, choice: EpisodeChoice) -> Result<PlayedEpisode> {
        self.play_with(choice, |_, _| {})
    }

    /// Plays `choice`, drawing every step with `renderer` into the GIF `video` (and
    /// `frames_dir/frame-NNNN.png` when given).
    pub fn render(
        &mut self,
        choice: EpisodeChoice,
        renderer: &mut SceneRenderer,
        video: &Path,
        frames_dir: Option<&Path>,
    ) -> Result<RenderedEpisode> {
        let started = Instant::now();
        let view = renderer.view().clone();
        let frame_seconds = 1.0 / self.config.env.control_hz();
        let mut gif = GifVideo::create(video, view.width, view.height, frame_seconds)?;
        let header = format!(
            "{} · grasp {} · {} · policy v{}",
            self.config.env.task.name(),
            choice.grasp_id,
            if choice.explore {
                "with training noise"
            } else {
                "deterministic"
            },
            self.policy.version()
        );
        let max_steps = self.env.max_episode_steps();
        let mut step = 0usize;
        let mut succeeded = false;
        let mut failure: Option<RunError> = None;
        let mut timing = StepTiming::default();
        let episode = self.play_with(choice, |env, transition| {
            step += 1;
            succeeded |= transition.terminated;
            if failure.is_some() {
                return;
            }
            let caption = vec![
                header.clone(),
                format!(
                    "step {step}/{max_steps} · distance to goal {:.2} · success: {}",
                    transition.goal_distance(),
                    if succeeded { "yes" } else { "not yet" }
                ),
            ];
            let drawn = draw_step(
                renderer,
                env,
                &caption,
                &mut gif,
                frames_dir,
                step,
                &mut timing,
            );
            if let Err(e) = drawn {
                failure = Some(e);
            }
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        let frames = gif.finish()?;
        let seconds = started.elapsed().as_secs_f64();
        Ok(RenderedEpisode {
            episode,
            video: video.display().to_string(),
            frames,
            frames_dir: frames_dir.map(|d| d.display().to_string()),
            frames_per_second: frames as f64 / seconds.max(1e-9),
            draw_seconds: timing.draw,
            encode_seconds: timing.encode,
        })
    }

    fn play_with(
        &mut self,
        choice: EpisodeChoice,
        after_step: impl FnMut(&ManipulationEnv, &Transition),
    ) -> Result<PlayedEpisode> {
        let id = choice.grasp_id;
        let entry = self.table.get(u64::from(id)).ok_or_else(|| {
            RunError::Invalid(format!(
                "grasp {id} is not among the run's {} feasible candidates (ids {}): pick one \
                 of those (`garla grasps` lists them)",
                self.table.len(),
                id_range(&self.table)
            ))
        })?;
        let pose = entry.world_pose;
        let plan = match self.plans.get(&id) {
            Some(plan) => *plan,
            None => {
                let plan = grasp::plan(&mut self.env, &pose, &self.config.grasps.controller)?
                    .map_err(|reason| {
                        RunError::Invalid(format!(
                            "grasp {id} is not reachable ({reason:?}): the candidate cache does \
                             not belong to this config"
                        ))
                    })?;
                *self.plans.entry(id).or_insert(plan)
            }
        };
        let controller = &self.config.grasps.controller;
        let execution = grasp::execute(&mut self.env, &plan, &pose, choice.seed, controller)?;
        let mut rng = ChaCha8Rng::seed_from_u64(actor_seed(choice.seed, 1));
        let episode = play_observed(
            &mut self.env,
            &self.policy,
            execution.s_g,
            choice.explore,
            &mut rng,
            after_step,
        )?;
        Ok(PlayedEpisode {
            choice,
            held: execution.holds,
            steps: episode.len(),
            success: episode.succeeded(),
            final_goal_distance: episode.final_goal_distance(),
        })
    }
}

fn id_range(table: &GraspTable) -> String {
    match (table.ids().first(), table.ids().last()) {
        (Some(a), Some(b)) => format!("{a}..={b}, with gaps"),
        _ => "none".into(),
    }
}

/// Where a video's time goes, summed over its frames.
#[derive(Debug, Default)]
struct StepTiming {
    draw: f64,
    encode: f64,
}

fn draw_step(
    renderer: &mut SceneRenderer,
    env: &ManipulationEnv,
    caption: &[String],
    gif: &mut GifVideo,
    frames_dir: Option<&Path>,
    step: usize,
    timing: &mut StepTiming,
) -> Result<()> {
    let started = Instant::now();
    let mut frame: Frame = renderer.frame(env.data())?;
    let drawn = Instant::now();
    timing.draw += (drawn - started).as_secs_f64();
    frame.caption(caption)?;
    gif.push(&frame)?;
    if let Some(dir) = frames_dir {
        frame.save_png(&dir.join(format!("frame-{step:04}.png")))?;
    }
    timing.encode += drawn.elapsed().as_secs_f64();
    Ok(())
}

/// The view of a task's video: `camera` (default [`DEFAULT_CAMERA`]) at `width` × `height`.
pub fn episode_view(camera: Option<&str>, width: u32, height: u32) -> View {
    View::camera(camera.unwrap_or(DEFAULT_CAMERA), width, height)
}

/// A run's grasp ids, best first by its classifier's predicted success at the checkpoint
/// `classifier` (bytes of a checkpoint's `classifier` file), or `None` while the classifier
/// has never been trained.
pub fn classifier_ranking(
    classifier: &[u8],
    table: &GraspTable,
) -> Result<Option<Vec<(u32, f32)>>> {
    let togc =
        restore_classifier_bytes(classifier, &Device::flex(), "the checkpoint's classifier")?;
    if !togc.trained_once() {
        return Ok(None);
    }
    let predicted = togc.predict_success(table.inputs())?;
    let mut ranked: Vec<(u32, f32)> = table
        .ids()
        .iter()
        .zip(predicted)
        .map(|(&id, p)| (id as u32, p))
        .collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    Ok(Some(ranked))
}

/// What [`final_videos`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FinalVideos {
    /// A successful episode of the final policy, when one was found.
    pub success: Option<RenderedEpisode>,
    /// A failed one, when one was found.
    pub failure: Option<RenderedEpisode>,
    /// Episodes played to find them.
    pub searched: usize,
}

impl FinalVideos {
    /// The videos' paths.
    pub fn paths(&self) -> Vec<String> {
        [&self.success, &self.failure]
            .into_iter()
            .flatten()
            .map(|r| r.video.clone())
            .collect()
    }
}

/// The end of a run with `run.final_videos`: from the run folder's newest checkpoint, plays
/// the final policy deterministically from grasps in the order its classifier ranks them
/// (a seeded shuffle while it is untrained; failures searched from the worst-ranked end) for
/// at most [`FINAL_VIDEO_SEARCH`] episodes, and draws the first success and the first
/// failure into `episode-success.gif` and `episode-failure.gif` in the folder.
pub fn final_videos(
    config: &GarlaConfig,
    run_dir: &Path,
    table: Arc<GraspTable>,
) -> Result<FinalVideos> {
    let folder = RunFolder::open(run_dir)?;
    let dir = folder
        .checkpoint_dir()
        .expect("RunFolder::open found a checkpoint");
    let files = RunFolder::read_checkpoint_dir(&dir)?;
    let restored = restore_bytes(&files.learner, &Device::flex())?;
    let order: Vec<u32> = match classifier_ranking(&files.classifier, &table)? {
        Some(ranked) => ranked.into_iter().map(|(id, _)| id).collect(),
        None => {
            let mut ids: Vec<u32> = table.ids().iter().map(|&id| id as u32).collect();
            ids.shuffle(&mut ChaCha8Rng::seed_from_u64(config.run.seed));
            ids
        }
    };
    let mut player = EpisodePlayer::new(config, table, &restored.td3.export_policy()?)?;
    let mut found: [Option<EpisodeChoice>; 2] = [None, None];
    let mut searched = 0;
    // Alternate between the best-ranked and the worst-ranked ends of the order.
    let mut ends = (0usize, order.len());
    while searched < FINAL_VIDEO_SEARCH.min(order.len()) && found.iter().any(Option::is_none) {
        let id = if searched % 2 == 0 {
            ends.0 += 1;
            order[ends.0 - 1]
        } else {
            ends.1 -= 1;
            order[ends.1]
        };
        let choice = EpisodeChoice {
            grasp_id: id,
            explore: false,
            seed: actor_seed(config.run.seed, u64::from(id)),
        };
        let played = player.play(choice)?;
        searched += 1;
        let slot = &mut found[usize::from(!played.success)];
        if slot.is_none() {
            *slot = Some(choice);
        }
    }
    let mut renderer = SceneRenderer::new(
        player.env().shared_model(),
        episode_view(None, DEFAULT_WIDTH, DEFAULT_HEIGHT),
    )?;
    let mut videos = FinalVideos {
        searched,
        ..FinalVideos::default()
    };
    for (slot, name) in found
        .into_iter()
        .zip(["episode-success.gif", "episode-failure.gif"])
    {
        let Some(choice) = slot else { continue };
        let rendered = player.render(choice, &mut renderer, &run_dir.join(name), None)?;
        tracing::info!(
            video = %rendered.video,
            grasp = choice.grasp_id,
            steps = rendered.episode.steps,
            success = rendered.episode.success,
            "drew an episode of the final policy"
        );
        let wanted = name == "episode-success.gif";
        if rendered.episode.success != wanted {
            return Err(RunError::Invalid(format!(
                "grasp {} with seed {} {} when searched and {} when drawn: the episode does \
                 not replay from its seed, so {name} does not show the episode chosen",
                choice.grasp_id,
                choice.seed,
                if wanted { "succeeded" } else { "failed" },
                if wanted { "failed" } else { "succeeded" },
            )));
        }
        if wanted {
            videos.success = Some(rendered);
        } else {
            videos.failure = Some(rendered);
        }
    }
    Ok(videos)
}

/// Where `garla render` writes by default: `RUN/render/episode-grasp<ID>.gif`.
pub fn default_video_path(run_dir: &Path, grasp_id: u32) -> PathBuf {
    run_dir
        .join("render")
        .join(format!("episode-grasp{grasp_id}.gif"))
}
