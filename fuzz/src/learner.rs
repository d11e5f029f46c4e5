//! The learner's records: policy snapshots, classifier weights and checkpoints, in the small
//! shapes the targets expect (so that a valid record stays a few kilobytes).

use std::collections::BTreeMap;

use garla_learner::checkpoint::{checkpoint_bytes, classifier_bytes};
use garla_learner::{Device, PolicyShape, Td3, Td3Config, Togc, TogcConfig};

/// Policy input width (observation + goal) of the targets' run.
pub const OBS: usize = 5;
/// Action width of the targets' run.
pub const ACTION: usize = 2;
/// Hidden widths of the targets' actor, critics and classifier.
pub const HIDDEN: [usize; 2] = [8, 8];

/// The policy shape the policy target's receiver expects.
pub fn policy_shape() -> PolicyShape {
    PolicyShape {
        obs_dim: OBS,
        action_dim: ACTION,
        hidden: HIDDEN,
    }
}

/// The classifier config of the targets' run (pose-only input).
pub fn togc_config() -> TogcConfig {
    TogcConfig {
        hidden: HIDDEN,
        batch_size: 4,
        ..TogcConfig::default()
    }
}

/// A small TD3 learner after a few updates (so its Adam state is not empty).
fn td3() -> Td3 {
    let config = Td3Config {
        hidden: HIDDEN,
        batch_size: 4,
        ..Td3Config::default()
    };
    let mut td3 = Td3::new(config, OBS, ACTION, &Device::flex()).expect("a valid config");
    for i in 0..3 {
        let batch = garla_learner::bench::random_batch(4, OBS, ACTION, i);
        td3.update(&batch).expect("the batch fits");
    }
    td3
}

/// A small classifier with a few recorded grasps.
fn togc() -> Togc {
    let mut togc = Togc::new(togc_config(), &Device::flex()).expect("a valid config");
    for id in 0..4_u64 {
        let x = id as f32 / 4.0;
        togc.record(
            id,
            [x, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            vec![x; OBS],
            id % 2 == 0,
        )
        .expect("the input fits");
    }
    togc
}

/// A policy snapshot of [`policy_shape`].
pub fn policy_seeds() -> Vec<Vec<u8>> {
    vec![td3().policy().to_bytes().expect("encodes")]
}

/// Classifier weights of [`togc_config`], as the classifier broadcasts them.
pub fn classifier_seeds() -> Vec<Vec<u8>> {
    vec![togc().weights_bytes().expect("encodes")]
}

/// A learner checkpoint with and without a classifier, and a classifier checkpoint.
pub fn checkpoint_seeds() -> Vec<Vec<u8>> {
    let (td3, togc) = (td3(), togc());
    let counters: BTreeMap<String, u64> = [("episodes".to_string(), 42)].into();
    vec![
        checkpoint_bytes(&td3, Some(&togc), &counters).expect("encodes"),
        checkpoint_bytes(&td3, None, &BTreeMap::new()).expect("encodes"),
        classifier_bytes(&togc).expect("encodes"),
    ]
}
