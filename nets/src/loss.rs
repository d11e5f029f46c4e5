//! The weighted cross-entropy every garla classifier trains on (the TOGC, ATOG's tail, the
//! stability branch): `L = (1/N) Σ_i w_i · CE_i` over a minibatch of `N` — the seed's
//! eq. 5.11 scaled by the constant `1/N`. With every `w_i = 1` it is the plain mean
//! cross-entropy, and the gradient of example `i` scales linearly with `w_i`.

use burn::tensor::Tensor;
use burn::tensor::activation::log_softmax;

use crate::matrix;

/// Weighted cross-entropy (see the module docs): `logits [N, 2]`, `labels [N]` in {0, 1},
/// `weights [N]` → `(1/N) Σ w_i · CE_i`.
pub fn weighted_cross_entropy(logits: Tensor<2>, labels: &[bool], weights: &[f32]) -> Tensor<1> {
    let device = logits.device();
    let n = labels.len();
    let one_hot: Vec<f32> = labels
        .iter()
        .flat_map(|&l| if l { [0.0, 1.0] } else { [1.0, 0.0] })
        .collect();
    let one_hot = matrix(one_hot, n, 2, &device);
    let w = matrix(weights.to_vec(), n, 1, &device);
    let ce = (log_softmax(logits, 1) * one_hot).sum_dim(1).neg();
    (ce * w).mean()
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;
    use crate::to_vec;

    fn logits(values: Vec<f32>, rows: usize, device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(values, [rows, 2]), device)
    }

    #[test]
    fn weighted_ce_with_unit_weights_is_plain_ce() {
        // logits [0, 0] labelled 1: CE = ln 2. logits [1, 2] labelled 0: CE = ln(1 + e).
        let l = logits(vec![0.0, 0.0, 1.0, 2.0], 2, &Device::flex());
        let loss = to_vec(weighted_cross_entropy(l, &[true, false], &[1.0, 1.0]))[0];
        let plain = (2.0_f32.ln() + (1.0 + 1.0_f32.exp()).ln()) / 2.0;
        assert!((loss - plain).abs() < 1e-6, "{loss} vs {plain}");
    }

    #[test]
    fn gradient_scales_with_the_weight() {
        let device = Device::flex().autodiff();
        let grad = |weights: [f32; 2]| -> Vec<f32> {
            let l = logits(vec![0.3, -0.2, 1.0, 2.0], 2, &device).require_grad();
            let loss = weighted_cross_entropy(l.clone(), &[true, false], &weights);
            let grads = loss.backward();
            to_vec(l.grad(&grads).expect("logits require grad"))
        };
        let unit = grad([1.0, 1.0]);
        let doubled = grad([3.0, 1.0]);
        for k in 0..2 {
            assert!((doubled[k] - 3.0 * unit[k]).abs() < 1e-6, "row 0 scales ×3");
            assert!(
                (doubled[2 + k] - unit[2 + k]).abs() < 1e-6,
                "row 1 unchanged"
            );
        }
        // d CE / d logits = softmax − one-hot, divided by N = 2.
        let p1 = 1.0 / (1.0 + 0.5_f32.exp());
        assert!((unit[1] - (p1 - 1.0) / 2.0).abs() < 1e-6);
    }
}
