use super::*;

/// Two objects, one view pair each, five GEN samples (ten frames) per pair, in `dir`.
fn tiny(dir: &std::path::Path, seed: u64) -> DatasetConfig {
    DatasetConfig {
        objects: 2,
        view_pairs: 1,
        candidates_per_pair: 1000,
        generator: GenConfig {
            num_centroids: 5,
            grasp_depth: 0.0,
            ..GenConfig::default()
        },
        cache_dir: dir.to_path_buf(),
        workers: 2,
        seed,
        ..DatasetConfig::default()
    }
}

#[test]
fn the_same_seed_gives_the_same_labels_and_a_second_build_reads_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let config = tiny(dir.path(), 3);
    let first = build_dataset(&config, &|_, _, _| {}).unwrap();
    assert_eq!(first.from_cache, 0);
    let n = first.examples().count();
    assert!(n > 0, "no candidate on two objects");
    for e in first.examples() {
        assert!(
            !e.outcomes.iter().all(|&o| o == Outcome::Collides),
            "the default rule keeps a candidate where some type places: {e:?}"
        );
    }
    let seed_rule = build_dataset(
        &DatasetConfig {
            keep: KeepRule::NoTypeCollides,
            cache_dir: dir.path().join("seed-rule"),
            ..config.clone()
        },
        &|_, _, _| {},
    )
    .unwrap();
    assert!(seed_rule.examples().all(Example::no_type_collides));
    assert_eq!(
        seed_rule.examples().count(),
        first.examples().filter(|e| e.no_type_collides()).count(),
        "the seed's rule keeps the default's collision-free candidates"
    );
    let again = build_dataset(&config, &|_, _, _| {}).unwrap();
    assert_eq!(again.from_cache, 2);
    assert_eq!(
        again.objects, first.objects,
        "the views retaken for the cached labels are the built ones, point for point"
    );
    assert_eq!(again.differing_pairs, 0);
    assert_eq!(load_cached(&config).unwrap().objects, first.objects);
    // The files hold the labels and poses, not the clouds.
    let clouds: usize = first
        .objects
        .iter()
        .flat_map(|o| &o.pairs)
        .map(|p| p.fused.points.len() + p.first.points.len())
        .sum();
    let bytes: u64 = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.unwrap().metadata().ok().filter(|m| m.is_file()))
        .map(|m| m.len())
        .sum();
    assert!(
        bytes < 80 * n as u64 + 1024 && (bytes as usize) < 12 * clouds,
        "{bytes} bytes for {n} candidates"
    );
    let other = tempfile::tempdir().unwrap();
    let rebuilt = build_dataset(&tiny(other.path(), 3), &|_, _, _| {}).unwrap();
    let labels = |d: &Dataset| -> Vec<[bool; 5]> { d.examples().map(Example::labels).collect() };
    assert_eq!(
        labels(&rebuilt),
        labels(&first),
        "a fresh build of the same seed"
    );
    let elsewhere = build_dataset(&tiny(other.path(), 4), &|_, _, _| {}).unwrap();
    assert_ne!(
        elsewhere.objects[0].pairs[0].first.points, first.objects[0].pairs[0].first.points,
        "another seed views the objects from elsewhere"
    );
}

#[test]
fn bad_settings_are_named() {
    let mut config = DatasetConfig {
        view_pairs: 0,
        ..DatasetConfig::default()
    };
    let err = config.validate().unwrap_err().to_string();
    assert!(err.contains("dataset.view_pairs"), "{err}");
    config.view_pairs = 1;
    config.attempt.grip = -1.0;
    let err = config.validate().unwrap_err().to_string();
    assert!(err.contains("attempt.grip"), "{err}");
    config.attempt.grip = 1.5;
    config.views.elevations_deg = vec![90.0];
    let err = config.validate().unwrap_err().to_string();
    assert!(err.contains("views.elevations_deg"), "{err}");
}
