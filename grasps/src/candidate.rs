//! Grasp candidates, the stable set GEN returns, and the counts of what was pruned.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One grasp candidate: the hand-frame pose in the object frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Stable id: the candidates that survive the geometric pruning are numbered 0, 1, 2, … in
    /// generation order. Later pruning ([`CandidateSet::retain`], e.g. by IK) keeps the ids,
    /// so in a set they increase but may have gaps.
    pub id: u32,
    /// The hand-frame origin (the grasp centre, site `ee`), object frame, metres.
    pub position: Vector3<f64>,
    /// Columns are the hand x (closing), y (finger spread) and z (approach) axes.
    pub rotation: Matrix3<f64>,
    /// Index into the cloud of the sampled centroid this candidate came from.
    pub centroid_index: usize,
    /// 0 = the Darboux frame, 1 = the same rotated 90° about the approach axis.
    pub variant: u8,
}

impl Candidate {
    /// The approach direction (hand z), unit, object frame.
    pub fn approach(&self) -> Vector3<f64> {
        self.rotation.column(2).into_owned()
    }

    /// The closing direction (hand x), unit, object frame.
    pub fn closing(&self) -> Vector3<f64> {
        self.rotation.column(0).into_owned()
    }

    /// The hand origin `distance` metres back along the approach (the pre-grasp is 0.10 m).
    pub fn pre_grasp_position(&self, distance: f64) -> Vector3<f64> {
        self.position - distance * self.approach()
    }

    /// The rotation as a unit quaternion with w ≥ 0, so equal rotations give equal
    /// quaternions. For a half turn (|w| < 1e-9) the first of x, y, z with magnitude above
    /// 1e-9 is made positive instead.
    pub fn quaternion(&self) -> UnitQuaternion<f64> {
        let q =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        let c = q.quaternion().coords; // [x, y, z, w]
        const TIE: f64 = 1e-9;
        let flip = if c.w.abs() > TIE {
            c.w < 0.0
        } else {
            c.iter()
                .take(3)
                .find(|v| v.abs() > TIE)
                .is_some_and(|v| *v < 0.0)
        };
        if flip {
            UnitQuaternion::new_unchecked(-q.into_inner())
        } else {
            q
        }
    }

    /// The pose as an isometry from the hand frame to the object frame.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.position), self.quaternion())
    }

    /// The TOGC input, **w-first** like MuJoCo: `[px, py, pz, qw, qx, qy, qz]`, object frame,
    /// with the quaternion canonicalised as in [`Candidate::quaternion`] (qw ≥ 0).
    pub fn togc_input(&self) -> [f32; 7] {
        let q = self.quaternion();
        let p = self.position;
        [p.x, p.y, p.z, q.w, q.i, q.j, q.k].map(|v| v as f32)
    }
}

/// How many candidates each stage produced or dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PruneStats {
    /// Centroids sampled (k).
    pub centroids: usize,
    /// Centroids skipped because their neighbourhood was too small or flat-degenerate.
    pub degenerate_centroids: usize,
    /// Candidates built (two per usable centroid).
    pub generated: usize,
    /// Pruned: a cloud point inside the palm, the wrist or an open finger.
    pub collision: usize,
    /// Pruned: too few points in the closing region.
    pub empty_closing_region: usize,
    /// Pruned by the caller's [`CandidateSet::retain`] (e.g. IK cannot reach it); 0 here.
    #[serde(default)]
    pub unreachable: usize,
    /// Kept.
    pub feasible: usize,
}

/// The feasible candidates, in id order, and the pruning counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateSet {
    /// Points in the cloud the set was generated from.
    pub cloud_points: usize,
    /// Feasible candidates, ids increasing.
    pub candidates: Vec<Candidate>,
    /// What each stage produced or dropped.
    pub stats: PruneStats,
}

impl CandidateSet {
    /// Keeps only the candidates for which `keep` is true (e.g. reachable by IK), leaving
    /// their ids unchanged; the dropped ones are counted in `stats.unreachable`. Returns how
    /// many were dropped.
    pub fn retain(&mut self, mut keep: impl FnMut(&Candidate) -> bool) -> usize {
        let before = self.candidates.len();
        self.candidates.retain(|c| keep(c));
        let dropped = before - self.candidates.len();
        self.stats.unreachable += dropped;
        self.stats.feasible = self.candidates.len();
        dropped
    }

    /// The candidate with this id, if it is in the set.
    pub fn get(&self, id: u32) -> Option<&Candidate> {
        self.candidates
            .binary_search_by_key(&id, |c| c.id)
            .ok()
            .map(|i| &self.candidates[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(rotation: Matrix3<f64>) -> Candidate {
        Candidate {
            id: 0,
            position: Vector3::new(0.1, 0.2, 0.3),
            rotation,
            centroid_index: 0,
            variant: 0,
        }
    }

    #[test]
    fn togc_input_is_w_first_and_canonical() {
        let c = cand(Matrix3::identity());
        assert_eq!(c.togc_input(), [0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0]);
        // 270° about z: nalgebra may give w < 0; the input must not.
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 1.5 * std::f64::consts::PI);
        let t = cand(*r.matrix()).togc_input();
        assert!(t[3] >= 0.0);
        let norm: f32 = t[3..].iter().map(|v| v * v).sum();
        assert!((norm - 1.0).abs() < 1e-6);
        let back = cand(*r.matrix()).quaternion().to_rotation_matrix();
        assert!((back.matrix() - r.matrix()).norm() < 1e-12);
    }

    #[test]
    fn half_turn_has_a_canonical_sign() {
        // w = 0: the first non-zero vector component is made positive.
        let r = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let q = cand(*r.matrix()).quaternion();
        assert!(q.w.abs() < 1e-9 && q.i > 0.0);
    }

    #[test]
    fn retain_keeps_ids_and_counts_the_dropped() {
        let mut set = CandidateSet {
            cloud_points: 10,
            candidates: (0..5)
                .map(|i| Candidate {
                    id: i,
                    ..cand(Matrix3::identity())
                })
                .collect(),
            stats: PruneStats {
                feasible: 5,
                ..PruneStats::default()
            },
        };
        assert_eq!(set.retain(|c| c.id % 2 == 0), 2);
        let ids: Vec<u32> = set.candidates.iter().map(|c| c.id).collect();
        assert_eq!(ids, [0, 2, 4]);
        assert_eq!((set.stats.unreachable, set.stats.feasible), (2, 3));
        assert_eq!(set.get(2).map(|c| c.id), Some(2));
        assert!(set.get(1).is_none());
    }

    #[test]
    fn pre_grasp_is_behind_along_the_approach() {
        let c = cand(Matrix3::identity());
        assert!((c.pre_grasp_position(0.1) - Vector3::new(0.1, 0.2, 0.2)).norm() < 1e-12);
    }
}
