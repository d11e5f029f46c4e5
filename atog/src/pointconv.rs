//! PointConv (Wu, Qi & Fuxin, CVPR 2019), the encoder of the seed's grasp-stability branch
//! (§3.3, §4.3.1), in its memory-efficient form: a set-abstraction layer samples centroids
//! by farthest-point sampling, groups each centroid's `k` nearest points, and convolves them
//! with weights that an MLP computes from the points' coordinates relative to the centroid,
//! after scaling each point's features by its inverse density (a kernel density estimate
//! mapped through a small MLP), so that sparse and dense parts of a partial cloud count alike.
//!
//! The geometry (sampling, grouping, relative coordinates, densities) depends only on the
//! input coordinates, so it is computed once per cloud on the host ([`GroupingPlan`]); only
//! features flow through tensors.

use burn::module::Module;
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::{Device, Int, Tensor, TensorData};
use garla_grasps::KdTree;
use garla_nets::{Dense, ReluMlp, matrix};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::AtogError;

/// One set-abstraction layer's shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerShape {
    /// Centroids (output points); `None`: one centroid at the origin grouping every point
    /// (the last layer, "group all").
    pub centroids: Option<usize>,
    /// Neighbours per centroid (ignored by a group-all layer).
    pub neighbours: usize,
    /// Kernel density bandwidth σ, in the cloud's units.
    pub bandwidth: f32,
    /// Widths of the per-point MLP on `[relative xyz, features]`.
    pub mlp: Vec<usize>,
    /// Output channels.
    pub out: usize,
}

/// Hidden width of the weight MLP (relative xyz → convolution weights) and its output width.
pub const WEIGHT_NET: [usize; 2] = [8, 16];
/// Hidden width of the density MLP (normalised inverse density → feature scale).
pub const DENSITY_NET: usize = 8;

/// Kernel density estimate at every point: `d_i = mean_j exp(−|x_i − x_j|² / 2σ²) / (2.5 σ)`
/// (the PointConv reference implementation's Gaussian kernel and normaliser).
pub fn kde_density(xyz: &[[f32; 3]], bandwidth: f32) -> Vec<f32> {
    let two_s2 = 2.0 * bandwidth * bandwidth;
    xyz.iter()
        .map(|a| {
            let sum: f32 = xyz
                .iter()
                .map(|b| (-squared_distance(*a, *b) / two_s2).exp())
                .sum();
            sum / xyz.len() as f32 / (2.5 * bandwidth)
        })
        .collect()
}

fn squared_distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// `count` indices of `xyz` by farthest-point sampling from index 0: each next point is the
/// one farthest from all taken so far (ties to the lower index).
pub fn farthest_point_sample(xyz: &[[f32; 3]], count: usize) -> Vec<usize> {
    let count = count.min(xyz.len());
    let mut taken = Vec::with_capacity(count);
    if count == 0 {
        return taken;
    }
    let mut nearest = vec![f32::INFINITY; xyz.len()];
    let mut next = 0;
    for _ in 0..count {
        taken.push(next);
        let c = xyz[next];
        let mut best = (f32::NEG_INFINITY, 0);
        for (i, p) in xyz.iter().enumerate() {
            nearest[i] = nearest[i].min(squared_distance(*p, c));
            if nearest[i] > best.0 {
                best = (nearest[i], i);
            }
        }
        next = best.1;
    }
    taken
}

/// The kd-tree of a layer's input points.
fn tree_of(points: &[[f32; 3]]) -> KdTree<f32> {
    KdTree::new(&points.iter().map(|&p| p.into()).collect::<Vec<_>>())
}

/// The `k` points of `tree` nearest `centre`, nearest first (ties to the lower index).
fn neighbours(tree: &KdTree<f32>, centre: [f32; 3], k: usize) -> Vec<usize> {
    // CRUCIAL: exactly `k` long, no spare room: the stability dataset holds 27,000 plans at
    // once, and groups that kept a cloud's room (4 KiB per group of 16 at 256 points) took
    // 17 GB.
    let mut group = Vec::with_capacity(k.min(tree.len()));
    group.extend(tree.nearest(&centre.into(), k).into_iter().map(|(i, _)| i));
    group
}

/// One layer's geometry for one cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerPlan {
    /// The output points (centroids), in the cloud's units.
    pub centroids: Vec<[f32; 3]>,
    /// For each centroid, its group: indices into the layer's input points.
    pub groups: Vec<Vec<usize>>,
    /// For each group member, its coordinates relative to the centroid.
    pub relative: Vec<Vec<[f32; 3]>>,
    /// For each group member, its inverse density divided by the group's largest.
    pub density_scale: Vec<Vec<f32>>,
}

/// Every layer's geometry for one cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupingPlan {
    /// Points of the input cloud.
    pub input_points: usize,
    /// One per layer, first to last.
    pub layers: Vec<LayerPlan>,
}

impl GroupingPlan {
    /// The plan of `layers` for the cloud `xyz`.
    pub fn new(xyz: &[[f32; 3]], layers: &[LayerShape]) -> Result<Self, AtogError> {
        if xyz.is_empty() {
            return Err(AtogError::Invalid("PointConv input cloud is empty".into()));
        }
        if let Some(i) = xyz.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(AtogError::Invalid(format!(
                "PointConv input point {i} is not finite: {:?}",
                xyz[i]
            )));
        }
        let mut points = xyz.to_vec();
        let mut plans = Vec::with_capacity(layers.len());
        for shape in layers {
            let inverse: Vec<f32> = kde_density(&points, shape.bandwidth)
                .into_iter()
                .map(|d| 1.0 / d.max(f32::MIN_POSITIVE))
                .collect();
            let (centroids, groups): (Vec<[f32; 3]>, Vec<Vec<usize>>) = match shape.centroids {
                None => (vec![[0.0; 3]], vec![(0..points.len()).collect()]),
                Some(s) => {
                    let tree = tree_of(&points);
                    farthest_point_sample(&points, s)
                        .into_iter()
                        .map(|c| (points[c], neighbours(&tree, points[c], shape.neighbours)))
                        .unzip()
                }
            };
            let relative = centroids
                .iter()
                .zip(&groups)
                .map(|(c, g)| {
                    g.iter()
                        .map(|&i| {
                            let p = points[i];
                            [p[0] - c[0], p[1] - c[1], p[2] - c[2]]
                        })
                        .collect()
                })
                .collect();
            let density_scale = groups
                .iter()
                .map(|g| {
                    let max = g.iter().map(|&i| inverse[i]).fold(0.0, f32::max);
                    g.iter().map(|&i| inverse[i] / max).collect()
                })
                .collect();
            plans.push(LayerPlan {
                centroids: centroids.clone(),
                groups,
                relative,
                density_scale,
            });
            points = centroids;
        }
        Ok(GroupingPlan {
            input_points: xyz.len(),
            layers: plans,
        })
    }
}

/// One PointConv set-abstraction layer.
#[derive(Module, Debug)]
pub struct PointConvLayer {
    mlp: ReluMlp,
    weight_net: ReluMlp,
    density_hidden: Dense,
    density_out: Dense,
    out: Dense,
    channels: usize,
    weights: usize,
}

impl PointConvLayer {
    /// A fresh layer reading `input` feature channels per point (0 for bare coordinates).
    pub fn new(input: usize, shape: &LayerShape, rng: &mut ChaCha8Rng, device: &Device) -> Self {
        let channels = *shape.mlp.last().unwrap_or(&(3 + input));
        PointConvLayer {
            mlp: ReluMlp::new(3 + input, &shape.mlp, rng, device),
            weight_net: ReluMlp::new(3, &WEIGHT_NET, rng, device),
            density_hidden: Dense::new(1, DENSITY_NET, rng, device),
            density_out: Dense::new(DENSITY_NET, 1, rng, device),
            out: Dense::new(channels * WEIGHT_NET[1], shape.out, rng, device),
            channels,
            weights: WEIGHT_NET[1],
        }
    }

    /// Features of every centroid of `plans` (one per cloud of the batch), as rows
    /// `[clouds · centroids, out]`, from `features` of the layer's input points as rows
    /// `[clouds · points, input]` (`None` for bare coordinates). Every cloud's plan has the
    /// same centroid and group counts.
    pub fn forward(
        &self,
        features: Option<Tensor<2>>,
        plans: &[&LayerPlan],
        device: &Device,
    ) -> Tensor<2> {
        let centroids = plans[0].centroids.len();
        let group = plans[0].groups[0].len();
        let rows = plans.len() * centroids * group;
        let relative: Vec<f32> = plans
            .iter()
            .flat_map(|p| p.relative.iter().flatten().flatten().copied())
            .collect();
        let relative = matrix(relative, rows, 3, device);
        let density: Vec<f32> = plans
            .iter()
            .flat_map(|p| p.density_scale.iter().flatten().copied())
            .collect();
        let density = matrix(density, rows, 1, device);
        let input = match features {
            None => relative.clone(),
            Some(f) => {
                // Rows of the input points of cloud b start at b · points.
                let points: usize = f.dims()[0] / plans.len();
                let index: Vec<i64> = plans
                    .iter()
                    .enumerate()
                    .flat_map(|(b, p)| {
                        p.groups
                            .iter()
                            .flatten()
                            .map(move |&i| (b * points + i) as i64)
                    })
                    .collect();
                let index = Tensor::<1, Int>::from_data(TensorData::new(index, [rows]), device);
                Tensor::cat(vec![relative.clone(), f.select(0, index)], 1)
            }
        };
        let scale = sigmoid(
            self.density_out
                .forward(relu(self.density_hidden.forward(density))),
        );
        let x = self.mlp.forward(input) * scale;
        let w = self.weight_net.forward(relative);
        let x = x.reshape([plans.len() * centroids, group, self.channels]);
        let w = w.reshape([plans.len() * centroids, group, self.weights]);
        // CRUCIAL: the convolution sums over the group: [C, K] · [K, W] per centroid.
        let conv = x.swap_dims(1, 2).matmul(w);
        let conv = conv.reshape([plans.len() * centroids, self.channels * self.weights]);
        relu(self.out.forward(conv))
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;

    impl PointConvLayer {
        /// A layer from its parts: `mlp` ends in `channels`, `weight_net` in `weights`;
        /// `density` is (1 → h, h → 1); `out` reads `channels · weights`.
        fn from_parts(
            mlp: ReluMlp,
            weight_net: ReluMlp,
            density: (Dense, Dense),
            out: Dense,
            channels: usize,
            weights: usize,
        ) -> Self {
            PointConvLayer {
                mlp,
                weight_net,
                density_hidden: density.0,
                density_out: density.1,
                out,
                channels,
                weights,
            }
        }
    }

    fn cpu() -> Device {
        Device::flex()
    }

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn the_density_of_two_points_by_hand() {
        // Two points 0.2 apart, σ = 0.1: each sees itself (e^0 = 1) and the other
        // (e^(−0.04 / 0.02) = e^−2); mean (1 + e^−2) / 2, over 2.5 σ = 0.25.
        let d = kde_density(&[[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]], 0.1);
        let want = (1.0 + (-2.0f32).exp()) / 2.0 / 0.25;
        assert!(
            (d[0] - want).abs() < 1e-5 && (d[1] - want).abs() < 1e-5,
            "{d:?} vs {want}"
        );
        // A lone point far from a pair is sparser than either of the pair.
        let d = kde_density(&[[0.0; 3], [0.01, 0.0, 0.0], [1.0, 0.0, 0.0]], 0.1);
        assert!(d[2] < d[0] && (d[0] - d[1]).abs() < 1e-6, "{d:?}");
    }

    #[test]
    fn farthest_point_sampling_and_neighbours_by_hand() {
        let xyz = [
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
        ];
        // From 0: farthest is 2 (1.0); then the point farthest from both {0, 2} is 3 (0.5).
        assert_eq!(farthest_point_sample(&xyz, 3), vec![0, 2, 3]);
        assert_eq!(neighbours(&tree_of(&xyz), [0.45, 0.0, 0.0], 2), vec![3, 1]);
    }

    /// The brute force the kd-tree replaced (as it was): every point's squared distance in
    /// `f32`, the `k` smallest, ties to the lower index.
    fn brute_force(xyz: &[[f32; 3]], centre: [f32; 3], k: usize) -> Vec<usize> {
        let mut order: Vec<(f32, usize)> = xyz
            .iter()
            .enumerate()
            .map(|(i, p)| (squared_distance(*p, centre), i))
            .collect();
        let k = k.min(order.len());
        order.select_nth_unstable_by(k.saturating_sub(1), |a, b| {
            a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
        });
        let nearest = &mut order[..k];
        nearest.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        nearest.iter().map(|&(_, i)| i).collect()
    }

    /// `cargo test -p garla-atog --lib -- --ignored neighbour_search_rate --nocapture`: the
    /// groups of one layer (its points' kd-tree built, then each centroid's neighbours) against
    /// the brute force, at the default branch's layer sizes and on the seed's 1,024 points.
    #[test]
    #[ignore = "a benchmark: prints figures"]
    fn neighbour_search_rate() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for (points, centroids, k) in [(256, 128, 16), (128, 32, 16), (1024, 512, 16)] {
            let cloud: Vec<[f32; 3]> = (0..points)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect();
            let centres = farthest_point_sample(&cloud, centroids);
            let time = |f: &dyn Fn() -> Vec<Vec<usize>>| {
                let mut runs: Vec<f64> = (0..31)
                    .map(|_| {
                        let started = std::time::Instant::now();
                        for _ in 0..20 {
                            std::hint::black_box(f());
                        }
                        started.elapsed().as_secs_f64() / 20.0
                    })
                    .collect();
                runs.sort_by(f64::total_cmp);
                runs[runs.len() / 2] * 1e6
            };
            let tree = || {
                let tree = tree_of(&cloud);
                centres
                    .iter()
                    .map(|&c| neighbours(&tree, cloud[c], k))
                    .collect()
            };
            let brute = || {
                centres
                    .iter()
                    .map(|&c| brute_force(&cloud, cloud[c], k))
                    .collect()
            };
            assert_eq!(tree(), brute());
            println!(
                "{points} points, {centroids} centroids, k {k}: kd-tree {:.1} µs, brute force \
                 {:.1} µs per layer (median of 31)",
                time(&tree),
                time(&brute)
            );
        }
    }

    #[test]
    fn groups_are_the_brute_force_neighbours_ties_included() {
        // A lattice (exact ties everywhere), a random cloud with repeated points, and sizes
        // around the kd-tree's leaves.
        let lattice: Vec<[f32; 3]> = (0..256)
            .map(|i| {
                let c = |v: usize| v as f32 * 0.125 - 0.5;
                [c(i % 8), c((i / 8) % 8), c(i / 64) * 2.0]
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut random: Vec<[f32; 3]> = (0..300)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        random.extend_from_within(0..60);
        for cloud in [&lattice[..], &random[..], &random[..9], &random[..17]] {
            let tree = tree_of(cloud);
            for (c, centre) in cloud.iter().enumerate().step_by(3) {
                for k in [1, 2, 8, 16, 40] {
                    assert_eq!(
                        neighbours(&tree, *centre, k),
                        brute_force(cloud, *centre, k),
                        "centre {c}, k {k}, {} points",
                        cloud.len()
                    );
                }
            }
        }
    }

    #[test]
    fn a_plan_keeps_no_room_beyond_its_groups() {
        // The stability dataset holds 27,000 plans at once: a group that kept the whole
        // cloud's room (256 entries for 16) made pre-training peak at 17.6 GB.
        let cloud: Vec<[f32; 3]> = (0..256)
            .map(|i| {
                let t = i as f32 / 256.0;
                [t, (t * 9.0).sin(), (t * 5.0).cos()]
            })
            .collect();
        let layers = crate::BranchConfig::default().layers;
        let plan = GroupingPlan::new(&cloud, &layers).unwrap();
        for group in plan.layers.iter().flat_map(|l| &l.groups) {
            assert_eq!(group.capacity(), group.len(), "a group keeps spare room");
        }
        assert_eq!(
            neighbours(&tree_of(&cloud), [0.5, 0.0, 1.0], 16).capacity(),
            16
        );
    }

    #[test]
    fn a_pointconv_layer_by_hand() {
        let device = cpu();
        // Two points grouped around the origin (one group-all layer), relative coordinates
        // p1 = (0.2, 0.5, 0), p2 = (0.4, −0.5, 0); equal densities, so both density inputs
        // are 1.
        let plan = LayerPlan {
            centroids: vec![[0.0; 3]],
            groups: vec![vec![0, 1]],
            relative: vec![vec![[0.2, 0.5, 0.0], [0.4, -0.5, 0.0]]],
            density_scale: vec![vec![1.0, 1.0]],
        };
        // MLP: one channel, relu(x): 0.2, 0.4.
        let mlp = ReluMlp::from_layers(vec![Dense::from_values(
            &[vec![1.0], vec![0.0], vec![0.0]],
            &[0.0],
            &device,
        )]);
        // Weight net: one weight, relu(y + 1): 1.5, 0.5.
        let weight_net = ReluMlp::from_layers(vec![Dense::from_values(
            &[vec![0.0], vec![1.0], vec![0.0]],
            &[1.0],
            &device,
        )]);
        // Density net: hidden relu(0 · s) = 0, out sigmoid(0 · 0 + 0) = 0.5 for every point.
        let density = (
            Dense::from_values(&[vec![0.0]], &[0.0], &device),
            Dense::from_values(&[vec![0.0]], &[0.0], &device),
        );
        // Out: relu(2 · conv + 0.5).
        let out = Dense::from_values(&[vec![2.0]], &[0.5], &device);
        let layer = PointConvLayer::from_parts(mlp, weight_net, density, out, 1, 1);
        // conv = 0.5 · (0.2 · 1.5 + 0.4 · 0.5) = 0.25; out = relu(2 · 0.25 + 0.5) = 1.0.
        let y = values(layer.forward(None, &[&plan], &device));
        assert_eq!(y.len(), 1);
        assert!((y[0] - 1.0).abs() < 1e-6, "{y:?}");
        // A second cloud in the batch, its points mirrored in y: its weights swap (0.5, 1.5),
        // conv = 0.5 · (0.2 · 0.5 + 0.4 · 1.5) = 0.35, out = 1.2; the first is unchanged.
        let mirrored = LayerPlan {
            relative: vec![vec![[0.2, -0.5, 0.0], [0.4, 0.5, 0.0]]],
            ..plan.clone()
        };
        let y = values(layer.forward(None, &[&plan, &mirrored], &device));
        assert!(
            (y[0] - 1.0).abs() < 1e-6 && (y[1] - 1.2).abs() < 1e-6,
            "{y:?}"
        );
    }

    #[test]
    fn features_of_a_previous_layer_are_gathered_by_group() {
        let device = cpu();
        // Input features of 3 points: 10, 20, 30. One centroid grouping points 2 and 0.
        let plan = LayerPlan {
            centroids: vec![[0.0; 3]],
            groups: vec![vec![2, 0]],
            relative: vec![vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]],
            density_scale: vec![vec![1.0, 1.0]],
        };
        // MLP reads [x, y, z, feature] and passes the feature; weight net gives 1 (bias).
        let mlp = ReluMlp::from_layers(vec![Dense::from_values(
            &[vec![0.0], vec![0.0], vec![0.0], vec![1.0]],
            &[0.0],
            &device,
        )]);
        let weight_net = ReluMlp::from_layers(vec![Dense::from_values(
            &[vec![0.0], vec![0.0], vec![0.0]],
            &[1.0],
            &device,
        )]);
        let density = (
            Dense::from_values(&[vec![0.0]], &[0.0], &device),
            Dense::from_values(&[vec![0.0]], &[0.0], &device),
        );
        let out = Dense::from_values(&[vec![1.0]], &[0.0], &device);
        let layer = PointConvLayer::from_parts(mlp, weight_net, density, out, 1, 1);
        let features =
            Tensor::<2>::from_data(TensorData::new(vec![10.0f32, 20.0, 30.0], [3, 1]), &device);
        // 0.5 · (30 + 10) = 20.
        let y = values(layer.forward(Some(features), &[&plan], &device));
        assert!((y[0] - 20.0).abs() < 1e-5, "{y:?}");
    }

    #[test]
    fn a_plan_groups_each_centroid_with_its_nearest_points() {
        // Ten points 0.125 apart on x (exact in binary, so distances tie exactly).
        let xyz: Vec<[f32; 3]> = (0..10).map(|i| [i as f32 * 0.125, 0.0, 0.0]).collect();
        let shapes = [
            LayerShape {
                centroids: Some(3),
                neighbours: 2,
                bandwidth: 0.1,
                mlp: vec![4],
                out: 4,
            },
            LayerShape {
                centroids: None,
                neighbours: 0,
                bandwidth: 0.2,
                mlp: vec![4],
                out: 4,
            },
        ];
        let plan = GroupingPlan::new(&xyz, &shapes).unwrap();
        // Farthest-point sampling from 0: 9; then 4 and 5 are both 0.5 from {0, 9}, and the
        // tie goes to the lower index, 4.
        assert_eq!(plan.layers[0].centroids, vec![xyz[0], xyz[9], xyz[4]]);
        assert_eq!(plan.layers[0].groups[0], vec![0, 1]);
        assert_eq!(plan.layers[1].groups, vec![vec![0, 1, 2]]);
        // Relative coordinates of a group-all layer are the centroids themselves.
        assert_eq!(plan.layers[1].relative[0][1], xyz[9]);
        // The densest point of a group has scale < 1; the sparsest exactly 1.
        let s = &plan.layers[0].density_scale[0];
        assert!(
            s.contains(&1.0) && s.iter().all(|v| *v > 0.0 && *v <= 1.0),
            "{s:?}"
        );
        let err = GroupingPlan::new(&[[f32::NAN, 0.0, 0.0]], &shapes).unwrap_err();
        assert!(err.to_string().contains("point 0"), "{err}");
    }
}
