//! The stability dataset and the branch's pre-training at a scale CI runs in a few minutes:
//! the 10 cylinders with 100 GEN centroids each (about 660 labelled grasp-and-lift attempts
//! in MuJoCo), 30 epochs at lr 1e-3, two whole cylinders held out.

use garla_atog::stability_data::{Attempt, StabilityDatasetConfig, build_dataset};
use garla_atog::{PretrainConfig, pretrain};

fn tiny_dataset_config(dir: &std::path::Path) -> StabilityDatasetConfig {
    let mut config = StabilityDatasetConfig::default();
    config.grasps.generator.num_centroids = 100;
    config.grasps.cache_dir = dir.join("candidates").display().to_string();
    config.cache_dir = dir.join("stability").display().to_string();
    config
}

#[test]
fn every_feasible_grasp_is_labelled_and_the_pretrained_branch_beats_chance_on_held_out_cylinders() {
    let dir = std::env::temp_dir().join(format!("garla-pretraining-{}", std::process::id()));
    let config = tiny_dataset_config(&dir);
    let data = build_dataset(&config, &|_, _, _| {}).unwrap();
    assert_eq!(data.cylinders.len(), 10);
    assert_eq!(data.from_cache, 0);
    for (i, c) in data.cylinders.iter().enumerate() {
        // Nothing silently skipped: every feasible candidate is labelled or counted.
        assert_eq!(
            c.examples.len() + c.too_few_points,
            c.feasible,
            "cylinder {i}"
        );
        assert!(
            c.examples
                .iter()
                .all(|e| e.crop.len() == config.crop.points)
        );
        assert!(
            c.examples
                .iter()
                .all(|e| e.lifted == (e.outcome == Attempt::Lifted))
        );
    }
    // Both classes, neither rare (0.59 lifted when this was written).
    let lifted = data.positive_fraction();
    assert!(data.len() > 500, "{} attempts", data.len());
    assert!((0.3..0.8).contains(&lifted), "lifted fraction {lifted}");
    // A second build reads every cylinder back from its cache file, unchanged.
    let again = build_dataset(&config, &|_, _, _| {}).unwrap();
    assert_eq!(again.from_cache, 10);
    assert_eq!(again.cylinders, data.cylinders);

    let pretrain_config = PretrainConfig {
        epochs: 30,
        lr: 1e-3,
        ..PretrainConfig::default()
    };
    let trained = pretrain(&data, &pretrain_config, &|row| eprintln!("{row:?}")).unwrap();
    let last = trained.epochs.last().unwrap();
    let first = trained.epochs.first().unwrap();
    eprintln!(
        "held out: chance {:.3}, accuracy {:.3} → {:.3}, AUC {:.3} → {:.3}",
        trained.held_out_chance,
        first.held_out_accuracy,
        last.held_out_accuracy,
        first.held_out_auc,
        last.held_out_auc
    );
    // When written: chance 0.590, accuracy 0.821 and AUC 0.904 after 30 epochs (AUC 0.47
    // after the first). A branch that learns nothing stays at the majority class (accuracy =
    // chance) with an AUC near 0.5.
    assert!(
        last.held_out_accuracy >= trained.held_out_chance + 0.1,
        "held-out accuracy {} vs chance {}",
        last.held_out_accuracy,
        trained.held_out_chance
    );
    assert!(
        last.held_out_auc >= 0.75,
        "held-out AUC {}",
        last.held_out_auc
    );
    std::fs::remove_dir_all(dir).ok();
}
