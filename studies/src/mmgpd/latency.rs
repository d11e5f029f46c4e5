//! `garla mmgpd latency` (issue 25 item 8): how long one grasp decision takes, stage by stage:
//! the two depth views of a held-out object at rest on the table, GEN's frames on the fused
//! cloud, the five open-hand tests at each, the crops, the detector's pass, the ranking. A
//! benchmark that prints figures (medians over the decisions, with the range), not a test.

use std::path::Path;
use std::time::Instant;

use garla_mmgpd::attempt::ObjectScene;
use garla_mmgpd::decide::{DecisionConfig, Scorer, decide};
use garla_mmgpd::detector_file::TrainedDetector;
use garla_mmgpd::objects::held_out_objects;
use garla_mmgpd::views::capture_pair;
use garla_mmgpd::{GraspType, HandGeometry, MmgpdConfig};
use serde::Serialize;

use crate::error::{Result, bail};

/// One stage's times over the decisions, milliseconds.
#[derive(Debug, Clone, Serialize)]
pub struct StageFigures {
    /// The stage.
    pub stage: &'static str,
    /// Median.
    pub median_ms: f64,
    /// Fastest.
    pub min_ms: f64,
    /// Slowest.
    pub max_ms: f64,
}

/// What `garla mmgpd latency` prints.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyReport {
    /// The detector timed: a file, or an untrained one of the config's shape.
    pub detector: String,
    /// Its architecture.
    pub architecture: garla_mmgpd::detector::Architecture,
    /// Decisions timed.
    pub decisions: usize,
    /// GEN's frames per decision, median.
    pub frames_median: usize,
    /// Candidates scored per decision, median.
    pub candidates_median: usize,
    /// Each stage, then the whole decision.
    pub stages: Vec<StageFigures>,
}

fn figures(stage: &'static str, seconds: &mut [f64]) -> StageFigures {
    seconds.sort_by(f64::total_cmp);
    StageFigures {
        stage,
        median_ms: 1e3 * seconds[seconds.len() / 2],
        min_ms: 1e3 * seconds[0],
        max_ms: 1e3 * seconds[seconds.len() - 1],
    }
}

/// Times `repeats` decisions on each of `objects` held-out objects with the config's views,
/// GEN and hand, and `detector` (or an untrained detector of the config's shape).
pub fn latency(
    config: &MmgpdConfig,
    detector: Option<&Path>,
    objects: usize,
    repeats: usize,
) -> Result<LatencyReport> {
    if objects == 0 || repeats == 0 {
        bail!("--objects and --repeats must be at least 1");
    }
    let (net, name) = match detector {
        Some(path) => (TrainedDetector::load(path)?, path.display().to_string()),
        None => (
            TrainedDetector::untrained(
                config.train.architecture,
                &config.train.branch,
                &config.train.crop,
            )?,
            "untrained, of the config's shape (the time does not depend on the weights)".into(),
        ),
    };
    let geometry = HandGeometry::measure()?;
    let dataset = &config.dataset;
    let decision_config = DecisionConfig {
        generator: dataset.generator.clone(),
        min_closing_points: dataset.min_closing_points,
        table_z: 0.0,
        types: GraspType::ALL.to_vec(),
    };
    let mut stages: [Vec<f64>; 6] = Default::default();
    let (mut frames, mut candidates) = (Vec::new(), Vec::new());
    for (index, object) in held_out_objects(objects, 0).iter().enumerate() {
        let files = object.asset_files("o_")?;
        let scene = ObjectScene::settle(object, &files, index as u64, &dataset.attempt)?;
        let mut data = scene.parked_data();
        for r in 0..repeats {
            let seed = (index * repeats + r) as u64;
            let started = Instant::now();
            let azimuth = 360.0 * r as f64 / repeats as f64;
            let elevation = dataset.views.elevations_deg[r % dataset.views.elevations_deg.len()];
            let pair = capture_pair(
                &mut data,
                scene.centre(),
                &dataset.views,
                azimuth,
                elevation,
                seed,
                &object.name,
            )?;
            let views = started.elapsed().as_secs_f64();
            let decision = decide(
                &pair.fused,
                &geometry,
                Scorer::Detector(&net),
                &decision_config,
                seed,
            )?;
            let s = decision.seconds;
            for (k, v) in [views, s.generate, s.prune, s.crop, s.detect]
                .into_iter()
                .enumerate()
            {
                stages[k].push(v);
            }
            stages[5].push(started.elapsed().as_secs_f64());
            frames.push(decision.frames);
            candidates.push(decision.candidates.len());
        }
    }
    frames.sort_unstable();
    candidates.sort_unstable();
    let names = ["views", "generate", "prune", "crop", "detect", "decision"];
    Ok(LatencyReport {
        detector: name,
        architecture: net.net.architecture(),
        decisions: frames.len(),
        frames_median: frames[frames.len() / 2],
        candidates_median: candidates[candidates.len() / 2],
        stages: names
            .into_iter()
            .zip(stages.iter_mut())
            .map(|(n, s)| figures(n, s))
            .collect(),
    })
}

/// The report as lines for a terminal.
pub fn latency_text(r: &LatencyReport) -> String {
    let mut text = format!(
        "{} decisions, {:?} detector ({}); median {} GEN frames, {} candidates scored\n\
         stage       median ms    min ms    max ms\n",
        r.decisions, r.architecture, r.detector, r.frames_median, r.candidates_median
    );
    for s in &r.stages {
        text.push_str(&format!(
            "{:<10} {:>10.1} {:>9.1} {:>9.1}\n",
            s.stage, s.median_ms, s.min_ms, s.max_ms
        ));
    }
    text
}
