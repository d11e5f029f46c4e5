//! Tests that fail when the physics, the controller or the env interface are wrong. They run
//! the real MuJoCo models.

use garla_envs::scripted::{
    ScriptedTaskPolicy, check_task, grasp_by_hand, hand_placed_grasp, turn_about,
};
use garla_envs::{
    ArmStart, EnvConfig, EnvError, HOME_ARM_QPOS, ManipulationEnv, OPEN_FINGER_QPOS, TaskKind,
};
use garla_types::{GoalEnv, GoalReward};
use mujoco_rs::prelude::*;

fn env(task: TaskKind) -> ManipulationEnv {
    ManipulationEnv::new(EnvConfig::for_task(task)).expect("the embedded model loads")
}

/// Home posture with an open hand that stays open, away from the object.
fn open_hand_start() -> ArmStart {
    ArmStart {
        arm_qpos: HOME_ARM_QPOS,
        finger_qpos: OPEN_FINGER_QPOS,
        gripper_command: -1.0,
    }
}

const ZERO: [f32; 6] = [0.0; 6];

/// Control steps in `seconds` of simulated time.
fn steps_in(env: &ManipulationEnv, seconds: f64) -> usize {
    (seconds * env.config().control_hz()).round() as usize
}

fn drift_over_two_seconds(config: EnvConfig) -> f64 {
    let mut env = ManipulationEnv::new(config).unwrap();
    env.reset_to(&open_hand_start(), 0).unwrap();
    let start = env.ee_pose().position;
    for _ in 0..steps_in(&env, 2.0) {
        env.step(&ZERO).unwrap();
    }
    (env.ee_pose().position - start).norm()
}

#[test]
fn gravity_compensation_holds_a_pose() {
    // Stiffness near zero: only the bias compensation can hold the arm up.
    let mut config = EnvConfig::for_task(TaskKind::Switch);
    config.controller.kp_position = 1e-6;
    config.controller.kp_orientation = 1e-6;
    config.controller.kp_null = 0.0;
    config.max_episode_steps = 1000;
    let compensated = drift_over_two_seconds(config.clone());
    assert!(
        compensated < 0.01,
        "drift with gravity compensation: {compensated} m"
    );
    config.controller.gravity_compensation = false;
    let uncompensated = drift_over_two_seconds(config);
    assert!(
        uncompensated > 0.1,
        "without compensation the arm must fall, drifted {uncompensated} m"
    );
}

#[test]
fn zero_actions_hold_the_pose_under_the_default_controller() {
    let mut config = EnvConfig::for_task(TaskKind::Door);
    config.max_episode_steps = 1000;
    let drift = drift_over_two_seconds(config);
    assert!(drift < 0.01, "drift {drift} m");
}

#[test]
fn a_commanded_position_change_moves_the_end_effector_by_that_amount() {
    let mut env = env(TaskKind::Switch);
    let max = env.config().max_delta_position;
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            env.reset_to(&open_hand_start(), 0).unwrap();
            let start = env.ee_pose().position;
            let mut action = ZERO;
            action[axis] = 0.5 * sign;
            env.step(&action).unwrap();
            for _ in 0..steps_in(&env, 0.5) {
                env.step(&ZERO).unwrap();
            }
            let moved = env.ee_pose().position - start;
            let commanded = 0.5 * max * f64::from(sign);
            let along = moved[axis];
            assert!(
                (along - commanded).abs() <= 0.2 * commanded.abs(),
                "axis {axis}: commanded {commanded} m, moved {along} m"
            );
            let across = (moved.norm_squared() - along * along).max(0.0).sqrt();
            assert!(
                across <= 0.2 * commanded.abs(),
                "axis {axis}: {across} m off-axis"
            );
        }
    }
}

#[test]
fn a_commanded_rotation_turns_the_end_effector_by_that_angle() {
    let mut env = env(TaskKind::Switch);
    let max = env.config().max_delta_orientation;
    env.reset_to(&open_hand_start(), 0).unwrap();
    let start = env.ee_pose().rotation;
    env.step(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]).unwrap();
    for _ in 0..steps_in(&env, 0.5) {
        env.step(&ZERO).unwrap();
    }
    let turned = (env.ee_pose().rotation * start.inverse()).scaled_axis();
    assert!(
        (turned.x - max).abs() <= 0.2 * max,
        "turned {turned:?}, commanded {max} about x"
    );
}

fn touch(env: &ManipulationEnv) -> Vec<f32> {
    let obs = env.observe().observation;
    obs[obs.len() - 6..].to_vec()
}

#[test]
fn touch_sensors_read_zero_in_free_air_and_positive_on_the_handle() {
    let mut env = env(TaskKind::Door);
    env.reset_to(&open_hand_start(), 0).unwrap();
    for _ in 0..10 {
        env.step(&ZERO).unwrap();
    }
    assert!(
        touch(&env).iter().all(|&t| t == 0.0),
        "free air: {:?}",
        touch(&env)
    );
    // Closing in free air touches nothing either.
    env.hold_and_close(20, 1.0).unwrap();
    assert!(
        touch(&env).iter().all(|&t| t == 0.0),
        "closed in air: {:?}",
        touch(&env)
    );

    let grasp = hand_placed_grasp(&env).unwrap();
    grasp_by_hand(&mut env, &grasp, 0).unwrap();
    let readings = touch(&env);
    let fingers_in_contact = readings
        .chunks(2)
        .filter(|links| links.iter().any(|&t| t > 0.0))
        .count();
    assert!(
        fingers_in_contact >= 2,
        "closed on the handle: {readings:?}"
    );
}

#[test]
fn the_latch_blocks_the_door_until_the_handle_is_turned() {
    let mut env = env(TaskKind::Door);
    env.reset(0).unwrap();
    let grasp = hand_placed_grasp(&env).unwrap();
    grasp_by_hand(&mut env, &grasp, 0).unwrap();
    let door_hinge = env
        .model()
        .name_to_id(MjtObjBase::mjOBJ_JOINT, "door_hinge")
        .unwrap();
    // Pull the door open without turning the handle.
    for _ in 0..60 {
        let data = env.data().ffi();
        // SAFETY: joint id from this model.
        let (point, axis) = unsafe {
            let a = std::slice::from_raw_parts(data.xanchor.add(3 * door_hinge), 3);
            let x = std::slice::from_raw_parts(data.xaxis.add(3 * door_hinge), 3);
            (
                nalgebra::Vector3::new(a[0], a[1], a[2]),
                nalgebra::Vector3::new(x[0], x[1], x[2]),
            )
        };
        let action = turn_about(&env, point, axis, 0.03);
        env.step(&action).unwrap();
    }
    let q_o = env.observe().achieved_goal;
    assert!(q_o[1].abs() < 0.01, "latched door moved to {} rad", q_o[1]);
    assert!(env.latched());
    // The scripted policy turns the handle first, and the door then opens.
    let outcome = check_task(&mut env, 0).unwrap();
    assert!(outcome.success, "{outcome:?}");
    assert!(!env.latched());
}

#[test]
fn the_scripted_policy_completes_every_task_from_a_hand_placed_grasp() {
    for task in TaskKind::ALL {
        let mut env = env(task);
        let outcome = check_task(&mut env, 0).unwrap();
        assert!(outcome.success, "{task:?}: {outcome:?}");
        assert!(outcome.steps < env.config().max_episode_steps);
        let q_o = outcome.final_q_o;
        match task {
            TaskKind::Door => assert!(q_o[1] >= 0.5 && q_o[0].abs() > 1.0, "{q_o:?}"),
            TaskKind::Switch => assert!(q_o[0] >= 3.0, "{q_o:?}"),
            TaskKind::Mug | TaskKind::Cylinder => assert!(q_o[0] >= 0.15, "{q_o:?}"),
            TaskKind::Pitcher => {
                assert!(
                    q_o[0] >= 0.15 && q_o[1] >= std::f32::consts::FRAC_PI_2,
                    "{q_o:?}"
                )
            }
        }
    }
}

#[test]
fn holding_still_on_the_grasp_does_not_complete_the_task() {
    // Success is the policy's doing, not the reward's: a grasp held still earns nothing.
    for task in TaskKind::ALL {
        let mut env = env(task);
        env.reset(0).unwrap();
        let grasp = hand_placed_grasp(&env).unwrap();
        grasp_by_hand(&mut env, &grasp, 0).unwrap();
        let mut last = None;
        for _ in 0..env.config().max_episode_steps {
            let out = env.step(&ZERO).unwrap();
            assert_eq!(out.reward, 0.0, "{task:?}");
            assert!(!out.terminated, "{task:?}");
            last = Some(out);
        }
        let last = last.unwrap();
        assert!(last.truncated, "{task:?}");
        // A free object's tilt may change as the hand closes (the mug's grasp from above
        // tilts it by 0.5 rad); its height, the goal's coordinate, must not.
        let moved = if task.is_free_object() {
            &last.obs.achieved_goal[..1]
        } else {
            &last.obs.achieved_goal[..]
        };
        assert!(
            moved.iter().all(|q| q.abs() < 0.1),
            "{task:?}: {:?}",
            last.obs.achieved_goal
        );
    }
}

#[test]
fn the_observation_has_the_documented_size_and_order() {
    for (task, k) in [
        (TaskKind::Door, 2),
        (TaskKind::Switch, 1),
        (TaskKind::Mug, 2),
    ] {
        let mut env = env(task);
        assert_eq!(env.obs_dim(), 6 + 6 + 6 + 6 + k + k + 6);
        let start = ArmStart {
            arm_qpos: [0.1, 0.4, 1.5, 0.2, -0.5, 0.3],
            finger_qpos: [0.2, 0.1, 0.3, 0.15, 0.25, 0.05],
            gripper_command: 0.0,
        };
        let obs = env.reset_to(&start, 0).unwrap();
        let o = &obs.observation;
        assert_eq!(o.len(), env.obs_dim());
        let close = |a: &[f32], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (f64::from(*x) - y).abs() < 1e-6)
        };
        assert!(close(&o[0..6], &start.arm_qpos), "q_r {:?}", &o[0..6]);
        assert!(o[6..12].iter().all(|v| *v == 0.0), "q̇_r at rest");
        assert!(
            close(&o[12..18], &start.finger_qpos),
            "q_g {:?}",
            &o[12..18]
        );
        assert!(o[18..24].iter().all(|v| *v == 0.0), "q̇_g at rest");
        assert_eq!(
            &o[24..24 + k],
            obs.achieved_goal.as_slice(),
            "q_o is the achieved goal"
        );
        assert_eq!(obs.desired_goal.len(), env.goal_dim());
        // Velocities follow positions: after a step the arm moves, and q̇_r is its velocity.
        let out = env.step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        let v = &out.obs.observation;
        let data = env.data();
        for (i, joint) in env.robot().arm.iter().enumerate() {
            assert_eq!(v[6 + i], data.qvel()[joint.dof] as f32);
            assert_eq!(v[i], data.qpos()[joint.qpos] as f32);
        }
        for (i, joint) in env.objects().joints.iter().enumerate() {
            assert_eq!(v[24 + k + i], data.qvel()[joint.dof] as f32);
        }
    }
}

#[test]
fn a_nan_action_is_refused_with_its_index_and_loses_nothing() {
    let mut env = env(TaskKind::Door);
    env.reset(0).unwrap();
    let before = env.observe();
    let err = env.step(&[0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0]).unwrap_err();
    assert!(
        matches!(err, EnvError::NonFiniteAction { index: 3, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("action[3]"), "{err}");
    let err = env
        .step(&[f32::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(err.to_string().contains("action[0]"), "{err}");
    assert_eq!(
        env.observe(),
        before,
        "a refused action must not change the state"
    );
    assert_eq!(env.steps(), 0);
    let err = env.step(&[0.0; 5]).unwrap_err();
    assert!(
        matches!(
            err,
            EnvError::WrongLength {
                expected: 6,
                got: 5,
                ..
            }
        ),
        "{err}"
    );
    env.step(&ZERO).expect("the env is still usable");
}

#[test]
fn out_of_bound_actions_are_clipped_and_counted() {
    let mut clipped = env(TaskKind::Switch);
    let mut bounded = env(TaskKind::Switch);
    clipped.reset_to(&open_hand_start(), 0).unwrap();
    bounded.reset_to(&open_hand_start(), 0).unwrap();
    let a = clipped.step(&[3.0, -2.0, 0.5, 0.0, 0.0, 0.0]).unwrap();
    let b = bounded.step(&[1.0, -1.0, 0.5, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(a.obs, b.obs, "a clipped action acts as its bound");
    assert_eq!(clipped.clipped_action_entries(), 2);
    assert_eq!(bounded.clipped_action_entries(), 0);
}

#[test]
fn resets_are_seeded_and_deterministic() {
    let mut config = EnvConfig::for_task(TaskKind::Door);
    config.reset_noise = 0.05;
    let mut a = ManipulationEnv::new(config.clone()).unwrap();
    let mut b = ManipulationEnv::new(config).unwrap();
    let first = a.reset(7).unwrap();
    assert_eq!(first, b.reset(7).unwrap());
    assert_ne!(first, a.reset(8).unwrap());
    a.reset(7).unwrap();
    let actions = [
        [0.3, -0.2, 0.1, 0.05, -0.1, 0.2],
        [1.0, 1.0, -1.0, 0.0, 0.0, -1.0],
    ];
    for action in actions.iter().cycle().take(20) {
        assert_eq!(a.step(action).unwrap(), b.step(action).unwrap());
    }
}

#[test]
fn episodes_truncate_at_the_step_limit_apart_from_termination() {
    let mut config = EnvConfig::for_task(TaskKind::Switch);
    config.max_episode_steps = 5;
    let mut env = ManipulationEnv::new(config).unwrap();
    env.reset(0).unwrap();
    for step in 1..=5 {
        let out = env.step(&ZERO).unwrap();
        assert!(!out.terminated);
        assert_eq!(out.truncated, step == 5, "step {step}");
        assert_eq!(out.reward, 0.0);
    }
    assert!(matches!(env.step(&ZERO), Err(EnvError::EpisodeOver)));
}

#[test]
fn success_terminates_with_reward_one() {
    let mut env = env(TaskKind::Switch);
    env.reset(0).unwrap();
    let grasp = hand_placed_grasp(&env).unwrap();
    grasp_by_hand(&mut env, &grasp, 0).unwrap();
    let policy = ScriptedTaskPolicy::default();
    loop {
        let out = env.step(&policy.act(&env)).unwrap();
        assert_eq!(
            out.reward,
            env.compute_reward(&out.obs.achieved_goal, &out.obs.desired_goal)
        );
        if out.terminated {
            assert_eq!(out.reward, 1.0);
            assert!(!out.truncated);
            break;
        }
        assert!(!out.truncated, "the scripted policy must finish the switch");
    }
}

#[test]
fn a_malformed_mjcf_names_the_file_and_mujocos_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken_door.xml");
    std::fs::write(
        &path,
        "<mujoco><worldbody><geom type=\"sphere\" size=\"-1\"/><bodyy/></worldbody></mujoco>",
    )
    .unwrap();
    let mut config = EnvConfig::for_task(TaskKind::Door);
    config.model_path = path.display().to_string();
    let err = ManipulationEnv::new(config.clone()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("broken_door.xml"), "{msg}");
    assert!(
        msg.to_lowercase().contains("bodyy")
            || msg.contains("Schema violation")
            || msg.contains("XML"),
        "MuJoCo's text missing: {msg}"
    );

    config.model_path = dir.path().join("missing.xml").display().to_string();
    let msg = ManipulationEnv::new(config.clone())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("missing.xml") && msg.contains("no such file"),
        "{msg}"
    );

    // A valid MJCF without the arm names the missing element.
    std::fs::write(&path, "<mujoco model=\"empty\"><worldbody/></mujoco>").unwrap();
    config.model_path = path.display().to_string();
    let msg = ManipulationEnv::new(config).unwrap_err().to_string();
    assert!(msg.contains("model empty has no"), "{msg}");
}
