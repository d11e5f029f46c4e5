//! Tests of [`super`]: the split, every method on a synthetic bar domain, ATOG Retrained.

use super::*;
use crate::{DomainExample, save_branch};
use rand::Rng;

#[test]
fn a_split_holds_out_a_fifth_apart_from_the_draws_and_repeats_per_seed() {
    let a = split(101, 0.2, 3);
    assert_eq!(a.test.len(), 20);
    assert_eq!(a.draws.len(), 81);
    let mut all: Vec<usize> = a.test.iter().chain(&a.draws).copied().collect();
    all.sort_unstable();
    assert_eq!(all, (0..101).collect::<Vec<_>>());
    assert_eq!(split(101, 0.2, 3), a);
    assert_ne!(split(101, 0.2, 4), a);
    // A tiny domain keeps one example on each side.
    let tiny = split(2, 0.2, 0);
    assert_eq!((tiny.test.len(), tiny.draws.len()), (1, 1));
}

/// Grasps along a 20 cm bar; the task succeeds iff the grasp is on its +x half. Crops
/// are noise, so only the pose tells.
fn bar_domain(n: usize) -> DomainData {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let examples = (0..n)
        .map(|i| {
            let x: f32 = rng.random_range(-0.1..0.1);
            let angle: f32 = rng.random_range(0.0..std::f32::consts::PI);
            DomainExample {
                candidate: i as u32,
                pose: [x, 0.0, 0.0, angle.cos(), angle.sin(), 0.0, 0.0],
                crop: (0..256)
                    .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                    .collect(),
                held: true,
                success: x > 0.0,
            }
        })
        .collect();
    DomainData {
        task: TaskKind::Door,
        generated: n,
        feasible: n,
        too_few_points: 0,
        examples,
        seconds: 0.0,
    }
}

#[test]
fn every_method_is_scored_at_every_size_and_the_tails_learn_the_bar_rule() {
    let device = Device::flex();
    let branch = BranchConfig::default();
    let net = StabilityNet::new(&branch, &device).unwrap();
    let dir = std::env::temp_dir().join(format!("garla-compare-{}", std::process::id()));
    let checkpoint = dir.join("branch.bin");
    save_branch(&checkpoint, &net, &branch, &crate::CropConfig::default()).unwrap();
    let domain = PreparedDomain::new(bar_domain(150), &net, &branch).unwrap();
    let config = CompareConfig {
        seeds: vec![0],
        max_examples: 20,
        finetune: FinetuneConfig {
            epochs: 2,
            ..FinetuneConfig::default()
        },
        ..CompareConfig::default()
    };
    let run = run_seed(&domain, 0, &config, &checkpoint).unwrap();
    std::fs::remove_dir_all(dir).ok();
    assert_eq!(run.points.len(), 3 * 20);
    assert_eq!(run.seconds.len(), 3);
    let split = split(150, 0.2, 0);
    for method in Method::ALL {
        let curve: Vec<&CurvePoint> = run.points.iter().filter(|p| p.method == method).collect();
        assert_eq!(
            curve.iter().map(|p| p.examples).collect::<Vec<_>>(),
            (1..=20).collect::<Vec<_>>()
        );
        // Every method saw the same draws: the positives so far agree.
        let positives = split.draws[..20]
            .iter()
            .filter(|&&i| domain.data.examples[i].success)
            .count();
        assert_eq!(curve[19].positives, positives);
    }
    for method in [Method::Atog, Method::PoseNet] {
        let last = run
            .points
            .iter()
            .find(|p| p.method == method && p.examples == 20)
            .unwrap();
        // Learnt: accuracy 0.80 (ATOG) and 0.83 (Pose-Net), precision 1 on this seed; a
        // tail at chance scores ~0.5 on both. (PoMS here is 0.64: the bar's grasps are
        // 7 mm apart and the top ones sit near its middle; PoMS is tested by hand in
        // garla_nets::scores.)
        assert!(last.accuracy >= 0.75, "{method:?}: {last:?}");
        assert!(last.precision.unwrap_or(0.0) >= 0.8, "{method:?}: {last:?}");
    }
}

/// ATOG Retrained reads the second branch's probabilities, ATOG the first's: on labels
/// the pose cannot tell (drawn at random), a second "branch" that knows them (the labels
/// themselves) is learnt from 20 examples, the first (an untrained net on noise crops)
/// is not. Without a second branch the method is a clear error.
#[test]
fn atog_retrained_learns_from_the_second_branch_and_needs_one() {
    let device = Device::flex();
    let branch = BranchConfig::default();
    let net = StabilityNet::new(&branch, &device).unwrap();
    let checkpoint = std::path::PathBuf::from("unused-by-the-tails.bin");
    let mut data = bar_domain(150);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for e in &mut data.examples {
        e.success = rng.random_bool(0.5);
    }
    let mut domain = PreparedDomain::new(data, &net, &branch).unwrap();
    let config = CompareConfig {
        methods: vec![Method::Atog, Method::AtogRetrained],
        seeds: vec![0],
        max_examples: 20,
        ..CompareConfig::default()
    };
    let err = run_seed(&domain, 0, &config, &checkpoint)
        .unwrap_err()
        .to_string();
    assert!(err.contains("--retrained"), "{err}");
    let knows: Vec<f32> = domain
        .data
        .examples
        .iter()
        .map(|e| f32::from(u8::from(e.success)))
        .collect();
    domain.retrained = Some(knows);
    let run = run_seed(&domain, 0, &config, &checkpoint).unwrap();
    let last = |method| {
        run.points
            .iter()
            .find(|p| p.method == method && p.examples == 20)
            .unwrap()
            .accuracy
    };
    // Measured when written: ATOG Retrained 1.00, ATOG 0.67 (30 test grasps of random
    // labels: chance is 0.5 ± 0.09).
    assert!(
        last(Method::AtogRetrained) >= 0.9,
        "{}",
        last(Method::AtogRetrained)
    );
    assert!(last(Method::Atog) <= 0.8, "{}", last(Method::Atog));
}
