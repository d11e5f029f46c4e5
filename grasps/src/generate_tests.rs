use std::time::Instant;

use nalgebra::{Matrix3, Vector3};

use super::*;
use crate::gripper::GripperConfig;
use crate::synthetic::{noisy_cylinder, wall_x};

fn cylinder() -> PointCloud {
    noisy_cylinder(0.012, 0.13, 3000, 0.0005, 11).0
}

fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a.dot(b) / (a.norm() * b.norm()))
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

#[test]
fn cylinder_candidates_close_around_the_circumference() {
    for seed in [5, 6] {
        let bad = off_circumference(&cylinder(), seed, |_| true);
        assert!(bad.is_empty(), "seed {seed}: {bad:?}");
    }
}

#[test]
fn half_seen_cylinder_candidates_close_around_it_away_from_the_silhouette() {
    // One camera in front (−z): only the facing half of the bar is seen. Right at the
    // silhouette the neighbourhood is one-sided and PCA normals tilt, as on real clouds.
    let (full, _) = noisy_cylinder(0.012, 0.13, 4000, 0.0005, 12);
    let front = PointCloud {
        points: full.points.into_iter().filter(|p| p.z < -0.002).collect(),
        viewpoints: vec![Vector3::new(0.0, 0.0, -0.5)],
    };
    // Points more than 45° from the silhouette (z < −R sin 45°) must all be right.
    let bad = off_circumference(&front, 1, |p| p.z < -0.0085);
    assert!(bad.is_empty(), "{bad:?}");
    let all = off_circumference(&front, 1, |_| true);
    println!(
        "half-seen bar: {} variant-0 candidates off by > 10°, all near the silhouette",
        all.len()
    );
}

/// Generates 200 centroids' candidates on a bar along y and returns the variant-0 ones (on a
/// centroid passing `judge`) whose closing is not ⊥ the axis or whose approach misses the
/// axis, by more than 10°.
fn off_circumference(
    cloud: &PointCloud,
    seed: u64,
    judge: impl Fn(&Vector3<f64>) -> bool,
) -> Vec<(Vector3<f64>, f64, f64)> {
    let config = GenConfig {
        num_centroids: 200,
        ..GenConfig::default()
    };
    let set = generate_candidates(cloud, &config, seed).unwrap();
    println!("{:?}", set.stats);
    // Turned 90°, the thumb lies along the bar and hits it, except near the bar's ends.
    assert!(set.stats.collision > 0);
    // Rotation matrices are proper and orthonormal.
    for c in &set.candidates {
        assert!((c.rotation.transpose() * c.rotation - Matrix3::identity()).norm() < 1e-9);
        assert!((c.rotation.determinant() - 1.0).abs() < 1e-9);
    }
    let v0: Vec<&Candidate> = set.candidates.iter().filter(|c| c.variant == 0).collect();
    assert!(v0.len() >= 150, "{:?}", set.stats);
    let mut bad = Vec::new();
    for c in v0 {
        let p = cloud.points[c.centroid_index];
        assert_eq!(c.position, p + config.grasp_depth * c.approach());
        if !judge(&p) {
            continue;
        }
        let into_axis = Vector3::new(0.0, p.y, 0.0) - p;
        let closing_off = (angle_deg(&c.closing(), &Vector3::y()) - 90.0).abs();
        let approach_off = angle_deg(&c.approach(), &into_axis);
        // The grasp centre sits about on the axis (depth = radius).
        let near_axis = (c.position - Vector3::new(0.0, c.position.y, 0.0)).norm() < 0.003;
        if closing_off > 10.0 || approach_off > 10.0 || !near_axis {
            bad.push((p, closing_off, approach_off));
        }
    }
    bad
}

#[test]
fn variant_one_is_turned_about_the_approach() {
    let set = generate_candidates(
        &cylinder(),
        &GenConfig {
            num_centroids: 300,
            ..GenConfig::default()
        },
        2,
    )
    .unwrap();
    let frame = darboux_frame(
        &cylinder(),
        &KdTree::new(&cylinder().points),
        0,
        &GenConfig::default(),
    )
    .unwrap();
    let turned = turn_about_approach(&frame);
    assert_eq!(turned.column(0), frame.column(1));
    assert_eq!(turned.column(2), frame.column(2));
    for c in set.candidates.iter().filter(|c| c.variant == 1) {
        // Its closing direction now runs along the bar.
        assert!(
            angle_deg(&c.closing(), &Vector3::y()).min(angle_deg(&-c.closing(), &Vector3::y()))
                < 10.0
        );
    }
}

#[test]
fn a_finger_through_the_cloud_is_pruned_as_collision() {
    let cloud = cylinder();
    let config = GenConfig {
        num_centroids: 50,
        ..GenConfig::default()
    };
    let set = generate_candidates(&cloud, &config, 3).unwrap();
    let c = set.candidates.iter().find(|c| c.variant == 0).unwrap();
    let tree = KdTree::new(&cloud.points);
    let model = GripperModel::new(&config.gripper);
    let closing = model.check(&cloud, &tree, &c.position, &c.rotation, 10);
    assert!(matches!(closing, Ok(n) if n >= 10), "{closing:?}");

    // A wall of points where finger 1 goes (hand x = 0.05, y = 0.025, z = 0.01).
    let mut walled = cloud.clone();
    let wall = wall_x(0.05, 0.025, 0.01, 0.008, 0.002);
    walled
        .points
        .extend(wall.iter().map(|q| c.rotation * q + c.position));
    let tree = KdTree::new(&walled.points);
    assert_eq!(
        model.check(&walled, &tree, &c.position, &c.rotation, 10),
        Err(PruneReason::Collision)
    );

    let base = generate_candidates(
        &cloud,
        &GenConfig {
            num_centroids: 3000,
            ..config.clone()
        },
        3,
    )
    .unwrap();
    let more = generate_candidates(
        &walled,
        &GenConfig {
            num_centroids: 3000,
            ..config
        },
        3,
    )
    .unwrap();
    assert!(
        more.stats.feasible < base.stats.feasible,
        "{:?} vs {:?}",
        more.stats,
        base.stats
    );
}

#[test]
fn an_empty_closing_region_is_pruned() {
    let cloud = cylinder();
    let tree = KdTree::new(&cloud.points);
    let model = GripperModel::new(&GripperConfig::default());
    // The hand just past the end of the bar (which ends at y = 0.065): nothing to close on.
    let position = Vector3::new(0.0, 0.11, 0.0);
    let outcome = model.check(&cloud, &tree, &position, &Matrix3::identity(), 10);
    assert_eq!(outcome, Err(PruneReason::EmptyClosingRegion));
    // Far away in free space, too.
    let far = Vector3::new(1.0, 1.0, 1.0);
    assert_eq!(
        model.check(&cloud, &tree, &far, &Matrix3::identity(), 1),
        Err(PruneReason::EmptyClosingRegion)
    );
    // And with a threshold no candidate can meet, generation says so instead of returning nothing.
    let config = GenConfig {
        num_centroids: 20,
        min_points_in_closing_region: 100_000,
        ..GenConfig::default()
    };
    match generate_candidates(&cloud, &config, 1) {
        Err(GenError::NoFeasibleCandidates { stats }) => {
            assert_eq!(stats.feasible, 0);
            assert!(stats.empty_closing_region > 0, "{stats:?}");
        }
        other => panic!("expected NoFeasibleCandidates, got {other:?}"),
    }
}

#[test]
fn two_runs_give_the_identical_set() {
    let cloud = cylinder();
    let config = GenConfig {
        num_centroids: 300,
        ..GenConfig::default()
    };
    let a = generate_candidates(&cloud, &config, 42).unwrap();
    let b = generate_candidates(&cloud, &config, 42).unwrap();
    assert_eq!(a, b);
    assert!(
        a.candidates
            .iter()
            .enumerate()
            .all(|(i, c)| c.id as usize == i)
    );
    let togc_a: Vec<[f32; 7]> = a.candidates.iter().map(Candidate::togc_input).collect();
    let togc_b: Vec<[f32; 7]> = b.candidates.iter().map(Candidate::togc_input).collect();
    assert_eq!(togc_a, togc_b);
    assert_ne!(
        a,
        generate_candidates(&cloud, &config, 43).unwrap(),
        "the seed matters"
    );
}

#[test]
fn bad_input_gives_typed_errors() {
    let config = GenConfig::default();
    let empty = PointCloud {
        points: vec![],
        viewpoints: vec![],
    };
    assert_eq!(
        generate_candidates(&empty, &config, 0),
        Err(GenError::Cloud(CloudError::Empty))
    );
    let few = PointCloud {
        points: vec![Vector3::zeros(); 3],
        viewpoints: vec![],
    };
    assert!(matches!(
        generate_candidates(&few, &config, 0),
        Err(GenError::Cloud(CloudError::TooFewPoints {
            found: 3,
            needed: 6
        }))
    ));
    let mut nan = cylinder();
    nan.points[5].z = f64::NAN;
    assert!(matches!(
        generate_candidates(&nan, &config, 0),
        Err(GenError::Cloud(CloudError::NonFinitePoint { index: 5, .. }))
    ));
    let bad = GenConfig {
        axis_radius: -1.0,
        ..GenConfig::default()
    };
    match generate_candidates(&cylinder(), &bad, 0) {
        Err(GenError::Config(e)) => assert_eq!(e.key, "axis_radius"),
        other => panic!("{other:?}"),
    }
}

/// Timing figure: `cargo test -p garla-grasps --release -- --ignored --nocapture bench`.
#[test]
#[ignore = "benchmark"]
fn bench_500_centroids_on_5000_points() {
    let (cloud, _) = noisy_cylinder(0.012, 0.13, 5000, 0.0005, 1);
    let config = GenConfig {
        num_centroids: 500,
        ..GenConfig::default()
    };
    let _ = generate_candidates(&cloud, &config, 0).unwrap();
    let runs = 5;
    let start = Instant::now();
    let mut set = None;
    for seed in 0..runs {
        set = Some(generate_candidates(&cloud, &config, seed).unwrap());
    }
    let per_run = start.elapsed().as_secs_f64() / runs as f64;
    println!(
        "k = 500 on 5000 points: {:.1} ms per run, {:?}",
        per_run * 1e3,
        set.unwrap().stats
    );
}
