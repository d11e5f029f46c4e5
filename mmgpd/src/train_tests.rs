use super::*;
use crate::attempt::Outcome;
use crate::dataset::{Example, ObjectData};
use crate::objects::training_objects;
use crate::views::ViewPair;
use garla_grasps::PointCloud;
use nalgebra::Vector3;

/// A dataset of two objects whose clouds differ in shape (a ball, a flat plate) and whose
/// labels follow the shape: the ball's candidates succeed for types 0, 2, 4, the plate's for
/// 1 and 3.
fn shapes_decide_the_labels() -> Dataset {
    let ball: Vec<Vector3<f64>> = (0..600)
        .map(|i| {
            let (a, b) = (i as f64 * 2.399, (i as f64 / 600.0) * 2.0 - 1.0);
            let r = (1.0 - b * b).sqrt();
            Vector3::new(r * a.cos(), r * a.sin(), b) * 0.03
        })
        .collect();
    let plate: Vec<Vector3<f64>> = (0..600)
        .map(|i| {
            Vector3::new(
                (i % 30) as f64 * 0.003 - 0.045,
                (i / 30) as f64 * 0.003 - 0.03,
                0.0,
            )
        })
        .collect();
    let specs = training_objects(2, 0);
    let object = |k: usize, cloud: Vec<Vector3<f64>>, outcomes: [Outcome; 5]| {
        let pc = PointCloud::new(cloud.clone(), vec![Vector3::new(0.0, 0.0, 1.0)]).unwrap();
        let examples = (0..40)
            .map(|i| {
                let p = cloud[i * 13 % cloud.len()];
                Example {
                    pair: 0,
                    point: [p.x as f32, p.y as f32, p.z as f32],
                    rotation: [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0],
                    variant: 0,
                    feasible: [true; 5],
                    outcomes,
                }
            })
            .collect();
        ObjectData {
            object: specs[k].clone(),
            pairs: vec![ViewPair {
                azimuth_deg: 0.0,
                elevation_deg: 45.0,
                first: pc.clone(),
                fused: pc,
            }],
            frames: 40,
            examples,
            seconds: 0.0,
        }
    };
    use Outcome::{Dropped as D, Held as H};
    Dataset {
        objects: vec![
            object(0, ball, [H, D, H, D, H]),
            object(1, plate, [D, H, D, H, D]),
        ],
        from_cache: 0,
        differing_pairs: 0,
    }
}

/// A PointConv branch small enough for a test: 32 centroids of 8, then one layer over them.
fn small_branch() -> BranchConfig {
    use garla_atog::pointconv::LayerShape;
    BranchConfig {
        layers: vec![
            LayerShape {
                centroids: Some(32),
                neighbours: 8,
                bandwidth: 0.1,
                mlp: vec![16],
                out: 32,
            },
            LayerShape {
                centroids: None,
                neighbours: 0,
                bandwidth: 0.4,
                mlp: vec![32],
                out: 64,
            },
        ],
        head: vec![32],
        seed: 0,
    }
}

#[test]
fn the_detector_learns_labels_that_the_cloud_decides_where_chance_is_a_half() {
    let dataset = shapes_decide_the_labels();
    for architecture in [Architecture::Combined, Architecture::Separate] {
        let config = TrainConfig {
            architecture,
            epochs: 25,
            batch_size: 8,
            lr: 1e-3,
            validation_share: 0.1,
            branch: small_branch(),
            crop: CropConfig {
                points: 128,
                ..TrainConfig::default().crop
            },
            ..TrainConfig::default()
        };
        let trained = train(&dataset, &config, &|_| {}).unwrap();
        let last = trained.epochs.last().unwrap();
        assert!(
            last.test.accuracy > 0.9,
            "{architecture:?}: test accuracy {} after {} epochs (chance 0.5)",
            last.test.accuracy,
            config.epochs
        );
        assert!(
            trained.epochs[0].loss > last.loss,
            "{architecture:?}: the loss fell"
        );
        assert_eq!(trained.sizes.iter().sum::<usize>(), 80);
        assert!(
            last.test.accuracy > trained.majority_test_accuracy + 0.2,
            "{architecture:?}: {} against the majority's {}",
            last.test.accuracy,
            trained.majority_test_accuracy
        );
    }
}

#[test]
fn an_object_split_holds_out_whole_objects() {
    let dataset = shapes_decide_the_labels();
    let config = TrainConfig {
        split: Split::Object,
        test_share: 0.5,
        ..TrainConfig::default()
    };
    let [train, validation, test] = split(&dataset, &config);
    let objects = |part: &[(usize, usize)]| -> Vec<usize> {
        let mut o: Vec<usize> = part.iter().map(|p| p.0).collect();
        o.dedup();
        o
    };
    assert_eq!(test.len(), 40);
    assert_eq!(objects(&test).len(), 1);
    assert!(!objects(&train).contains(&objects(&test)[0]));
    assert!(!objects(&validation).contains(&objects(&test)[0]));
}

#[test]
fn scores_by_hand() {
    // Two candidates: predictions ≥ 0.5 are successes.
    let p = [[0.9, 0.1, 0.6, 0.4, 0.5], [0.2, 0.8, 0.3, 0.7, 0.1]];
    let l = [
        [true, false, false, true, true],
        [false, true, false, true, true],
    ];
    let s = score(&p, &l);
    // Predicted successes: (0,0) right, (0,2) wrong, (0,4) right, (1,1) right, (1,3) right;
    // failures: (0,1) right, (0,3) wrong, (1,0) right, (1,2) right, (1,4) wrong.
    assert!((s.accuracy - 0.7).abs() < 1e-12);
    assert!((s.precision - 0.8).abs() < 1e-12);
    let recall = 4.0 / 6.0;
    assert!((s.f1 - 2.0 * 0.8 * recall / (0.8 + recall)).abs() < 1e-12);
    assert_eq!(s.per_type_accuracy, [1.0, 1.0, 0.5, 0.5, 0.5]);
}

#[test]
fn separate_takes_each_type_at_its_own_best_epoch() {
    // Two epochs of 10 test candidates: types 0-2 are best at epoch 1, types 3-4 at epoch 2.
    let confusion = |correct: usize| Confusion {
        true_positive: correct,
        true_negative: 0,
        false_positive: 10 - correct,
        false_negative: 0,
    };
    let row = |epoch: usize, correct: [usize; 5]| {
        let scores = Scores::from_confusions(correct.map(confusion));
        EpochRow {
            epoch,
            loss: 0.0,
            validation: scores,
            test: scores,
            seconds: 0.0,
        }
    };
    let rows = [row(1, [9, 8, 7, 2, 1]), row(2, [5, 5, 5, 6, 7])];
    let picked = per_type_epochs(&rows).unwrap();
    assert_eq!(picked.best_test_epochs, [1, 1, 1, 2, 2]);
    assert_eq!(picked.best_validation_epochs, [1, 1, 1, 2, 2]);
    // (9 + 8 + 7 + 6 + 7) / 50 correct; every prediction a success, so precision = accuracy.
    assert!((picked.at_best_test_epochs.accuracy - 37.0 / 50.0).abs() < 1e-12);
    assert!((picked.at_best_test_epochs.precision - 37.0 / 50.0).abs() < 1e-12);
    assert_eq!(
        picked.at_best_test_epochs.per_type_accuracy,
        [0.9, 0.8, 0.7, 0.6, 0.7]
    );
    assert!(per_type_epochs(&[]).is_none());
}

#[test]
fn a_killed_training_resumes_from_its_checkpoint_and_ends_as_the_uninterrupted_one() {
    let dataset = shapes_decide_the_labels();
    let config = |epochs| TrainConfig {
        epochs,
        batch_size: 8,
        lr: 1e-3,
        branch: small_branch(),
        crop: CropConfig {
            points: 128,
            ..TrainConfig::default().crop
        },
        ..TrainConfig::default()
    };
    let without_times = |t: &Trained| -> Vec<EpochRow> {
        t.epochs
            .iter()
            .map(|r| EpochRow {
                seconds: 0.0,
                ..r.clone()
            })
            .collect()
    };
    let whole = train(&dataset, &config(3), &|_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("train.ckpt");
    let first = train_resumable(&dataset, &config(2), Some(&file), &|_| {}).unwrap();
    assert_eq!(first.epochs.len(), 2);
    let seen = std::sync::Mutex::new(Vec::new());
    let resumed = train_resumable(&dataset, &config(3), Some(&file), &|rows| {
        seen.lock().unwrap().push(rows.len())
    })
    .unwrap();
    assert_eq!(*seen.lock().unwrap(), [3], "only the third epoch ran again");
    assert_eq!(without_times(&resumed), without_times(&whole));
    assert_eq!(resumed.best_validation_epoch, whole.best_validation_epoch);

    // Fewer epochs than the file holds, or another config: refused, naming the file.
    let err = train_resumable(&dataset, &config(2), Some(&file), &|_| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("train.ckpt") && err.contains("3 epochs"),
        "{err}"
    );
    let other = TrainConfig {
        lr: 2e-3,
        ..config(4)
    };
    let err = train_resumable(&dataset, &other, Some(&file), &|_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("another config"), "{err}");
}
