//! The objects MMGPD is trained and tested on (issue 25 item 3). BigBIRD and YCB cannot be
//! downloaded here, so the training family is procedural: MuJoCo's primitives (cylinders,
//! boxes, spheres, capsules, ellipsoids) in the seed's three size classes, with masses up to a
//! heavy bottle's; the held-out family is shapes the training family has none of (cones and
//! hexagonal prisms as meshes, mugs, dumbbells and L-blocks as several geoms). A user's own
//! meshes come from a folder (`mesh_folder.rs`).

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::MmgpdError;

/// Mixed into the held-out family's seed, so that it draws other numbers than the training
/// family of the same seed.
const HELD_OUT_STREAM: u64 = 0x0004_e1d0;

/// The geom group of every object geom: the group the depth cameras see.
pub const OBJECT_GROUP: usize = 1;

/// The seed's object size classes (§3.5), by the object's largest dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SizeClass {
    /// Up to 6 cm.
    Small,
    /// 6 to 12 cm.
    Medium,
    /// 12 to 25 cm.
    Large,
}

impl SizeClass {
    /// The range of the largest dimension, metres.
    pub fn extent(self) -> (f64, f64) {
        match self {
            SizeClass::Small => (0.03, 0.06),
            SizeClass::Medium => (0.06, 0.12),
            SizeClass::Large => (0.12, 0.25),
        }
    }
}

/// An object's shape, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// An upright cylinder.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Half the height.
        half_height: f64,
    },
    /// A box.
    Cuboid {
        /// Half-extents along x, y, z.
        half: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A capsule along z.
    Capsule {
        /// Radius.
        radius: f64,
        /// Half the length of the cylindrical part.
        half_length: f64,
    },
    /// An ellipsoid.
    Ellipsoid {
        /// Semi-axes along x, y, z.
        radii: [f64; 3],
    },
    /// Held out: a cone standing on its base (a mesh of 24 sides).
    Cone {
        /// Radius of the base.
        radius: f64,
        /// Height.
        height: f64,
    },
    /// Held out: a hexagonal prism standing on a face (a mesh).
    HexPrism {
        /// Distance from the axis to a corner.
        radius: f64,
        /// Half the height.
        half_height: f64,
    },
    /// Held out: a cylinder with a box handle on its side.
    Mug {
        /// The cup's radius.
        radius: f64,
        /// Half the cup's height.
        half_height: f64,
    },
    /// Held out: two spheres joined by a bar.
    Dumbbell {
        /// The spheres' radius.
        radius: f64,
        /// Half the distance between the spheres' centres.
        half_length: f64,
    },
    /// Held out: two boxes in an L.
    LBlock {
        /// Half the length of each arm.
        half_length: f64,
        /// Half the arms' thickness.
        half_thickness: f64,
    },
    /// A user's mesh file (OBJ or STL), scaled; MuJoCo collides with its convex hull.
    Mesh {
        /// The file.
        file: PathBuf,
        /// Scale applied to its coordinates (files in millimetres: 0.001).
        scale: f64,
    },
}

/// One object: a shape, its mass and friction, its size class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// A name unique in its set (used in cache files and reports).
    pub name: String,
    /// The shape.
    pub shape: Shape,
    /// Mass, kg.
    pub mass: f64,
    /// Sliding friction against the fingers and the table (the object's geoms outrank the
    /// fingers', so this is the contacts' friction).
    pub friction: f64,
    /// The size class.
    pub class: SizeClass,
}

impl ObjectSpec {
    /// Checks the mass, friction and every dimension.
    pub fn validate(&self) -> Result<(), MmgpdError> {
        let bad = |problem: String| Err(MmgpdError::object(&self.name, problem));
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return bad(format!("mass {} kg must be a number > 0", self.mass));
        }
        if !(self.friction.is_finite() && self.friction > 0.0) {
            return bad(format!("friction {} must be a number > 0", self.friction));
        }
        let dims = self.dimensions();
        if let Some(d) = dims.iter().find(|d| !(d.is_finite() && **d > 0.0)) {
            return bad(format!(
                "dimension {d} m must be a number > 0 ({:?})",
                self.shape
            ));
        }
        Ok(())
    }

    fn dimensions(&self) -> Vec<f64> {
        match &self.shape {
            Shape::Cylinder {
                radius,
                half_height,
            }
            | Shape::HexPrism {
                radius,
                half_height,
            } => {
                vec![*radius, *half_height]
            }
            Shape::Mug {
                radius,
                half_height,
            } => vec![*radius, *half_height],
            Shape::Cuboid { half } => half.to_vec(),
            Shape::Sphere { radius } => vec![*radius],
            Shape::Capsule {
                radius,
                half_length,
            }
            | Shape::Dumbbell {
                radius,
                half_length,
            } => vec![*radius, *half_length],
            Shape::Ellipsoid { radii } => radii.to_vec(),
            Shape::Cone { radius, height } => vec![*radius, *height],
            Shape::LBlock {
                half_length,
                half_thickness,
            } => vec![*half_length, *half_thickness],
            Shape::Mesh { scale, .. } => vec![*scale],
        }
    }

    /// The MJCF `<asset>` entries this object needs (meshes), `asset_name`-prefixed.
    pub fn assets_xml(&self, prefix: &str) -> String {
        match &self.shape {
            Shape::Cone { radius, height } => mesh_xml(prefix, &cone_vertices(*radius, *height)),
            Shape::HexPrism {
                radius,
                half_height,
            } => mesh_xml(prefix, &prism_vertices(6, *radius, *half_height)),
            Shape::Mesh { file, scale } => format!(
                r#"<mesh name="{prefix}mesh" file="{}" scale="{scale} {scale} {scale}"/>"#,
                mesh_file_name(prefix, file)
            ),
            _ => String::new(),
        }
    }

    /// The object as an MJCF `<body>` named `body` with a free joint, its geoms in
    /// [`OBJECT_GROUP`], at `pos` with orientation `quat` (w, x, y, z); `prefix` as in
    /// [`ObjectSpec::assets_xml`].
    pub fn body_xml(&self, body: &str, prefix: &str, pos: [f64; 3], quat: [f64; 4]) -> String {
        // Collision bits: 2 with the hand (contype 1, conaffinity 2) and the plane, 4 with the
        // other objects of a pile (the hand never touches itself: 1 & 2 = 0).
        // Priority 3, above the fingers' 2: the object's own friction decides each contact
        // (MuJoCo takes the higher-priority geom's), with the fingers' stiff contact parameters
        // (mixed with MuJoCo's defaults the fingertips sank mm deep and the grip crept away).
        let class = format!(
            r#"contype="6" conaffinity="5" condim="4" group="{OBJECT_GROUP}" priority="3" friction="{} 0.02 0.001" solref="0.005 1" solimp="0.95 0.99 0.001" rgba="0.8 0.45 0.2 1""#,
            self.friction
        );
        // Each geom's share of the mass: MuJoCo then computes the inertia from the shapes.
        let mut geoms = String::new();
        let mass = self.mass;
        let mut geom = |kind: &str, share: f64, rest: String| {
            let _ = write!(
                geoms,
                r#"<geom type="{kind}" mass="{}" {rest} {class}/>"#,
                share * mass
            );
        };
        match &self.shape {
            Shape::Cylinder {
                radius,
                half_height,
            } => geom("cylinder", 1.0, format!(r#"size="{radius} {half_height}""#)),
            Shape::Cuboid { half: [x, y, z] } => geom("box", 1.0, format!(r#"size="{x} {y} {z}""#)),
            Shape::Sphere { radius } => geom("sphere", 1.0, format!(r#"size="{radius}""#)),
            Shape::Capsule {
                radius,
                half_length,
            } => geom("capsule", 1.0, format!(r#"size="{radius} {half_length}""#)),
            Shape::Ellipsoid { radii: [a, b, c] } => {
                geom("ellipsoid", 1.0, format!(r#"size="{a} {b} {c}""#))
            }
            Shape::Cone { .. } | Shape::HexPrism { .. } | Shape::Mesh { .. } => {
                geom("mesh", 1.0, format!(r#"mesh="{prefix}mesh""#))
            }
            Shape::Mug {
                radius,
                half_height,
            } => {
                geom("cylinder", 0.9, format!(r#"size="{radius} {half_height}""#));
                let (w, t) = (0.6 * half_height, 0.25 * radius);
                geom(
                    "box",
                    0.1,
                    format!(r#"size="{t} 0.006 {w}" pos="{} 0 0""#, radius + t),
                );
            }
            Shape::Dumbbell {
                radius,
                half_length,
            } => {
                for side in [-1.0, 1.0] {
                    geom(
                        "sphere",
                        0.45,
                        format!(r#"size="{radius}" pos="{} 0 0""#, side * half_length),
                    );
                }
                geom(
                    "capsule",
                    0.1,
                    format!(
                        r#"size="{}" fromto="{} 0 0 {} 0 0""#,
                        0.4 * radius,
                        -half_length,
                        half_length
                    ),
                );
            }
            Shape::LBlock {
                half_length,
                half_thickness,
            } => {
                let (l, t) = (half_length, half_thickness);
                geom("box", 0.5, format!(r#"size="{l} {t} {t}""#));
                geom(
                    "box",
                    0.5,
                    format!(r#"size="{t} {} {t}" pos="{} {} 0""#, l - t, l - t, l),
                );
            }
        }
        let [x, y, z] = pos;
        let [qw, qx, qy, qz] = quat;
        format!(
            r#"<body name="{body}" pos="{x} {y} {z}" quat="{qw} {qx} {qy} {qz}"><freejoint/>{geoms}</body>"#
        )
    }

    /// The object's largest dimension, metres (meshes: the scale only, unknown before load).
    pub fn largest_extent(&self) -> f64 {
        match &self.shape {
            Shape::Cylinder {
                radius,
                half_height,
            }
            | Shape::HexPrism {
                radius,
                half_height,
            } => (2.0 * radius).max(2.0 * half_height),
            Shape::Mug {
                radius,
                half_height,
            } => (2.5 * radius).max(2.0 * half_height),
            Shape::Cuboid { half } => 2.0 * half.iter().fold(0.0f64, |a, b| a.max(*b)),
            Shape::Sphere { radius } => 2.0 * radius,
            Shape::Capsule {
                radius,
                half_length,
            } => 2.0 * (radius + half_length),
            Shape::Dumbbell {
                radius,
                half_length,
            } => 2.0 * (radius + half_length),
            Shape::Ellipsoid { radii } => 2.0 * radii.iter().fold(0.0f64, |a, b| a.max(*b)),
            Shape::Cone { radius, height } => (2.0 * radius).max(*height),
            Shape::LBlock { half_length, .. } => 2.0 * half_length,
            Shape::Mesh { scale, .. } => *scale,
        }
    }
}

/// The name a mesh file has in the scene's virtual file system, under `prefix`.
pub fn mesh_file_name(prefix: &str, file: &std::path::Path) -> String {
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("obj")
        .to_ascii_lowercase();
    format!("{prefix}mesh.{ext}")
}

impl ObjectSpec {
    /// The files the object's assets name (a mesh object's file, read now), for the scene's
    /// virtual file system; none for the other shapes.
    pub fn asset_files(&self, prefix: &str) -> Result<Vec<(String, Vec<u8>)>, MmgpdError> {
        match &self.shape {
            Shape::Mesh { file, .. } => {
                let bytes = std::fs::read(file).map_err(|e| MmgpdError::File {
                    path: file.clone(),
                    problem: format!("cannot be read ({e}): object `{}`", self.name),
                })?;
                Ok(vec![(mesh_file_name(prefix, file), bytes)])
            }
            _ => Ok(Vec::new()),
        }
    }
}

fn mesh_xml(prefix: &str, vertices: &[[f64; 3]]) -> String {
    let list: Vec<String> = vertices
        .iter()
        .map(|[x, y, z]| format!("{x:.6} {y:.6} {z:.6}"))
        .collect();
    format!(r#"<mesh name="{prefix}mesh" vertex="{}"/>"#, list.join(" "))
}

/// A cone's vertices, its base on z = −height/2 (MuJoCo makes the hull).
fn cone_vertices(radius: f64, height: f64) -> Vec<[f64; 3]> {
    let mut v: Vec<[f64; 3]> = (0..24)
        .map(|k| {
            let a = 2.0 * PI * f64::from(k) / 24.0;
            [radius * a.cos(), radius * a.sin(), -height / 2.0]
        })
        .collect();
    v.push([0.0, 0.0, height / 2.0]);
    v
}

/// A prism of `sides` sides, corners `radius` from its axis, `half_height` high each way.
fn prism_vertices(sides: u32, radius: f64, half_height: f64) -> Vec<[f64; 3]> {
    (0..sides)
        .flat_map(|k| {
            let a = 2.0 * PI * f64::from(k) / f64::from(sides);
            [-half_height, half_height].map(|z| [radius * a.cos(), radius * a.sin(), z])
        })
        .collect()
}

/// The training family: `count` objects drawn with `seed`, the five primitives in turn and
/// the size classes in turn (small, medium, large), densities 150–900 kg/m³ with masses
/// clamped to 20 g–2 kg (a full 2-litre bottle: the hand's pincher drops a 2 kg can that
/// its power grasp holds, `attempt.rs`' tests), friction 0.5–1.0.
pub fn training_objects(count: usize, seed: u64) -> Vec<ObjectSpec> {
    family(
        count,
        ChaCha8Rng::seed_from_u64(seed),
        "train",
        |i, extent, rng| {
            // Graspable across: nothing wider than the open hand's reach (about 9 cm) in both
            // directions across the closing plane.
            let across = |rng: &mut ChaCha8Rng| rng.random_range(0.3..0.5) * extent.min(0.16);
            match (i / 3) % 5 {
                0 => Shape::Cylinder {
                    radius: across(rng).min(0.045),
                    half_height: extent / 2.0,
                },
                1 => Shape::Cuboid {
                    half: [
                        extent / 2.0,
                        across(rng).min(0.045),
                        rng.random_range(0.25..0.5) * extent,
                    ],
                },
                2 => Shape::Sphere {
                    radius: (extent / 2.0).min(0.06),
                },
                3 => {
                    let radius = across(rng).min(0.04);
                    Shape::Capsule {
                        radius,
                        half_length: (extent / 2.0 - radius).max(0.005),
                    }
                }
                _ => Shape::Ellipsoid {
                    radii: [
                        extent / 2.0,
                        across(rng).min(0.045),
                        rng.random_range(0.3..0.5) * extent,
                    ],
                },
            }
        },
    )
}

/// The held-out family: `count` objects of shapes the training family lacks (cones,
/// hexagonal prisms, mugs, dumbbells, L-blocks in turn), drawn with `seed` as
/// [`training_objects`].
pub fn held_out_objects(count: usize, seed: u64) -> Vec<ObjectSpec> {
    let rng = ChaCha8Rng::seed_from_u64(seed ^ HELD_OUT_STREAM);
    family(count, rng, "held-out", |i, extent, rng| {
        let across = rng.random_range(0.3..0.5) * extent.min(0.16);
        match (i / 3) % 5 {
            0 => Shape::Cone {
                radius: across.min(0.05),
                height: extent,
            },
            1 => Shape::HexPrism {
                radius: across.min(0.045),
                half_height: extent / 2.0,
            },
            2 => Shape::Mug {
                radius: (across * 0.9).min(0.04),
                half_height: extent / 2.0,
            },
            3 => Shape::Dumbbell {
                radius: (0.25 * extent).min(0.04),
                half_length: 0.3 * extent,
            },
            _ => Shape::LBlock {
                half_length: extent / 2.0,
                half_thickness: (0.15 * extent).clamp(0.006, 0.02),
            },
        }
    })
}

/// `count` objects named `{prefix}-NNN`: object i's class is small, medium, large in turn, its
/// largest extent drawn in the class's range, its shape `shape(i, extent, rng)`, then its
/// density (150–900 kg/m³, the mass clamped to 20 g–2 kg) and friction (0.5–1.0), in that
/// order from `rng`.
fn family(
    count: usize,
    mut rng: ChaCha8Rng,
    prefix: &str,
    shape: impl Fn(usize, f64, &mut ChaCha8Rng) -> Shape,
) -> Vec<ObjectSpec> {
    (0..count)
        .map(|i| {
            let class = [SizeClass::Small, SizeClass::Medium, SizeClass::Large][i % 3];
            let (lo, hi) = class.extent();
            let extent = rng.random_range(lo..hi);
            let shape = shape(i, extent, &mut rng);
            let density = rng.random_range(150.0..900.0);
            let friction = rng.random_range(0.5..1.0);
            let mass = (density * approximate_volume(&shape)).clamp(0.02, 2.0);
            ObjectSpec {
                name: format!("{prefix}-{i:03}"),
                shape,
                mass,
                friction,
                class,
            }
        })
        .collect()
}

/// The shape's volume, m³ (compound shapes: the sum of their parts; meshes: unknown, 0).
pub fn approximate_volume(shape: &Shape) -> f64 {
    match shape {
        Shape::Cylinder {
            radius,
            half_height,
        } => PI * radius * radius * 2.0 * half_height,
        Shape::Cuboid { half: [x, y, z] } => 8.0 * x * y * z,
        Shape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
        Shape::Capsule {
            radius,
            half_length,
        } => PI * radius * radius * (2.0 * half_length + 4.0 / 3.0 * radius),
        Shape::Ellipsoid { radii: [a, b, c] } => 4.0 / 3.0 * PI * a * b * c,
        Shape::Cone { radius, height } => PI * radius * radius * height / 3.0,
        Shape::HexPrism {
            radius,
            half_height,
        } => 1.5 * 3f64.sqrt() * radius * radius * 2.0 * half_height,
        Shape::Mug {
            radius,
            half_height,
        } => PI * radius * radius * 2.0 * half_height,
        Shape::Dumbbell {
            radius,
            half_length,
        } => {
            2.0 * 4.0 / 3.0 * PI * radius.powi(3) + PI * (0.4 * radius).powi(2) * 2.0 * half_length
        }
        Shape::LBlock {
            half_length,
            half_thickness,
        } => 2.0 * 8.0 * half_length * half_thickness * half_thickness,
        Shape::Mesh { .. } => 0.0,
    }
}

#[cfg(test)]
#[path = "objects_tests.rs"]
mod tests;
