//! The small networks of garla, as burn modules with explicit parameters:
//! a three-layer MLP (the TD3 actor and the TOGC) and an *ensemble* of three-layer MLPs
//! (TD3's twin critics `qf1`, `qf2` as one module, evaluated with one batched matmul).
//!
//! Weights are initialised on the host from a seeded ChaCha8 RNG with PyTorch's `nn.Linear`
//! default, `U(-1/√fan_in, 1/√fan_in)` for weights and biases, so a seed fixes the network.

use burn::module::{Module, Param};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

fn uniform<const D: usize>(
    shape: [usize; D],
    fan_in: usize,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Param<Tensor<D>> {
    let bound = 1.0 / (fan_in as f32).sqrt();
    let n: usize = shape.iter().product();
    let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
    Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), device))
}

/// Polyak averaging of one parameter: `target ← τ·online + (1 − τ)·target`.
pub(crate) fn soft_update<const D: usize>(
    target: Param<Tensor<D>>,
    online: &Param<Tensor<D>>,
    tau: f32,
) -> Param<Tensor<D>> {
    let online = online.val().inner();
    target.map(|t| t.mul_scalar(1.0 - tau) + online.mul_scalar(tau))
}

/// `input → hidden1 → ReLU → hidden2 → ReLU → output` (no output activation).
#[derive(Module, Debug)]
pub struct Mlp3 {
    w1: Param<Tensor<2>>,
    b1: Param<Tensor<2>>,
    w2: Param<Tensor<2>>,
    b2: Param<Tensor<2>>,
    w3: Param<Tensor<2>>,
    b3: Param<Tensor<2>>,
}

impl Mlp3 {
    /// A freshly initialised MLP with layer sizes `[input, hidden[0], hidden[1], output]`.
    pub fn new(
        input: usize,
        hidden: [usize; 2],
        output: usize,
        rng: &mut ChaCha8Rng,
        device: &Device,
    ) -> Self {
        let [h1, h2] = hidden;
        Self {
            w1: uniform([input, h1], input, rng, device),
            b1: uniform([1, h1], input, rng, device),
            w2: uniform([h1, h2], h1, rng, device),
            b2: uniform([1, h2], h1, rng, device),
            w3: uniform([h2, output], h2, rng, device),
            b3: uniform([1, output], h2, rng, device),
        }
    }

    /// `[batch, input] → [batch, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let x = relu(x.matmul(self.w1.val()) + self.b1.val());
        let x = relu(x.matmul(self.w2.val()) + self.b2.val());
        x.matmul(self.w3.val()) + self.b3.val()
    }

    /// Polyak update of `self` (a target network) towards `online`.
    pub fn soft_update_from(self, online: &Self, tau: f32) -> Self {
        Self {
            w1: soft_update(self.w1, &online.w1, tau),
            b1: soft_update(self.b1, &online.b1, tau),
            w2: soft_update(self.w2, &online.w2, tau),
            b2: soft_update(self.b2, &online.b2, tau),
            w3: soft_update(self.w3, &online.w3, tau),
            b3: soft_update(self.b3, &online.b3, tau),
        }
    }
}

/// `members` independent three-layer MLPs stored as stacked weights `[members, in, out]` and
/// evaluated together with batched matmuls. Member 0 is `qf1`, member 1 is `qf2`.
#[derive(Module, Debug)]
pub struct EnsembleMlp3 {
    w1: Param<Tensor<3>>,
    b1: Param<Tensor<3>>,
    w2: Param<Tensor<3>>,
    b2: Param<Tensor<3>>,
    w3: Param<Tensor<3>>,
    b3: Param<Tensor<3>>,
}

impl EnsembleMlp3 {
    /// `members` freshly initialised MLPs of layer sizes `[input, hidden[0], hidden[1], output]`.
    pub fn new(
        members: usize,
        input: usize,
        hidden: [usize; 2],
        output: usize,
        rng: &mut ChaCha8Rng,
        device: &Device,
    ) -> Self {
        let [h1, h2] = hidden;
        Self {
            w1: uniform([members, input, h1], input, rng, device),
            b1: uniform([members, 1, h1], input, rng, device),
            w2: uniform([members, h1, h2], h1, rng, device),
            b2: uniform([members, 1, h2], h1, rng, device),
            w3: uniform([members, h2, output], h2, rng, device),
            b3: uniform([members, 1, output], h2, rng, device),
        }
    }

    /// Number of members.
    pub fn members(&self) -> usize {
        self.w1.val().dims()[0]
    }

    /// Every member on the same input: `[batch, input] → [members, batch, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<3> {
        let [batch, input] = x.dims();
        let x = x
            .unsqueeze_dim::<3>(0)
            .expand([self.members(), batch, input]);
        let x = relu(x.matmul(self.w1.val()) + self.b1.val());
        let x = relu(x.matmul(self.w2.val()) + self.b2.val());
        x.matmul(self.w3.val()) + self.b3.val()
    }

    /// Member `index` alone: `[batch, input] → [batch, output]`.
    pub fn forward_member(&self, index: usize, x: Tensor<2>) -> Tensor<2> {
        let member = |p: &Param<Tensor<3>>| -> Tensor<2> {
            let t = p.val().narrow(0, index, 1);
            let [_, rows, cols] = t.dims();
            t.reshape([rows, cols])
        };
        let x = relu(x.matmul(member(&self.w1)) + member(&self.b1));
        let x = relu(x.matmul(member(&self.w2)) + member(&self.b2));
        x.matmul(member(&self.w3)) + member(&self.b3)
    }

    /// Polyak update of `self` (a target ensemble) towards `online`.
    pub fn soft_update_from(self, online: &Self, tau: f32) -> Self {
        Self {
            w1: soft_update(self.w1, &online.w1, tau),
            b1: soft_update(self.b1, &online.b1, tau),
            w2: soft_update(self.w2, &online.w2, tau),
            b2: soft_update(self.b2, &online.b2, tau),
            w3: soft_update(self.w3, &online.w3, tau),
            b3: soft_update(self.b3, &online.b3, tau),
        }
    }
}

/// Host `f32`s of a tensor, row-major.
pub(crate) fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_to_vec::<f32>()
        .expect("a float tensor converts to f32")
}

/// A `[rows, cols]` tensor from row-major host data.
pub(crate) fn matrix(values: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn filled(shape: [usize; 2], v: f32, device: &Device) -> Param<Tensor<2>> {
        Param::from_tensor(Tensor::full(shape, v, device))
    }

    #[test]
    fn polyak_update_by_hand() {
        let device = Device::flex();
        // target 1, online 3, τ = 0.25 → 0.25·3 + 0.75·1 = 1.5 in every entry.
        let target = filled([2, 3], 1.0, &device);
        let online = filled([2, 3], 3.0, &device);
        let updated = soft_update(target, &online, 0.25);
        assert_eq!(to_vec(updated.val()), vec![1.5; 6]);
    }

    #[test]
    fn polyak_update_of_whole_networks_and_ensembles() {
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let target = Mlp3::new(3, [4, 5], 2, &mut rng, &device);
        let online = Mlp3::new(3, [4, 5], 2, &mut rng, &device);
        let (t, o) = (to_vec(target.w2.val()), to_vec(online.w2.val()));
        let id = target.w2.id;
        let updated = target.soft_update_from(&online, 0.005);
        assert_eq!(updated.w2.id, id, "the target keeps its parameter ids");
        for ((u, t), o) in to_vec(updated.w2.val()).iter().zip(&t).zip(&o) {
            assert!((u - (0.005 * o + 0.995 * t)).abs() < 1e-7);
        }
        let target = EnsembleMlp3::new(2, 3, [4, 4], 1, &mut rng, &device);
        let online = EnsembleMlp3::new(2, 3, [4, 4], 1, &mut rng, &device);
        let (t, o) = (to_vec(target.b3.val()), to_vec(online.b3.val()));
        let updated = target.soft_update_from(&online, 0.5);
        for ((u, t), o) in to_vec(updated.b3.val()).iter().zip(&t).zip(&o) {
            assert!((u - 0.5 * (o + t)).abs() < 1e-7);
        }
    }

    #[test]
    fn ensemble_members_are_independent_networks() {
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let qf = EnsembleMlp3::new(2, 3, [4, 4], 1, &mut rng, &device);
        let x = matrix(vec![0.1, -0.2, 0.3, 0.5, 0.0, -1.0], 2, 3, &device);
        let both = to_vec(qf.forward(x.clone()));
        let qf1 = to_vec(qf.forward_member(0, x.clone()));
        let qf2 = to_vec(qf.forward_member(1, x));
        assert_eq!(both.len(), 4);
        for (a, b) in both[..2].iter().zip(&qf1) {
            assert!((a - b).abs() < 1e-6);
        }
        for (a, b) in both[2..].iter().zip(&qf2) {
            assert!((a - b).abs() < 1e-6);
        }
        assert_ne!(qf1, qf2);
    }
}
