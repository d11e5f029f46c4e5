use super::*;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The deepest a finger may sink into an object, metres.
const MAX_PENETRATION: f64 = 0.0015;

/// The seed's palm stand-off for fingertip grips (§3.3.2), metres.
const D_F: f64 = 0.0822;

struct Sim {
    model: Arc<MjModel>,
    data: HandData,
    grip: HandGrip,
    /// The deepest hand-object penetration seen, metres.
    deepest: f64,
    object: Option<usize>,
}

impl Sim {
    fn new(bodies: &str, object: Option<&str>) -> Self {
        let model = load_hand_scene(bodies).unwrap();
        let mut data = MjData::new(model.clone());
        data.forward();
        let object = object.map(|name| geom(&model, name));
        let grip = HandGrip::new(&model, DEFAULT_GRIP);
        Sim {
            model,
            data,
            grip,
            deepest: 0.0,
            object,
        }
    }

    /// Puts the hand (palm centre) at `position` with axes `rotation` (columns: closing,
    /// spread, approach) and the spread in `mode`, fingers open.
    fn place(&mut self, position: Vector3<f64>, rotation: Matrix3<f64>, mode: HandMode) {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
        self.data.mocap_pos_mut()[0] = [position.x, position.y, position.z];
        self.data.mocap_quat_mut()[0] = [q.w, q.i, q.j, q.k];
        self.spread(mode.spread());
    }

    /// Sets B's spread to `angle` (C mirrors it), fingers open.
    fn spread(&mut self, angle: f64) {
        self.data.ctrl_mut()[SPREAD_ACTUATOR] = angle;
        self.grip.open(&mut self.data);
        self.run(0.6);
    }

    fn close(&mut self) {
        self.grip.close(&mut self.data);
    }

    fn run(&mut self, seconds: f64) {
        let steps = (seconds / self.model.opt().timestep).round() as usize;
        for _ in 0..steps {
            self.grip.step(&mut self.data);
            self.track_penetration();
        }
    }

    fn track_penetration(&mut self) {
        let Some(object) = self.object else { return };
        for c in self.data.contact() {
            if c.geom1 as usize == object || c.geom2 as usize == object {
                let other = if c.geom1 as usize == object {
                    c.geom2
                } else {
                    c.geom1
                };
                if other as usize != geom(&self.model, "plane") {
                    self.deepest = self.deepest.max(-c.dist);
                }
            }
        }
    }

    fn body_height(&self, body: &str) -> f64 {
        let id = self.model.name_to_id(MjtObjBase::mjOBJ_BODY, body).unwrap();
        self.data.xpos()[id][2]
    }

    fn qpos(&self, joint: &str) -> f64 {
        let id = self
            .model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, joint)
            .unwrap();
        self.data.qpos()[self.model.jnt_qposadr()[id] as usize]
    }

    /// Whether geoms `a` and `b` touch now.
    fn touching(&self, a: &str, b: &str) -> bool {
        let (a, b) = (geom(&self.model, a) as i32, geom(&self.model, b) as i32);
        self.data
            .contact()
            .iter()
            .any(|c| (c.geom1 == a && c.geom2 == b) || (c.geom1 == b && c.geom2 == a))
    }
}

/// With `GARLA_HAND_PICTURES=DIR`, draws the scene now to `DIR/name-{side,front}.png` from
/// the scene's two cameras.
fn picture(sim: &Sim, name: &str) {
    let Ok(dir) = std::env::var("GARLA_HAND_PICTURES") else {
        return;
    };
    for camera in ["side", "front"] {
        let view = garla_render::View::camera(camera, 480, 360);
        let mut renderer = garla_render::SceneRenderer::new(sim.model.clone(), view).unwrap();
        let frame = renderer.frame(&sim.data).unwrap();
        let path = std::path::Path::new(&dir).join(format!("{name}-{camera}.png"));
        frame.save_png(&path).unwrap();
    }
}

fn geom(model: &MjModel, name: &str) -> usize {
    model
        .name_to_id(MjtObjBase::mjOBJ_GEOM, name)
        .unwrap_or_else(|| panic!("no geom {name}"))
}

/// Hand axes whose approach (z) is `approach` and closing direction (x) is `closing`.
fn axes(closing: Vector3<f64>, approach: Vector3<f64>) -> Matrix3<f64> {
    Matrix3::from_columns(&[closing, approach.cross(&closing), approach])
}

#[test]
fn the_hand_closes_in_every_mode_proximal_links_first() {
    for mode in HandMode::ALL {
        let mut sim = Sim::new("", None);
        sim.place(
            Vector3::new(0.0, 0.0, 0.2),
            axes(Vector3::x(), -Vector3::z()),
            mode,
        );
        let spread = sim.qpos("b_spread");
        assert!(
            (spread - mode.spread()).abs() < 0.02,
            "{mode:?}: spread {spread}"
        );
        assert!(
            (sim.qpos("c_spread") + spread).abs() < 0.01,
            "{mode:?}: C mirrors B"
        );
        for [proximal, medial, _] in FINGER_LINKS {
            assert!(sim.qpos(proximal) < 0.05, "{mode:?}: {proximal} open");
            assert!(sim.qpos(medial) < 0.01, "{mode:?}: {medial} on its stop");
        }
        sim.close();
        // In free air the proximal links reach their limit before the outer links bend.
        let mut bent_with_proximal = None;
        for _ in 0..2500 {
            sim.run(0.002);
            if bent_with_proximal.is_none() && sim.qpos("a_medial") > 0.05 {
                bent_with_proximal = Some(sim.qpos("a_proximal"));
            }
        }
        let at_bend = bent_with_proximal.expect("the medial link bends within 5 s");
        assert!(
            at_bend > 1.1,
            "{mode:?}: the medial bent at proximal angle {at_bend}"
        );
        for [proximal, medial, distal] in FINGER_LINKS {
            assert!(sim.qpos(proximal) > 1.15, "{mode:?}: {proximal} closed");
            assert!(
                sim.qpos(medial) > 0.8,
                "{mode:?}: {medial} {}",
                sim.qpos(medial)
            );
            assert!(
                sim.qpos(distal) > 0.5,
                "{mode:?}: {distal} {}",
                sim.qpos(distal)
            );
        }
    }
}

#[test]
fn a_power_grasp_on_a_6_cm_cylinder_wraps_all_three_proximal_links_around_it() {
    let cylinder = r#"<body name="can" pos="0 0 0.09">
      <freejoint/>
      <geom name="can" type="cylinder" size="0.03 0.09" mass="0.3" contype="2" conaffinity="1"
            condim="4" friction="1 0.02 0.001" rgba="0.8 0.4 0.2 1"/>
    </body>"#;
    let mut sim = Sim::new(cylinder, Some("can"));
    // Approach along +x at the can's middle, closing across it (y), palm 1.9 cm from the
    // surface point (-0.03, 0, 0.09): the seed's d_e.
    let palm = Vector3::new(-0.03 - 0.019, 0.0, 0.09);
    sim.place(palm, axes(Vector3::y(), Vector3::x()), HandMode::Basic);
    sim.close();
    sim.run(5.0);
    picture(&sim, "basic-power-can");
    // Every proximal link on the can, and every distal link wrapped round onto it.
    for [proximal, _, distal] in FINGER_LINKS {
        assert!(sim.touching(proximal, "can"), "{proximal} touches the can");
        assert!(sim.touching(distal, "can"), "{distal} wraps onto the can");
    }
    assert!(
        sim.deepest < MAX_PENETRATION,
        "the fingers sank {:.4} m into the can",
        sim.deepest
    );
}

/// A free 2 cm cube of 50 g on the plane.
const CUBE: &str = r#"<body name="cube" pos="0 0 0.01">
      <freejoint/>
      <geom name="cube" type="box" size="0.01 0.01 0.01" mass="0.05" contype="2" conaffinity="1"
            condim="4" friction="1 0.02 0.001" rgba="0.2 0.5 0.8 1"/>
    </body>"#;

/// A top-down grasp of [`CUBE`] at the seed's fingertip stand-off (the palm d_f above the
/// centre of its top face) with B's spread at `spread`, closed for 5 s, then the plane taken
/// away for 2 s: how far the cube fell, metres.
fn cube_fall_after_a_top_down_grasp(spread: f64, picture_name: &str) -> (f64, Sim) {
    let mut sim = Sim::new(CUBE, Some("cube"));
    sim.place(
        Vector3::new(0.0, 0.0, 0.02 + D_F),
        axes(Vector3::x(), -Vector3::z()),
        HandMode::Pincher,
    );
    sim.spread(spread);
    sim.close();
    sim.run(5.0);
    let before = sim.body_height("cube");
    remove_table(&sim.model, &mut sim.data).unwrap();
    sim.run(2.0);
    picture(&sim, picture_name);
    (before - sim.body_height("cube"), sim)
}

#[test]
fn a_pincher_grasp_at_d_f_holds_a_2_cm_cube_once_the_plane_is_gone() {
    let (fall, sim) = cube_fall_after_a_top_down_grasp(HandMode::Pincher.spread(), "pincher-cube");
    assert!(fall < 0.005, "the cube fell {fall:.3} m out of the pinch");
    for [_, _, distal] in FINGER_LINKS {
        assert!(sim.touching(distal, "cube"), "{distal} holds the cube");
    }
    assert!(
        sim.deepest < MAX_PENETRATION,
        "the fingertips sank {:.4} m into the cube",
        sim.deepest
    );
}

#[test]
fn at_the_urdfs_10_degree_spread_the_same_pinch_drops_the_cube() {
    // Why the pincher mode departs from the URDF's spread limit (the model file): B's and C's
    // tips close beside the cube and the thumb pushes it alone.
    let (fall, _) = cube_fall_after_a_top_down_grasp(0.1745, "pincher-cube-urdf-spread");
    assert!(fall > 0.1, "the cube fell only {fall:.3} m");
}
