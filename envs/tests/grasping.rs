//! The perception and grasp-controller half of GARLA's grasp path, on the real MuJoCo tasks.

use garla_envs::grasp::{self, GraspControllerConfig, Unreachable};
use garla_envs::osc::Pose;
use garla_envs::perception::{self, CameraConfig, PerceptionConfig};
use garla_envs::scripted::{ScriptedTaskPolicy, hand_placed_grasp, run_episode};
use garla_envs::{EnvConfig, EnvError, ManipulationEnv, TaskKind};
use garla_types::GoalEnv;
use nalgebra::Vector3;

fn env(task: TaskKind) -> ManipulationEnv {
    let mut env = ManipulationEnv::new(EnvConfig::for_task(task)).unwrap();
    env.reset(0).unwrap();
    env
}

#[test]
fn depth_views_see_only_the_graspable_part_in_the_object_frame() {
    for (task, bar_length) in [(TaskKind::Door, 0.13), (TaskKind::Switch, 0.24)] {
        let mut env = env(task);
        let cloud = perception::capture(&mut env, &PerceptionConfig::default()).unwrap();
        assert_eq!(cloud.points_per_camera.len(), 2);
        assert!(
            cloud.points_per_camera.iter().all(|&n| n > 100),
            "{task:?}: {:?}",
            cloud.points_per_camera
        );
        // The bar is a capsule of radius ≤ 14 mm starting at the body origin: every point
        // lies within its radius (plus noise) of the bar's axis segment.
        let axis_end = match task {
            TaskKind::Door => Vector3::new(0.0, -bar_length, 0.0),
            TaskKind::Switch => Vector3::new(0.0, 0.0, -bar_length),
            _ => unreachable!("hinged tasks only"),
        };
        for p in &cloud.points {
            let t = (p.dot(&axis_end) / axis_end.norm_squared()).clamp(0.0, 1.0);
            let distance = (p - axis_end * t).norm();
            assert!(
                distance < 0.017,
                "{task:?}: point {p:?} is {distance} m off the bar"
            );
        }
    }
}

#[test]
fn depth_views_of_a_free_cylinder_lie_on_its_surface_in_its_body_frame() {
    let mut env = env(TaskKind::Cylinder);
    let object = env.config().object.clone();
    let cloud = perception::capture(&mut env, &PerceptionConfig::default()).unwrap();
    assert!(
        cloud.points_per_camera.iter().all(|&n| n > 100),
        "{:?}",
        cloud.points_per_camera
    );
    let half = 0.5 * object.height;
    for p in &cloud.points {
        let radial = (p.x * p.x + p.y * p.y).sqrt();
        let on_side = (radial - object.radius).abs() < 0.003 && p.z.abs() <= half + 0.003;
        let on_top = (p.z - half).abs() < 0.003 && radial <= object.radius + 0.003;
        assert!(on_side || on_top, "point {p:?} is off the cylinder");
    }
    // The cameras look from above: the top face is seen, the bottom (on the table) is not.
    assert!(cloud.points.iter().any(|p| (p.z - half).abs() < 0.003));
    assert!(
        cloud
            .points
            .iter()
            .all(|p| p.z > -half + 0.003 || (p.x * p.x + p.y * p.y).sqrt() > object.radius - 0.003)
    );
}

#[test]
fn the_mug_handle_is_seen_off_the_body() {
    let mut env = env(TaskKind::Mug);
    let radius = env.config().object.radius;
    let cloud = perception::capture(&mut env, &PerceptionConfig::default()).unwrap();
    let off_body = cloud
        .points
        .iter()
        .filter(|p| (p.x * p.x + p.y * p.y).sqrt() > radius + 0.01)
        .count();
    assert!(off_body > 50, "{off_body} handle points");
}

#[test]
fn the_cloud_is_the_same_for_the_same_seed() {
    let mut env = env(TaskKind::Door);
    let a = perception::capture(&mut env, &PerceptionConfig::default()).unwrap();
    let b = perception::capture(&mut env, &PerceptionConfig::default()).unwrap();
    assert_eq!(a, b);
    let other = PerceptionConfig {
        seed: 1,
        ..PerceptionConfig::default()
    };
    assert_ne!(
        a.points,
        perception::capture(&mut env, &other).unwrap().points
    );
}

#[test]
fn an_empty_graspable_group_or_a_blind_camera_is_a_clear_error() {
    let mut env = env(TaskKind::Switch);
    let no_group = PerceptionConfig {
        graspable_group: 5,
        ..PerceptionConfig::default()
    };
    let Err(err) = perception::capture(&mut env, &no_group) else {
        panic!("an empty graspable group must be an error");
    };
    assert!(
        matches!(err, EnvError::NoGraspablePart { group: 5 }),
        "{err}"
    );
    assert!(err.to_string().contains("graspable group 5"), "{err}");

    // A third camera 3 m away, beyond the 2 m range of the depth readings.
    let mut blind = PerceptionConfig::default();
    blind.cameras.push(CameraConfig {
        offset: [-3.0, 0.0, 0.0],
        width: 8,
        height: 8,
        fov_y_deg: 10.0,
    });
    let Err(err) = perception::capture(&mut env, &blind) else {
        panic!("a camera out of range must be an error");
    };
    assert!(
        matches!(err, EnvError::CameraSeesNothing { camera: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("cameras[2]"), "{err}");
}

#[test]
fn the_grasp_controller_forms_a_holding_grasp_and_hands_over_at_step_zero() {
    // The free objects stand on a table: their contact with it must not make every plan
    // collide (only the robot's contacts count).
    for task in TaskKind::ALL {
        let mut env = env(task);
        let config = GraspControllerConfig::default();
        let pose = hand_placed_grasp(&env).unwrap();
        let plan = grasp::plan(&mut env, &pose, &config)
            .unwrap()
            .unwrap_or_else(|e| panic!("{task:?}: the hand-placed grasp is unreachable: {e:?}"));
        let execution = grasp::execute(&mut env, &plan, &pose, 0, &config).unwrap();
        assert!(execution.holds, "{task:?}: {execution:?}");
        assert!(execution.approach_error < 0.01, "{task:?}: {execution:?}");
        assert_eq!(env.steps(), 0);
        assert_eq!(execution.s_g, env.observe());
        let start = env.ee_pose().position;
        let outcome = run_episode(&mut env, &ScriptedTaskPolicy::default()).unwrap();
        assert!(outcome.success, "{task:?}: {outcome:?}");
        // The slip is measured on the part: the hand travelled with it, far in the world,
        // and hardly moved along it.
        let travelled = (env.ee_pose().position - start).norm();
        // Measured when written: slip 0.1–1.1 cm, travelled 15–31 cm.
        assert!(
            outcome.max_slip < 0.03 && travelled > 0.1,
            "{task:?}: slip {} m, travelled {travelled} m",
            outcome.max_slip
        );
    }
}

#[test]
fn a_grasp_through_the_table_collides() {
    let mut env = env(TaskKind::Cylinder);
    let config = GraspControllerConfig::default();
    let mut pose = hand_placed_grasp(&env).unwrap();
    // Down to the table top: the fingers' lower edge would be inside it.
    pose.position.z = garla_envs::free_object::TABLE_TOP_Z + 0.01;
    let verdict = grasp::plan(&mut env, &pose, &config).unwrap();
    assert!(
        matches!(
            verdict,
            Err(Unreachable::GraspCollision | Unreachable::PregraspCollision)
        ),
        "{verdict:?}"
    );
    // The same grasp at the middle of the body is free.
    pose.position.z = hand_placed_grasp(&env).unwrap().position.z;
    assert!(grasp::plan(&mut env, &pose, &config).unwrap().is_ok());
}

#[test]
fn a_grasp_in_free_air_does_not_hold() {
    let mut env = env(TaskKind::Switch);
    let config = GraspControllerConfig::default();
    let mut pose = hand_placed_grasp(&env).unwrap();
    pose.position.y -= 0.1;
    let plan = grasp::plan(&mut env, &pose, &config)
        .unwrap()
        .expect("reachable");
    let execution = grasp::execute(&mut env, &plan, &pose, 0, &config).unwrap();
    assert!(!execution.holds, "{execution:?}");
    assert_eq!(execution.fingers_in_contact, 0);
}

#[test]
fn unreachable_and_colliding_poses_are_pruned() {
    let mut env = env(TaskKind::Door);
    let config = GraspControllerConfig::default();
    let hand = hand_placed_grasp(&env).unwrap();
    let far = Pose {
        position: Vector3::new(1.6, 0.0, 0.5),
        rotation: hand.rotation,
    };
    assert_eq!(
        grasp::plan(&mut env, &far, &config).unwrap(),
        Err(Unreachable::PregraspIk)
    );
    // The hand pushed 4 cm further along the approach puts the palm through the handle.
    let through = Pose {
        position: hand.position + hand.rotation * Vector3::new(0.0, 0.0, 0.04),
        rotation: hand.rotation,
    };
    assert_eq!(
        grasp::plan(&mut env, &through, &config).unwrap(),
        Err(Unreachable::GraspCollision)
    );
}
