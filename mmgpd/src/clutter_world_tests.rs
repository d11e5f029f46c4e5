use super::*;
use crate::clutter_trial::{TrialRules, run_trial};
use crate::pile::build_pile;

/// A pile of two small or medium held-out objects, cleared by the no-learning baseline.
#[test]
fn a_tiny_clutter_trial_carries_an_object_off_the_table_into_the_bin() {
    let pile_config = PileConfig {
        dropped: 2,
        large: 0,
        ..PileConfig::default()
    };
    let pile = build_pile(&pile_config, 3).unwrap();
    let geometry = HandGeometry::measure().unwrap();
    let parts = WorldParts {
        geometry: &geometry,
        scorer: Scorer::ClosingPoints,
        generator: GenConfig {
            grasp_depth: 0.0,
            ..GenConfig::default()
        },
        min_closing_points: 10,
        types: GraspType::ALL.to_vec(),
        views: SceneViews::default(),
        robot: RobotConfig::default(),
    };
    let mut world = MujocoClutterWorld::new(&pile, &pile_config, 3, parts).unwrap();
    assert_eq!(world.objects_left(), 2);
    let trial = run_trial(
        &mut world,
        &TrialRules {
            samples: 60,
            max_attempts: 6,
        },
    )
    .unwrap();
    eprintln!(
        "{trial:#?}\n{:#?}\n{:?}",
        world.details(),
        world.reach_counts()
    );
    assert!(
        trial.objects_removed >= 1 && world.objects_in_bin() == trial.objects_removed,
        "{trial:#?}"
    );
    for d in world.details() {
        assert!(
            d.strays.len() <= d.lifted,
            "a stray is a lifted object: {d:#?}"
        );
        if d.carried > 0 {
            // What was carried is let go low over the bin, not from the carry height.
            assert!(
                d.palm_above_rim < CARRY_HEIGHT - 0.01 && d.palm_above_rim > LOWEST_PALM - 0.02,
                "{d:#?}"
            );
        }
    }
    assert_eq!(
        trial.objects_left + trial.objects_removed,
        2,
        "every object is on the table or in the bin (strays are put back): {trial:#?}"
    );
}
