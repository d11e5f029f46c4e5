//! The point cloud GEN works on: points and the sensor origins that saw them, in the object frame.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Why a point cloud cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudError {
    /// The cloud holds no point at all.
    #[error(
        "the point cloud is empty: no camera saw the graspable part (check the camera poses, \
         the field of view and that the graspable geoms are in the ray-cast group)"
    )]
    Empty,
    /// The cloud holds fewer points than one neighbourhood needs.
    #[error(
        "the point cloud has {found} points but a neighbourhood needs at least {needed}: \
         raise the camera resolution or lower `min_neighbours`"
    )]
    TooFewPoints {
        /// Points in the cloud.
        found: usize,
        /// Points one neighbourhood needs (`min_neighbours`).
        needed: usize,
    },
    /// A point has a NaN or infinite coordinate.
    #[error(
        "point {index} of the cloud is not finite ({point:?}): drop rays that hit nothing \
         before building the cloud"
    )]
    NonFinitePoint {
        /// Index of the offending point.
        index: usize,
        /// Its coordinates.
        point: [f64; 3],
    },
    /// A viewpoint has a NaN or infinite coordinate.
    #[error("viewpoint {index} is not finite ({point:?}): check the camera pose")]
    NonFiniteViewpoint {
        /// Index of the offending viewpoint.
        index: usize,
        /// Its coordinates.
        point: [f64; 3],
    },
}

/// A point cloud in the object frame.
///
/// `viewpoints` are the camera origins (same frame) that produced the points; normals are
/// oriented towards the nearest one. With no viewpoint, normals point away from the cloud's
/// centroid instead.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointCloud {
    /// The points, metres, object frame.
    pub points: Vec<Vector3<f64>>,
    /// The sensor origins, metres, object frame.
    pub viewpoints: Vec<Vector3<f64>>,
}

impl PointCloud {
    /// Builds a cloud and checks it (see [`PointCloud::validate`]).
    pub fn new(
        points: Vec<Vector3<f64>>,
        viewpoints: Vec<Vector3<f64>>,
    ) -> Result<Self, CloudError> {
        let cloud = Self { points, viewpoints };
        cloud.validate()?;
        Ok(cloud)
    }

    /// Checks that the cloud is non-empty and every point and viewpoint is finite.
    pub fn validate(&self) -> Result<(), CloudError> {
        if self.points.is_empty() {
            return Err(CloudError::Empty);
        }
        if let Some((index, point)) = first_non_finite(&self.points) {
            return Err(CloudError::NonFinitePoint { index, point });
        }
        if let Some((index, point)) = first_non_finite(&self.viewpoints) {
            return Err(CloudError::NonFiniteViewpoint { index, point });
        }
        Ok(())
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The mean of the points (zero for an empty cloud).
    pub fn centroid(&self) -> Vector3<f64> {
        if self.points.is_empty() {
            return Vector3::zeros();
        }
        self.points.iter().sum::<Vector3<f64>>() / self.points.len() as f64
    }

    /// The cloud's principal axes, largest spread first (unit, each with its largest
    /// component positive): the axes a picture of the cloud is best drawn along.
    pub fn principal_axes(&self) -> [Vector3<f64>; 3] {
        let mean = self.centroid();
        let mut cov = nalgebra::Matrix3::zeros();
        for p in &self.points {
            let d = p - mean;
            cov += d * d.transpose();
        }
        let (_, v) = crate::normals::sorted_eigen(&cov);
        [v[2], v[1], v[0]]
    }

    /// The direction a normal at `p` should face: towards the nearest viewpoint, or away from
    /// the cloud centroid when there is no viewpoint.
    pub fn outward_hint(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let nearest = self
            .viewpoints
            .iter()
            .min_by(|a, b| (*a - p).norm_squared().total_cmp(&(*b - p).norm_squared()));
        match nearest {
            Some(v) => v - p,
            None => p - self.centroid(),
        }
    }
}

/// The index and coordinates of the first point with a NaN or infinite coordinate.
fn first_non_finite(points: &[Vector3<f64>]) -> Option<(usize, [f64; 3])> {
    let index = points
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))?;
    Some((index, points[index].into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_cloud_is_refused_with_a_hint() {
        let err = PointCloud::new(vec![], vec![]).unwrap_err();
        assert_eq!(err, CloudError::Empty);
        assert!(err.to_string().contains("ray-cast group"));
    }

    #[test]
    fn nan_point_is_named() {
        let pts = vec![Vector3::zeros(), Vector3::new(f64::NAN, 0.0, 0.0)];
        let err = PointCloud::new(pts, vec![]).unwrap_err();
        assert!(
            matches!(err, CloudError::NonFinitePoint { index: 1, .. }),
            "{err}"
        );
    }

    #[test]
    fn nan_viewpoint_is_named() {
        let err = PointCloud::new(
            vec![Vector3::zeros()],
            vec![Vector3::new(0.0, f64::INFINITY, 0.0)],
        )
        .unwrap_err();
        assert!(
            matches!(err, CloudError::NonFiniteViewpoint { index: 0, .. }),
            "{err}"
        );
    }

    #[test]
    fn hint_faces_the_nearest_viewpoint() {
        let cloud = PointCloud::new(
            vec![Vector3::zeros()],
            vec![Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, -0.5, 0.0)],
        )
        .unwrap();
        let h = cloud.outward_hint(&Vector3::zeros());
        assert_eq!(h, Vector3::new(0.0, -0.5, 0.0));
    }
}
