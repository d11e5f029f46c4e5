//! Checkpoints of the learning state: TD3's actor, both critics, their targets, both Adam
//! states, counters and noise RNG; the TOGC's network, Adam state, dataset and RNG; and any
//! named counters of the caller. Written atomically ([`write_atomic`]): a reader after a
//! crash finds the old checkpoint or the new one.

use std::collections::BTreeMap;
use std::path::Path;

use burn::optim::ModuleOptimizer;
use burn::tensor::{Bytes, Device};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::codec::{Reader, Writer};
use crate::policy::{load_bytes, record_bytes};
use crate::togc::GraspExample;
use crate::{LearnerError, Td3, Td3Config, Togc, TogcConfig};

const MAGIC: &[u8; 8] = b"GARLACK1";
const CLASSIFIER_MAGIC: &[u8; 8] = b"GARLATG1";

#[derive(Debug, Serialize, Deserialize)]
struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_pos: String,
}

impl RngState {
    fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    fn restore(&self) -> Result<ChaCha8Rng, String> {
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse::<u128>().map_err(|e| e.to_string())?);
        Ok(rng)
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct TogcMeta {
    config: TogcConfig,
    dataset: Vec<(u64, GraspExample)>,
    times_trained: u64,
    rng: RngState,
}

#[derive(Debug, Serialize, Deserialize)]
struct Meta {
    td3_config: Td3Config,
    obs_dim: usize,
    action_dim: usize,
    updates: u64,
    actor_updates: u64,
    td3_rng: RngState,
    togc: Option<TogcMeta>,
    counters: BTreeMap<String, u64>,
}

/// What [`load_checkpoint`] gives back.
#[derive(Debug)]
pub struct Restored {
    /// The TD3 learner, ready to continue training.
    pub td3: Td3,
    /// The TOGC with its dataset, if one was saved.
    pub togc: Option<Togc>,
    /// The caller's named counters (episodes, environment steps, ...).
    pub counters: BTreeMap<String, u64>,
}

/// The optimizer state as burnpack bytes, its tensors in name order: burn-optim lists them
/// in the order of a hash map, which differs from process to process, so that the same state
/// gave different bytes (and the same run different checkpoints).
fn optim_bytes(optim: &ModuleOptimizer) -> Result<Vec<u8>, LearnerError> {
    let record = |e: &dyn std::fmt::Display| LearnerError::Record(format!("optimizer state: {e}"));
    let bytes = optim.into_bytes().map_err(|e| record(&e))?;
    let reader = burn_pack::Reader::from_bytes(bytes).map_err(|e| record(&e))?;
    let scalars = reader.scalars().clone();
    let metadata = reader.metadata().clone();
    let mut tensors = reader.into_tensors().map_err(|e| record(&e))?;
    tensors.sort_by(|a, b| a.name.cmp(&b.name));
    let mut writer = burn_pack::Writer::new(tensors);
    for (key, value) in &scalars {
        writer = writer.with_scalar(key, *value);
    }
    for (key, value) in &metadata {
        writer = writer.with_metadata(key, value);
    }
    Ok(writer.into_bytes().map_err(|e| record(&e))?.to_vec())
}

fn optim_load(optim: ModuleOptimizer, bytes: &[u8]) -> Result<ModuleOptimizer, LearnerError> {
    let bytes = Bytes::from_bytes_vec(bytes.to_vec());
    crate::policy::check_record(bytes.clone(), "optimizer state")?;
    optim
        .from_bytes(bytes)
        .map_err(|e| LearnerError::Record(e.to_string()))
}

/// Encodes the learning state (see the module docs) as bytes.
pub fn checkpoint_bytes(
    td3: &Td3,
    togc: Option<&Togc>,
    counters: &BTreeMap<String, u64>,
) -> Result<Vec<u8>, LearnerError> {
    let meta = Meta {
        td3_config: td3.config.clone(),
        obs_dim: td3.obs_dim,
        action_dim: td3.action_dim,
        updates: td3.updates,
        actor_updates: td3.actor_updates,
        td3_rng: RngState::of(&td3.rng),
        togc: togc.map(togc_meta),
        counters: counters.clone(),
    };
    let mut w = Writer::new(MAGIC);
    w.bytes(&serde_json::to_vec(&meta).map_err(|e| LearnerError::Record(e.to_string()))?);
    // With a native engine the burn networks carry its weights and its Adam states are
    // written as burn-optim's records, so a checkpoint reads back with either engine.
    w.bytes(&record_bytes(td3.burn_module(&td3.actor, "actor"))?);
    w.bytes(&record_bytes(
        td3.burn_module(&td3.actor_target, "actor_target"),
    )?);
    w.bytes(&record_bytes(td3.burn_module(&td3.qf, "qf"))?);
    w.bytes(&record_bytes(td3.burn_module(&td3.qf_target, "qf_target"))?);
    let records = match &td3.native {
        Some(native) => native.optimizer_records(td3)?,
        None => crate::native::OptimizerRecords {
            actor: None,
            qf: None,
        },
    };
    w.bytes(
        &records
            .actor
            .map_or_else(|| optim_bytes(&td3.actor_optimizer), Ok)?,
    );
    w.bytes(
        &records
            .qf
            .map_or_else(|| optim_bytes(&td3.q_optimizer), Ok)?,
    );
    if let Some(t) = togc {
        w.bytes(&record_bytes(t.net.clone())?);
        w.bytes(&optim_bytes(&t.optimizer)?);
    }
    Ok(w.finish())
}

/// Decodes [`checkpoint_bytes`] output onto `device` (e.g. `Device::flex()`).
pub fn restore_bytes(bytes: &[u8], device: &Device) -> Result<Restored, LearnerError> {
    restore(bytes, device).map_err(bad_checkpoint("(bytes)"))
}

/// [`LearnerError::BadCheckpoint`] of `path`, for the problem it is given.
fn bad_checkpoint(path: impl Into<String>) -> impl FnOnce(String) -> LearnerError {
    let path = path.into();
    move |problem| LearnerError::BadCheckpoint { path, problem }
}

fn restore(bytes: &[u8], device: &Device) -> Result<Restored, String> {
    let mut r = Reader::new(bytes, MAGIC)?;
    let meta: Meta = serde_json::from_slice(r.bytes()?).map_err(|e| e.to_string())?;
    let e = |e: LearnerError| e.to_string();
    // Sizes are checked before any network is built from them (the config's widths are
    // checked by Td3::new): a damaged file must not make the process allocate without bound.
    for (what, d) in [("obs_dim", meta.obs_dim), ("action_dim", meta.action_dim)] {
        if !(1..=crate::MAX_LAYER_WIDTH).contains(&d) {
            return Err(format!(
                "{what} {d} is outside 1..={}",
                crate::MAX_LAYER_WIDTH
            ));
        }
    }
    let mut td3 = Td3::new(meta.td3_config, meta.obs_dim, meta.action_dim, device).map_err(e)?;
    td3.actor = load_bytes(td3.actor, r.bytes()?).map_err(e)?;
    td3.actor_target = load_bytes(td3.actor_target, r.bytes()?).map_err(e)?;
    td3.qf = load_bytes(td3.qf, r.bytes()?).map_err(e)?;
    td3.qf_target = load_bytes(td3.qf_target, r.bytes()?).map_err(e)?;
    let (actor_state, q_state) = (r.bytes()?, r.bytes()?);
    td3.actor_optimizer = optim_load(td3.actor_optimizer, actor_state).map_err(e)?;
    td3.q_optimizer = optim_load(td3.q_optimizer, q_state).map_err(e)?;
    td3.updates = meta.updates;
    td3.actor_updates = meta.actor_updates;
    if td3.native.is_some() {
        td3.native = Some(crate::NativeTd3::restore(&td3, actor_state, q_state).map_err(e)?);
    }
    td3.rng = meta.td3_rng.restore()?;
    let togc = match meta.togc {
        None => None,
        Some(tm) => Some(togc_restore(tm, &mut r, device)?),
    };
    Ok(Restored {
        td3,
        togc,
        counters: meta.counters,
    })
}

/// Writes a checkpoint to `path` atomically ([`garla_support::fs::write_atomic`]: a temporary
/// file in the same folder, fsynced, renamed over `path`, the folder fsynced).
pub fn save_checkpoint(
    path: &Path,
    td3: &Td3,
    togc: Option<&Togc>,
    counters: &BTreeMap<String, u64>,
) -> Result<(), LearnerError> {
    let bytes = checkpoint_bytes(td3, togc, counters)?;
    garla_support::fs::write_atomic(path, &bytes).map_err(|source| LearnerError::Io {
        path: path.display().to_string(),
        source,
    })?;
    tracing::info!(path = %path.display(), bytes = bytes.len(), "checkpoint saved");
    Ok(())
}

fn togc_meta(t: &Togc) -> TogcMeta {
    TogcMeta {
        config: t.config.clone(),
        dataset: t.dataset.iter().map(|(k, v)| (*k, v.clone())).collect(),
        times_trained: t.times_trained,
        rng: RngState::of(&t.rng),
    }
}

fn togc_restore(tm: TogcMeta, r: &mut Reader<'_>, device: &Device) -> Result<Togc, String> {
    let e = |e: LearnerError| e.to_string();
    let mut t = Togc::new(tm.config, device).map_err(e)?;
    t.net = load_bytes(t.net, r.bytes()?).map_err(e)?;
    t.optimizer = optim_load(t.optimizer, r.bytes()?).map_err(e)?;
    t.dataset = tm.dataset.into_iter().collect();
    t.times_trained = tm.times_trained;
    t.rng = tm.rng.restore()?;
    Ok(t)
}

/// Encodes the grasp classifier alone (network, Adam state, dataset, RNG, training count):
/// what the classifier actor contributes to a run's checkpoint.
pub fn classifier_bytes(togc: &Togc) -> Result<Vec<u8>, LearnerError> {
    let mut w = Writer::new(CLASSIFIER_MAGIC);
    w.bytes(
        &serde_json::to_vec(&togc_meta(togc)).map_err(|e| LearnerError::Record(e.to_string()))?,
    );
    w.bytes(&record_bytes(togc.net.clone())?);
    w.bytes(&optim_bytes(&togc.optimizer)?);
    Ok(w.finish())
}

/// Decodes [`classifier_bytes`] output onto `device`; `origin` names the source in errors.
pub fn restore_classifier_bytes(
    bytes: &[u8],
    device: &Device,
    origin: &str,
) -> Result<Togc, LearnerError> {
    let restore = || -> Result<Togc, String> {
        let mut r = Reader::new(bytes, CLASSIFIER_MAGIC)?;
        let meta: TogcMeta = serde_json::from_slice(r.bytes()?).map_err(|e| e.to_string())?;
        togc_restore(meta, &mut r, device)
    };
    restore().map_err(bad_checkpoint(origin))
}

/// Reads a checkpoint written by [`save_checkpoint`].
pub fn load_checkpoint(path: &Path, device: &Device) -> Result<Restored, LearnerError> {
    let bytes = std::fs::read(path).map_err(|source| LearnerError::Io {
        path: path.display().to_string(),
        source,
    })?;
    restore(&bytes, device).map_err(bad_checkpoint(path.display().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::random_batch;
    use crate::togc::TogcInput;

    /// Pose-only predictions for `poses`.
    fn predict(togc: &Togc, poses: &[[f32; 7]]) -> Vec<f32> {
        let inputs: Vec<TogcInput> = poses.iter().map(|&p| p.into()).collect();
        togc.predict_success(&inputs).expect("pose-only inputs fit")
    }

    fn small_td3() -> Td3 {
        let config = Td3Config {
            hidden: [32, 32],
            batch_size: 16,
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            ..Td3Config::default()
        };
        Td3::new(config, 5, 2, &Device::flex()).expect("valid")
    }

    #[test]
    fn save_and_load_give_bit_identical_actions_q_values_and_training() {
        let mut td3 = small_td3();
        for i in 0..5 {
            td3.update(&random_batch(16, 5, 2, i)).expect("dims");
        }
        let mut togc = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
        for id in 0..24 {
            let x = id as f32 / 24.0;
            togc.record(
                id,
                [x, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                vec![x; 5],
                id % 2 == 0,
            )
            .expect("the input fits");
        }
        togc.train_epochs(2, &[1.0; 24]).expect("ready");
        let counters: BTreeMap<String, u64> = [("episodes".to_string(), 42)].into();

        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("learner.ckpt");
        save_checkpoint(&path, &td3, Some(&togc), &counters).expect("saves");
        assert_eq!(
            std::fs::read_dir(dir.path()).expect("dir").count(),
            1,
            "no temp left"
        );
        let restored = load_checkpoint(&path, &Device::flex()).expect("loads");
        let (mut td3b, togcb) = (restored.td3, restored.togc.expect("togc saved"));
        assert_eq!(restored.counters, counters);

        let states: Vec<Vec<f32>> = (0..7).map(|i| vec![i as f32 * 0.1 - 0.3; 5]).collect();
        let actions: Vec<Vec<f32>> = (0..7).map(|i| vec![0.1 * i as f32 - 0.3, 0.2]).collect();
        let bits =
            |v: Vec<Vec<f32>>| -> Vec<u32> { v.iter().flatten().map(|x| x.to_bits()).collect() };
        assert_eq!(
            bits(td3.policy().act_batch(&states).expect("dims")),
            bits(td3b.policy().act_batch(&states).expect("dims"))
        );
        assert_eq!(
            bits(td3.q_values(&states, &actions).expect("dims")),
            bits(td3b.q_values(&states, &actions).expect("dims"))
        );
        assert_eq!(td3b.updates(), 5);
        assert_eq!(td3b.policy_version(), td3.policy_version());
        let poses: Vec<[f32; 7]> = (0..5)
            .map(|i| [i as f32 * 0.2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
            .collect();
        assert_eq!(predict(&togc, &poses), predict(&togcb, &poses));
        assert_eq!(togc.dataset(), togcb.dataset());
        // The classifier alone round-trips too (the classifier actor's share of a run checkpoint).
        let alone = restore_classifier_bytes(
            &classifier_bytes(&togc).expect("encodes"),
            &Device::flex(),
            "test",
        )
        .expect("decodes");
        assert_eq!(predict(&togc, &poses), predict(&alone, &poses));
        assert_eq!(togc.dataset(), alone.dataset());
        assert!(alone.trained_once());
        let err = restore_classifier_bytes(b"GARLACK1 nope", &Device::flex(), "classifier.ckpt")
            .expect_err("a learner checkpoint is not a classifier checkpoint");
        assert!(err.to_string().contains("classifier.ckpt"), "{err}");

        // Optimizer states, targets and noise RNG came back too: training continues identically.
        for i in 10..14 {
            td3.update(&random_batch(16, 5, 2, i)).expect("dims");
            td3b.update(&random_batch(16, 5, 2, i)).expect("dims");
        }
        assert_eq!(
            bits(td3.q_values(&states, &actions).expect("dims")),
            bits(td3b.q_values(&states, &actions).expect("dims"))
        );
        assert_eq!(
            bits(td3.policy().act_batch(&states).expect("dims")),
            bits(td3b.policy().act_batch(&states).expect("dims"))
        );
    }

    #[test]
    fn a_foreign_file_is_a_clear_error() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("x.ckpt");
        std::fs::write(&path, b"not a checkpoint").expect("write");
        let err = load_checkpoint(&path, &Device::flex()).expect_err("garbage");
        assert!(err.to_string().contains("not written by"), "{err}");
        assert!(load_checkpoint(&dir.path().join("missing"), &Device::flex()).is_err());
    }

    /// Decodes `n` mutations of `valid` with `decode`: each is a value or an error, never a
    /// panic; how many were refused.
    fn refused_mutations<T, E>(
        valid: &[u8],
        n: usize,
        mut decode: impl FnMut(&[u8]) -> Result<T, E>,
    ) -> usize {
        let mut mutator = garla_protocol::fuzz::Mutator::new(valid.len() as u64);
        (0..n)
            .filter(|_| decode(&mutator.mutate(valid)).is_err())
            .count()
    }

    #[test]
    fn mutated_checkpoints_classifiers_and_policies_are_refused_or_read_never_a_panic() {
        let td3 = small_td3();
        let mut togc = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
        togc.record(1, [0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], vec![0.5; 5], true)
            .expect("the input fits");
        let device = Device::flex();
        let checkpoint = checkpoint_bytes(&td3, Some(&togc), &BTreeMap::new()).expect("encodes");
        let refused = refused_mutations(&checkpoint, 400, |b| restore_bytes(b, &device));
        eprintln!("{refused} of 400 mutated checkpoints refused");
        assert!(
            refused >= 100,
            "{refused} of 400 mutated checkpoints refused"
        );
        let classifier = classifier_bytes(&togc).expect("encodes");
        let refused = refused_mutations(&classifier, 400, |b| {
            restore_classifier_bytes(b, &device, "t")
        });
        eprintln!("{refused} of 400 mutated classifiers refused");
        assert!(
            refused >= 100,
            "{refused} of 400 mutated classifiers refused"
        );
        let weights = togc.weights_bytes().expect("encodes");
        let mut held = Togc::new(TogcConfig::default(), &device).expect("valid");
        let refused = refused_mutations(&weights, 1000, |b| held.load_weights(b));
        eprintln!("{refused} of 1,000 mutated classifier weights refused");
        assert!(
            refused >= 100,
            "{refused} of 1,000 mutated classifier weights refused"
        );
        let policy = td3.export_policy().expect("encodes");
        let shape = crate::PolicyShape {
            obs_dim: 5,
            action_dim: 2,
            hidden: [32, 32],
        };
        let refused = refused_mutations(&policy, 1000, |b| {
            crate::Policy::from_bytes_expecting(b, &device, &shape)
        });
        eprintln!("{refused} of 1,000 mutated policies refused");
        assert!(
            refused >= 100,
            "{refused} of 1,000 mutated policies refused"
        );
    }

    #[test]
    fn a_checkpoint_declaring_huge_sizes_is_refused_before_building_networks() {
        let td3 = small_td3();
        let bytes = checkpoint_bytes(&td3, None, &BTreeMap::new()).expect("encodes");
        // The frame: magic (8 bytes), the meta's length (u64), the meta's JSON, the records.
        let len = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
        let meta = String::from_utf8(bytes[16..16 + len].to_vec()).expect("json");
        let forged_meta = meta.replacen("\"obs_dim\":5", "\"obs_dim\":1099511627776", 1);
        assert_ne!(forged_meta, meta, "the meta names obs_dim");
        let mut forged = bytes[..8].to_vec();
        forged.extend_from_slice(&(forged_meta.len() as u64).to_le_bytes());
        forged.extend_from_slice(forged_meta.as_bytes());
        forged.extend_from_slice(&bytes[16 + len..]);
        let Err(err) = restore_bytes(&forged, &Device::flex()) else {
            panic!("a checkpoint declaring obs_dim 2^40 was read");
        };
        assert!(err.to_string().contains("obs_dim"), "{err}");
        let config = Td3Config {
            hidden: [1 << 20, 32],
            ..Td3Config::default()
        };
        let Err(err) = Td3::new(config, 5, 2, &Device::flex()) else {
            panic!("a hidden width of 2^20 was accepted");
        };
        assert!(err.to_string().contains("td3.hidden"), "{err}");
    }

    /// Found by the `checkpoint` fuzz target: an optimizer record whose tensor carries no
    /// parameter id made burn-optim's loader panic ("Optimizer record tensors should carry a
    /// parameter id"), aborting the process that read the checkpoint.
    #[test]
    fn an_optimizer_record_naming_no_parameter_is_refused() {
        use burn::tensor::DType;
        let moment = burn_pack::Tensor::new(
            "7.moment_1".into(),
            DType::F32,
            [1],
            None,
            Bytes::from_bytes_vec(1.0_f32.to_le_bytes().to_vec()),
        );
        let pack = burn_pack::Writer::new(vec![moment])
            .into_bytes()
            .expect("a pack");
        let td3 = small_td3();
        let Err(err) = optim_load(td3.actor_optimizer, &pack) else {
            panic!("an optimizer record naming no parameter loaded");
        };
        assert!(err.to_string().contains("names no parameter"), "{err}");
        // The record of a trained optimizer still loads.
        let mut td3 = small_td3();
        td3.update(&random_batch(16, 5, 2, 0)).expect("dims");
        let bytes = optim_bytes(&td3.q_optimizer).expect("encodes");
        optim_load(td3.q_optimizer, &bytes).expect("a real record loads");
    }

    /// Found by the `checkpoint` fuzz target, in a classifier checkpoint (and reachable from
    /// the network through `Togc::load_weights` and `Policy::from_bytes_expecting`): a network
    /// record whose tensor is stored as i32 made burn panic ("Expected float dtype, got I32").
    #[test]
    fn a_network_record_of_integers_is_refused() {
        let togc = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
        let real = record_bytes(togc.net.clone()).expect("encodes");
        let tensors = burn_pack::Reader::from_bytes(Bytes::from_bytes_vec(real))
            .and_then(burn_pack::Reader::into_tensors)
            .expect("a real record");
        let as_integers = tensors
            .into_iter()
            .map(|t| {
                let (name, _, shape, id, bytes) = t.into_parts().expect("in memory");
                burn_pack::Tensor::new(name, burn::tensor::DType::I32, shape, id, bytes)
            })
            .collect();
        let forged = burn_pack::Writer::new(as_integers)
            .into_bytes()
            .expect("a pack");
        let mut loader = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
        let Err(err) = loader.load_weights(&forged) else {
            panic!("a record of i32 tensors loaded");
        };
        assert!(err.to_string().contains("not f32"), "{err}");
    }

    /// Found by the `checkpoint` fuzz target: an optimizer record declaring a parameter's
    /// state of rank 18 made burn-optim panic ("Unsupported tensor rank for optimizer state").
    #[test]
    fn an_optimizer_state_of_an_unsupported_rank_is_refused() {
        let mut td3 = small_td3();
        td3.update(&random_batch(16, 5, 2, 0)).expect("dims");
        let real = optim_bytes(&td3.q_optimizer).expect("encodes");
        let reader = burn_pack::Reader::from_bytes(Bytes::from_bytes_vec(real)).expect("a pack");
        let tensors = reader.into_tensors().expect("in memory");
        let id = tensors[0].param_id.expect("a parameter's state");
        // burn-optim reads a state's rank from `<param id>.__rank` when the record has one.
        let forged = burn_pack::Writer::new(tensors)
            .with_scalar(&format!("{id}.__rank"), burn_pack::Scalar::UInt(18));
        let forged = forged.into_bytes().expect("a pack");
        let Err(err) = optim_load(small_td3().q_optimizer, &forged) else {
            panic!("an optimizer state of rank 18 loaded");
        };
        assert!(err.to_string().contains("__rank is 18"), "{err}");
    }
}
