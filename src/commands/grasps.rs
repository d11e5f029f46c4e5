//! `garla grasps`: the candidate grasps of a task (`garla_envs::candidates`: the simulated
//! depth views through GEN and reachability pruning), and optionally a label per candidate
//! from the grasp controller and the scripted task policy, a label map picture and a JSON
//! summary.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use garla_envs::{CacheUse, ManipulationEnv, label_candidates, task_candidates};
use serde::Serialize;

use garla_run::GarlaConfig;

/// Options of `garla grasps`.
#[derive(Debug, Clone, clap::Args)]
pub struct GraspsOptions {
    /// Execute every feasible candidate and record whether the task succeeds.
    #[arg(long)]
    pub label: bool,
    /// Draw the label map (cloud and candidates coloured by label) to this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Draw the candidates in the task's scene as gripper glyphs coloured by label (as the
    /// label map: green success, red failure, blue unreachable, grey unlabelled) to this PNG.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// With --scene: draw at most this many, evenly spread over the candidates (0: all).
    #[arg(long, default_value_t = 300)]
    pub scene_glyphs: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Candidate cache file (default: one file per config under grasps.cache_dir).
    #[arg(long)]
    pub cache: Option<PathBuf>,
}

/// What `garla grasps` prints with `--json`.
#[derive(Debug, Serialize)]
pub struct GraspsReport {
    /// Task name.
    pub task: &'static str,
    /// Points in the fused cloud.
    pub cloud_points: usize,
    /// Candidates GEN proposed (before any pruning).
    pub candidates_generated: usize,
    /// Pruned because the open hand collides with the cloud.
    pub pruned_collision: usize,
    /// Pruned because the closing region holds too few points.
    pub pruned_empty_closing_region: usize,
    /// Pruned because the arm cannot reach them (IK or collision with the objects).
    pub pruned_unreachable: usize,
    /// Candidates left: the fixed set the agent chooses from.
    pub candidates_feasible: usize,
    /// Whether the set came from the cache.
    pub from_cache: bool,
    /// The cache file.
    pub cache_file: String,
    /// With `--label`: fraction of feasible candidates the grasp controller held.
    pub hold_fraction: Option<f64>,
    /// With `--label`: fraction of feasible candidates from which the scripted policy succeeded.
    pub positive_fraction: Option<f64>,
    /// With `--label`: seconds taken to label.
    pub label_seconds: Option<f64>,
}

/// Runs `garla grasps`.
pub fn run(config: &GarlaConfig, options: &GraspsOptions) -> anyhow::Result<GraspsReport> {
    let mut env = ManipulationEnv::new(config.env.clone())?;
    let task = task_candidates(
        &mut env,
        &config.env,
        &config.grasps,
        options.cache.as_deref(),
        CacheUse::LoadOrBuild,
    )?;
    let started = Instant::now();
    let labelled = label_candidates(&mut env, &task, &config.grasps.controller, options.label)?;
    let n = task.feasible.candidates.len() as f64;
    let report = GraspsReport {
        task: config.env.task.name(),
        cloud_points: task.cloud.points.len(),
        candidates_generated: task.geometric.stats.generated,
        pruned_collision: task.geometric.stats.collision,
        pruned_empty_closing_region: task.geometric.stats.empty_closing_region,
        pruned_unreachable: task.geometric.candidates.len() - task.feasible.candidates.len(),
        candidates_feasible: task.feasible.candidates.len(),
        from_cache: task.from_cache,
        cache_file: task.cache_file.display().to_string(),
        hold_fraction: options.label.then(|| labelled.holds as f64 / n),
        positive_fraction: options.label.then(|| labelled.successes as f64 / n),
        label_seconds: options.label.then(|| started.elapsed().as_secs_f64()),
    };
    if let Some(png) = &options.png {
        garla_plots::draw_label_map(
            &task.point_cloud,
            &task.geometric.candidates,
            &labelled.labels,
            png,
            1200,
            760,
        )
        .with_context(|| format!("cannot draw the label map to {}", png.display()))?;
    }
    if let Some(scene) = &options.scene {
        draw_scene(config, &task, &labelled.labels, options.scene_glyphs, scene)?;
    }
    if options.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "grasps {}: {} cloud points, {} candidates generated, {} feasible ({} from cache: {})",
            report.task,
            report.cloud_points,
            report.candidates_generated,
            report.candidates_feasible,
            if report.from_cache {
                "loaded"
            } else {
                "written"
            },
            report.cache_file
        );
        if let (Some(h), Some(p), Some(s)) = (
            report.hold_fraction,
            report.positive_fraction,
            report.label_seconds,
        ) {
            println!(
                "  labelled in {s:.1} s: {:.1} % held, {:.1} % completed the task",
                100.0 * h,
                100.0 * p
            );
        }
    }
    Ok(report)
}

/// `--scene`: the geometric candidates as glyphs in the scene, coloured by label.
fn draw_scene(
    config: &GarlaConfig,
    task: &garla_envs::TaskCandidates,
    labels: &[garla_grasps::Label],
    max: usize,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    use garla_studies::render::grasps::{draw_glyph_scene, glyph_at, spread};
    let candidates = &task.geometric.candidates;
    let glyphs: Vec<_> = spread(candidates.len(), 0, max)
        .into_iter()
        .map(|i| {
            let [r, g, b] = garla_plots::label_colour(labels[i]).map(|c| f32::from(c) / 255.0);
            glyph_at(
                &garla_envs::world_pose(&task.cloud, &candidates[i]),
                [r, g, b, 1.0],
            )
        })
        .collect();
    let caption = [
        format!(
            "{} · {} of {} candidates by label",
            config.env.task.name(),
            glyphs.len(),
            candidates.len()
        ),
        "green success · red failure · blue unreachable · grey unlabelled".to_owned(),
    ];
    let view = garla_render::View::camera("grasp", 640, 480);
    draw_glyph_scene(&config.env, &glyphs, view, &caption, out)
        .with_context(|| format!("cannot draw the scene to {}", out.display()))
}
