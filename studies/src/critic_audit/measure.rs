//! The two measurements of `garla critic-audit`, as pure functions of a policy and a replay
//! buffer: the critics against the returns the stored episodes earned, and the parts of the
//! TD target on batches sampled as the learner samples them.

use garla_learner::td3::clipped_noise;
use garla_learner::{LearnerError, Policy};
use garla_replay::{ReplayBuffer, StoredEpisode};

use crate::Result;
use garla_types::GoalReward;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// The critics' mean values at the stored transitions that were `steps_to_end` steps from the
/// end of their episode, beside the return those transitions earned (a row of
/// `steps_to_end.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepsToEndRow {
    /// `success` or `failure` (the episode's outcome).
    pub outcome: &'static str,
    /// `T − t`: 1 for an episode's last transition.
    pub steps_to_end: usize,
    /// Transitions averaged.
    pub transitions: usize,
    /// Mean `Q1(s_t, a_t)`.
    pub q1: f64,
    /// Mean `Q2(s_t, a_t)`.
    pub q2: f64,
    /// Mean `min(Q1, Q2)(s_t, a_t)`.
    pub q_min: f64,
    /// The discounted return the transition earned: `γ^(T−1−t)` for a success, 0 for a
    /// failure (a truncated episode earned nothing within its steps).
    pub observed_return: f64,
}

/// Means over the transitions of the newest stored episodes, with their own goals.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StoredValues {
    /// Episodes read.
    pub episodes: usize,
    /// Of those, successes.
    pub successes: usize,
    /// Transitions read.
    pub transitions: usize,
    /// Mean over transitions of successful episodes of `min(Q1, Q2)(s_t, a_t) − return`.
    pub success_bias: f64,
    /// Mean over transitions of failed episodes of `min(Q1, Q2)(s_t, a_t)` (their return is 0).
    pub failure_q_min: f64,
    /// Share of all transitions where `min(Q1, Q2)(s_t, a_t) < 0`, below every true value.
    pub share_below_zero: f64,
    /// Share of all transitions where `max(Q1, Q2)(s_t, a_t) > 1`, above every true value.
    pub share_above_one: f64,
    /// The least-squares slope of `min(Q1, Q2) − return` against `steps_to_end` over successful
    /// episodes' transitions: a per-step bias compounded through the bootstrap chain makes it
    /// negative and steady.
    pub success_bias_per_step: f64,
    /// Mean `min(Q1, Q2)(s_0, π(s_0))` at the episodes' first states: WeightGrasp's value of
    /// the episode's grasp (`s_0` is its `s_g`) under the checkpoint's policy.
    pub first_state_q_min: f64,
    /// Mean discounted return from the first state over the same episodes.
    pub first_state_return: f64,
}

/// What the learner's TD targets are made of, on batches sampled as the learner samples them.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TargetParts {
    /// Transitions sampled (HER-relabelled as configured).
    pub transitions: usize,
    /// Share with reward 1.
    pub share_rewarded: f64,
    /// Rows whose reward is not 0 or 1, or whose `terminated` differs from `reward == 1`:
    /// each is a bug in relabelling or storage (0 expected).
    pub inconsistent_rows: usize,
    /// Mean `Q1(s, a)`.
    pub q1: f64,
    /// Mean `Q2(s, a)`.
    pub q2: f64,
    /// Mean TD target of TD3, `r + γ (1 − d) min(Q'1, Q'2)(s', ã)`, before any `target_clip`
    /// (so a clipped run shows what its clamp cuts off).
    pub target_min: f64,
    /// Mean of the same target with the mean of the twin targets instead of their minimum.
    pub target_mean: f64,
    /// Mean of `target_mean − target_min` over the bootstrapped rows (`d = 0`): the per-step
    /// cost of clipped double-Q.
    pub clipped_double_q_gap: f64,
    /// Share of rows whose TD3 target is below 0.
    pub share_target_below_zero: f64,
    /// Share of rows whose TD3 target is above 1.
    pub share_target_above_one: f64,
}

fn mean(sum: f64, n: usize) -> f64 {
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// Discounted return of step `t` of `episode`: `γ^(T−1−t)` for a success, else 0.
pub(crate) fn observed_return(episode: &StoredEpisode, t: usize, gamma: f64) -> f64 {
    if episode.succeeded {
        gamma.powi((episode.len() - 1 - t) as i32)
    } else {
        0.0
    }
}

/// The critics of `policy` on every transition of `episodes`, against the returns they earned:
/// the summary and the rows by steps to the end (successes first, then failures).
pub fn stored_values(
    policy: &Policy,
    episodes: &[StoredEpisode],
    gamma: f64,
) -> Result<(StoredValues, Vec<StepsToEndRow>), LearnerError> {
    let longest = episodes.iter().map(StoredEpisode::len).max().unwrap_or(0);
    // [outcome][steps_to_end] sums of (q1, q2, min, return) and counts.
    let mut sums = vec![vec![[0.0_f64; 4]; longest + 1]; 2];
    let mut counts = vec![vec![0_usize; longest + 1]; 2];
    let mut out = StoredValues {
        episodes: episodes.len(),
        ..StoredValues::default()
    };
    let (mut below, mut above, mut bias_sum, mut fail_sum, mut fail_n) = (0, 0, 0.0, 0.0, 0);
    // Least squares of (min − return) on steps_to_end, successes only.
    let (mut sx, mut sy, mut sxx, mut sxy, mut sn) = (0.0, 0.0, 0.0, 0.0, 0_usize);
    let (mut first_q, mut first_return) = (0.0, 0.0);
    for episode in episodes {
        let pairs = policy.q_values(&episode.inputs, &episode.actions)?;
        let outcome = usize::from(!episode.succeeded);
        out.successes += usize::from(episode.succeeded);
        for (t, pair) in pairs.iter().enumerate() {
            let (q1, q2) = (f64::from(pair[0]), f64::from(pair[1]));
            let q_min = q1.min(q2);
            let g = observed_return(episode, t, gamma);
            let k = episode.len() - t;
            let cell = &mut sums[outcome][k];
            for (s, v) in cell.iter_mut().zip([q1, q2, q_min, g]) {
                *s += v;
            }
            counts[outcome][k] += 1;
            below += usize::from(q_min < 0.0);
            above += usize::from(q1.max(q2) > 1.0);
            if episode.succeeded {
                bias_sum += q_min - g;
                let (x, y) = (k as f64, q_min - g);
                (sx, sy, sxx, sxy, sn) = (sx + x, sy + y, sxx + x * x, sxy + x * y, sn + 1);
            } else {
                fail_sum += q_min;
                fail_n += 1;
            }
        }
        out.transitions += pairs.len();
        let first = policy.q_values_of_policy(&episode.inputs[..1])?;
        first_q += f64::from(first[0][0].min(first[0][1]));
        first_return += observed_return(episode, 0, gamma);
    }
    let success_n = out.transitions - fail_n;
    out.success_bias = mean(bias_sum, success_n);
    out.failure_q_min = mean(fail_sum, fail_n);
    out.share_below_zero = mean(below as f64, out.transitions);
    out.share_above_one = mean(above as f64, out.transitions);
    let n = sn as f64;
    out.success_bias_per_step = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    out.first_state_q_min = mean(first_q, episodes.len());
    out.first_state_return = mean(first_return, episodes.len());
    let mut rows = Vec::new();
    for (outcome, name) in [(0, "success"), (1, "failure")] {
        for k in 1..=longest {
            let c = counts[outcome][k];
            if c == 0 {
                continue;
            }
            let [q1, q2, q_min, g] = sums[outcome][k].map(|s| s / c as f64);
            rows.push(StepsToEndRow {
                outcome: name,
                steps_to_end: k,
                transitions: c,
                q1,
                q2,
                q_min,
                observed_return: g,
            });
        }
    }
    Ok((out, rows))
}

/// How [`target_parts`] samples and smooths, from the run's config.
#[derive(Debug, Clone, Copy)]
pub struct TargetSampling {
    /// Batches to sample.
    pub batches: usize,
    /// Rows per batch.
    pub batch_size: usize,
    /// Discount γ.
    pub gamma: f32,
    /// Target policy smoothing noise σ̃.
    pub policy_noise: f32,
    /// Its clip c.
    pub noise_clip: f32,
    /// Seed of the smoothing noise.
    pub seed: u64,
}

/// The parts of TD3's target on `sampling.batches` batches drawn from `buffer` with its HER
/// strategy and `reward_fn` (as the learner draws them), with the online critics of `online`
/// and the target networks of `target`.
pub fn target_parts(
    online: &Policy,
    target: &Policy,
    buffer: &mut ReplayBuffer,
    reward_fn: &dyn GoalReward,
    sampling: TargetSampling,
) -> Result<TargetParts> {
    let mut rng = ChaCha8Rng::seed_from_u64(sampling.seed);
    let mut out = TargetParts::default();
    let (mut rewarded, mut q1, mut q2, mut y_min, mut y_mean) = (0, 0.0, 0.0, 0.0, 0.0);
    let (mut gap, mut gap_n, mut below, mut above) = (0.0, 0, 0, 0);
    let gamma = f64::from(sampling.gamma);
    for _ in 0..sampling.batches {
        let batch = buffer.sample(sampling.batch_size, reward_fn)?;
        let (od, ad) = (batch.obs_width, batch.action_width);
        let rows = |v: &[f32], w: usize| v.chunks(w).map(<[f32]>::to_vec).collect::<Vec<_>>();
        let (states, actions) = (rows(&batch.obs, od), rows(&batch.action, ad));
        let next_states = rows(&batch.next_obs, od);
        let noise = clipped_noise(
            batch.size * ad,
            sampling.policy_noise,
            sampling.noise_clip,
            &mut rng,
        );
        let mut next_actions = Vec::with_capacity(batch.size);
        for (i, s) in next_states.iter().enumerate() {
            let mut a = target.act(s, false, &mut rng)?;
            for (a, e) in a.iter_mut().zip(&noise[i * ad..(i + 1) * ad]) {
                *a = (*a + e).clamp(-1.0, 1.0);
            }
            next_actions.push(a);
        }
        let q = online.q_values(&states, &actions)?;
        let q_next = target.q_values(&next_states, &next_actions)?;
        for i in 0..batch.size {
            let (r, d) = (batch.reward[i], batch.terminated[i]);
            let consistent = (r == 0.0 || r == 1.0) && ((d == 1.0) == (r == 1.0));
            out.inconsistent_rows += usize::from(!consistent);
            rewarded += usize::from(r == 1.0);
            q1 += f64::from(q[i][0]);
            q2 += f64::from(q[i][1]);
            let (n1, n2) = (f64::from(q_next[i][0]), f64::from(q_next[i][1]));
            let bootstrap = gamma * (1.0 - f64::from(d));
            let ym = f64::from(r) + bootstrap * n1.min(n2);
            let ya = f64::from(r) + bootstrap * 0.5 * (n1 + n2);
            y_min += ym;
            y_mean += ya;
            if d == 0.0 {
                gap += ya - ym;
                gap_n += 1;
            }
            below += usize::from(ym < 0.0);
            above += usize::from(ym > 1.0);
        }
        out.transitions += batch.size;
    }
    let n = out.transitions;
    out.share_rewarded = mean(rewarded as f64, n);
    out.q1 = mean(q1, n);
    out.q2 = mean(q2, n);
    out.target_min = mean(y_min, n);
    out.target_mean = mean(y_mean, n);
    out.clipped_double_q_gap = mean(gap, gap_n);
    out.share_target_below_zero = mean(below as f64, n);
    out.share_target_above_one = mean(above as f64, n);
    Ok(out)
}
