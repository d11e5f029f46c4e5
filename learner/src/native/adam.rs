//! Adam as burn-optim 0.22 computes it (`AdaptiveMomentum::transform`, no weight decay), on
//! the host buffers of an [`Mlp`]: same moments, same bias corrections, same ε placement, so
//! that [`super::NativeTd3`]'s steps equal [`crate::Td3`]'s.

use super::mlp::{Grads, Mlp};

const BETA_1: f32 = 0.9;
const BETA_2: f32 = 0.999;
const EPSILON: f32 = 1e-8;

/// First and second moments of every parameter of one [`Mlp`], and the step count.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Adam {
    /// Moments per parameter tensor, in the order `w1, b1, w2, b2, w3, b3`.
    moment_1: Vec<Vec<f32>>,
    moment_2: Vec<Vec<f32>>,
    time: i32,
}

impl Adam {
    /// Zero moments for `net`'s shapes (burn's state before a parameter's first step).
    pub(crate) fn new(net: &Mlp) -> Self {
        let zeros: Vec<Vec<f32>> = net
            .layers
            .iter()
            .flat_map(|l| [vec![0.0; l.w.len()], vec![0.0; l.b.len()]])
            .collect();
        Self {
            moment_1: zeros.clone(),
            moment_2: zeros,
            time: 0,
        }
    }

    /// One step `θ ← θ − lr · m̂ / (√v̂ + ε)` in burn's form:
    /// `θ ← θ − lr · m · (√(1 − β₂ᵗ) / (1 − β₁ᵗ)) / (√v + ε √(1 − β₂ᵗ))`.
    pub(crate) fn step(&mut self, net: &mut Mlp, grads: &Grads, lr: f64) {
        self.time += 1;
        let bias_correction2_sqrt = (1.0 - BETA_2.powi(self.time)).sqrt();
        let combined_factor = bias_correction2_sqrt / (1.0 - BETA_1.powi(self.time));
        let eps = EPSILON * bias_correction2_sqrt;
        let lr = lr as f32;
        let params = net
            .layers
            .iter_mut()
            .flat_map(|l| [&mut l.w, &mut l.b])
            .zip(grads.w.iter().zip(&grads.b).flat_map(|(w, b)| [w, b]));
        for ((param, grad), (m1, m2)) in
            params.zip(self.moment_1.iter_mut().zip(&mut self.moment_2))
        {
            for (((p, g), m), v) in param
                .iter_mut()
                .zip(grad)
                .zip(m1.iter_mut())
                .zip(m2.iter_mut())
            {
                // burn's first step sets m = (1 − β₁)g, v = (1 − β₂)g²: the same as from zero.
                *m = *m * BETA_1 + g * (1.0 - BETA_1);
                *v = *v * BETA_2 + g * g * (1.0 - BETA_2);
                *p -= (*m * combined_factor / (v.sqrt() + eps)) * lr;
            }
        }
    }
}
