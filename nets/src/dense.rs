//! The dense layer, `x · w + b`, with PyTorch's `nn.Linear` initialisation, and a stack of
//! dense layers with a ReLU after each ([`ReluMlp`]: PointConv's per-point and weight
//! networks, the stability branch's head).
//!
//! Weights and biases are drawn on the host from a seeded ChaCha8 RNG,
//! `U(-1/√fan_in, 1/√fan_in)`, a layer's weights first and then its biases, layer by layer,
//! so a seed fixes the network.

use burn::module::{Module, Param, ParamId};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A parameter of `shape` drawn from PyTorch's `nn.Linear` default for a layer of `fan_in`
/// inputs, `U(-1/√fan_in, 1/√fan_in)`, row-major.
pub(crate) fn uniform<const D: usize>(
    shape: [usize; D],
    fan_in: usize,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Param<Tensor<D>> {
    let bound = 1.0 / (fan_in as f32).sqrt();
    let n: usize = shape.iter().product();
    let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
    let id = value_id(&values);
    let mut param = Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), device));
    param.id = id;
    param
}

/// A parameter id that is a function of the parameter's initial values (their FNV-1a
/// digest), not burn's default random one: checkpoints, whose records and optimizer states
/// name every parameter by id, are then the same bytes for the same seed. (Drawing the id
/// from the seeded RNG would have shifted every network's weights from what a seed gave
/// before.)
fn value_id(values: &[f32]) -> ParamId {
    let mut hash = garla_support::hash::Fnv1a::new();
    for v in values {
        hash.write(&v.to_bits().to_le_bytes());
    }
    ParamId::from(hash.finish())
}

/// `x · w + b`, for one layer (`D = 2`) or a stack of them (`D = 3`, batched).
pub(crate) fn affine<const D: usize>(
    x: Tensor<D>,
    w: &Param<Tensor<D>>,
    b: &Param<Tensor<D>>,
) -> Tensor<D> {
    x.matmul(w.val()) + b.val()
}

/// `x · w + b`, with weights and biases initialised like PyTorch's `nn.Linear`.
#[derive(Module, Debug)]
pub struct Dense {
    w: Param<Tensor<2>>,
    b: Param<Tensor<2>>,
}

impl Dense {
    /// A fresh `input → output` layer.
    pub fn new(input: usize, output: usize, rng: &mut ChaCha8Rng, device: &Device) -> Self {
        Dense {
            w: uniform([input, output], input, rng, device),
            b: uniform([1, output], input, rng, device),
        }
    }

    /// A layer with the given weights (`[input][output]`, row-major) and biases.
    pub fn from_values(w: &[Vec<f32>], b: &[f32], device: &Device) -> Self {
        let (input, output) = (w.len(), b.len());
        let flat: Vec<f32> = w.iter().flatten().copied().collect();
        assert_eq!(flat.len(), input * output, "weights of {input} × {output}");
        Dense {
            w: Param::from_tensor(matrix(flat, input, output, device)),
            b: Param::from_tensor(matrix(b.to_vec(), 1, output, device)),
        }
    }

    /// `[n, input] → [n, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        affine(x, &self.w, &self.b)
    }
}

/// Dense layers with a ReLU after each.
#[derive(Module, Debug)]
pub struct ReluMlp {
    layers: Vec<Dense>,
}

impl ReluMlp {
    /// `input → widths[0] → … → widths[last]`.
    pub fn new(input: usize, widths: &[usize], rng: &mut ChaCha8Rng, device: &Device) -> Self {
        let mut layers = Vec::with_capacity(widths.len());
        let mut from = input;
        for &w in widths {
            layers.push(Dense::new(from, w, rng, device));
            from = w;
        }
        ReluMlp { layers }
    }

    /// From given layers.
    pub fn from_layers(layers: Vec<Dense>) -> Self {
        ReluMlp { layers }
    }

    /// `[n, input] → [n, last width]`.
    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        for layer in &self.layers {
            x = relu(layer.forward(x));
        }
        x
    }
}

/// A `[rows, cols]` tensor from row-major host data.
pub fn matrix(values: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

/// Host `f32`s of a tensor, row-major.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_to_vec::<f32>()
        .expect("a float tensor converts to f32")
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn a_dense_layer_draws_its_weights_then_its_biases_within_the_linear_bound() {
        let device = Device::flex();
        let layer = Dense::new(4, 3, &mut ChaCha8Rng::seed_from_u64(9), &device);
        // The same draws by hand: 12 weights, then 3 biases, all from U(−½, ½) (fan-in 4).
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let drawn: Vec<f32> = (0..15).map(|_| rng.random_range(-0.5..0.5)).collect();
        assert_eq!(to_vec(layer.w.val()), drawn[..12]);
        assert_eq!(to_vec(layer.b.val()), drawn[12..]);
        // x · w + b by hand on a layer of known values.
        let known = Dense::from_values(&[vec![1.0, 2.0], vec![3.0, 4.0]], &[0.5, -1.0], &device);
        let y = to_vec(known.forward(matrix(vec![1.0, -1.0], 1, 2, &device)));
        assert_eq!(y, vec![1.0 - 3.0 + 0.5, 2.0 - 4.0 - 1.0]);
        let mlp = ReluMlp::from_layers(vec![known]);
        let y = to_vec(mlp.forward(matrix(vec![1.0, -1.0], 1, 2, &device)));
        assert_eq!(y, vec![0.0, 0.0], "the ReLU after the layer");
    }
}
