//! The three-layer MLP of [`super::NativeTd3`] on host `f32` buffers: forward with the
//! activations kept, backward to the weights and (optionally) the input, on gemm's kernels.
//!
//! Layout is burn's `Mlp3`'s: `w` is `[in, out]` row-major (`y = x · w + b`), so weights copy
//! across unchanged. Batches are row-major `[rows, width]`.

use gemm::Parallelism;

/// `c = (accumulate ? c : 0) + op(a) · op(b)` on row-major buffers: `op(a)` is `m × k`
/// (stored `k × m` when `a_transposed`), `op(b)` is `k × n` (stored `n × k` when
/// `b_transposed`), `c` is `m × n`.
pub(crate) fn matmul(
    (m, n, k): (usize, usize, usize),
    c: &mut [f32],
    accumulate: bool,
    a: &[f32],
    a_transposed: bool,
    b: &[f32],
    b_transposed: bool,
) {
    assert!(
        c.len() >= m * n && a.len() >= m * k && b.len() >= k * n,
        "matmul sizes"
    );
    let (a_rs, a_cs) = if a_transposed {
        (1, m as isize)
    } else {
        (k as isize, 1)
    };
    let (b_rs, b_cs) = if b_transposed {
        (1, k as isize)
    } else {
        (n as isize, 1)
    };
    // SAFETY: the assert above keeps every index gemm forms inside the three slices (row
    // strides as given, column strides of one element or one row), and `c` does not alias.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            Parallelism::None,
        );
    }
}

/// One dense layer, `x · w + b`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Dense {
    /// `[inputs, outputs]`, row-major.
    pub(crate) w: Vec<f32>,
    /// `[outputs]`.
    pub(crate) b: Vec<f32>,
    pub(crate) inputs: usize,
    pub(crate) outputs: usize,
}

/// `relu(relu(x·w1 + b1)·w2 + b2)·w3 + b3`, with `tanh` on the output for the actor.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mlp {
    pub(crate) layers: [Dense; 3],
    pub(crate) tanh_output: bool,
}

/// The activations of one forward pass (after each layer's activation), kept for backward.
#[derive(Debug, Default)]
pub(crate) struct Trace {
    pub(crate) rows: usize,
    pub(crate) input: Vec<f32>,
    pub(crate) h1: Vec<f32>,
    pub(crate) h2: Vec<f32>,
    pub(crate) output: Vec<f32>,
}

/// Gradients of an [`Mlp`]'s weights and biases, same shapes.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Grads {
    pub(crate) w: [Vec<f32>; 3],
    pub(crate) b: [Vec<f32>; 3],
}

impl Grads {
    /// Adds `other` element by element (summing the shards of one batch).
    pub(crate) fn add(&mut self, other: &Grads) {
        for (mine, theirs) in self
            .w
            .iter_mut()
            .chain(&mut self.b)
            .zip(other.w.iter().chain(&other.b))
        {
            add_into(mine, theirs);
        }
    }
}

fn add_into(a: &mut [f32], b: &[f32]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x += y;
    }
}

impl Dense {
    /// `y = x · w + b` for `rows` rows, then `relu` when asked.
    fn forward(&self, x: &[f32], rows: usize, y: &mut Vec<f32>, relu: bool) {
        y.clear();
        for _ in 0..rows {
            y.extend_from_slice(&self.b);
        }
        matmul(
            (rows, self.outputs, self.inputs),
            y,
            true,
            x,
            false,
            &self.w,
            false,
        );
        if relu {
            y.iter_mut().for_each(|v| *v = v.max(0.0));
        }
    }

    /// Given `dz = ∂L/∂(x·w + b)`: `∂L/∂w = xᵀ·dz` and `∂L/∂b = Σ_rows dz` into `grads`.
    fn weight_gradients(&self, x: &[f32], dz: &[f32], rows: usize, gw: &mut [f32], gb: &mut [f32]) {
        matmul(
            (self.inputs, self.outputs, rows),
            gw,
            false,
            x,
            true,
            dz,
            false,
        );
        gb.iter_mut().for_each(|v| *v = 0.0);
        for row in dz.chunks_exact(self.outputs) {
            add_into(gb, row);
        }
    }

    /// `∂L/∂x = dz · wᵀ`.
    fn input_gradient(&self, dz: &[f32], rows: usize, dx: &mut Vec<f32>) {
        dx.resize(rows * self.inputs, 0.0);
        matmul(
            (rows, self.inputs, self.outputs),
            dx,
            false,
            dz,
            false,
            &self.w,
            true,
        );
    }
}

/// Zeroes `d` where the layer's output was not positive (ReLU's derivative).
fn relu_backward(d: &mut [f32], activated: &[f32]) {
    // A select, not a branch, so that it vectorises (the branch took 12 % of an update).
    for (d, h) in d.iter_mut().zip(activated) {
        *d = if *h > 0.0 { *d } else { 0.0 };
    }
}

impl Mlp {
    /// Zero gradients of this network's shapes.
    pub(crate) fn zero_grads(&self) -> Grads {
        Grads {
            w: [0, 1, 2].map(|i| vec![0.0; self.layers[i].w.len()]),
            b: [0, 1, 2].map(|i| vec![0.0; self.layers[i].b.len()]),
        }
    }

    /// The forward pass over `rows` rows of `x`, every activation kept in `trace`.
    pub(crate) fn forward(&self, x: &[f32], rows: usize, trace: &mut Trace) {
        trace.rows = rows;
        trace.input.clear();
        trace.input.extend_from_slice(x);
        let [l1, l2, l3] = &self.layers;
        l1.forward(&trace.input, rows, &mut trace.h1, true);
        l2.forward(&trace.h1, rows, &mut trace.h2, true);
        l3.forward(&trace.h2, rows, &mut trace.output, false);
        if self.tanh_output {
            trace.output.iter_mut().for_each(|v| *v = v.tanh());
        }
    }

    /// Backward from `d_output = ∂L/∂output` (consumed): the weight gradients into `grads`
    /// when given, `∂L/∂input` into `d_input` when given.
    pub(crate) fn backward(
        &self,
        trace: &Trace,
        mut d_output: Vec<f32>,
        mut grads: Option<&mut Grads>,
        d_input: Option<&mut Vec<f32>>,
    ) {
        let rows = trace.rows;
        let [l1, l2, l3] = &self.layers;
        if self.tanh_output {
            for (d, y) in d_output.iter_mut().zip(&trace.output) {
                *d *= 1.0 - y * y;
            }
        }
        if let Some(g) = grads.as_deref_mut() {
            l3.weight_gradients(&trace.h2, &d_output, rows, &mut g.w[2], &mut g.b[2]);
        }
        let mut d2 = Vec::new();
        l3.input_gradient(&d_output, rows, &mut d2);
        relu_backward(&mut d2, &trace.h2);
        if let Some(g) = grads.as_deref_mut() {
            l2.weight_gradients(&trace.h1, &d2, rows, &mut g.w[1], &mut g.b[1]);
        }
        let mut d1 = Vec::new();
        l2.input_gradient(&d2, rows, &mut d1);
        relu_backward(&mut d1, &trace.h1);
        if let Some(g) = grads {
            l1.weight_gradients(&trace.input, &d1, rows, &mut g.w[0], &mut g.b[0]);
        }
        if let Some(dx) = d_input {
            l1.input_gradient(&d1, rows, dx);
        }
    }

    /// Polyak averaging `self ← τ·online + (1 − τ)·self` (burn's `soft_update_from`).
    pub(crate) fn soft_update_from(&mut self, online: &Mlp, tau: f32) {
        for (t, o) in self.layers.iter_mut().zip(&online.layers) {
            for (a, b) in t.w.iter_mut().zip(&o.w).chain(t.b.iter_mut().zip(&o.b)) {
                *a = *a * (1.0 - tau) + b * tau;
            }
        }
    }
}
