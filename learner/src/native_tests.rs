use burn::tensor::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::bench::random_batch;
use crate::td3::{Engine, burn_gradients, clipped_noise};

/// A config whose steps are large enough to see (lr 1e-3, τ = 0.5) on networks whose
/// widths differ from each other and from gemm's tile sizes.
fn config(threads: usize) -> Td3Config {
    Td3Config {
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        tau: 0.5,
        hidden: [48, 40],
        batch_size: 37,
        seed: 11,
        threads,
        ..Td3Config::default()
    }
}

fn noise(n: usize, seed: u64) -> Vec<f32> {
    clipped_noise(n, 0.2, 0.5, &mut ChaCha8Rng::seed_from_u64(seed))
}

/// Largest `|a − b|` over two named tensor lists, relative to the largest `|b|` of each
/// tensor, with the tensor's name.
fn worst_relative_difference(a: &[NamedTensor], b: &[NamedTensor]) -> (f32, String) {
    assert_eq!(a.len(), b.len());
    let mut worst = (0.0f32, String::new());
    for (x, y) in a.iter().zip(b) {
        assert_eq!((&x.name, &x.shape), (&y.name, &y.shape));
        let scale = y
            .values
            .iter()
            .fold(0.0f32, |m, v| m.max(v.abs()))
            .max(1e-12);
        let diff = x
            .values
            .iter()
            .zip(&y.values)
            .fold(0.0f32, |m, (p, q)| m.max((p - q).abs()));
        if diff / scale > worst.0 {
            worst = (diff / scale, x.name.clone());
        }
    }
    worst
}

/// The native TD3's gradients of the same losses, as named tensors in burn's layout.
fn native_gradients(native: &NativeTd3, batch: &Batch, noise: &[f32]) -> Vec<NamedTensor> {
    let shards = crate::shard::shard_rows(batch.size, native.config.threads);
    let mut critic = run_shards(&shards, |rows| native.critic_shard(batch, noise, rows));
    let mut actor = run_shards(&shards, |rows| native.actor_shard(batch, rows));
    let (mut c, mut a) = (critic.remove(0), actor.remove(0));
    for (part_c, part_a) in critic.iter().zip(&actor) {
        c.grads[0].add(&part_c.grads[0]);
        c.grads[1].add(&part_c.grads[1]);
        a.grads.add(&part_a.grads);
    }
    let as_mlp = |g: &Grads, like: &Mlp| {
        let mut m = like.clone();
        for ((layer, w), b) in m.layers.iter_mut().zip(&g.w).zip(&g.b) {
            layer.w.clone_from(w);
            layer.b.clone_from(b);
        }
        m
    };
    let mut all = named(&[&as_mlp(&a.grads, &native.actor)], "actor");
    let qf1 = as_mlp(&c.grads[0], &native.qf[0]);
    let qf2 = as_mlp(&c.grads[1], &native.qf[1]);
    all.extend(named(&[&qf1, &qf2], "qf"));
    all
}

#[test]
fn native_gradients_equal_burns_within_1e_5_on_one_and_two_shards() {
    for threads in [1, 2] {
        let td3 = Td3::new(config(threads), 13, 4, &Device::flex()).unwrap();
        let mut batch = random_batch(37, 13, 4, 5);
        // Some terminated rows, so that the mask is exercised.
        for i in (0..37).step_by(3) {
            batch.terminated[i] = 1.0;
        }
        let noise = noise(37 * 4, 6);
        let native = NativeTd3::from_fresh(&td3).unwrap();
        let reference = burn_gradients(&td3, &batch, &noise);
        let ours = native_gradients(&native, &batch, &noise);
        let (worst, name) = worst_relative_difference(&ours, &reference);
        println!("{threads} shards: worst gradient difference {worst:e} of its scale ({name})");
        assert!(
            worst <= 1e-5,
            "{threads} shards: {name} differs by {worst:e} of its scale"
        );
        // And the comparison can fail: a gradient that misses the MSE's factor 2 is caught.
        let mut halved = ours.clone();
        halved[6].values.iter_mut().for_each(|v| *v *= 0.5);
        assert!(worst_relative_difference(&halved, &reference).0 > 0.1);
    }
}

#[test]
fn native_updates_equal_burns_td3_adam_steps_and_targets_included() {
    let device = Device::flex();
    let mut burn = Td3::new(config(1), 13, 4, &device).unwrap();
    let mut native = NativeTd3::from_fresh(&Td3::new(config(2), 13, 4, &device).unwrap()).unwrap();
    let start = burn.named_parameters();
    assert_eq!(
        native.named_parameters(),
        start,
        "the same starting weights"
    );
    for k in 0..6 {
        let batch = random_batch(37, 13, 4, 100 + k);
        burn.update(&batch).unwrap();
        native.update(&batch).unwrap();
    }
    assert_eq!((native.updates(), native.actor_updates), (6, 3));
    let (worst, name) =
        worst_relative_difference(&native.named_parameters(), &burn.named_parameters());
    println!("after 6 updates: worst parameter difference {worst:e} of its scale ({name})");
    assert!(
        worst <= 1e-5,
        "{name} differs by {worst:e} of its scale after 6 updates"
    );
    // Every network moved, targets included (τ = 0.5), so the comparison tests the steps.
    let moved = worst_relative_difference(&start, &burn.named_parameters()).0;
    assert!(moved > 1e-3, "parameters moved by only {moved:e}");
    let (ours, theirs) = (native.last_losses().unwrap(), burn.last_losses().unwrap());
    for (a, b) in [
        (ours.qf_loss, theirs.qf_loss),
        (ours.actor_loss, theirs.actor_loss),
    ] {
        assert!(
            (a - b).abs() <= 1e-5 * b.abs().max(1e-3),
            "losses {ours:?} vs {theirs:?}"
        );
    }
}

#[test]
fn a_native_td3_refuses_an_updated_learner_and_a_misshapen_batch() {
    let mut td3 = Td3::new(config(1), 13, 4, &Device::flex()).unwrap();
    let mut native = NativeTd3::from_fresh(&td3).unwrap();
    let err = native.update(&random_batch(37, 12, 4, 1)).unwrap_err();
    assert!(err.to_string().contains("batch.obs row"), "{err}");
    td3.update(&random_batch(37, 13, 4, 1)).unwrap();
    let err = NativeTd3::from_fresh(&td3).unwrap_err();
    assert!(err.to_string().contains("made 1 updates"), "{err}");
}

fn engine(engine: Engine, threads: usize) -> Td3Config {
    Td3Config {
        engine,
        ..config(threads)
    }
}

#[test]
fn a_td3_with_the_native_engine_updates_like_burn_and_acts_with_its_own_weights() {
    let device = Device::flex();
    let mut burn = Td3::new(engine(Engine::Burn, 1), 13, 4, &device).unwrap();
    let mut native = Td3::new(engine(Engine::Native, 2), 13, 4, &device).unwrap();
    for k in 0..5 {
        let batch = random_batch(37, 13, 4, 200 + k);
        burn.update(&batch).unwrap();
        native.update(&batch).unwrap();
    }
    assert_eq!((native.updates(), native.policy_version()), (5, 2));
    let (worst, name) =
        worst_relative_difference(&native.named_parameters(), &burn.named_parameters());
    assert!(worst <= 1e-5, "{name} differs by {worst:e}");
    // The policy a native learner exports is its own (not the burn fields' first weights).
    let states: Vec<Vec<f32>> = (0..6).map(|i| vec![0.1 * i as f32; 13]).collect();
    let q = |td3: &Td3| td3.q_values_of_policy(&states).unwrap();
    let (ours, theirs) = (q(&native), q(&burn));
    let fresh = q(&Td3::new(engine(Engine::Burn, 1), 13, 4, &device).unwrap());
    for ((a, b), f) in ours
        .iter()
        .flatten()
        .zip(theirs.iter().flatten())
        .zip(fresh.iter().flatten())
    {
        assert!(
            (a - b).abs() <= 1e-5 * b.abs().max(1.0),
            "{ours:?} vs {theirs:?}"
        );
        assert!(
            (a - f).abs() > 1e-4,
            "the exported critics did not move: {ours:?}"
        );
    }
    assert!(native.last_losses().unwrap().qf_loss.is_finite());
}

#[test]
fn a_native_checkpoint_resumes_bit_for_bit_and_its_adam_state_loads_into_burn() {
    let device = Device::flex();
    let mut td3 = Td3::new(engine(Engine::Native, 2), 13, 4, &device).unwrap();
    let batches: Vec<Batch> = (0..9).map(|k| random_batch(37, 13, 4, 300 + k)).collect();
    // Five updates: the critics stepped five times, the actor twice.
    for batch in &batches[..5] {
        td3.update(batch).unwrap();
    }
    let bytes = crate::checkpoint::checkpoint_bytes(&td3, None, &Default::default()).unwrap();
    // (restoring loads the native Adam records into burn's optimizers too, which refuse a
    // record that names no parameter of theirs)
    let mut resumed = crate::checkpoint::restore_bytes(&bytes, &device)
        .unwrap()
        .td3;
    assert!(resumed.native.is_some());
    assert_eq!(resumed.named_parameters(), td3.named_parameters());
    for batch in &batches[5..] {
        td3.update(batch).unwrap();
        resumed.update(batch).unwrap();
    }
    assert_eq!(resumed.named_parameters(), td3.named_parameters());
    assert_eq!(resumed.last_losses(), td3.last_losses());
    // A checkpoint written before any update restores as well.
    let fresh = Td3::new(engine(Engine::Native, 1), 13, 4, &device).unwrap();
    let bytes = crate::checkpoint::checkpoint_bytes(&fresh, None, &Default::default()).unwrap();
    let restored = crate::checkpoint::restore_bytes(&bytes, &device)
        .unwrap()
        .td3;
    assert_eq!(restored.named_parameters(), fresh.named_parameters());
}

#[test]
fn the_engine_is_a_toml_setting_and_burn_stays_the_default() {
    let c: Td3Config = toml::from_str("engine = \"native\"").unwrap();
    assert_eq!(c.engine, Engine::Native);
    assert_eq!(Td3Config::default().engine, Engine::Burn);
    // The default is not written, so configs and checkpoints written before it read the same.
    assert!(
        !toml::to_string(&Td3Config::default())
            .unwrap()
            .contains("engine")
    );
    let err = toml::from_str::<Td3Config>("engine = \"torch\"").unwrap_err();
    assert!(
        err.to_string().contains("burn") && err.to_string().contains("native"),
        "{err}"
    );
}
