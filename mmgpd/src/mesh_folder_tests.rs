use super::*;
use crate::attempt::{AttemptConfig, ObjectScene, Outcome};
use crate::grasp_type::GraspType;
use nalgebra::{Matrix3, Vector3};

/// An OBJ cube of side `side` in the file's units.
fn obj_cube(side: f64) -> String {
    let h = side / 2.0;
    let mut text = String::new();
    for x in [-h, h] {
        for y in [-h, h] {
            for z in [-h, h] {
                text.push_str(&format!("v {x} {y} {z}\n"));
            }
        }
    }
    // Vertices 1..8 as (x, y, z) bits 4-2-1 of index − 1; faces outward.
    for f in [
        "1 2 4 3", "5 7 8 6", "1 5 6 2", "3 4 8 7", "1 3 7 5", "2 6 8 4",
    ] {
        text.push_str(&format!("f {f}\n"));
    }
    text
}

/// A binary STL of a tetrahedron with edge `a`.
fn stl_tetrahedron(a: f64) -> Vec<u8> {
    let v = [[0.0, 0.0, 0.0], [a, 0.0, 0.0], [0.0, a, 0.0], [0.0, 0.0, a]];
    let faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&(faces.len() as u32).to_le_bytes());
    for f in faces {
        bytes.extend_from_slice(&[0u8; 12]);
        for i in f {
            for c in v[i] {
                bytes.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        bytes.extend_from_slice(&[0u8; 2]);
    }
    bytes
}

#[test]
fn a_users_meshes_load_with_their_masses_and_the_hand_picks_up_a_small_cube() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("block.obj"), obj_cube(20.0)).unwrap();
    std::fs::write(dir.path().join("wedge.stl"), stl_tetrahedron(0.15)).unwrap();
    std::fs::write(
        dir.path().join("objects.toml"),
        "[[object]]\nfile = \"block.obj\"\nmass = 0.05\nscale = 0.001\n\n\
         [[object]]\nfile = \"wedge.stl\"\nmass = 0.4\n",
    )
    .unwrap();
    let objects = load_mesh_folder(dir.path()).unwrap();
    assert_eq!(objects.len(), 2);
    assert_eq!(
        (objects[0].name.as_str(), objects[0].class),
        ("block", SizeClass::Small)
    );
    assert_eq!(objects[1].class, SizeClass::Large);
    let config = AttemptConfig::default();
    let block = &objects[0];
    let scene = ObjectScene::settle(block, &block.asset_files("o_").unwrap(), 0, &config).unwrap();
    let top = scene.centre() + Vector3::new(0.0, 0.0, 0.01);
    let down = Matrix3::from_columns(&[Vector3::x(), -Vector3::y(), -Vector3::z()]);
    assert_eq!(
        scene.attempt(GraspType::Pincher, &top, &down, &config),
        Outcome::Held
    );
}

#[test]
fn bad_folders_name_the_file_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let err = load_mesh_folder(dir.path()).unwrap_err().to_string();
    assert!(err.contains("objects.toml"), "{err}");
    let listing = |text: &str| std::fs::write(dir.path().join("objects.toml"), text).unwrap();
    std::fs::write(dir.path().join("block.obj"), obj_cube(0.02)).unwrap();
    listing("[[object]]\nfile = \"block.obj\"\nmass = 0.0\n");
    let err = load_mesh_folder(dir.path()).unwrap_err().to_string();
    assert!(err.contains("block") && err.contains("mass"), "{err}");
    listing("[[object]]\nfile = \"missing.obj\"\nmass = 0.1\n");
    let err = load_mesh_folder(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("missing.obj") && err.contains("cannot be read"),
        "{err}"
    );
    listing("[[object]]\nfile = \"block.ply\"\nmass = 0.1\n");
    let err = load_mesh_folder(dir.path()).unwrap_err().to_string();
    assert!(err.contains(".obj or .stl"), "{err}");
    // A flat mesh: four points in a plane, two triangles.
    std::fs::write(
        dir.path().join("flat.obj"),
        "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n",
    )
    .unwrap();
    listing("[[object]]\nfile = \"flat.obj\"\nmass = 0.1\n");
    let err = load_mesh_folder(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("flat") && err.contains("MuJoCo cannot load it"),
        "{err}"
    );
}
