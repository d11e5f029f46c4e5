//! How much arithmetic one TD3 update is, and how fast this machine's GEMM runs at the
//! update's largest layer: the two figures that turn `garla bench learner`'s updates/s into a
//! share of what the hardware gave a matmul of the same size.

use std::time::Instant;

use burn::tensor::Device;
use garla_nets::{matrix, to_vec};

/// FLOPs of a `[m, k] · [k, n]` matmul (one multiply and one add per term).
fn gemm(m: usize, k: usize, n: usize) -> f64 {
    2.0 * (m * k * n) as f64
}

/// The matmul FLOPs of one [`crate::Td3::update`] at batch `batch`, policy input `obs_dim`,
/// action `action_dim` and hidden widths `[h1, h2]`, the actor step amortised over
/// `policy_delay` calls. Counted layer by layer (elementwise work, the Adam steps and Polyak
/// averaging are left out: they are O(parameters), not O(batch × parameters)):
///
/// - critic step: the target actor and both target critics forward on `s'`; both critics
///   forward on `(s, a)`; their backward: every layer's weight gradient and the input
///   gradients of layers 2 and 3 (nothing needs the gradient of the input itself);
/// - actor step: the actor and `qf1` forward on `s`; `qf1`'s backward to its input (the
///   action's gradient; its weights are frozen); the actor's weight gradients and the input
///   gradients of its layers 2 and 3.
pub fn td3_update_flops(
    batch: usize,
    obs_dim: usize,
    action_dim: usize,
    hidden: [usize; 2],
    policy_delay: u64,
) -> f64 {
    let [h1, h2] = hidden;
    let b = batch;
    let actor_forward = gemm(b, obs_dim, h1) + gemm(b, h1, h2) + gemm(b, h2, action_dim);
    let critic_forward = gemm(b, obs_dim + action_dim, h1) + gemm(b, h1, h2) + gemm(b, h2, 1);
    let critic_inner_input_grads = gemm(b, h2, h1) + gemm(b, 1, h2);
    let critic_step = actor_forward
        + 2.0 * critic_forward // targets
        + 2.0 * critic_forward // online
        + 2.0 * critic_forward // weight gradients (same shapes as the forward)
        + 2.0 * critic_inner_input_grads;
    let actor_inner_input_grads = gemm(b, h2, h1) + gemm(b, action_dim, h2);
    let actor_step = actor_forward
        + critic_forward
        + critic_forward // qf1's input gradients, all three layers
        + actor_forward // the actor's weight gradients
        + actor_inner_input_grads;
    critic_step + actor_step / policy_delay as f64
}

/// GFLOP/s of burn's matmul on `device` for `[m, k] · [k, n]`, timed over about `seconds`
/// after a warm-up (the best of five timed rounds: a peak, not a typical figure).
pub fn gemm_gflops(m: usize, k: usize, n: usize, seconds: f64, device: &Device) -> f64 {
    let a = matrix(
        (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect(),
        m,
        k,
        device,
    );
    let w = matrix(
        (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect(),
        k,
        n,
        device,
    );
    let round = |iterations: usize| -> f64 {
        let start = Instant::now();
        let mut last = None;
        for _ in 0..iterations {
            last = Some(a.clone().matmul(w.clone()));
        }
        // flex is eager; reading the last product also syncs a lazy backend.
        let _ = to_vec(last.expect("at least one iteration").narrow(0, 0, 1));
        start.elapsed().as_secs_f64()
    };
    round(4);
    let once = round(8) / 8.0;
    let iterations = ((seconds / 5.0 / once.max(1e-9)) as usize).max(1);
    let best = (0..5)
        .map(|_| round(iterations))
        .fold(f64::INFINITY, f64::min);
    gemm(m, k, n) * iterations as f64 / best / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn update_flops_by_hand_for_one_unit_networks() {
        // Batch 1, input 1, action 1, hidden [1, 1]: a [1,1]·[1,1] matmul is 2 FLOPs, the
        // critics' first layer ([1,2]·[2,1]) 4, so an actor forward is 6 and a critic's 8.
        // Critic step: 6 + 6 critic passes · 8 + 2 · (2 + 2) inner input gradients = 62.
        // Actor step: 6 + 8 + 8 (qf1 to its input) + 6 (weight gradients) + 4 = 32.
        assert_eq!(td3_update_flops(1, 1, 1, [1, 1], 1), 62.0 + 32.0);
        assert_eq!(td3_update_flops(1, 1, 1, [1, 1], 2), 62.0 + 16.0);
        // The door's sizes: about 0.44 GFLOP (the 0.47 also counts elementwise work).
        let door = td3_update_flops(256, 36, 6, [256, 256], 2);
        assert!((door / 1e9 - 0.437).abs() < 0.001, "{door}");
    }

    #[test]
    fn gemm_is_timed_to_a_positive_rate() {
        let rate = gemm_gflops(32, 32, 32, 0.05, &Device::flex());
        assert!(rate.is_finite() && rate > 0.0, "{rate}");
    }
}
