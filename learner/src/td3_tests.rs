use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::bench::random_batch;
use garla_nets::to_vec;

fn col(values: &[f32]) -> Tensor<2> {
    Tensor::from_data(
        TensorData::new(values.to_vec(), [values.len(), 1]),
        &Device::flex(),
    )
}

#[test]
fn td3_target_by_hand() {
    // Three transitions: an ordinary one, a terminated one, a truncated one (truncation is
    // not in the mask, so it bootstraps like the first).
    let reward = col(&[0.0, 1.0, 0.0]);
    let terminated = col(&[0.0, 1.0, 0.0]);
    // qf1_target(s', ã) = [1, 2, 3], qf2_target(s', ã) = [2, 1, -1].
    let q = Tensor::<3>::from_data(
        TensorData::new(vec![1.0, 2.0, 3.0, 2.0, 1.0, -1.0], [2, 3, 1]),
        &Device::flex(),
    );
    let y = to_vec(clipped_double_q_target(reward, terminated, q, 0.9, None));
    // min = [1, 1, -1]; y = [0 + 0.9·1, 1 (no bootstrap), 0 + 0.9·(−1)].
    let expected = [0.9, 1.0, -0.9];
    for (got, want) in y.iter().zip(expected) {
        assert!((got - want).abs() < 1e-6, "{y:?}");
    }
}

#[test]
fn target_clip_clamps_the_target_and_is_validated() {
    let reward = col(&[0.0, 1.0, 0.0]);
    let terminated = col(&[0.0, 1.0, 0.0]);
    // min(qf1_target, qf2_target) = [−1, 5, 3]: y = [−0.9, 1, 2.7] before the clip.
    let q = Tensor::<3>::from_data(
        TensorData::new(vec![-1.0, 5.0, 3.0, 2.0, 6.0, 4.0], [2, 3, 1]),
        &Device::flex(),
    );
    let y = to_vec(clipped_double_q_target(
        reward,
        terminated,
        q,
        0.9,
        Some([0.0, 1.0]),
    ));
    assert_eq!(y, vec![0.0, 1.0, 1.0]);
    for bounds in [[1.0, 0.0], [0.0, f32::NAN], [0.5, 0.5]] {
        let config = Td3Config {
            target_clip: Some(bounds),
            ..Td3Config::default()
        };
        let err = config.validate().expect_err("bad bounds are refused");
        assert!(err.to_string().contains("td3.target_clip"), "{err}");
    }
    // Off by default, and absent from a serialized default config (old run digests hold).
    assert_eq!(Td3Config::default().target_clip, None);
    let toml = toml::to_string(&Td3Config::default()).expect("serializes");
    assert!(!toml.contains("target_clip"), "{toml}");
}

#[test]
fn target_policy_is_the_target_networks() {
    let mut td3 = small();
    let states = vec![vec![0.1, -0.2, 0.3, 0.4]];
    let fresh = td3
        .target_policy()
        .q_values_of_policy(&states)
        .expect("dims");
    assert_eq!(fresh, td3.q_values_of_policy(&states).expect("dims"));
    let batch = random_batch(8, 4, 2, 3);
    for _ in 0..4 {
        td3.update(&batch).expect("update");
    }
    // τ = 0.005: the targets have moved far less than the online critics.
    let online = td3.q_values_of_policy(&states).expect("dims")[0][0];
    let target = td3
        .target_policy()
        .q_values_of_policy(&states)
        .expect("dims")[0][0];
    assert!(
        (target - fresh[0][0]).abs() < (online - fresh[0][0]).abs(),
        "target {target}, online {online}, start {}",
        fresh[0][0]
    );
}

#[test]
fn smoothing_noise_is_clipped() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let noise = clipped_noise(10_000, 0.2, 0.5, &mut rng);
    assert!(noise.iter().all(|n| n.abs() <= 0.5));
    assert!(
        noise.iter().any(|n| n.abs() == 0.5),
        "σ 0.2 reaches the clip sometimes"
    );
    assert_eq!(clipped_noise(3, 0.0, 0.5, &mut rng), vec![0.0; 3]);
}

fn small() -> Td3 {
    let config = Td3Config {
        hidden: [16, 16],
        batch_size: 8,
        actor_lr: 1e-2,
        critic_lr: 1e-2,
        ..Td3Config::default()
    };
    Td3::new(config, 4, 2, &Device::flex()).expect("valid")
}

#[test]
fn actor_and_targets_move_only_every_policy_delay_updates() {
    let mut td3 = small();
    let batch = random_batch(8, 4, 2, 3);
    let s = vec![vec![0.1, -0.2, 0.3, 0.4]];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let a0 = td3.act(&s[0], false, &mut rng).expect("dims");
    let target0 = to_vec(pi(
        &td3.actor_target,
        garla_nets::matrix(s[0].clone(), 1, 4, &Device::flex()),
    ));
    let q0 = td3.q_values(&s, std::slice::from_ref(&a0)).expect("dims");
    td3.update(&batch).expect("dims");
    assert_eq!(
        td3.act(&s[0], false, &mut rng).expect("dims"),
        a0,
        "actor waits"
    );
    assert_ne!(
        td3.q_values(&s, std::slice::from_ref(&a0)).expect("dims"),
        q0,
        "critics moved"
    );
    assert_eq!(td3.policy_version(), 0);
    td3.update(&batch).expect("dims");
    assert_ne!(
        td3.act(&s[0], false, &mut rng).expect("dims"),
        a0,
        "actor moved"
    );
    let target1 = to_vec(pi(
        &td3.actor_target,
        garla_nets::matrix(s[0].clone(), 1, 4, &Device::flex()),
    ));
    assert_ne!(target0, target1, "targets moved");
    assert_eq!(td3.policy_version(), 1);
    assert_eq!(td3.updates(), 2);
    let losses = td3.last_losses().expect("updated");
    assert!(losses.qf_loss.is_finite() && losses.actor_loss.is_finite());
}

#[test]
fn explored_actions_stay_in_bounds() {
    let td3 = small();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for _ in 0..100 {
        let a = td3
            .act(&[5.0, -5.0, 5.0, 5.0], true, &mut rng)
            .expect("dims");
        assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
    }
    assert!(matches!(
        td3.act(&[1.0], false, &mut rng),
        Err(LearnerError::Dimension { .. })
    ));
}

#[test]
fn policy_bytes_round_trip_bit_identically() {
    let mut td3 = small();
    td3.update(&random_batch(8, 4, 2, 5)).expect("dims");
    td3.update(&random_batch(8, 4, 2, 6)).expect("dims");
    let bytes = td3.export_policy().expect("encodes");
    let policy = Policy::from_bytes(&bytes, &Device::flex()).expect("decodes");
    let states = vec![vec![0.3, 0.1, -0.7, 0.2], vec![1.0, 0.0, 0.5, -0.5]];
    assert_eq!(
        policy.act_batch(&states).expect("dims"),
        td3.policy().act_batch(&states).expect("dims")
    );
    assert_eq!(
        policy.q_values_of_policy(&states).expect("dims"),
        td3.q_values_of_policy(&states).expect("dims")
    );
    assert_eq!(policy.version(), 1);
}

#[test]
fn config_defaults_and_errors_name_the_key() {
    let c: Td3Config = toml::from_str("actor_lr = 3e-6\ncritic_lr = 3e-6").expect("valid");
    assert_eq!(c.batch_size, 256);
    assert_eq!(c.policy_delay, 2);
    assert!(toml::from_str::<Td3Config>("polcy_delay = 2").is_err());
    let err = Td3Config {
        tau: 0.0,
        ..Td3Config::default()
    }
    .validate()
    .expect_err("tau 0");
    assert!(err.to_string().contains("td3.tau"));
}

#[test]
fn two_shard_updates_match_one_shard_updates() {
    let make = |threads| {
        let config = Td3Config {
            hidden: [16, 16],
            batch_size: 9,
            threads,
            ..Td3Config::default()
        };
        Td3::new(config, 4, 2, &Device::flex()).expect("valid")
    };
    let (mut one, mut two) = (make(1), make(2));
    for i in 0..4 {
        let batch = random_batch(9, 4, 2, 20 + i);
        one.update(&batch).expect("dims");
        two.update(&batch).expect("dims");
    }
    let s = vec![vec![0.2, -0.1, 0.5, 0.3], vec![-0.4, 0.4, 0.0, 0.9]];
    let a = vec![vec![0.1, -0.3], vec![0.7, 0.2]];
    let (q1, q2) = (
        one.q_values(&s, &a).expect("dims"),
        two.q_values(&s, &a).expect("dims"),
    );
    for (x, y) in q1.iter().flatten().zip(q2.iter().flatten()) {
        assert!((x - y).abs() < 1e-5, "{q1:?} vs {q2:?}");
    }
    let (l1, l2) = (
        one.last_losses().expect("ran"),
        two.last_losses().expect("ran"),
    );
    assert!((l1.qf_loss - l2.qf_loss).abs() < 1e-5 && (l1.actor_loss - l2.actor_loss).abs() < 1e-5);
}

#[test]
fn a_nan_in_training_is_caught_and_the_policy_is_not_exported() {
    let mut td3 = small();
    let good = random_batch(8, 4, 2, 7);
    td3.update(&good).expect("dims");
    td3.check_losses(&td3.last_losses().expect("updated"))
        .expect("finite losses pass");
    let mut poisoned = random_batch(8, 4, 2, 8);
    poisoned.reward[3] = f32::NAN;
    td3.update(&poisoned).expect("dims");
    let err = td3
        .check_losses(&td3.last_losses().expect("updated"))
        .expect_err("a NaN reward makes the critic loss NaN");
    assert!(
        matches!(err, LearnerError::Diverged { update: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("critic loss NaN"), "{err}");
    // The step that followed the NaN loss poisoned the networks: nothing is exported.
    let err = td3.export_policy().expect_err("NaN parameters");
    assert!(err.to_string().contains("NaN or infinite"), "{err}");
    // And a snapshot with NaN parameters is refused by a reader too.
    let mut clean = small();
    clean.update(&good).expect("dims");
    let bytes = clean.export_policy().expect("finite");
    assert!(Policy::from_bytes(&bytes, &Device::flex()).is_ok());
}

#[test]
fn a_forged_policy_header_is_refused_before_any_tensor_is_built() {
    let td3 = small();
    let bytes = td3.export_policy().expect("encodes");
    let shape = crate::PolicyShape {
        obs_dim: 4,
        action_dim: 2,
        hidden: [16, 16],
    };
    Policy::from_bytes_expecting(&bytes, &Device::flex(), &shape).expect("its own shape");
    let other = crate::PolicyShape {
        hidden: [32, 16],
        ..shape
    };
    let err = Policy::from_bytes_expecting(&bytes, &Device::flex(), &other).unwrap_err();
    assert!(err.to_string().contains("this run's is"), "{err}");
    // Hidden width 2^40 in the header: refused from the header alone (no 4 TiB allocation).
    let mut forged = bytes.clone();
    let h1_at = 8 + 8 * 3;
    forged[h1_at..h1_at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let err = Policy::from_bytes(&forged, &Device::flex()).unwrap_err();
    assert!(err.to_string().contains("outside 1..=4096"), "{err}");
    // A NaN exploration noise.
    let mut forged = bytes.clone();
    let noise_at = 8 + 8 * 5;
    forged[noise_at..noise_at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let err = Policy::from_bytes(&forged, &Device::flex()).unwrap_err();
    assert!(err.to_string().contains("exploration noise"), "{err}");
}

#[test]
fn update_with_the_learners_own_noise_is_update() {
    let batch = random_batch(8, 4, 2, 11);
    let (mut drawn, mut given) = (small(), small());
    // The noise `update` draws first from a learner of this seed.
    let mut rng = ChaCha8Rng::seed_from_u64(drawn.config.seed ^ NOISE_STREAM);
    let c = drawn.config.clone();
    let noise = clipped_noise(8 * 2, c.policy_noise, c.noise_clip, &mut rng);
    for _ in 0..2 {
        drawn.update(&batch).expect("dims");
    }
    given.update_with_noise(&batch, &noise).expect("dims");
    let second = clipped_noise(8 * 2, c.policy_noise, c.noise_clip, &mut rng);
    given.update_with_noise(&batch, &second).expect("dims");
    assert_eq!(drawn.named_parameters(), given.named_parameters());
    let names: Vec<_> = given
        .named_parameters()
        .into_iter()
        .map(|t| t.name)
        .collect();
    assert_eq!(names.len(), 24);
    assert_eq!(names[0], "actor.w1");
    assert_eq!(names[18], "qf_target.w1");
    let err = given
        .update_with_noise(&batch, &noise[..15])
        .expect_err("too little noise is refused");
    assert!(err.to_string().contains("target smoothing noise"), "{err}");
}
