//! The stability dataset of the seed's §4.3.2: cylinders of varying height, radius and mass
//! in MuJoCo, two depth views of each, GEN candidates pruned by reachability, and for every
//! feasible candidate a grasp-and-lift attempt with the grasp controller whose outcome is the
//! binary label; with each label the grasp-centred crop of the cylinder's cloud in the grasp
//! frame (what the branch reads). Cylinders are built in parallel, one per worker at a time,
//! and each is cached in its own file, so an interrupted build resumes where it stopped.

use std::path::PathBuf;
use std::time::Instant;

use garla_envs::grasp::TrialOutcome;
use garla_envs::{
    CacheUse, EnvConfig, FreeObjectConfig, GraspsConfig, ManipulationEnv, ObjectTop, TaskKind,
    task_candidates,
};
use garla_grasps::CacheKey;
use garla_support::parallel::{threads_or_cores, try_map};
use serde::{Deserialize, Serialize};

use crate::attempt::attempt;
use crate::{AtogError, CropConfig};
use garla_support::cache_file::load_or_build;

/// Format of a cylinder's cache file; bump when [`CylinderData`] changes.
const FORMAT: u32 = 1;

/// How the stability dataset is made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilityDatasetConfig {
    /// The objects: cylinders (the seed: 10 "with varying heights, radii, and masses"), or
    /// with `top = "dome"` capsules (its §4.6.1).
    pub cylinders: Vec<FreeObjectConfig>,
    /// The cylinder task (the lift height, the episode length of the lift).
    pub env: EnvConfig,
    /// Depth views, GEN, the grasp controller, the candidate cache folder.
    pub grasps: GraspsConfig,
    /// The grasp-centred crop stored with each label.
    pub crop: CropConfig,
    /// Threads building cylinders side by side (0: one per core).
    pub workers: usize,
    /// Seed of the crops' resampling.
    pub seed: u64,
    /// Folder of the dataset's cache files, relative to the working directory.
    pub cache_dir: String,
}

/// Ten cylinders spread over radius 1.2–2.2 cm (GEN's hand model closes on at most 5 cm),
/// height 8–24 cm, mass 0.55–0.95 kg and friction 0.3–0.75, each range cut in ten and the cuts
/// paired in a fixed shuffled order (a Latin hypercube), so no two share a value.
fn default_cylinders() -> Vec<FreeObjectConfig> {
    const RADIUS: [f64; 10] = [
        0.012, 0.0131, 0.0142, 0.0153, 0.0164, 0.0176, 0.0187, 0.0198, 0.0209, 0.022,
    ];
    const HEIGHT: [f64; 10] = [0.20, 0.12, 0.24, 0.08, 0.16, 0.10, 0.22, 0.14, 0.18, 0.09];
    const MASS: [f64; 10] = [0.60, 0.75, 0.90, 0.65, 0.85, 0.55, 0.70, 0.95, 0.80, 0.78];
    const FRICTION: [f64; 10] = [0.5, 0.3, 0.65, 0.75, 0.35, 0.6, 0.4, 0.7, 0.45, 0.55];
    (0..10)
        .map(|i| FreeObjectConfig {
            radius: RADIUS[i],
            height: HEIGHT[i],
            mass: MASS[i],
            friction: FRICTION[i],
            top: ObjectTop::Flat,
        })
        .collect()
}

impl Default for StabilityDatasetConfig {
    fn default() -> Self {
        let mut grasps = GraspsConfig::default();
        // About 2,500 labelled attempts per cylinder (100 centroids gave 66 on average).
        grasps.generator.num_centroids = 3800;
        StabilityDatasetConfig {
            cylinders: default_cylinders(),
            env: EnvConfig {
                max_episode_steps: 30,
                ..EnvConfig::for_task(TaskKind::Cylinder)
            },
            grasps,
            crop: CropConfig {
                points: 256,
                ..CropConfig::default()
            },
            workers: 0,
            seed: 0,
            cache_dir: ".garla-cache/stability".to_string(),
        }
    }
}

impl StabilityDatasetConfig {
    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), AtogError> {
        if self.cylinders.is_empty() {
            return Err(AtogError::config(
                "dataset.cylinders",
                "at least one cylinder",
            ));
        }
        if self.env.task != TaskKind::Cylinder {
            return Err(AtogError::config(
                "dataset.env.task",
                "must be \"cylinder\" (the grasp-and-lift task)",
            ));
        }
        for i in 0..self.cylinders.len() {
            self.cylinder_env(i)
                .validate()
                .map_err(|e| AtogError::Config {
                    key: format!("dataset.cylinders[{i}]"),
                    problem: e.to_string(),
                })?;
        }
        self.grasps.validate().map_err(|e| AtogError::Config {
            key: "dataset.grasps".into(),
            problem: e.to_string(),
        })?;
        self.crop.validate()?;
        if self.cache_dir.is_empty() {
            return Err(AtogError::config("dataset.cache_dir", "name a folder"));
        }
        Ok(())
    }

    /// The env config of cylinder `index`.
    pub fn cylinder_env(&self, index: usize) -> EnvConfig {
        EnvConfig {
            object: self.cylinders[index].clone(),
            ..self.env.clone()
        }
    }
}

/// One labelled grasp-and-lift attempt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilityExample {
    /// Index of the cylinder in the config.
    pub cylinder: u16,
    /// The candidate's id in its cylinder's set.
    pub candidate: u32,
    /// The grasp pose in the cylinder's frame, `[px, py, pz, qw, qx, qy, qz]`.
    pub pose: [f32; 7],
    /// The grasp-centred crop, `crop.points` points in crop units.
    pub crop: Vec<[f32; 3]>,
    /// Whether the lift succeeded (the cylinder rose by the lift height).
    pub lifted: bool,
    /// What the attempt did.
    pub outcome: Attempt,
}

/// What a grasp-and-lift attempt did (a feasible candidate is always reachable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Attempt {
    /// The hand closed but too few fingers touched the cylinder.
    NoHold,
    /// The grasp held but the cylinder did not rise by the lift height (it slipped).
    Slipped,
    /// The cylinder rose by the lift height.
    Lifted,
}

/// One cylinder's share of the dataset and how it was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CylinderData {
    /// The object (a cylinder, or a capsule).
    #[serde(with = "object_in_cache")]
    pub object: FreeObjectConfig,
    /// GEN candidates after geometric pruning.
    pub generated: usize,
    /// Feasible candidates (reachable, collision-free), each attempted once.
    pub feasible: usize,
    /// Feasible candidates whose crop held too few points (counted, not labelled).
    pub too_few_points: usize,
    /// The labelled attempts.
    pub examples: Vec<StabilityExample>,
    /// Seconds the cylinder took (candidates and attempts), when built.
    pub seconds: f64,
}

impl CylinderData {
    /// Lifted attempts.
    pub fn positives(&self) -> usize {
        self.examples.iter().filter(|e| e.lifted).count()
    }
}

/// How a cache file holds its object: the four numbers of the files written before capsules
/// existed (bincode has no field names, so a fifth would make every older file unreadable).
/// The top is not stored: the file's name hashes the whole object, top included, and
/// [`build_dataset`] puts the config's object back on what it reads.
mod object_in_cache {
    use garla_envs::{FreeObjectConfig, ObjectTop};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    struct Stored {
        radius: f64,
        height: f64,
        mass: f64,
        friction: f64,
    }

    pub fn serialize<S: Serializer>(o: &FreeObjectConfig, s: S) -> Result<S::Ok, S::Error> {
        Stored {
            radius: o.radius,
            height: o.height,
            mass: o.mass,
            friction: o.friction,
        }
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<FreeObjectConfig, D::Error> {
        let s = Stored::deserialize(d)?;
        Ok(FreeObjectConfig {
            radius: s.radius,
            height: s.height,
            mass: s.mass,
            friction: s.friction,
            top: ObjectTop::Flat,
        })
    }
}

/// The whole dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityDataset {
    /// Per cylinder, in config order.
    pub cylinders: Vec<CylinderData>,
    /// How many cylinders came from the cache.
    pub from_cache: usize,
}

impl StabilityDataset {
    /// Every example, cylinder by cylinder.
    pub fn examples(&self) -> impl Iterator<Item = &StabilityExample> {
        self.cylinders.iter().flat_map(|c| &c.examples)
    }

    /// Labelled attempts in all.
    pub fn len(&self) -> usize {
        self.cylinders.iter().map(|c| c.examples.len()).sum()
    }

    /// Whether no attempt was labelled.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Fraction of attempts that lifted.
    pub fn positive_fraction(&self) -> f64 {
        let positives: usize = self.cylinders.iter().map(CylinderData::positives).sum();
        positives as f64 / self.len().max(1) as f64
    }
}

/// The cache file of cylinder `index`: named by a hash of everything that shapes its data.
pub fn cylinder_cache_file(config: &StabilityDatasetConfig, index: usize) -> PathBuf {
    let key = cylinder_key(config, index);
    PathBuf::from(&config.cache_dir).join(format!("cylinder-{index}-{key}.bin"))
}

fn cylinder_key(config: &StabilityDatasetConfig, index: usize) -> String {
    let shaping = serde_json::to_vec(&(
        FORMAT,
        config.cylinder_env(index),
        &config.grasps.perception,
        &config.grasps.generator,
        &config.grasps.controller,
        config.grasps.seed,
        &config.crop,
        config.seed,
    ))
    .expect("configs serialise");
    CacheKey::of(&shaping).to_string()
}

/// Builds cylinder `index`: its candidates (through the candidate cache), then one
/// grasp-and-lift attempt per feasible candidate, with the crop of each.
pub fn build_cylinder(
    config: &StabilityDatasetConfig,
    index: usize,
) -> Result<CylinderData, AtogError> {
    let started = Instant::now();
    let env_config = config.cylinder_env(index);
    let env_error = |message: String| AtogError::Env {
        cylinder: index,
        message,
    };
    let mut env = ManipulationEnv::new(env_config.clone()).map_err(|e| env_error(e.to_string()))?;
    let candidates = task_candidates(
        &mut env,
        &env_config,
        &config.grasps,
        None,
        CacheUse::LoadOrBuild,
    )
    .map_err(|e| env_error(e.to_string()))?;
    let mut examples = Vec::with_capacity(candidates.feasible.candidates.len());
    let mut too_few_points = 0;
    for candidate in &candidates.feasible.candidates {
        let crop_seed = config.seed ^ ((index as u64) << 32) ^ u64::from(candidate.id);
        let Some(attempted) = attempt(
            &mut env,
            &candidates,
            candidate,
            &config.grasps,
            &config.crop,
            crop_seed,
            &env_error,
        )?
        else {
            too_few_points += 1;
            continue;
        };
        let outcome = match attempted.outcome {
            TrialOutcome::Success => Attempt::Lifted,
            TrialOutcome::Failure => Attempt::Slipped,
            TrialOutcome::NoHold | TrialOutcome::Unreachable(_) => Attempt::NoHold,
        };
        examples.push(StabilityExample {
            cylinder: index as u16,
            candidate: candidate.id,
            pose: candidate.togc_input(),
            crop: attempted.crop,
            lifted: outcome == Attempt::Lifted,
            outcome,
        });
    }
    Ok(CylinderData {
        object: config.cylinders[index].clone(),
        generated: candidates.geometric.candidates.len(),
        feasible: candidates.feasible.candidates.len(),
        too_few_points,
        examples,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Builds (or loads from the cache) every cylinder, `workers` at a time, calling `progress`
/// with each finished cylinder. Each cylinder's file is written as soon as it is done.
pub fn build_dataset(
    config: &StabilityDatasetConfig,
    progress: &(dyn Fn(usize, &CylinderData, bool) + Sync),
) -> Result<StabilityDataset, AtogError> {
    config.validate()?;
    let indices: Vec<usize> = (0..config.cylinders.len()).collect();
    let threads = threads_or_cores(Some(config.workers).filter(|&w| w > 0));
    let built = try_map(
        &indices,
        threads,
        || Ok::<(), AtogError>(()),
        |_, &index| {
            let file = cylinder_cache_file(config, index);
            let key = cylinder_key(config, index);
            let mut built = load_or_build(&file, FORMAT, &key, "the cylinder", || {
                build_cylinder(config, index)
            })?;
            // The file holds no top (see `object_in_cache`); its name, the key, vouches for the
            // config's object.
            built.0.object = config.cylinders[index].clone();
            progress(index, &built.0, built.1);
            Ok(built)
        },
    )?;
    Ok(StabilityDataset {
        from_cache: built.iter().filter(|(_, cached)| *cached).count(),
        cylinders: built.into_iter().map(|(data, _)| data).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use garla_support::cache_file::{read_cache, write_cache};

    #[test]
    fn the_default_cylinders_share_no_radius_height_mass_or_friction() {
        let c = default_cylinders();
        assert_eq!(c.len(), 10);
        for field in [
            |o: &FreeObjectConfig| o.radius,
            |o: &FreeObjectConfig| o.height,
            |o: &FreeObjectConfig| o.mass,
            |o: &FreeObjectConfig| o.friction,
        ] {
            let mut values: Vec<f64> = c.iter().map(field).collect();
            values.sort_by(f64::total_cmp);
            values.dedup();
            assert_eq!(values.len(), 10);
        }
        StabilityDatasetConfig::default().validate().unwrap();
    }

    #[test]
    fn a_cylinder_too_wide_for_the_hand_is_named() {
        let mut config = StabilityDatasetConfig::default();
        config.cylinders[3].radius = 0.09;
        let err = config.validate().unwrap_err().to_string();
        assert!(
            err.contains("cylinders[3]") && err.contains("env.object.radius"),
            "{err}"
        );
    }

    #[test]
    fn each_cylinder_has_its_own_cache_file_and_a_config_change_renames_it() {
        let config = StabilityDatasetConfig::default();
        let a = cylinder_cache_file(&config, 0);
        assert_ne!(a, cylinder_cache_file(&config, 1));
        let mut other = config.clone();
        other.crop.points = 128;
        assert_ne!(a, cylinder_cache_file(&other, 0));
        // A capsule of the same size is another object (its file holds no top: the name does).
        let mut capsule = config.clone();
        capsule.cylinders[0].top = ObjectTop::Dome;
        assert_ne!(a, cylinder_cache_file(&capsule, 0));
    }

    #[test]
    fn a_cache_file_round_trips_and_one_of_another_config_is_refused() {
        let dir = std::env::temp_dir().join(format!("garla-stability-{}", std::process::id()));
        let path = dir.join("cylinder.bin");
        let data = CylinderData {
            object: FreeObjectConfig::default(),
            generated: 3,
            feasible: 2,
            too_few_points: 1,
            examples: vec![StabilityExample {
                cylinder: 0,
                candidate: 7,
                pose: [0.0, 0.0, 0.01, 1.0, 0.0, 0.0, 0.0],
                crop: vec![[0.1, -0.2, 0.3]; 4],
                lifted: false,
                outcome: Attempt::Slipped,
            }],
            seconds: 1.5,
        };
        write_cache(&path, FORMAT, "key-a", &data).unwrap();
        assert_eq!(
            read_cache(&path, FORMAT, "key-a", "it").unwrap(),
            Some(data.clone())
        );
        // A capsule's file reads back as its numbers (build_dataset restores the top).
        let capsule = CylinderData {
            object: FreeObjectConfig {
                top: ObjectTop::Dome,
                ..data.object.clone()
            },
            ..data.clone()
        };
        write_cache(&path, FORMAT, "key-a", &capsule).unwrap();
        assert_eq!(
            read_cache(&path, FORMAT, "key-a", "it").unwrap(),
            Some(data)
        );
        let err = read_cache::<CylinderData>(&path, FORMAT, "key-b", "it")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("cylinder.bin") && err.contains("another config"),
            "{err}"
        );
        std::fs::write(&path, b"garbage").unwrap();
        let err = read_cache::<CylinderData>(&path, FORMAT, "key-a", "it")
            .unwrap_err()
            .to_string();
        assert!(err.contains("cannot be decoded"), "{err}");
        assert_eq!(
            read_cache::<CylinderData>(&dir.join("absent.bin"), FORMAT, "key-a", "it").unwrap(),
            None
        );
        std::fs::remove_dir_all(dir).ok();
    }
}
