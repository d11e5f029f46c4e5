//! A static kd-tree over a cloud's points for radius and k-nearest queries: GEN's normals
//! and gripper checks (`f64`), PointConv's groups (`f32`, in `garla-atog`).
//!
//! The tree is stored implicitly: the index array is recursively partitioned around its
//! median along the axis of largest spread, so building is O(n log n) and a node is the
//! median of its sub-slice. Slices of at most [`LEAF_SIZE`] points are scanned directly.
//! Distances are computed and compared in the points' own type, so the neighbours (ties to
//! the lower index) are exactly those a brute-force scan in that type finds.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::{RealField, Vector3};

/// Sub-slices this small are scanned linearly.
const LEAF_SIZE: usize = 8;

/// A coordinate type of a [`KdTree`]: `f64` or `f32`.
pub trait Coordinate: RealField + Copy {
    /// IEEE 754's total order (`f64::total_cmp`), which ranks neighbours.
    fn total_order(&self, other: &Self) -> Ordering;
}

impl Coordinate for f64 {
    fn total_order(&self, other: &Self) -> Ordering {
        self.total_cmp(other)
    }
}

impl Coordinate for f32 {
    fn total_order(&self, other: &Self) -> Ordering {
        self.total_cmp(other)
    }
}

/// A kd-tree over a fixed set of points; queries return indices into the original slice.
#[derive(Debug, Clone)]
pub struct KdTree<T: Coordinate = f64> {
    points: Vec<Vector3<T>>,
    /// Point indices, permuted so each sub-slice's median splits it.
    order: Vec<usize>,
    /// `axis[m]` is the split axis of the node whose median sits at position `m` of `order`.
    axis: Vec<u8>,
}

impl<T: Coordinate> KdTree<T> {
    /// Builds the tree over a copy of `points`.
    pub fn new(points: &[Vector3<T>]) -> Self {
        let mut tree = Self {
            points: points.to_vec(),
            order: (0..points.len()).collect(),
            axis: vec![0; points.len()],
        };
        tree.build(0, points.len());
        tree
    }

    fn build(&mut self, lo: usize, hi: usize) {
        if hi - lo <= LEAF_SIZE {
            return;
        }
        let slice = &self.order[lo..hi];
        let (mut min, mut max) = (self.points[slice[0]], self.points[slice[0]]);
        for &i in slice {
            min = min.inf(&self.points[i]);
            max = max.sup(&self.points[i]);
        }
        let axis = (max - min).imax();
        let mid = lo + (hi - lo) / 2;
        let points = &self.points;
        self.order[lo..hi].select_nth_unstable_by(mid - lo, |&a, &b| {
            points[a][axis]
                .total_order(&points[b][axis])
                .then(a.cmp(&b))
        });
        self.axis[mid] = axis as u8;
        self.build(lo, mid);
        self.build(mid + 1, hi);
    }

    /// Number of points in the tree.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The indices of all points within `radius` (inclusive) of `query`, ascending.
    pub fn within_radius(&self, query: &Vector3<T>, radius: T) -> Vec<usize> {
        let mut out = Vec::new();
        self.within_radius_into(query, radius, &mut out);
        out
    }

    /// Like [`KdTree::within_radius`], reusing `out` (cleared first).
    pub fn within_radius_into(&self, query: &Vector3<T>, radius: T, out: &mut Vec<usize>) {
        out.clear();
        if radius >= T::zero() {
            self.radius_rec(0, self.points.len(), query, radius * radius, out);
        }
        out.sort_unstable();
    }

    fn radius_rec(&self, lo: usize, hi: usize, q: &Vector3<T>, r2: T, out: &mut Vec<usize>) {
        if hi - lo <= LEAF_SIZE {
            out.extend(
                self.order[lo..hi]
                    .iter()
                    .copied()
                    .filter(|&i| (self.points[i] - q).norm_squared() <= r2),
            );
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let i = self.order[mid];
        let axis = self.axis[mid] as usize;
        if (self.points[i] - q).norm_squared() <= r2 {
            out.push(i);
        }
        let d = q[axis] - self.points[i][axis];
        let (near, far) = if d <= T::zero() {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.radius_rec(near.0, near.1, q, r2, out);
        if d * d <= r2 {
            self.radius_rec(far.0, far.1, q, r2, out);
        }
    }

    /// The `k` points nearest `query` as `(index, squared distance)`, nearest first (ties by
    /// index). Returns fewer when the tree holds fewer than `k` points.
    pub fn nearest(&self, query: &Vector3<T>, k: usize) -> Vec<(usize, T)> {
        let mut heap = BinaryHeap::with_capacity(k + 1);
        if k > 0 {
            self.knn_rec(0, self.points.len(), query, k, &mut heap);
        }
        let mut out: Vec<(usize, T)> = heap.into_iter().map(|e| (e.index, e.dist2)).collect();
        out.sort_by(|a, b| a.1.total_order(&b.1).then(a.0.cmp(&b.0)));
        out
    }

    fn knn_rec(
        &self,
        lo: usize,
        hi: usize,
        q: &Vector3<T>,
        k: usize,
        heap: &mut BinaryHeap<Entry<T>>,
    ) {
        let mut offer = |index: usize| {
            let entry = Entry {
                dist2: (self.points[index] - q).norm_squared(),
                index,
            };
            if heap.len() < k {
                heap.push(entry);
            } else if heap.peek().is_some_and(|worst| entry < *worst) {
                heap.pop();
                heap.push(entry);
            }
        };
        if hi - lo <= LEAF_SIZE {
            self.order[lo..hi].iter().for_each(|&i| offer(i));
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let i = self.order[mid];
        offer(i);
        let axis = self.axis[mid] as usize;
        let d = q[axis] - self.points[i][axis];
        let (near, far) = if d <= T::zero() {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.knn_rec(near.0, near.1, q, k, heap);
        // CRUCIAL: `<=`, so that a point of the far side at the worst distance, which wins
        // the tie by a lower index, is still looked at.
        if heap.len() < k || heap.peek().is_some_and(|worst| d * d <= worst.dist2) {
            self.knn_rec(far.0, far.1, q, k, heap);
        }
    }
}

/// A heap entry ordered by squared distance, then index (the max is the worst candidate).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry<T> {
    dist2: T,
    index: usize,
}

impl<T: Coordinate> Eq for Entry<T> {}

impl<T: Coordinate> PartialOrd for Entry<T> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl<T: Coordinate> Ord for Entry<T> {
    fn cmp(&self, other: &Self) -> Ordering {
        self.dist2
            .total_order(&other.dist2)
            .then(self.index.cmp(&other.index))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_points(n: usize, seed: u64) -> Vec<Vector3<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                    rng.random::<f64>() * 0.1,
                )
            })
            .collect()
    }

    #[test]
    fn radius_search_matches_brute_force() {
        let pts = random_points(2000, 1);
        let tree = KdTree::new(&pts);
        let queries = random_points(100, 2);
        for q in &queries {
            for r in [0.0, 0.01, 0.05, 0.2, 2.0] {
                let brute: Vec<usize> = (0..pts.len())
                    .filter(|&i| (pts[i] - q).norm_squared() <= r * r)
                    .collect();
                assert_eq!(tree.within_radius(q, r), brute, "q={q:?} r={r}");
            }
        }
    }

    #[test]
    fn knn_matches_brute_force() {
        // Duplicated points check the tie-breaking by index.
        let mut pts = random_points(1500, 3);
        pts.extend_from_within(0..50);
        let tree = KdTree::new(&pts);
        for q in random_points(60, 4).iter().chain(pts.iter().take(5)) {
            for k in [1, 5, 17, 100] {
                let mut brute: Vec<(usize, f64)> = (0..pts.len())
                    .map(|i| (i, (pts[i] - q).norm_squared()))
                    .collect();
                brute.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                brute.truncate(k);
                assert_eq!(tree.nearest(q, k), brute, "q={q:?} k={k}");
            }
        }
    }

    #[test]
    fn small_and_empty_trees() {
        let empty = KdTree::new(&[]);
        assert!(empty.is_empty());
        assert!(empty.within_radius(&Vector3::zeros(), 1.0).is_empty());
        assert!(empty.nearest(&Vector3::zeros(), 3).is_empty());
        let pts = random_points(3, 5);
        let tree = KdTree::new(&pts);
        assert_eq!(tree.nearest(&Vector3::zeros(), 10).len(), 3);
    }
}
