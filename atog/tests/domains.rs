//! A task domain's labels on real MuJoCo at a scale CI runs in seconds: the switch with 60 GEN
//! centroids. Every feasible candidate is labelled, on any number of workers alike, a slip
//! limit only turns successes into failures, and a second call reads the cache back unchanged.

use garla_atog::{CropConfig, DomainSpec, build_domain};
use garla_envs::{EnvConfig, GraspsConfig, TaskKind};

#[test]
fn every_feasible_switch_candidate_is_labelled_alike_on_one_or_two_workers_and_cached() {
    let dir = std::env::temp_dir().join(format!("garla-domains-{}", std::process::id()));
    let env = EnvConfig::for_task(TaskKind::Switch);
    let mut grasps = GraspsConfig::default();
    grasps.generator.num_centroids = 60;
    grasps.cache_dir = dir.join("candidates").display().to_string();
    let crop = CropConfig {
        points: 256,
        ..CropConfig::default()
    };
    let spec = DomainSpec {
        env: &env,
        grasps: &grasps,
        crop: &crop,
        slip_limit: None,
    };
    let progress = std::sync::Mutex::new(Vec::new());
    let (two, cached) = build_domain(spec, 2, &dir.join("two"), &|done, total| {
        progress.lock().unwrap().push((done, total));
    })
    .unwrap();
    assert!(!cached);
    assert_eq!(two.task, TaskKind::Switch);
    assert!(two.feasible >= 20, "{} feasible", two.feasible);
    // Nothing silently skipped, and the progress counted every attempt once.
    assert_eq!(two.examples.len() + two.too_few_points, two.feasible);
    let progress = progress.into_inner().unwrap();
    assert_eq!(progress.len(), two.feasible);
    assert!(progress.contains(&(two.feasible, two.feasible)));
    assert!(two.examples.iter().all(|e| e.crop.len() == 256));
    assert!(two.examples.iter().all(|e| e.held || !e.success));
    assert!(
        two.examples
            .windows(2)
            .all(|w| w[0].candidate < w[1].candidate),
        "examples in candidate order"
    );
    // The switch from its lever: both outcomes occur (57 % succeeded at full scale).
    let positive = two.positive_fraction();
    assert!(
        positive > 0.0 && positive < 1.0,
        "positive fraction {positive}"
    );
    // One worker labels every candidate the same way (each trial is seeded by its id).
    let (one, _) = build_domain(spec, 1, &dir.join("one"), &|_, _| {}).unwrap();
    let labels = |d: &garla_atog::DomainData| -> Vec<(u32, bool, bool)> {
        d.examples
            .iter()
            .map(|e| (e.candidate, e.held, e.success))
            .collect()
    };
    assert_eq!(labels(&one), labels(&two));
    // §4.6.2's slip limit: at 1 mm (the hand moves about 1 cm along the lever as it turns it)
    // successes become failures, never the reverse; the labels get a cache file of their own.
    let strict = DomainSpec {
        slip_limit: Some(0.001),
        ..spec
    };
    assert_ne!(strict.cache_file(&dir), spec.cache_file(&dir));
    let (slipped, _) = build_domain(strict, 2, &dir.join("two"), &|_, _| {}).unwrap();
    assert_eq!(slipped.examples.len(), two.examples.len());
    assert!(
        slipped
            .examples
            .iter()
            .zip(&two.examples)
            .all(|(s, t)| s.candidate == t.candidate && (!s.success || t.success))
    );
    assert!(
        slipped.positive_fraction() < positive,
        "{}",
        slipped.positive_fraction()
    );
    let bad = DomainSpec {
        slip_limit: Some(-0.1),
        ..spec
    };
    let err = build_domain(bad, 1, &dir, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("slip_limit"), "{err}");
    // The second call reads the file back.
    let (again, cached) = build_domain(spec, 2, &dir.join("two"), &|_, _| {}).unwrap();
    assert!(cached);
    assert_eq!(again, two);
    // A corrupt cache file is an error naming it, not a silent rebuild.
    let file = spec.cache_file(&dir.join("two"));
    std::fs::write(&file, b"not a cache").unwrap();
    let err = build_domain(spec, 2, &dir.join("two"), &|_, _| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains(&file.display().to_string()), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
