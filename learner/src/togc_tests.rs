use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::weight_grasp::flipping_weights;

fn logits(values: Vec<f32>, rows: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values, [rows, 2]), device)
}

#[test]
fn weighted_ce_with_unit_weights_is_plain_ce() {
    // logits [0, 0] labelled 1: CE = ln 2. logits [1, 2] labelled 0: CE = ln(1 + e).
    let l = logits(vec![0.0, 0.0, 1.0, 2.0], 2, &Device::flex());
    let loss = to_vec(weighted_cross_entropy(l, &[true, false], &[1.0, 1.0]))[0];
    let plain = (2.0_f32.ln() + (1.0 + 1.0_f32.exp()).ln()) / 2.0;
    assert!((loss - plain).abs() < 1e-6, "{loss} vs {plain}");
}

#[test]
fn gradient_scales_with_the_weight() {
    let device = Device::flex().autodiff();
    let grad = |weights: [f32; 2]| -> Vec<f32> {
        let l = logits(vec![0.3, -0.2, 1.0, 2.0], 2, &device).require_grad();
        let loss = weighted_cross_entropy(l.clone(), &[true, false], &weights);
        let grads = loss.backward();
        to_vec(l.grad(&grads).expect("logits require grad"))
    };
    let unit = grad([1.0, 1.0]);
    let doubled = grad([3.0, 1.0]);
    for k in 0..2 {
        assert!((doubled[k] - 3.0 * unit[k]).abs() < 1e-6, "row 0 scales ×3");
        assert!(
            (doubled[2 + k] - unit[2 + k]).abs() < 1e-6,
            "row 1 unchanged"
        );
    }
    // d CE / d logits = softmax − one-hot, divided by N = 2.
    let p1 = 1.0 / (1.0 + 0.5_f32.exp());
    assert!((unit[1] - (p1 - 1.0) / 2.0).abs() < 1e-6);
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
        togc.record(id, [0.0; 7], vec![0.0], true);
    }
    for id in 10..19 {
        togc.record(id, [0.0; 7], vec![0.0], false);
    }
    assert!(!togc.ready());
    assert!(matches!(
        togc.train_epochs(1, &[1.0; 19]),
        Err(LearnerError::NotReady { .. })
    ));
    togc.record(3, [1.0; 7], vec![5.0], false); // overwrite: one positive fewer
    assert_eq!(togc.class_counts(), (9, 10));
    assert_eq!(togc.dataset()[&3].state, vec![5.0]);
    assert!(!togc.ready());
    togc.record(19, [1.0; 7], vec![6.0], true);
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
        togc.record(id, [id as f32 * 0.05; 7], vec![0.0], id < 10);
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
        togc.record(id, [id as f32 * 0.05; 7], vec![1.0], false);
        assert!(togc.ready(), "after overwrite of grasp {id}");
    }
    assert_eq!(togc.class_counts(), (0, 20));
    let loss = togc
        .train_epochs(2, &[1.0; 20])
        .expect("trains with one class");
    assert!(loss.is_finite() && loss >= 0.0, "loss {loss}");
    // It learned the one label it holds: every stored grasp now predicts failure.
    let poses: Vec<[f32; POSE_DIM]> = togc.dataset().values().map(|e| e.pose).collect();
    let before = togc.predict_success(&poses);
    togc.train_epochs(20, &[1.0; 20]).expect("trains again");
    let after = togc.predict_success(&poses);
    let mean = |p: &[f32]| p.iter().sum::<f32>() / p.len() as f32;
    assert!(mean(&after) < mean(&before), "{before:?} → {after:?}");
}

/// `every_training` (§5.3.3's reading) keeps gating after the first training.
#[test]
fn the_every_training_gate_refuses_once_a_class_falls_below_the_minimum() {
    let mut togc = ten_of_each(TrainingGate::EveryTraining);
    togc.train_epochs(1, &[1.0; 20]).expect("first training");
    togc.record(0, [0.0; 7], vec![1.0], false);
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
    let p = togc.predict_success(poses);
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
            togc.record(id, pose, vec![], label);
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
            togc.record(i as u64, *p, vec![], *l);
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
        );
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
    assert_eq!(copy.predict_success(&poses), togc.predict_success(&poses));
}

#[test]
fn classifier_weights_with_a_nan_are_refused_and_the_held_net_kept() {
    let mut poisoned = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    for id in 0..20 {
        poisoned.record(
            id,
            [id as f32 / 20.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            vec![],
            id < 10,
        );
    }
    // A NaN weight makes the loss and then every parameter NaN after one step.
    let mut weights = [1.0; 20];
    weights[3] = f32::NAN;
    poisoned.train_epochs(1, &weights).expect("ready");
    let mut held = Togc::new(TogcConfig::default(), &Device::flex()).expect("valid");
    let poses = [[0.3, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]];
    let before = held.predict_success(&poses);
    let err = held
        .load_weights(&poisoned.weights_bytes().expect("encodes"))
        .expect_err("NaN parameters");
    assert!(err.to_string().contains("NaN or infinite"), "{err}");
    assert_eq!(
        held.predict_success(&poses),
        before,
        "the held net is unchanged"
    );
    assert!(!held.trained_once());
}
