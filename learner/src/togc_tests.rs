use burn::tensor::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::weight_grasp::flipping_weights;

/// Pose-only predictions for `poses` (the inputs fit a pose-only classifier).
fn predict(togc: &Togc, poses: &[[f32; POSE_DIM]]) -> Vec<f32> {
    let inputs: Vec<TogcInput> = poses.iter().map(|&p| p.into()).collect();
    togc.predict_success(&inputs).expect("pose-only inputs fit")
}

#[test]
fn quaternions_are_canonical() {
    let a = canonical_pose([1.0, 2.0, 3.0], [-0.5, 0.5, -0.5, 0.5]);
    let b = canonical_pose([1.0, 2.0, 3.0], [0.5, -0.5, 0.5, -0.5]);
    assert_eq!(a, b);
    assert!(a[3] >= 0.0);
    let c = canonical_pose([0.0; 3], [0.0, 0.0, -2.0, 0.0]);
    assert_eq!(&c[3..], &[0.0, 0.0, 1.0, 0.0]);
}

#[test]
fn repeated_grasps_overwrite_and_readiness_needs_ten_of_each() {
    let mut togc = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    for id in 0..10 {
        togc.record(id, [0.0; 7], vec![0.0], true)
            .expect("the input fits");
    }
    for id in 10..19 {
        togc.record(id, [0.0; 7], vec![0.0], false)
            .expect("the input fits");
    }
    assert!(!togc.ready());
    assert!(matches!(
        togc.train_epochs(1, &[1.0; 19]),
        Err(LearnerError::NotReady { .. })
    ));
    togc.record(3, [1.0; 7], vec![5.0], false)
        .expect("the input fits"); // overwrite: one positive fewer
    assert_eq!(togc.class_counts(), (9, 10));
    assert_eq!(togc.dataset()[&3].state, vec![5.0]);
    assert!(!togc.ready());
    togc.record(19, [1.0; 7], vec![6.0], true)
        .expect("the input fits");
    assert!(togc.ready());
    assert_eq!(togc.dataset().len(), 20);
    assert!(
        togc.train_epochs(1, &[1.0; 19]).is_err(),
        "one weight per grasp"
    );
    togc.train_epochs(1, &[1.0; 20]).expect("ready");
    assert!(togc.trained_once());
}

/// A dataset of 10 positives (ids 0..10) and 10 negatives (ids 10..20) under `gate`.
fn ten_of_each(gate: TrainingGate) -> Togc {
    let config = TogcConfig {
        gate,
        ..TogcConfig::default()
    };
    let mut togc = Togc::new(config, &Device::flex()).expect("valid");
    for id in 0..20 {
        togc.record(id, [id as f32 * 0.05; 7], vec![0.0], id < 10)
            .expect("the input fits");
    }
    togc
}

/// The default gate (§5.4, SPEC §1.6): trained once, the TOGC trains after every later
/// episode, even when overwrites empty one class, and its loss stays finite.
#[test]
fn once_trained_the_default_gate_trains_after_every_episode_even_with_one_class_emptied() {
    let mut togc = ten_of_each(TrainingGate::default());
    assert!(togc.ready());
    togc.train_epochs(1, &[1.0; 20]).expect("first training");
    // Every positive is overwritten with a negative: one class is empty.
    for id in 0..10 {
        togc.record(id, [id as f32 * 0.05; 7], vec![1.0], false)
            .expect("the input fits");
        assert!(togc.ready(), "after overwrite of grasp {id}");
    }
    assert_eq!(togc.class_counts(), (0, 20));
    let loss = togc
        .train_epochs(2, &[1.0; 20])
        .expect("trains with one class");
    assert!(loss.is_finite() && loss >= 0.0, "loss {loss}");
    // It learned the one label it holds: every stored grasp now predicts failure.
    let poses: Vec<[f32; POSE_DIM]> = togc.dataset().values().map(|e| e.pose).collect();
    let before = predict(&togc, &poses);
    togc.train_epochs(20, &[1.0; 20]).expect("trains again");
    let after = predict(&togc, &poses);
    let mean = |p: &[f32]| p.iter().sum::<f32>() / p.len() as f32;
    assert!(mean(&after) < mean(&before), "{before:?} → {after:?}");
}

/// `every_training` (§5.3.3's reading) keeps gating after the first training.
#[test]
fn the_every_training_gate_refuses_once_a_class_falls_below_the_minimum() {
    let mut togc = ten_of_each(TrainingGate::EveryTraining);
    togc.train_epochs(1, &[1.0; 20]).expect("first training");
    togc.record(0, [0.0; 7], vec![1.0], false)
        .expect("the input fits");
    assert_eq!(togc.class_counts(), (9, 11));
    assert!(!togc.ready());
    assert!(matches!(
        togc.train_epochs(1, &[1.0; 20]),
        Err(LearnerError::NotReady { .. })
    ));
}

/// The gate parses from TOML by name, and a misspelt one is refused by its value.
#[test]
fn the_gate_is_a_named_config_value() {
    let config: TogcConfig = toml::from_str("gate = \"every_training\"").expect("valid");
    assert_eq!(config.gate, TrainingGate::EveryTraining);
    assert_eq!(TogcConfig::default().gate, TrainingGate::FirstTraining);
    let err = toml::from_str::<TogcConfig>("gate = \"always\"").expect_err("unknown");
    assert!(err.to_string().contains("always"), "{err}");
}

/// A synthetic grasp: position in the unit cube away from the plane x = 0 (margin 0.1), an
/// orientation near the identity (candidates of one approach direction, noise 0.2).
fn random_pose(rng: &mut ChaCha8Rng) -> [f32; POSE_DIM] {
    let mut u = || rng.random_range(-1.0_f32..1.0);
    loop {
        let position = [u(), u(), u()];
        if position[0].abs() > 0.1 {
            let q = [1.0 + 0.2 * u(), 0.2 * u(), 0.2 * u(), 0.2 * u()];
            return canonical_pose(position, q);
        }
    }
}

fn accuracy(
    togc: &Togc,
    poses: &[[f32; POSE_DIM]],
    truth: impl Fn(&[f32; POSE_DIM]) -> bool,
) -> f32 {
    let p = predict(togc, poses);
    let correct = poses
        .iter()
        .zip(&p)
        .filter(|(x, p)| (**p > 0.5) == truth(x))
        .count();
    correct as f32 / poses.len() as f32
}

#[test]
fn learns_a_separable_labeling_from_twenty_examples() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let truth = |p: &[f32; POSE_DIM]| p[0] > 0.0;
    let mut togc = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    let (mut pos, mut neg, mut id) = (0, 0, 0);
    while pos < 10 || neg < 10 {
        let pose = random_pose(&mut rng);
        let label = truth(&pose);
        if (label && pos < 10) || (!label && neg < 10) {
            togc.record(id, pose, vec![], label)
                .expect("the input fits");
            id += 1;
            if label { pos += 1 } else { neg += 1 }
        }
    }
    // Retrained for 10 epochs after each of 20 episodes, as in the loop.
    for _ in 0..20 {
        togc.train_epochs(10, &[1.0; 20]).expect("ready");
    }
    let test: Vec<_> = (0..1000).map(|_| random_pose(&mut rng)).collect();
    let acc = accuracy(&togc, &test, truth);
    println!("TOGC accuracy from 20 examples: {acc}");
    assert!(acc >= 0.9, "accuracy {acc}");
}

#[test]
fn flipping_weights_beat_stale_labels() {
    // The good policy succeeds from grasps with x > 0 and its critic agrees (Q ≈ x); the bad,
    // stale policy failed everywhere. First half of the grasps: stale labels; second half:
    // the good policy's labels.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let truth = |p: &[f32; POSE_DIM]| p[0] > 0.0;
    let poses: Vec<_> = (0..60).map(|_| random_pose(&mut rng)).collect();
    let labels: Vec<bool> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| i >= 30 && truth(p))
        .collect();
    let q: Vec<Vec<f32>> = poses
        .iter()
        .map(|p| vec![p[0] + 0.05 * rng.random_range(-1.0_f32..1.0), p[0]])
        .collect();
    let weights = flipping_weights(&q, &labels, 0.1).expect("sizes").weights;
    let test: Vec<_> = (0..1000).map(|_| random_pose(&mut rng)).collect();
    let train = |w: &[f32]| -> f32 {
        let mut togc = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
        for (i, (p, l)) in poses.iter().zip(&labels).enumerate() {
            togc.record(i as u64, *p, vec![], *l)
                .expect("the input fits");
        }
        for _ in 0..20 {
            togc.train_epochs(10, w).expect("ready");
        }
        accuracy(&togc, &test, truth)
    };
    let weighted = train(&weights);
    let unweighted = train(&[1.0; 60]);
    println!("stale labels: weighted {weighted}, unweighted {unweighted}");
    assert!(
        weighted > unweighted + 0.05,
        "weighted {weighted} vs unweighted {unweighted}"
    );
    assert!(weighted >= 0.85, "weighted {weighted}");
}

#[test]
fn weights_travel_as_bytes() {
    let mut togc = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    for id in 0..20 {
        togc.record(
            id,
            [id as f32 / 20.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            vec![],
            id < 10,
        )
        .expect("the input fits");
    }
    togc.train_epochs(3, &[1.0; 20]).expect("ready");
    let mut copy = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    assert!(!copy.trained_once());
    copy.load_weights(&togc.weights_bytes().expect("encodes"))
        .expect("decodes");
    assert!(copy.trained_once());
    let poses = [
        [0.3, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.9, 0.1, 0.0, 1.0, 0.0, 0.0, 0.0],
    ];
    assert_eq!(predict(&copy, &poses), predict(&togc, &poses));
}

#[test]
fn classifier_weights_with_a_nan_are_refused_and_the_held_net_kept() {
    let mut poisoned = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    for id in 0..20 {
        poisoned
            .record(
                id,
                [id as f32 / 20.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                vec![],
                id < 10,
            )
            .expect("the input fits");
    }
    // A NaN weight makes the loss and then every parameter NaN after one step.
    let mut weights = [1.0; 20];
    weights[3] = f32::NAN;
    poisoned.train_epochs(1, &weights).expect("ready");
    let mut held = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    let poses = [[0.3, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]];
    let before = predict(&held, &poses);
    let err = held
        .load_weights(&poisoned.weights_bytes().expect("encodes"))
        .expect_err("NaN parameters");
    assert!(err.to_string().contains("NaN or infinite"), "{err}");
    assert_eq!(predict(&held, &poses), before, "the held net is unchanged");
    assert!(!held.trained_once());
}

fn with_stability() -> TogcConfig {
    TogcConfig {
        stability_branch: Some("branch.bin".into()),
        ..TogcConfig::default()
    }
}

/// The §6.2 option widens the input by one, and a classifier refuses inputs that do not fit
/// its configuration by name: a missing prior, an unexpected one, one outside [0, 1], a NaN.
#[test]
fn the_stability_prior_is_an_eighth_input_checked_against_the_config() {
    assert_eq!(TogcConfig::default().input_dim(), POSE_DIM);
    assert_eq!(with_stability().input_dim(), POSE_DIM + 1);
    let mean_alone = TogcConfig {
        stability_input: crate::StabilityInput::Mean,
        ..TogcConfig::default()
    };
    let err = mean_alone.validate().expect_err("a mean of no branch");
    assert!(err.to_string().contains("togc.stability_input"), "{err}");
    let pose = [0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0];
    let with = TogcInput {
        pose,
        stability: Some(0.7),
    };
    let mut plain = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    let err = plain
        .record(4, with, vec![], true)
        .expect_err("unexpected prior");
    assert!(err.to_string().contains("grasp 4"), "{err}");
    assert!(plain.dataset().is_empty(), "nothing stored");
    let mut stable = Togc::new(with_stability(), &Device::flex()).expect("valid");
    let err = stable
        .record(5, pose, vec![], true)
        .expect_err("missing prior");
    assert!(err.to_string().contains("branch.bin"), "{err}");
    for bad in [1.5, f32::NAN] {
        let input = TogcInput {
            pose,
            stability: Some(bad),
        };
        assert!(stable.record(6, input, vec![], true).is_err(), "{bad}");
        assert!(stable.predict_success(&[with, input]).is_err(), "{bad}");
    }
    let mut nan_pose = with;
    nan_pose.pose[1] = f32::NAN;
    assert!(stable.record(7, nan_pose, vec![], true).is_err());
    stable.record(8, with, vec![], true).expect("fits");
    assert_eq!(stable.dataset()[&8].stability, Some(0.7));
    assert_eq!(stable.predict_success(&[with]).expect("fits").len(), 1);
    let err = stable.predict_success(&[pose.into()]).expect_err("missing");
    assert!(err.to_string().contains("input 0"), "{err}");
    let old_config = serde_json::to_value(TogcConfig::default()).expect("serialises");
    let mut old_config = old_config.as_object().expect("a table").clone();
    old_config.remove("stability_branch");
    let read: TogcConfig =
        serde_json::from_value(old_config.into()).expect("a config without the key reads");
    assert_eq!(read.stability_branch, None);
}

/// With the prior as an input, 20 examples whose label is the prior's (a grasp succeeds iff
/// it holds) teach a rule the pose alone cannot: positions are drawn independently of the
/// label, so a pose-only classifier stays near chance on new grasps while the one that reads
/// the prior is right on most of them.
#[test]
fn the_stability_input_is_learned_when_it_predicts_the_label() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    // Priors away from the boundary (below 0.35 or above 0.65), as a trained branch gives.
    let draw = |rng: &mut ChaCha8Rng| -> TogcInput {
        let stability: f32 = rng.random_range(0.0..0.35) + if rng.random() { 0.65 } else { 0.0 };
        TogcInput {
            pose: random_pose(rng),
            stability: Some(stability),
        }
    };
    let truth = |i: &TogcInput| i.stability.expect("drawn with one") > 0.5;
    let train: Vec<TogcInput> = (0..20).map(|_| draw(&mut rng)).collect();
    let test: Vec<TogcInput> = (0..1000).map(|_| draw(&mut rng)).collect();
    let score = |config: TogcConfig, strip: bool| -> f32 {
        let strip_if = |i: &TogcInput| {
            if strip { TogcInput::from(i.pose) } else { *i }
        };
        let mut togc = Togc::new(config, &Device::flex()).expect("valid");
        for (id, input) in train.iter().enumerate() {
            togc.record(id as u64, strip_if(input), vec![], truth(input))
                .expect("fits");
        }
        // 50 retrainings of 10 epochs: the prior is one input of eight, and the seven pose
        // values of 20 examples are noise the net first fits.
        for _ in 0..50 {
            togc.train_epochs(10, &[1.0; 20]).expect("ready");
        }
        let inputs: Vec<TogcInput> = test.iter().map(strip_if).collect();
        let p = togc.predict_success(&inputs).expect("fits");
        let correct = test
            .iter()
            .zip(&p)
            .filter(|(i, p)| (**p > 0.5) == truth(i))
            .count();
        correct as f32 / test.len() as f32
    };
    let with_prior = score(
        TogcConfig {
            min_per_class: 0,
            ..with_stability()
        },
        false,
    );
    let pose_only = score(
        TogcConfig {
            min_per_class: 0,
            ..TogcConfig::default()
        },
        true,
    );
    println!("prior-labelled grasps: with the prior {with_prior}, pose only {pose_only}");
    assert!(with_prior >= 0.85, "with the prior {with_prior}");
    assert!(pose_only <= 0.7, "pose only {pose_only}");
}

/// Weights of a pose-only classifier do not load into one that reads the prior (or back):
/// the error names the layer sizes and the config keys that differ.
#[test]
fn weights_of_another_input_width_are_refused() {
    let plain = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    let mut stable = Togc::new(with_stability(), &Device::flex()).expect("valid");
    let err = stable
        .load_weights(&plain.weights_bytes().expect("encodes"))
        .expect_err("7 inputs into 8");
    assert!(err.to_string().contains("stability_branch"), "{err}");
    // Refused on the record's index, naming the tensor, before burn decodes it.
    assert!(
        err.to_string().contains("has shape") && err.to_string().contains("weight"),
        "{err}"
    );
    assert!(!stable.trained_once());
    let mut plain = plain;
    assert!(
        plain
            .load_weights(&stable.weights_bytes().expect("encodes"))
            .is_err()
    );
}
