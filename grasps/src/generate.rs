//! GEN (ten Pas & Platt): sample centroids, build a Darboux frame at each, prune by geometry.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::candidate::{Candidate, CandidateSet, PruneStats};
use crate::cloud::{CloudError, PointCloud};
use crate::config::{ConfigError, GenConfig};
use crate::gripper::{GripperModel, PruneReason};
use crate::kdtree::KdTree;
use crate::normals::{NormalCache, sorted_eigen};

/// Why candidates could not be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GenError {
    /// The cloud is unusable.
    #[error(transparent)]
    Cloud(#[from] CloudError),
    /// The config is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Every candidate was pruned.
    #[error(
        "no feasible grasp candidate: of {} sampled centroids {} were degenerate, and of {} \
         candidates {} collided with the cloud and {} had fewer than the required points in the \
         closing region; check the cloud density, `normal_radius` and the gripper boxes",
        .stats.centroids, .stats.degenerate_centroids, .stats.generated, .stats.collision,
        .stats.empty_closing_region
    )]
    NoFeasibleCandidates {
        /// The counts per stage.
        stats: PruneStats,
    },
}

/// A candidate pose before the gripper test: a sampled cloud point and one of its frames.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateFrame {
    /// Index of the sampled point in the cloud.
    pub centroid_index: usize,
    /// 0 for the Darboux frame, 1 for the same frame turned 90° about the approach.
    pub variant: u8,
    /// Columns: the hand's closing (x), spread (y) and approach (z) axes.
    pub rotation: Matrix3<f64>,
}

/// GEN's frames for `cloud` without the gripper test, with the number of sampled centroids and
/// of degenerate ones (no frame): for each of `config.num_centroids` sampled cloud points
/// (seeded `ChaCha8Rng`), the [`darboux_frame`] as variant 0 and the same frame turned 90° about
/// the approach as variant 1. A hand other than `config.gripper` prunes these itself (the
/// three-finger hand's five types, garla-mmgpd).
pub fn candidate_frames(
    cloud: &PointCloud,
    config: &GenConfig,
    seed: u64,
) -> Result<(Vec<CandidateFrame>, PruneStats), GenError> {
    config.validate()?;
    cloud.validate()?;
    if cloud.len() < config.min_neighbours {
        return Err(CloudError::TooFewPoints {
            found: cloud.len(),
            needed: config.min_neighbours,
        }
        .into());
    }
    let tree = KdTree::new(&cloud.points);
    let mut normals = NormalCache::new(cloud, &tree, config.normal_radius, config.min_neighbours);
    let centroids = sample_centroids(cloud.len(), config.num_centroids, seed);
    let mut stats = PruneStats {
        centroids: centroids.len(),
        ..PruneStats::default()
    };
    let mut frames = Vec::with_capacity(2 * centroids.len());
    let mut scratch = Vec::new();
    for &c in &centroids {
        let Some(frame) =
            frame_with_cache(&mut normals, &tree, c, config.axis_radius, &mut scratch)
        else {
            stats.degenerate_centroids += 1;
            continue;
        };
        for (variant, rotation) in [(0u8, frame), (1u8, turn_about_approach(&frame))] {
            frames.push(CandidateFrame {
                centroid_index: c,
                variant,
                rotation,
            });
        }
    }
    stats.generated = frames.len();
    Ok((frames, stats))
}

/// Generates the candidate set for `cloud` (object frame) with `config` and `seed`.
///
/// Each of [`candidate_frames`]' frames is placed with its grasp centre `grasp_depth` inside
/// the surface and kept only if [`GripperModel::check`] passes. Same cloud, config and seed
/// give the same set.
pub fn generate_candidates(
    cloud: &PointCloud,
    config: &GenConfig,
    seed: u64,
) -> Result<CandidateSet, GenError> {
    let (frames, mut stats) = candidate_frames(cloud, config, seed)?;
    let tree = KdTree::new(&cloud.points);
    let model = GripperModel::new(&config.gripper);
    let mut candidates = Vec::new();
    let min_points = config.min_points_in_closing_region;
    for frame in frames {
        let rotation = frame.rotation;
        let position = cloud.points[frame.centroid_index] + config.grasp_depth * rotation.column(2);
        match model.check(cloud, &tree, &position, &rotation, min_points) {
            Err(PruneReason::Collision) => stats.collision += 1,
            Err(PruneReason::EmptyClosingRegion) => stats.empty_closing_region += 1,
            Ok(_) => candidates.push(Candidate {
                id: candidates.len() as u32,
                position,
                rotation,
                centroid_index: frame.centroid_index,
                variant: frame.variant,
            }),
        }
    }
    stats.feasible = candidates.len();
    if candidates.is_empty() {
        return Err(GenError::NoFeasibleCandidates { stats });
    }
    Ok(CandidateSet {
        cloud_points: cloud.len(),
        candidates,
        stats,
    })
}

/// `k` distinct cloud indices (or, for k > n, `k` indices drawn with replacement).
fn sample_centroids(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    if k <= n {
        rand::seq::index::sample(&mut rng, n, k).into_vec()
    } else {
        (0..k).map(|_| rng.random_range(0..n)).collect()
    }
}

/// The frame turned +90° about its z (approach) axis: x' = y, y' = −x, z' = z.
fn turn_about_approach(r: &Matrix3<f64>) -> Matrix3<f64> {
    let (x, y, z) = (r.column(0), r.column(1), r.column(2));
    Matrix3::from_columns(&[y.into_owned(), -x.into_owned(), z.into_owned()])
}

/// The Darboux frame at cloud point `index`, as a rotation whose columns are the hand axes.
///
/// z (approach) = −n, with n the PCA normal at the point (facing the sensor). The principal
/// curvature axis a is the eigenvector of the smallest eigenvalue of Σ nᵢnᵢᵀ over the normals
/// of the points within `config.axis_radius` (for a cylinder, its axis), made orthogonal to n.
/// x (closing) = n × a, around the circumference; y = z × x = a. `None` if a neighbourhood is
/// too small or degenerate.
pub fn darboux_frame(
    cloud: &PointCloud,
    tree: &KdTree,
    index: usize,
    config: &GenConfig,
) -> Option<Matrix3<f64>> {
    let mut normals = NormalCache::new(cloud, tree, config.normal_radius, config.min_neighbours);
    let radius = config.axis_radius;
    frame_with_cache(&mut normals, tree, index, radius, &mut Vec::new())
}

fn frame_with_cache(
    normals: &mut NormalCache<'_>,
    tree: &KdTree,
    index: usize,
    axis_radius: f64,
    scratch: &mut Vec<usize>,
) -> Option<Matrix3<f64>> {
    let n = normals.get(index)?.normal;
    let point = normals.point(index);
    tree.within_radius_into(&point, axis_radius, scratch);
    let mut m = Matrix3::zeros();
    let mut used = 0usize;
    for &j in scratch.iter() {
        if let Some(p) = normals.get(j) {
            m += p.normal * p.normal.transpose();
            used += 1;
        }
    }
    if used < normals.min_neighbours() {
        return None;
    }
    let (_, vectors) = sorted_eigen(&m);
    let a = vectors[0] - vectors[0].dot(&n) * n;
    if a.norm() < 1e-6 {
        return None;
    }
    let x: Vector3<f64> = n.cross(&a).normalize();
    let z = -n;
    let y = z.cross(&x);
    Some(Matrix3::from_columns(&[x, y, z]))
}

#[cfg(test)]
#[path = "generate_tests.rs"]
mod tests;
