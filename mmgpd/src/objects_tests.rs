use super::*;
use garla_envs::adaptive_hand::load_hand_scene_with;
use mujoco_rs::prelude::*;

fn kind(shape: &Shape) -> &'static str {
    match shape {
        Shape::Cylinder { .. } => "cylinder",
        Shape::Cuboid { .. } => "cuboid",
        Shape::Sphere { .. } => "sphere",
        Shape::Capsule { .. } => "capsule",
        Shape::Ellipsoid { .. } => "ellipsoid",
        Shape::Cone { .. } => "cone",
        Shape::HexPrism { .. } => "hex_prism",
        Shape::Mug { .. } => "mug",
        Shape::Dumbbell { .. } => "dumbbell",
        Shape::LBlock { .. } => "l_block",
        Shape::Mesh { .. } => "mesh",
    }
}

#[test]
fn the_families_cover_every_class_within_the_masses_and_share_no_shape() {
    let train = training_objects(30, 7);
    let held = held_out_objects(15, 7);
    for o in train.iter().chain(&held) {
        o.validate().unwrap();
        assert!((0.02..=2.0).contains(&o.mass), "{}: {} kg", o.name, o.mass);
        let (lo, hi) = o.class.extent();
        let extent = o.largest_extent();
        assert!(
            extent >= 0.8 * lo && extent <= 1.1 * hi,
            "{}: {extent} m is not {:?}",
            o.name,
            o.class
        );
    }
    let kinds = |set: &[ObjectSpec]| -> std::collections::BTreeSet<&'static str> {
        set.iter().map(|o| kind(&o.shape)).collect()
    };
    assert_eq!(kinds(&train).len(), 5);
    assert_eq!(kinds(&held).len(), 5);
    assert!(kinds(&train).is_disjoint(&kinds(&held)));
    for class in [SizeClass::Small, SizeClass::Medium, SizeClass::Large] {
        assert_eq!(train.iter().filter(|o| o.class == class).count(), 10);
    }
    assert!(
        train.iter().any(|o| o.mass > 0.5),
        "a heavy object is in the family"
    );
    assert_eq!(
        training_objects(30, 7),
        train,
        "the same seed gives the same family"
    );
}

#[test]
fn every_object_loads_with_its_mass_and_comes_to_rest_on_the_table() {
    for o in training_objects(10, 3)
        .iter()
        .chain(&held_out_objects(10, 3))
    {
        let body = o.body_xml("object", "o_", [0.0, 0.0, 0.15], [1.0, 0.0, 0.0, 0.0]);
        let model = load_hand_scene_with(&o.assets_xml("o_"), &body, &[])
            .unwrap_or_else(|e| panic!("{}: {e}", o.name));
        let id = model.name_to_id(MjtObjBase::mjOBJ_BODY, "object").unwrap();
        let mass = model.body_mass()[id];
        assert!((mass - o.mass).abs() < 1e-9, "{}: {mass} kg", o.name);
        let mut data = MjData::new(model.clone());
        // The hand out of the way.
        data.mocap_pos_mut()[0] = [0.0, 0.0, 1.0];
        for _ in 0..1500 {
            data.step();
        }
        let z = data.xpos()[id][2];
        let speed: f64 = data.qvel()[..6].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(z > 0.0 && z < 0.15, "{}: rests at {z} m", o.name);
        assert!(speed < 0.2, "{}: still moving at {speed}", o.name);
    }
}

#[test]
fn a_bad_mass_or_dimension_is_named() {
    let mut o = training_objects(1, 0).remove(0);
    o.mass = 0.0;
    let err = o.validate().unwrap_err().to_string();
    assert!(err.contains("train-000") && err.contains("mass"), "{err}");
    let mut o = training_objects(1, 0).remove(0);
    o.shape = Shape::Sphere { radius: f64::NAN };
    let err = o.validate().unwrap_err().to_string();
    assert!(err.contains("dimension"), "{err}");
}
