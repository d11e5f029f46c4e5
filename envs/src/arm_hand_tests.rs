use nalgebra::{Matrix3, Rotation3, Vector3};

use super::*;
use crate::adaptive_hand::{CLOSE_ACTUATORS, SPREAD_ACTUATOR, load_hand_scene};

fn scene() -> (Arc<MjModel>, ArmHand, HandData) {
    let model = load_arm_hand_scene("", "", &[]).unwrap();
    let arm = ArmHand::new(&model).unwrap();
    let mut data = MjData::new(model.clone());
    arm.place(&mut data, ARM_HOME);
    data.forward();
    (model, arm, data)
}

/// The palm facing down, closing along world x.
fn palm_down(position: Vector3<f64>) -> Pose {
    Pose {
        position,
        rotation: Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::x(),
            -Vector3::y(),
            -Vector3::z(),
        ])),
    }
}

#[test]
fn the_arm_carries_the_floating_hands_fingers_and_keeps_its_actuators_first() {
    let floating = load_hand_scene("").unwrap();
    let (model, arm, _) = scene();
    // The hand's joints, tendons and equality all came along; the arm added six joints.
    assert_eq!(model.ffi().njnt, floating.ffi().njnt + 6);
    assert_eq!(model.ffi().ntendon, floating.ffi().ntendon);
    assert_eq!(model.ffi().neq, floating.ffi().neq);
    assert_eq!(model.ffi().nmocap, 0, "the mounted hand floats no more");
    let name = |a: usize| {
        model
            .id_to_name(MjtObjBase::mjOBJ_ACTUATOR, a)
            .unwrap()
            .to_string()
    };
    assert_eq!(CLOSE_ACTUATORS.map(name), ["a_close", "b_close", "c_close"]);
    assert_eq!(name(SPREAD_ACTUATOR), "spread");
    assert_eq!(arm.servos, [4, 5, 6, 7, 8, 9]);
}

#[test]
fn the_servos_hold_the_parked_arm_against_gravity() {
    let (_, arm, mut data) = scene();
    let before = arm.palm(&data).position;
    for _ in 0..1000 {
        data.step();
    }
    let sag = (arm.palm(&data).position - before).norm();
    assert!(sag < 0.003, "the palm moved {sag} m in 2 s at rest");
}

#[test]
fn a_grasp_from_above_at_the_tables_centre_is_solved_and_tracked() {
    let (model, arm, mut data) = scene();
    let target = palm_down(Vector3::new(0.0, 0.0, 0.15));
    let mut scratch = MjData::new(model);
    let q = arm
        .solve(&mut scratch, &target, ARM_HOME, &IkOptions::default())
        .unwrap();
    // In 1.5 s of servoing along a smooth joint path the palm reaches the target.
    let start = arm.posture(&data);
    let steps = 750;
    for i in 1..=steps {
        let s = i as f64 / steps as f64;
        let s = s * s * (3.0 - 2.0 * s);
        arm.command(
            &mut data,
            std::array::from_fn(|j| start[j] + (q[j] - start[j]) * s),
        );
        data.step();
    }
    for _ in 0..150 {
        data.step();
    }
    let error = (arm.palm(&data).position - target.position).norm();
    assert!(error < 0.005, "the palm stopped {error} m from the target");
    // A pose beyond the arm's reach is refused by the solver.
    let far = palm_down(Vector3::new(1.2, 0.0, 0.15));
    assert!(
        arm.solve(&mut scratch, &far, ARM_HOME, &IkOptions::default())
            .is_err()
    );
}

/// The clutter planner solves each pose once, from `ARM_HOME`: this measures that one start
/// finds nearly every pose the arm can reach over the table (poses made by forward kinematics
/// of random joint positions within the limits, approaching down or sideways), so a grasp the
/// planner calls unreachable is out of the arm's reach, not missed by the solver. Measured:
/// 397 of 400 solved from home; 2 more with up to 7 random restarts.
#[test]
fn one_start_from_home_solves_the_poses_the_arm_can_reach_over_the_table() {
    use rand::{Rng, SeedableRng};
    let (model, arm, _) = scene();
    let mut scratch = MjData::new(model.clone());
    let limits = arm.chain.arm.map(|j| model.jnt_range()[j.id]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut reachable, mut solved) = (0, 0);
    while reachable < 400 {
        let q = limits.map(|[lo, hi]| rng.random_range(lo..hi));
        arm.place(&mut scratch, q);
        scratch.forward();
        let target = arm.palm(&scratch);
        let p = target.position;
        let approach_up = target.rotation.matrix()[(2, 2)];
        if !(0.03..0.4).contains(&p.z) || p.x.abs() > 0.4 || p.y.abs() > 0.4 || approach_up > 0.2 {
            continue;
        }
        reachable += 1;
        let found = arm.solve(&mut scratch, &target, ARM_HOME, &IkOptions::default());
        solved += usize::from(found.is_ok());
    }
    assert!(
        solved >= 390,
        "{solved} of {reachable} reachable poses solved from home"
    );
}
