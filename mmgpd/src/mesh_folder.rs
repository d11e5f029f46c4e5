//! A user's own objects: a folder of OBJ or STL meshes and an `objects.toml` giving each one's
//! mass (the question a real user asks first: "will it pick up my objects?").
//!
//! ```toml
//! [[object]]
//! file = "mug.stl"     # relative to the folder
//! mass = 0.35          # kg, > 0
//! scale = 0.001        # optional: the file's units to metres (default 1)
//! friction = 0.8       # optional (default 0.8)
//! ```
//!
//! How a mesh becomes a MuJoCo body: the file is a mesh asset of the scene and the body's one
//! geom; MuJoCo computes the mesh's volume and inertia for the given mass, and collides with
//! its **convex hull** (MuJoCo's qhull). Limits: a concave object is simulated as its hull (a
//! mug's inside is solid, a ring a disc), so grasps that reach into a concavity meet the hull
//! instead; the depth views are cast against the hull as well. A file MuJoCo cannot read, or a
//! mesh without volume, is an error naming the file.

use std::path::{Path, PathBuf};

use garla_envs::adaptive_hand::load_hand_scene_with;
use mujoco_rs::prelude::*;
use serde::Deserialize;

use crate::MmgpdError;
use crate::objects::{ObjectSpec, Shape, SizeClass};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Listing {
    object: Vec<Entry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    file: PathBuf,
    mass: f64,
    #[serde(default = "one")]
    scale: f64,
    #[serde(default = "friction")]
    friction: f64,
}

fn one() -> f64 {
    1.0
}

fn friction() -> f64 {
    0.8
}

/// The objects of `dir`'s `objects.toml`, each checked by loading it into a hand scene (its
/// size class from the loaded mesh's extent).
pub fn load_mesh_folder(dir: &Path) -> Result<Vec<ObjectSpec>, MmgpdError> {
    let listing_file = dir.join("objects.toml");
    let file_error = |path: &Path, problem: String| MmgpdError::File {
        path: path.to_path_buf(),
        problem,
    };
    let text = std::fs::read_to_string(&listing_file).map_err(|e| {
        file_error(
            &listing_file,
            format!("cannot be read ({e}); a mesh folder lists its meshes and their masses there"),
        )
    })?;
    let listing: Listing = toml::from_str(&text)
        .map_err(|e| file_error(&listing_file, format!("is not a mesh listing: {e}")))?;
    if listing.object.is_empty() {
        return Err(file_error(&listing_file, "lists no [[object]]".into()));
    }
    listing
        .object
        .into_iter()
        .map(|entry| {
            let file = dir.join(&entry.file);
            let name = entry
                .file
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("mesh")
                .to_owned();
            let ext = file
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            if !matches!(ext.as_deref(), Some("obj" | "stl")) {
                return Err(file_error(
                    &file,
                    "is not an .obj or .stl file (MuJoCo reads those two)".into(),
                ));
            }
            let mut spec = ObjectSpec {
                name,
                shape: Shape::Mesh {
                    file: file.clone(),
                    scale: entry.scale,
                },
                mass: entry.mass,
                friction: entry.friction,
                class: SizeClass::Medium,
            };
            spec.validate()?;
            let extent = loaded_extent(&spec)?;
            spec.class = if extent <= SizeClass::Small.extent().1 {
                SizeClass::Small
            } else if extent <= SizeClass::Medium.extent().1 {
                SizeClass::Medium
            } else {
                SizeClass::Large
            };
            Ok(spec)
        })
        .collect()
}

/// Loads `spec` into a hand scene and returns its geom's largest extent, metres.
fn loaded_extent(spec: &ObjectSpec) -> Result<f64, MmgpdError> {
    let files = spec.asset_files("o_")?;
    let body = spec.body_xml("object", "o_", [0.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0]);
    let model = load_hand_scene_with(&spec.assets_xml("o_"), &body, &files).map_err(|e| {
        MmgpdError::object(
            &spec.name,
            format!("MuJoCo cannot load it ({e}); is the file a closed mesh with volume?"),
        )
    })?;
    let id = model
        .name_to_id(MjtObjBase::mjOBJ_BODY, "object")
        .ok_or_else(|| MmgpdError::object(&spec.name, "no body after loading"))?;
    let geom = model.body_geomadr()[id] as usize;
    let aabb = model.geom_aabb()[geom];
    let extent = 2.0 * aabb[3].max(aabb[4]).max(aabb[5]);
    if !(extent.is_finite() && extent > 1e-4) {
        return Err(MmgpdError::object(
            &spec.name,
            format!(
                "its mesh is {extent} m across: check `scale` (a file in millimetres wants 0.001)"
            ),
        ));
    }
    Ok(extent)
}

#[cfg(test)]
#[path = "mesh_folder_tests.rs"]
mod tests;
