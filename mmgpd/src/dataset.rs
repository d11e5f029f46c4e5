//! The labelled attempt dataset of §3.3.1 (issue 25 item 4): for each training object at rest
//! on the table, view pairs 54° apart; GEN's frames on each pair's first cloud (both of its
//! rotations); a frame kept by the `keep` rule is a candidate, and every one of the five types
//! is attempted at it in simulation. Objects are built side by side, each cached in its own
//! file as soon as it is done, so a killed build resumes where it stopped.
//!
//! A cache file holds what took simulation (the labels, the candidates' poses and each view
//! pair's point counts), not the clouds: those are a function of the seed, and reading a file
//! takes them again (settle the object, ray-cast the pairs), so a whole object's labels are
//! tens of kilobytes and a finished dataset can be committed.

use std::path::PathBuf;
use std::time::Instant;

use garla_grasps::{CacheKey, GenConfig, KdTree, candidate_frames};
use garla_support::cache_file::{load_or_build, read_cache};
use garla_support::parallel::{threads_or_cores, try_map};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::attempt::{AttemptConfig, ObjectScene, Outcome};
use crate::grasp_type::GraspType;
use crate::hand_geometry::HandGeometry;
use crate::objects::{ObjectSpec, training_objects};
use crate::views::{ViewConfig, ViewPair, capture_pair};

/// The layout of an object's cache file; a change renames every file.
const FORMAT: u32 = 2;

/// Which GEN frames become candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KeepRule {
    /// The seed's (§3.3.1): only where no type's open hand, placed in the simulation, goes
    /// into the object or the table. With this hand it keeps nothing on a small object: the
    /// power types' open fingers reach 8.5 cm past the candidate point, through the table.
    NoTypeCollides,
    /// garla's default: where at least one type places without a collision; a type that
    /// collides is labelled 0 without being simulated (it could not be executed), so the
    /// small objects the pincher is for are in the data. The report gives the positive rates
    /// of the seed's subset as well.
    AnyTypePlaces,
}

/// Everything that shapes the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetConfig {
    /// How many objects of the training family.
    pub objects: usize,
    /// The training family's seed (`objects::training_objects`).
    pub object_seed: u64,
    /// View pairs per object.
    pub view_pairs: usize,
    /// The most candidates kept per view pair (GEN's frames are taken in their order).
    pub candidates_per_pair: usize,
    /// GEN (its `gripper` is unused: the hand's types prune; `grasp_depth` is unused: the
    /// palm stands off by the type's d).
    pub generator: GenConfig,
    /// A type's closing region must hold this many cloud points.
    pub min_closing_points: usize,
    /// Which frames become candidates.
    pub keep: KeepRule,
    /// The cameras.
    pub views: ViewConfig,
    /// The attempts.
    pub attempt: AttemptConfig,
    /// Where each object's file goes.
    pub cache_dir: PathBuf,
    /// Objects built at once (0: one per core).
    pub workers: usize,
    /// Seed of the drops, the view azimuths, the depth noise and GEN.
    pub seed: u64,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig {
            objects: 60,
            object_seed: 0,
            view_pairs: 24,
            candidates_per_pair: 30,
            generator: GenConfig {
                num_centroids: 40,
                grasp_depth: 0.0,
                ..GenConfig::default()
            },
            min_closing_points: 10,
            keep: KeepRule::AnyTypePlaces,
            views: ViewConfig::default(),
            attempt: AttemptConfig::default(),
            cache_dir: PathBuf::from("docs/results/mmgpd/dataset"),
            workers: 0,
            seed: 0,
        }
    }
}

impl DatasetConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        let bad =
            |key: &str, problem: &str| Err(MmgpdError::config(format!("dataset.{key}"), problem));
        if self.objects == 0 || self.objects > 10_000 {
            return bad("objects", "must be 1 to 10,000");
        }
        if self.view_pairs == 0 || self.view_pairs > 1_000 {
            return bad("view_pairs", "must be 1 to 1,000");
        }
        if self.candidates_per_pair == 0 {
            return bad("candidates_per_pair", "must be at least 1");
        }
        self.generator
            .validate()
            .map_err(|e| MmgpdError::config(format!("dataset.generator.{}", e.key), e.reason))?;
        self.views.validate()?;
        self.attempt.validate()
    }

    /// The objects of the dataset.
    pub fn object_specs(&self) -> Vec<ObjectSpec> {
        training_objects(self.objects, self.object_seed)
    }
}

/// One candidate and its five attempts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Example {
    /// The view pair's index in its object.
    pub pair: u16,
    /// The candidate point c (the sampled cloud point), world frame.
    pub point: [f32; 3],
    /// The hand axes, row-major (columns: closing, spread, approach).
    pub rotation: [f32; 9],
    /// GEN's variant (0: the Darboux frame, 1: turned 90° about the approach).
    pub variant: u8,
    /// Which types passed the geometric test on the cloud, in [`GraspType::ALL`]'s order.
    pub feasible: [bool; 5],
    /// The five attempts' outcomes, in [`GraspType::ALL`]'s order.
    pub outcomes: [Outcome; 5],
}

impl Example {
    /// The five labels.
    pub fn labels(&self) -> [bool; 5] {
        self.outcomes.map(Outcome::label)
    }

    /// Whether every type placed without a collision (the seed's keep rule).
    pub fn no_type_collides(&self) -> bool {
        !self.outcomes.contains(&Outcome::Collides)
    }

    /// The candidate point c as a vector.
    pub fn point(&self) -> Vector3<f64> {
        Vector3::from(self.point.map(f64::from))
    }

    /// The hand axes as a matrix (columns: closing, spread, approach).
    pub fn rotation(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| f64::from(self.rotation[3 * i + j]))
    }
}

/// One object's part of the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectData {
    /// The object.
    pub object: ObjectSpec,
    /// Its view pairs (the network's input clouds).
    pub pairs: Vec<ViewPair>,
    /// GEN's frames over all pairs.
    pub frames: usize,
    /// Its candidates.
    pub examples: Vec<Example>,
    /// The seconds it took to build.
    pub seconds: f64,
}

/// What an object's cache file holds: [`ObjectData`] without its clouds, which
/// [`retake_views`] takes again from the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct CachedObject {
    object: ObjectSpec,
    /// Each pair's fused point count when it was built: a retaken pair of another count (a
    /// build on another kind of CPU, whose floats differ) is reported.
    pair_points: Vec<u32>,
    frames: usize,
    examples: Vec<Example>,
    seconds: f64,
}

impl CachedObject {
    /// `data` without its clouds, which are handed back.
    fn split(data: ObjectData) -> (Self, Vec<ViewPair>) {
        let cached = CachedObject {
            object: data.object,
            pair_points: data
                .pairs
                .iter()
                .map(|p| p.fused.points.len() as u32)
                .collect(),
            frames: data.frames,
            examples: data.examples,
            seconds: data.seconds,
        };
        (cached, data.pairs)
    }

    fn with_pairs(self, pairs: Vec<ViewPair>) -> ObjectData {
        ObjectData {
            object: self.object,
            pairs,
            frames: self.frames,
            examples: self.examples,
            seconds: self.seconds,
        }
    }
}

/// Where one view pair is taken from, and GEN's seed on it: drawn from the object's seed in
/// the order the pairs are taken, so that the views can be taken again without the attempts.
struct PairPlan {
    azimuth_deg: f64,
    elevation_deg: f64,
    noise_seed: u64,
    gen_seed: u64,
}

fn pair_plans(config: &DatasetConfig, index: usize) -> Vec<PairPlan> {
    let mut rng = ChaCha8Rng::seed_from_u64(object_seed(config, index) ^ 0x5eed);
    (0..config.view_pairs)
        .map(|p| PairPlan {
            azimuth_deg: rng.random_range(0.0..360.0),
            elevation_deg: config.views.elevations_deg[p % config.views.elevations_deg.len()],
            noise_seed: rng.random(),
            gen_seed: rng.random(),
        })
        .collect()
}

/// The view pairs of object `index` in `scene` (its settled scene), as its dataset build took
/// them.
fn take_views(
    config: &DatasetConfig,
    scene: &ObjectScene,
    object: &ObjectSpec,
    plans: &[PairPlan],
) -> Result<Vec<ViewPair>, MmgpdError> {
    let mut data = scene.parked_data();
    plans
        .iter()
        .map(|plan| {
            capture_pair(
                &mut data,
                scene.centre(),
                &config.views,
                plan.azimuth_deg,
                plan.elevation_deg,
                plan.noise_seed,
                &object.name,
            )
        })
        .collect()
}

/// Takes object `index`'s view pairs again (its clouds are not in its cache file): the same
/// settled object, cameras and noise as its build. Returns the pairs and how many of them hold
/// another point count than `built_points` says they had when it was built.
pub fn retake_views(
    config: &DatasetConfig,
    index: usize,
    object: &ObjectSpec,
    built_points: &[u32],
) -> Result<(Vec<ViewPair>, usize), MmgpdError> {
    let scene = object_scene(config, index, object)?;
    let pairs = take_views(config, &scene, object, &pair_plans(config, index))?;
    let differing = pairs
        .iter()
        .zip(built_points)
        .filter(|&(p, &n)| p.fused.points.len() as u32 != n)
        .count();
    Ok((pairs, differing))
}

/// The dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Each object's data, in the config's order.
    pub objects: Vec<ObjectData>,
    /// How many came from their cache files.
    pub from_cache: usize,
    /// View pairs that, taken again for a cached object, hold another point count than when
    /// the object was built (0 on the CPU kind that built it; see [`retake_views`]).
    pub differing_pairs: usize,
}

impl Dataset {
    /// Every candidate.
    pub fn examples(&self) -> impl Iterator<Item = &Example> {
        self.objects.iter().flat_map(|o| o.examples.iter())
    }

    /// The share of positive labels of each type.
    pub fn positive_rates(&self) -> [f64; 5] {
        type_positive_rates(&self.examples().collect::<Vec<_>>())
    }

    /// The share of positive labels of each type over the candidates the seed's rule keeps
    /// (no type collides when placed): the rates to set beside the seed's.
    pub fn seed_rule_positive_rates(&self) -> [f64; 5] {
        type_positive_rates(
            &self
                .examples()
                .filter(|e| e.no_type_collides())
                .collect::<Vec<_>>(),
        )
    }
}

/// Each type's share of positive labels among `examples` (0 for none).
pub fn type_positive_rates(examples: &[&Example]) -> [f64; 5] {
    let n = examples.len().max(1) as f64;
    std::array::from_fn(|i| examples.iter().filter(|e| e.labels()[i]).count() as f64 / n)
}

/// The cache file of object `index`, named by a hash of everything that shapes its data.
pub fn object_cache_file(config: &DatasetConfig, index: usize, object: &ObjectSpec) -> PathBuf {
    config.cache_dir.join(format!(
        "{}-{}.bin",
        object.name,
        object_key(config, index, object)
    ))
}

fn object_key(config: &DatasetConfig, index: usize, object: &ObjectSpec) -> String {
    let shaping = serde_json::to_vec(&(
        FORMAT,
        index,
        object,
        config.view_pairs,
        config.candidates_per_pair,
        &config.generator,
        config.min_closing_points,
        config.keep,
        &config.views,
        &config.attempt,
        config.seed,
    ))
    .expect("configs serialise");
    CacheKey::of(&shaping).to_string()
}

/// The seed of object `index`'s drop, views and GEN.
fn object_seed(config: &DatasetConfig, index: usize) -> u64 {
    config.seed ^ ((index as u64) << 20)
}

/// Object `index` settled on the table as its part of the dataset was built: its examples'
/// attempts replay there.
pub fn object_scene(
    config: &DatasetConfig,
    index: usize,
    object: &ObjectSpec,
) -> Result<ObjectScene, MmgpdError> {
    object.validate()?;
    let files = object.asset_files("o_")?;
    ObjectScene::settle(object, &files, object_seed(config, index), &config.attempt)
}

/// Builds object `index`: settles it, takes its view pairs, keeps GEN's frames by the rule,
/// and attempts every type at each.
pub fn build_object(
    config: &DatasetConfig,
    geometry: &HandGeometry,
    index: usize,
    object: &ObjectSpec,
) -> Result<ObjectData, MmgpdError> {
    let started = Instant::now();
    let scene = object_scene(config, index, object)?;
    let plans = pair_plans(config, index);
    let pairs = take_views(config, &scene, object, &plans)?;
    let mut examples = Vec::new();
    let mut frames_seen = 0;
    for (p, (pair, plan)) in pairs.iter().zip(&plans).enumerate() {
        let frames = match candidate_frames(&pair.first, &config.generator, plan.gen_seed) {
            Ok((frames, _)) => frames,
            // A view that shows too little of the object yields no frames.
            Err(_) => Vec::new(),
        };
        frames_seen += frames.len();
        let tree = KdTree::new(&pair.fused.points);
        let mut kept = 0;
        for frame in frames {
            if kept == config.candidates_per_pair {
                break;
            }
            let c = pair.first.points[frame.centroid_index];
            let checks = geometry.check_each(
                &pair.fused,
                &tree,
                &c,
                &frame.rotation,
                0.0,
                config.min_closing_points,
            );
            let feasible = checks.map(|r| r.is_ok());
            let placed =
                GraspType::ALL.map(|t| scene.place(t, &c, &frame.rotation, &config.attempt));
            let keep = match config.keep {
                KeepRule::NoTypeCollides => placed.iter().all(Option::is_some),
                KeepRule::AnyTypePlaces => placed.iter().any(Option::is_some),
            };
            if !keep {
                continue;
            }
            kept += 1;
            let outcomes = placed.map(|state| match state {
                Some(state) => scene.execute(state, &config.attempt, |_| {}),
                None => Outcome::Collides,
            });
            let r = frame.rotation;
            examples.push(Example {
                pair: p as u16,
                point: [c.x as f32, c.y as f32, c.z as f32],
                rotation: std::array::from_fn(|k| r[(k / 3, k % 3)] as f32),
                variant: frame.variant,
                feasible,
                outcomes,
            });
        }
    }
    Ok(ObjectData {
        object: object.clone(),
        pairs,
        frames: frames_seen,
        examples,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Builds (or loads from the cache) every object, `workers` at a time, calling `progress` with
/// each finished one (its index, its data, whether it came from the cache).
pub fn build_dataset(
    config: &DatasetConfig,
    progress: &(dyn Fn(usize, &ObjectData, bool) + Sync),
) -> Result<Dataset, MmgpdError> {
    config.validate()?;
    let geometry = HandGeometry::measure()?;
    let objects = config.object_specs();
    let indices: Vec<usize> = (0..objects.len()).collect();
    let threads = threads_or_cores(Some(config.workers).filter(|&w| w > 0));
    let built = try_map(
        &indices,
        threads,
        || Ok::<(), MmgpdError>(()),
        |_, &index| {
            let object = &objects[index];
            let file = object_cache_file(config, index, object);
            let key = object_key(config, index, object);
            let mut fresh_pairs = None;
            let (cached, from_cache) = load_or_build(&file, FORMAT, &key, "the object", || {
                let (cached, pairs) =
                    CachedObject::split(build_object(config, &geometry, index, object)?);
                fresh_pairs = Some(pairs);
                Ok::<_, MmgpdError>(cached)
            })?;
            let (pairs, differing) = match fresh_pairs {
                Some(pairs) => (pairs, 0),
                None => retake_views(config, index, object, &cached.pair_points)?,
            };
            let data = cached.with_pairs(pairs);
            progress(index, &data, from_cache);
            Ok((data, from_cache, differing))
        },
    )?;
    Ok(Dataset {
        from_cache: built.iter().filter(|(_, cached, _)| *cached).count(),
        differing_pairs: built.iter().map(|(_, _, differing)| differing).sum(),
        objects: built.into_iter().map(|(data, _, _)| data).collect(),
    })
}

/// The objects whose cache files exist (for training on a dataset still being built), in the
/// config's order; a file of another config or layout is an error naming it.
pub fn load_cached(config: &DatasetConfig) -> Result<Dataset, MmgpdError> {
    config.validate()?;
    let objects = config.object_specs();
    let mut cached = Vec::new();
    for (index, object) in objects.iter().enumerate() {
        let file = object_cache_file(config, index, object);
        let key = object_key(config, index, object);
        if let Some(data) = read_cache::<CachedObject>(&file, FORMAT, &key, "the object")? {
            cached.push((index, data));
        }
    }
    let threads = threads_or_cores(Some(config.workers).filter(|&w| w > 0));
    let retaken = try_map(
        &cached,
        threads,
        || Ok::<(), MmgpdError>(()),
        |_, (index, data)| retake_views(config, *index, &objects[*index], &data.pair_points),
    )?;
    let differing_pairs = retaken.iter().map(|(_, d)| d).sum();
    Ok(Dataset {
        from_cache: cached.len(),
        differing_pairs,
        objects: cached
            .into_iter()
            .zip(retaken)
            .map(|((_, data), (pairs, _))| data.with_pairs(pairs))
            .collect(),
    })
}

#[cfg(test)]
#[path = "dataset_tests.rs"]
mod tests;
