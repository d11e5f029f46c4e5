//! Surface normal and curvature at a point: PCA of the neighbourhood covariance.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::cloud::PointCloud;
use crate::kdtree::KdTree;

/// The local surface at a point, from the PCA of its neighbourhood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePatch {
    /// Unit normal: eigenvector of the smallest covariance eigenvalue, facing the sensor.
    pub normal: Vector3<f64>,
    /// Surface variation λ_min / (λ_0 + λ_1 + λ_2) of the weighted covariance, in [0, 1/3];
    /// 0 on a plane.
    pub curvature: f64,
    /// Neighbours used (the query point's own sample included when it is in the cloud).
    pub neighbours: usize,
}

/// Eigen-decomposition of a symmetric 3×3 matrix with eigenvalues ascending and each
/// eigenvector's largest-magnitude component made positive (so results are reproducible).
pub(crate) fn sorted_eigen(m: &Matrix3<f64>) -> ([f64; 3], [Vector3<f64>; 3]) {
    let eig = SymmetricEigen::new(*m);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let values = idx.map(|i| eig.eigenvalues[i].max(0.0));
    let vectors = idx.map(|i| {
        let v: Vector3<f64> = eig.eigenvectors.column(i).normalize();
        if v[v.iamax()] < 0.0 { -v } else { v }
    });
    (values, vectors)
}

/// Estimates the normal and curvature at `point` from the cloud points within `radius`.
///
/// The covariance is weighted by a Gaussian of bandwidth `radius / 3` about `point` (so the
/// ball holds the kernel out to 3σ): on a curved surface this keeps the far, curved-away points
/// from tilting the normal, which on a 12 mm bar with 0.5 mm noise is the main error.
///
/// Returns `None` when fewer than `min_neighbours` (at least 3) points fall in the ball or the
/// neighbourhood is degenerate (all points coincide). The normal is oriented towards the
/// nearest viewpoint (see [`PointCloud::outward_hint`]).
pub fn estimate_normal(
    cloud: &PointCloud,
    tree: &KdTree,
    point: &Vector3<f64>,
    radius: f64,
    min_neighbours: usize,
) -> Option<SurfacePatch> {
    let neighbours = tree.within_radius(point, radius);
    patch_from_neighbours(cloud, &neighbours, point, radius, min_neighbours)
}

/// PCA over the given neighbour indices; see [`estimate_normal`].
pub(crate) fn patch_from_neighbours(
    cloud: &PointCloud,
    neighbours: &[usize],
    point: &Vector3<f64>,
    radius: f64,
    min_neighbours: usize,
) -> Option<SurfacePatch> {
    if neighbours.len() < min_neighbours.max(3) {
        return None;
    }
    // Gaussian weights of bandwidth radius/3 about the query point, truncated at the radius:
    // far points, where the surface has curved away from the tangent plane, count less.
    let h2 = (radius / 3.0).powi(2);
    let weights: Vec<f64> = neighbours
        .iter()
        .map(|&i| (-(cloud.points[i] - point).norm_squared() / (2.0 * h2)).exp())
        .collect();
    let wsum: f64 = weights.iter().sum();
    let mean = neighbours
        .iter()
        .zip(&weights)
        .map(|(&i, w)| cloud.points[i] * *w)
        .sum::<Vector3<f64>>()
        / wsum;
    let mut cov = Matrix3::zeros();
    for (&i, w) in neighbours.iter().zip(&weights) {
        let d = cloud.points[i] - mean;
        cov += *w * d * d.transpose();
    }
    cov /= wsum;
    let (values, vectors) = sorted_eigen(&cov);
    let total: f64 = values.iter().sum();
    if total <= f64::EPSILON * f64::EPSILON {
        return None;
    }
    let mut normal = vectors[0];
    if normal.dot(&cloud.outward_hint(point)) < 0.0 {
        normal = -normal;
    }
    Some(SurfacePatch {
        normal,
        curvature: values[0] / total,
        neighbours: neighbours.len(),
    })
}

/// Normals at cloud points, computed on first use and kept.
pub(crate) struct NormalCache<'a> {
    cloud: &'a PointCloud,
    tree: &'a KdTree,
    radius: f64,
    min_neighbours: usize,
    patches: Vec<Option<Option<SurfacePatch>>>,
    scratch: Vec<usize>,
}

impl<'a> NormalCache<'a> {
    /// A cache over `cloud` with the given PCA radius and minimum neighbourhood.
    pub(crate) fn new(
        cloud: &'a PointCloud,
        tree: &'a KdTree,
        radius: f64,
        min_neighbours: usize,
    ) -> Self {
        Self {
            cloud,
            tree,
            radius,
            min_neighbours,
            patches: vec![None; cloud.len()],
            scratch: Vec::new(),
        }
    }

    /// Cloud point `i`.
    pub(crate) fn point(&self, i: usize) -> Vector3<f64> {
        self.cloud.points[i]
    }

    /// The minimum neighbourhood size.
    pub(crate) fn min_neighbours(&self) -> usize {
        self.min_neighbours
    }

    /// The patch at cloud point `i` (`None` if its neighbourhood is too small).
    pub(crate) fn get(&mut self, i: usize) -> Option<SurfacePatch> {
        if let Some(p) = self.patches[i] {
            return p;
        }
        let (point, radius, min) = (self.cloud.points[i], self.radius, self.min_neighbours);
        self.tree
            .within_radius_into(&point, radius, &mut self.scratch);
        let patch = patch_from_neighbours(self.cloud, &self.scratch, &point, radius, min);
        self.patches[i] = Some(patch);
        patch
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::noisy_cylinder;

    #[test]
    fn cylinder_normals_within_5_degrees() {
        for seed in [7, 8, 9] {
            cylinder_normals_for_seed(seed);
        }
    }

    fn cylinder_normals_for_seed(seed: u64) {
        // Radius 12 mm, length 130 mm, σ = 0.5 mm, 3000 points, seen from all around.
        let (cloud, truth) = noisy_cylinder(0.012, 0.13, 3000, 0.0005, seed);
        let tree = KdTree::new(&cloud.points);
        let radius = crate::config::GenConfig::default().normal_radius;
        let mut good = 0;
        let mut worst: f64 = 0.0;
        for (p, n_true) in cloud.points.iter().zip(&truth) {
            let patch = estimate_normal(&cloud, &tree, p, radius, 6).expect("dense enough");
            let angle = patch
                .normal
                .dot(n_true)
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees();
            worst = worst.max(angle);
            if angle <= 5.0 {
                good += 1;
            }
        }
        println!("worst {worst:.1}°");
        let frac = good as f64 / cloud.len() as f64;
        println!(
            "seed {seed}: cylinder normals within 5°: {:.1} %",
            100.0 * frac
        );
        assert!(frac >= 0.95, "only {:.1} % within 5°", 100.0 * frac);
    }

    #[test]
    fn plane_has_zero_curvature_and_faces_the_sensor() {
        let pts: Vec<_> = (0..100)
            .map(|i| Vector3::new((i % 10) as f64 * 0.001, (i / 10) as f64 * 0.001, 0.0))
            .collect();
        let cloud = PointCloud::new(pts, vec![Vector3::new(0.0, 0.0, -1.0)]).unwrap();
        let tree = KdTree::new(&cloud.points);
        let patch =
            estimate_normal(&cloud, &tree, &Vector3::new(0.005, 0.005, 0.0), 0.003, 6).unwrap();
        assert!((patch.normal - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
        assert!(patch.curvature < 1e-12);
    }

    #[test]
    fn too_few_neighbours_gives_none() {
        let cloud = PointCloud::new(vec![Vector3::zeros(), Vector3::x()], vec![]).unwrap();
        let tree = KdTree::new(&cloud.points);
        assert!(estimate_normal(&cloud, &tree, &Vector3::zeros(), 0.5, 3).is_none());
    }
}
