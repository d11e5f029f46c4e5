//! The three-layer MLP of the TD3 actor, the TOGC and ATOG's tail, and its *ensemble*: TD3's
//! twin critics `qf1`, `qf2` as one module of stacked weights `[members, in, out]`, every
//! member evaluated by one batched matmul per layer.
//!
//! Both are one module, [`ThreeLayers`] ([`Mlp3`] is `ThreeLayers<2>`, [`EnsembleMlp3`]
//! `ThreeLayers<3>`): three
//! [dense layers](crate::dense) initialised like PyTorch's `nn.Linear`, drawn layer by layer,
//! weights before biases. The field names `w1`, `b1`, …, `b3` are the record's paths: the
//! checkpoints and weight broadcasts already written are read by them.

use burn::module::{Module, Param, ParamId};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use rand_chacha::ChaCha8Rng;

use crate::dense::{affine, to_vec, uniform};

/// `input → hidden1 → ReLU → hidden2 → ReLU → output` (no output activation): one network
/// with `D = 2` ([`Mlp3`]), several stacked with `D = 3` ([`EnsembleMlp3`]).
#[derive(Module, Debug)]
pub struct ThreeLayers<const D: usize> {
    w1: Param<Tensor<D>>,
    b1: Param<Tensor<D>>,
    w2: Param<Tensor<D>>,
    b2: Param<Tensor<D>>,
    w3: Param<Tensor<D>>,
    b3: Param<Tensor<D>>,
}

/// One parameter tensor copied to the host with its name and shape ([`ThreeLayers::named_tensors`]).
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    /// `{network}.{field}`, e.g. `qf.w1`.
    pub name: String,
    /// Its dimensions.
    pub shape: Vec<usize>,
    /// Its values, row-major.
    pub values: Vec<f32>,
}

/// One three-layer MLP.
pub type Mlp3 = ThreeLayers<2>;

/// `members` independent three-layer MLPs stored as stacked weights `[members, in, out]` and
/// evaluated together with batched matmuls. Member 0 is `qf1`, member 1 is `qf2`.
pub type EnsembleMlp3 = ThreeLayers<3>;

impl<const D: usize> ThreeLayers<D> {
    /// Fresh layers `[input, hidden[0], hidden[1], output]`, `members` deep when `D = 3`.
    fn stacked(
        members: usize,
        input: usize,
        hidden: [usize; 2],
        output: usize,
        rng: &mut ChaCha8Rng,
        device: &Device,
    ) -> Self {
        let [h1, h2] = hidden;
        // `[rows, cols]`, behind `members` for an ensemble.
        let shape = |rows, cols| {
            let mut shape = [members; D];
            shape[D - 2] = rows;
            shape[D - 1] = cols;
            shape
        };
        Self {
            w1: uniform(shape(input, h1), input, rng, device),
            b1: uniform(shape(1, h1), input, rng, device),
            w2: uniform(shape(h1, h2), h1, rng, device),
            b2: uniform(shape(1, h2), h1, rng, device),
            w3: uniform(shape(h2, output), h2, rng, device),
            b3: uniform(shape(1, output), h2, rng, device),
        }
    }

    /// The three layers on `x` (`[batch, input]`, or `[members, batch, input]`).
    fn layers(&self, x: Tensor<D>) -> Tensor<D> {
        let x = relu(affine(x, &self.w1, &self.b1));
        let x = relu(affine(x, &self.w2, &self.b2));
        affine(x, &self.w3, &self.b3)
    }

    /// The six parameter tensors in record order (`w1`, `b1`, …, `b3`), each named
    /// `{prefix}.{field}`, with its shape and row-major values: what an implementation
    /// outside garla needs to start from the same weights (`x · w + b`, so `w` is
    /// `[in, out]`, behind the members of an ensemble).
    pub fn named_tensors(&self, prefix: &str) -> Vec<NamedTensor> {
        [
            ("w1", &self.w1),
            ("b1", &self.b1),
            ("w2", &self.w2),
            ("b2", &self.b2),
            ("w3", &self.w3),
            ("b3", &self.b3),
        ]
        .into_iter()
        .map(|(field, param)| {
            let value = param.val();
            NamedTensor {
                name: format!("{prefix}.{field}"),
                shape: value.dims().to_vec(),
                values: to_vec(value),
            }
        })
        .collect()
    }

    /// The parameters' ids in [`Self::named_tensors`]'s order and names (`w1`, `b1`, …): to
    /// read a parameter's gradient from burn's `GradientsParams`.
    pub fn param_ids(&self) -> [(&'static str, ParamId); 6] {
        [
            ("w1", self.w1.id),
            ("b1", self.b1.id),
            ("w2", self.w2.id),
            ("b2", self.b2.id),
            ("w3", self.w3.id),
            ("b3", self.b3.id),
        ]
    }

    /// This module with each parameter's values replaced by the tensor named
    /// `{prefix}.{field}` in `tensors` (the layout of [`Self::named_tensors`]), keeping every
    /// parameter's id (which optimizer records are keyed by) and whether it takes gradients.
    pub fn with_values(self, tensors: &[NamedTensor], prefix: &str) -> Result<Self, String> {
        let replace = |param: Param<Tensor<D>>, field: &str| -> Result<Param<Tensor<D>>, String> {
            let name = format!("{prefix}.{field}");
            let t = tensors
                .iter()
                .find(|t| t.name == name)
                .ok_or_else(|| format!("no tensor named {name}"))?;
            let dims = param.val().dims().to_vec();
            if t.shape != dims || t.values.len() != dims.iter().product::<usize>() {
                return Err(format!(
                    "{name} has shape {:?}, the network {dims:?}",
                    t.shape
                ));
            }
            Ok(param.map(|old| {
                let new = Tensor::from_data(TensorData::new(t.values.clone(), dims), &old.device());
                if old.is_require_grad() {
                    new.require_grad()
                } else {
                    new
                }
            }))
        };
        Ok(Self {
            w1: replace(self.w1, "w1")?,
            b1: replace(self.b1, "b1")?,
            w2: replace(self.w2, "w2")?,
            b2: replace(self.b2, "b2")?,
            w3: replace(self.w3, "w3")?,
            b3: replace(self.b3, "b3")?,
        })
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

impl Mlp3 {
    /// A freshly initialised MLP with layer sizes `[input, hidden[0], hidden[1], output]`.
    pub fn new(
        input: usize,
        hidden: [usize; 2],
        output: usize,
        rng: &mut ChaCha8Rng,
        device: &Device,
    ) -> Self {
        Self::stacked(1, input, hidden, output, rng, device)
    }

    /// `[batch, input] → [batch, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.layers(x)
    }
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
        Self::stacked(members, input, hidden, output, rng, device)
    }

    /// Number of members.
    pub fn members(&self) -> usize {
        self.w1.val().dims()[0]
    }

    /// Every member on the same input: `[batch, input] → [members, batch, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<3> {
        let [batch, input] = x.dims();
        self.layers(
            x.unsqueeze_dim::<3>(0)
                .expand([self.members(), batch, input]),
        )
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
}

/// Polyak averaging of one parameter: `target ← τ·online + (1 − τ)·target`.
fn soft_update<const D: usize>(
    target: Param<Tensor<D>>,
    online: &Param<Tensor<D>>,
    tau: f32,
) -> Param<Tensor<D>> {
    let online = online.val().inner();
    target.map(|t| t.mul_scalar(1.0 - tau) + online.mul_scalar(tau))
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::matrix;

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
    fn named_tensors_are_the_parameters_in_record_order() {
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let qf = EnsembleMlp3::new(2, 3, [4, 5], 1, &mut rng, &device);
        let named = qf.named_tensors("qf");
        let names: Vec<&str> = named.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            ["qf.w1", "qf.b1", "qf.w2", "qf.b2", "qf.w3", "qf.b3"]
        );
        assert_eq!(named[0].shape, [2, 3, 4]);
        assert_eq!(named[3].shape, [2, 1, 5]);
        assert_eq!(named[2].values, to_vec(qf.w2.val()));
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
