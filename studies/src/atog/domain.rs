//! `garla atog domain` labels one of chapter 4's task domains (a grasp attempt and the task's
//! scripted policy at every feasible candidate of its shipped config), draws its label map
//! and prints its reference levels on the comparison's splits (what always guessing
//! "succeeds", random picks and perfect picks score); `garla atog compare` builds on it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::error::{Context, Result, bail};
use garla_atog::compare::{CompareConfig, positions_and_truth, split};
use garla_atog::{AtogConfig, DomainData, DomainSpec, build_domain};
use garla_envs::{CacheUse, DoorGoalRule, ManipulationEnv, TaskKind, task_candidates};
use garla_grasps::Label;
use garla_nets::scores::poms;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use garla_run::GarlaConfig;

/// The positive fraction of each domain's candidates in the seed (§4.4.1).
pub fn seed_positive_fraction(task: TaskKind) -> Option<f64> {
    match task {
        TaskKind::Door => Some(0.5176),
        TaskKind::Switch => Some(0.6304),
        TaskKind::Mug => Some(0.3540),
        TaskKind::Pitcher => Some(0.4000),
        TaskKind::Cylinder => None,
    }
}

/// A domain's config in chapter 4: the task's shipped config, with the door's success
/// criterion the seed's §4.4.1 one: done when its handle has turned past 0.6 rad (the door
/// need not open; chapter 5's door: the handle past the latch at 1.4 rad, then the door
/// 0.5 rad open). The switch keeps chapter 5's 3 rad, a departure from §4.4.1's 0.75 rad
/// forced by a measurement: at 0.75 rad 1,224 of its 1,228 feasible grasps succeed (99.7 %),
/// so the labels would say nothing; at 3 rad 56.8 % do (the seed's 63.04 %). The candidates
/// are the shipped ones.
pub fn chapter4_task(task: TaskKind) -> Result<GarlaConfig> {
    let mut config = GarlaConfig::shipped(task)?;
    if task == TaskKind::Door {
        config.env.door_goal_rule = DoorGoalRule::HandleOnly;
        config.env.latch_angle = 0.6;
    }
    config.env.validate()?;
    Ok(config)
}

/// What `garla atog domain` prints, and each domain's line of the comparison's summary.
#[derive(Debug, Clone, Default, Serialize)]
pub struct DomainReport {
    /// The task.
    pub task: TaskKind,
    /// GEN candidates after geometric pruning.
    pub generated: usize,
    /// Feasible candidates.
    pub feasible: usize,
    /// Labelled candidates.
    pub labelled: usize,
    /// Feasible candidates whose crop held too few points.
    pub too_few_points: usize,
    /// Fraction of labelled candidates the hand held.
    pub held_fraction: f64,
    /// Fraction from which the task succeeded.
    pub positive_fraction: f64,
    /// The seed's positive fraction for the domain.
    pub seed_positive_fraction: Option<f64>,
    /// Whether the labels came from the cache.
    pub from_cache: bool,
    /// Seconds the labelling took when it was built.
    pub label_seconds: f64,
    /// On the config's comparison splits (`[compare]` seeds and test fraction), also printed
    /// by `garla atog domain`: the test sets' positive fraction, mean over seeds (what always
    /// guessing "succeeds" scores in accuracy).
    pub test_positive_fraction: Option<f64>,
    /// On the comparison splits: the PoMS of random predictions on the test sets (100 draws per seed,
    /// mean), the level a classifier must beat for its top grasps to be worth anything.
    pub random_poms: Option<f64>,
    /// On the comparison splits: the PoMS of the test labels themselves as the predictions (every
    /// success ranked above every failure, ties in a random order; 100 draws per seed, mean):
    /// what a classifier that knows each test grasp's own outcome scores when nothing tells it
    /// one success from another. Below 100 % where grasps within ε of a success failed, i.e.
    /// where outcomes at one position differ by orientation. (Not a strict ceiling: top grasps
    /// chosen where the neighbours also succeed score more.)
    pub perfect_poms: Option<f64>,
    /// In a comparison: the frozen branch's stability probability alone as the prediction,
    /// untrained on the task: its PoMS on the test sets (mean over seeds) ...
    pub stability_poms: Option<f64>,
    /// ... and its ROC AUC for the task labels over the whole domain (0.5: the stability
    /// prior says nothing about the task).
    pub stability_auc: Option<f64>,
    /// The same two of the second branch (`--retrained`), when one was given.
    pub retrained_poms: Option<f64>,
    /// Its ROC AUC for the task labels.
    pub retrained_auc: Option<f64>,
}

pub(crate) fn report_of(data: &DomainData, cached: bool, config: &CompareConfig) -> DomainReport {
    let held = data.examples.iter().filter(|e| e.held).count();
    let levels = references(data, config);
    DomainReport {
        task: data.task,
        generated: data.generated,
        feasible: data.feasible,
        labelled: data.examples.len(),
        too_few_points: data.too_few_points,
        held_fraction: held as f64 / data.examples.len().max(1) as f64,
        positive_fraction: data.positive_fraction(),
        seed_positive_fraction: seed_positive_fraction(data.task),
        from_cache: cached,
        label_seconds: data.seconds,
        test_positive_fraction: Some(levels.positive),
        random_poms: Some(levels.random_poms),
        perfect_poms: Some(levels.perfect_poms),
        ..DomainReport::default()
    }
}

/// A domain's labels, whether they came from the cache, and the cache file (its name
/// hashes everything that shaped them).
pub(crate) struct Labelled {
    pub(crate) data: DomainData,
    pub(crate) cached: bool,
    pub(crate) file: PathBuf,
}

/// Labels the task of `task_config` with the branch's crop (or loads the labels).
pub(crate) fn label(config: &AtogConfig, task_config: &GarlaConfig) -> Result<Labelled> {
    let task = task_config.env.task;
    let spec = DomainSpec {
        env: &task_config.env,
        grasps: &task_config.grasps,
        crop: &config.dataset.crop,
        slip_limit: config
            .compare
            .door_slip_limit
            .filter(|_| task == TaskKind::Door),
    };
    let cache_dir = Path::new(&config.compare.cache_dir);
    let (data, cached) = build_domain(spec, config.compare.workers, cache_dir, &|done, total| {
        if done % 200 == 0 || done == total {
            tracing::info!(task = task.name(), done, total, "labelling the domain");
        }
    })
    .with_context(|| format!("labelling the {} domain", task.name()))?;
    Ok(Labelled {
        data,
        cached,
        file: spec.cache_file(cache_dir),
    })
}

/// Runs `garla atog domain` on a task config: the labels, and the label map if `png` is
/// given.
pub fn domain(
    config: &AtogConfig,
    task_config: &GarlaConfig,
    png: Option<&Path>,
) -> Result<DomainReport> {
    if task_config.env.task == TaskKind::Cylinder {
        bail!("--env cylinder is the stability dataset's task: use `garla atog dataset`");
    }
    let Labelled { data, cached, .. } = label(config, task_config)?;
    if let Some(png) = png {
        let mut env = ManipulationEnv::new(task_config.env.clone())?;
        let candidates = task_candidates(
            &mut env,
            &task_config.env,
            &task_config.grasps,
            None,
            CacheUse::LoadOrBuild,
        )?;
        let by_id: HashMap<u32, bool> = data
            .examples
            .iter()
            .map(|e| (e.candidate, e.success))
            .collect();
        let feasible: std::collections::HashSet<u32> = candidates
            .feasible
            .candidates
            .iter()
            .map(|c| c.id)
            .collect();
        let labels: Vec<Label> = candidates
            .geometric
            .candidates
            .iter()
            .map(|c| match by_id.get(&c.id) {
                Some(true) => Label::Success,
                Some(false) => Label::Failure,
                None if feasible.contains(&c.id) => Label::Unlabelled,
                None => Label::Unreachable,
            })
            .collect();
        garla_plots::draw_label_map(
            &candidates.point_cloud,
            &candidates.geometric.candidates,
            &labels,
            png,
            1200,
            760,
        )
        .with_context(|| format!("cannot draw the label map to {}", png.display()))?;
    }
    Ok(report_of(&data, cached, &config.compare))
}

/// A domain's reference levels, each a mean over the config's seeds' test sets.
pub(crate) struct References {
    /// The positive fraction.
    pub(crate) positive: f64,
    /// The PoMS of random predictions.
    pub(crate) random_poms: f64,
    /// The PoMS of the true labels as predictions, ties at random.
    pub(crate) perfect_poms: f64,
}

/// [`References`] of `data`: random and perfect predictions drawn 100 times per seed (the
/// perfect ones break their ties with a random offset below 10⁻³).
pub(crate) fn references(data: &DomainData, config: &CompareConfig) -> References {
    let poms_config = config.poms(data.task);
    let (mut positive, mut random, mut perfect) = (0.0, 0.0, 0.0);
    let draws = 100;
    for &seed in &config.seeds {
        let test = split(data.examples.len(), config.test_fraction, seed).test;
        let (positions, truth) = positions_and_truth(&data.examples, &test);
        positive += truth.iter().sum::<f64>() / truth.len() as f64;
        // Two streams, so the random picks are those of the reports before perfect picks were
        // added.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut ties = ChaCha8Rng::seed_from_u64(seed ^ 0x7135);
        for _ in 0..draws {
            let predictions: Vec<f32> = test.iter().map(|_| rng.random()).collect();
            random += poms(&positions, &predictions, &truth, &poms_config) / f64::from(draws);
            let labels: Vec<f32> = truth
                .iter()
                .map(|&t| t as f32 + 1e-3 * ties.random::<f32>())
                .collect();
            perfect += poms(&positions, &labels, &truth, &poms_config) / f64::from(draws);
        }
    }
    let seeds = config.seeds.len() as f64;
    References {
        positive: positive / seeds,
        random_poms: random / seeds,
        perfect_poms: perfect / seeds,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use garla_atog::DomainExample;

    /// A domain of `sites` positions 10 cm apart, each with one grasp per entry of `outcomes`
    /// at the very same point (grasps that differ only in orientation).
    fn domain(sites: usize, outcomes: &[bool]) -> DomainData {
        let examples = (0..sites)
            .flat_map(|s| {
                outcomes
                    .iter()
                    .enumerate()
                    .map(move |(k, &success)| DomainExample {
                        candidate: (s * outcomes.len() + k) as u32,
                        pose: [0.1 * s as f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                        crop: Vec::new(),
                        held: success,
                        success,
                    })
            })
            .collect();
        DomainData {
            task: TaskKind::Switch,
            generated: 0,
            feasible: 0,
            too_few_points: 0,
            examples,
            seconds: 0.0,
        }
    }

    /// Perfect predictions score 100 % where every grasp at a position shares its outcome,
    /// and only the success share of a position where the orientations' outcomes differ:
    /// PoMS pools every grasp within ε of a top one, whatever its orientation.
    #[test]
    fn perfect_predictions_score_the_success_share_where_orientations_disagree() {
        let config = CompareConfig::default();
        let pure = references(&domain(40, &[true, true]), &config);
        assert!(
            (pure.perfect_poms - 1.0).abs() < 1e-9,
            "{}",
            pure.perfect_poms
        );
        assert!((pure.positive - 1.0).abs() < 1e-9);
        // One success and nine failures per position: the test set keeps about two of each
        // position's failures, which the perfect top grasps' ε-balls pool with them (about
        // 3 / (3 + 5.4) ≈ 0.36); random picks score near the positive share, 0.1.
        let mut outcomes = vec![false; 10];
        outcomes[0] = true;
        let mixed = references(&domain(40, &outcomes), &config);
        assert!(
            mixed.perfect_poms > 0.15 && mixed.perfect_poms < 0.8,
            "{}",
            mixed.perfect_poms
        );
        assert!((mixed.positive - 0.1).abs() < 0.05, "{}", mixed.positive);
        assert!(mixed.perfect_poms > mixed.random_poms + 0.1);
    }
}
