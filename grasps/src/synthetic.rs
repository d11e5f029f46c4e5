//! Synthetic clouds with known geometry, for tests here and in the crates that use this one.

use std::f64::consts::TAU;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::cloud::PointCloud;

/// A standard normal sample (Box–Muller), so no distribution crate is needed.
pub fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // in (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

/// A cylinder of `radius` and `length` along the object y axis, centred at the origin, with
/// `n` points sampled uniformly over its side and isotropic Gaussian noise of `sigma` metres.
///
/// Four viewpoints sit 0.5 m from the axis around it in the x–z plane, so every point faces
/// one. Returns the cloud and the analytic outward normal at each point: the normal of the
/// true surface at the point's nearest surface point (radial through the noisy point).
pub fn noisy_cylinder(
    radius: f64,
    length: f64,
    n: usize,
    sigma: f64,
    seed: u64,
) -> (PointCloud, Vec<Vector3<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for _ in 0..n {
        let theta = rng.random::<f64>() * TAU;
        let y = (rng.random::<f64>() - 0.5) * length;
        let radial = Vector3::new(theta.cos(), 0.0, theta.sin());
        let noise =
            Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)) * sigma;
        let p = radial * radius + Vector3::new(0.0, y, 0.0) + noise;
        points.push(p);
        normals.push(Vector3::new(p.x, 0.0, p.z).normalize());
    }
    let viewpoints = (0..4)
        .map(|k| {
            let a = k as f64 * TAU / 4.0;
            Vector3::new(a.cos(), 0.0, a.sin()) * 0.5
        })
        .collect();
    (PointCloud { points, viewpoints }, normals)
}

/// A square wall of points in the plane `x = x0`, spanning `y, z ∈ [-half, half]` around
/// `(y0, z0)`, on a grid of `step` metres.
pub fn wall_x(x0: f64, y0: f64, z0: f64, half: f64, step: f64) -> Vec<Vector3<f64>> {
    let n = (2.0 * half / step).round() as i64;
    let mut out = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            out.push(Vector3::new(
                x0,
                y0 - half + i as f64 * step,
                z0 - half + j as f64 * step,
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_variance() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let xs: Vec<f64> = (0..20000).map(|_| gaussian(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "mean {mean} var {var}"
        );
    }

    #[test]
    fn cylinder_points_lie_near_the_surface() {
        let (cloud, normals) = noisy_cylinder(0.012, 0.13, 500, 0.0, 1);
        for (p, n) in cloud.points.iter().zip(&normals) {
            assert!(((p.x * p.x + p.z * p.z).sqrt() - 0.012).abs() < 1e-12);
            assert!(p.y.abs() <= 0.065 && (n.norm() - 1.0).abs() < 1e-12);
            assert!((n * 0.012 - Vector3::new(p.x, 0.0, p.z)).norm() < 1e-12);
        }
    }
}
