use garla_learner::{Device, Td3, Td3Config};
use garla_replay::{GoalStrategy, ReplayBuffer, ReplayConfig, ReplayDims};
use garla_types::{Episode, GoalReward, Transition};

use super::*;

/// A 1-D goal, met when the achieved value reaches the desired one.
struct Reach;

impl GoalReward for Reach {
    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
        if achieved[0] >= desired[0] { 1.0 } else { 0.0 }
    }
    fn goal_dim(&self) -> usize {
        1
    }
}

/// A reward that is neither 0 nor 1: relabelled rows become inconsistent.
struct Half;

impl GoalReward for Half {
    fn compute_reward(&self, _: &[f32], _: &[f32]) -> f32 {
        0.5
    }
    fn goal_dim(&self) -> usize {
        1
    }
}

/// An episode of `steps` steps whose achieved value climbs by 1 a step toward the goal
/// `steps` (reached at the last step when `succeeds`, else the goal is out of reach).
fn episode(steps: usize, succeeds: bool) -> Episode {
    let goal = if succeeds { steps as f32 } else { 100.0 };
    Episode {
        transitions: (0..steps)
            .map(|t| {
                let last = t + 1 == steps;
                Transition {
                    observation: vec![t as f32 / 10.0],
                    achieved_goal: vec![t as f32],
                    desired_goal: vec![goal],
                    action: vec![0.25],
                    reward: if succeeds && last { 1.0 } else { 0.0 },
                    next_observation: vec![(t + 1) as f32 / 10.0],
                    next_achieved_goal: vec![(t + 1) as f32],
                    terminated: succeeds && last,
                    truncated: !succeeds && last,
                    policy_version: 0,
                }
            })
            .collect(),
    }
}

fn setup() -> (Td3, ReplayBuffer) {
    let config = Td3Config {
        hidden: [8, 8],
        ..Td3Config::default()
    };
    let td3 = Td3::new(config, 2, 1, &Device::flex()).expect("valid");
    let dims = ReplayDims {
        obs_dim: 1,
        goal_dim: 1,
        action_dim: 1,
    };
    let replay = ReplayConfig {
        capacity: 64,
        her: GoalStrategy::Final,
        seed: 5,
    };
    let mut buffer = ReplayBuffer::new(replay, dims).expect("valid");
    buffer.insert_episode(&episode(3, true)).expect("valid");
    buffer.insert_episode(&episode(2, false)).expect("valid");
    (td3, buffer)
}

#[test]
fn stored_values_set_each_critic_value_beside_the_return_it_earned() {
    let (td3, buffer) = setup();
    let policy = td3.policy();
    let episodes = buffer.newest_episodes(10);
    let gamma = 0.9;
    let (summary, rows) = stored_values(&policy, &episodes, gamma).expect("dims");
    assert_eq!((summary.episodes, summary.successes), (2, 1));
    assert_eq!(summary.transitions, 5);
    assert!((summary.first_state_return - 0.81 / 2.0).abs() < 1e-12);
    let kinds: Vec<_> = rows.iter().map(|r| (r.outcome, r.steps_to_end)).collect();
    assert_eq!(
        kinds,
        [
            ("success", 1),
            ("success", 2),
            ("success", 3),
            ("failure", 1),
            ("failure", 2)
        ]
    );
    // The success's first transition is 3 steps from its end: it earned γ².
    let q = policy
        .q_values(&episodes[0].inputs[..1], &episodes[0].actions[..1])
        .expect("dims");
    let first = &rows[2];
    assert!((first.observed_return - 0.81).abs() < 1e-12);
    assert!((first.q_min - f64::from(q[0][0].min(q[0][1]))).abs() < 1e-6);
    assert!(rows[3..].iter().all(|r| r.observed_return == 0.0));
}

#[test]
fn target_parts_check_relabelled_rewards_and_the_twin_minimum() {
    let (td3, mut buffer) = setup();
    let sampling = TargetSampling {
        batches: 20,
        batch_size: 5,
        gamma: 0.99,
        policy_noise: 0.2,
        noise_clip: 0.5,
        seed: 1,
    };
    let (online, target) = (td3.policy(), td3.target_policy());
    let parts = target_parts(&online, &target, &mut buffer, &Reach, sampling).expect("samples");
    assert_eq!(parts.transitions, 100);
    assert_eq!(parts.inconsistent_rows, 0);
    // HER "final" rewards the relabelled copies of the failure's last step and the success's
    // last step: some rows, not all.
    assert!(parts.share_rewarded > 0.0 && parts.share_rewarded < 1.0);
    assert!(parts.clipped_double_q_gap >= 0.0);
    assert!(parts.target_min <= parts.target_mean);
    // A reward of 0.5 on every relabelled row is caught.
    let broken = target_parts(&online, &target, &mut buffer, &Half, sampling).expect("samples");
    assert!(broken.inconsistent_rows > 0);
}

#[test]
fn bad_options_are_refused_before_the_run_is_read() {
    let options = |episodes, policy_noise| AuditOptions {
        run: "no-such-run".into(),
        checkpoint: None,
        episodes,
        batches: 1,
        policy_noise,
        seed: 0,
        out: "unused".into(),
        export_pool: None,
        offline_updates: None,
        offline_seed: None,
        lockstep: false,
        lockstep_dense: 3,
    };
    let message = |o: AuditOptions| run(&o).expect_err("refused").to_string();
    assert!(message(options(0, None)).contains("--episodes"));
    assert!(message(options(1, Some(-0.1))).contains("--policy-noise is -0.1"));
    assert!(message(options(1, Some(f32::NAN))).contains("--policy-noise"));
    // Valid options get as far as the missing run folder, and say so.
    assert!(message(options(1, Some(0.0))).contains("no-such-run"));
}

#[test]
fn the_export_holds_records_of_the_stated_widths_with_garlas_critics() {
    let (td3, mut buffer) = setup();
    let policy = td3.policy();
    let episodes = buffer.newest_episodes(10);
    let dir = tempfile::tempdir().expect("tempdir");
    let request = export::ExportRequest {
        out: dir.path(),
        pool_rows: 12,
        batch_size: 5,
        gamma: 0.9,
    };
    let info =
        export::write_export(request, &mut buffer, &Reach, &episodes, &policy).expect("writes");
    assert_eq!((info.obs_width, info.action_width), (2, 1));
    assert_eq!((info.pool_rows, info.eval_rows), (12, 5));
    let floats = |name: &str| -> Vec<f32> {
        std::fs::read(dir.path().join(name))
            .expect("written")
            .chunks(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    };
    let pool = floats("pool.f32");
    assert_eq!(pool.len(), 12 * (2 * 2 + 1 + 2));
    for row in pool.chunks(7) {
        let (reward, terminated) = (row[3], row[6]);
        assert_eq!(terminated == 1.0, reward == 1.0, "{row:?}");
    }
    let eval = floats("eval.f32");
    assert_eq!(eval.len(), 5 * (2 + 1 + 4));
    // The success's first transition: 3 steps from its end, earned γ² = 0.81, and garla's
    // critics there.
    let q = policy
        .q_values(&episodes[0].inputs[..1], &episodes[0].actions[..1])
        .expect("dims");
    assert_eq!(
        &eval[..3],
        &[episodes[0].inputs[0][0], episodes[0].inputs[0][1], 0.25]
    );
    assert_eq!(eval[3], 3.0);
    assert!((eval[4] - 0.81).abs() < 1e-6);
    assert_eq!(&eval[5..7], &q[0][..2]);

    // garla's own TD3 trained offline on that pool: its critics on the same five states.
    let config = Td3Config {
        hidden: [8, 8],
        batch_size: 4,
        ..Td3Config::default()
    };
    export::train_offline(dir.path(), &config, &info, 6, None).expect("trains");
    let offline = floats("eval-offline.f32");
    assert_eq!(offline.len(), 5 * 2);
    assert!(offline.iter().all(|v| v.is_finite()));
    assert_ne!(
        &offline[..2],
        &eval[5..7],
        "a fresh TD3 after 6 updates is not the run's"
    );

    // With --lockstep the same training writes every draw: a fresh TD3 fed the recorded
    // batches and noise from the recorded initial weights ends on the recorded weights.
    export::train_offline(dir.path(), &config, &info, 6, Some(4)).expect("trains");
    let trace = |name: &str| floats(&format!("lockstep/{name}"));
    let indices: Vec<usize> = std::fs::read(dir.path().join("lockstep/indices.u32"))
        .expect("written")
        .chunks(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        .collect();
    let (noise, losses) = (trace("noise.f32"), trace("losses.f32"));
    assert_eq!(
        (indices.len(), noise.len(), losses.len()),
        (6 * 4, 6 * 4, 6 * 2)
    );
    assert!(indices.iter().all(|&i| i < 12));
    for (update, pair) in losses.chunks(2).enumerate() {
        assert!(pair[0].is_finite());
        // policy_delay 2: the actor moves on updates 2, 4 and 6 only.
        assert_eq!(
            pair[1].is_nan(),
            update % 2 == 0,
            "update {}: {pair:?}",
            update + 1
        );
    }
    let params = |k: u64| trace(&format!("params-{k}.f32"));
    let mut replay = Td3::new(config.clone(), 2, 1, &Device::flex()).expect("valid");
    assert_eq!(td3_flat(&replay), params(0));
    for (update, rows) in indices.chunks(4).enumerate() {
        let mut batch = garla_replay::Batch::with_capacity(4, 2, 1);
        for &row in rows {
            export::push_pool_row(&mut batch, &pool[row * 7..][..7]);
        }
        replay
            .update_with_noise(&batch, &noise[update * 4..(update + 1) * 4])
            .expect("dims");
    }
    assert_eq!(td3_flat(&replay), params(6));
    assert_ne!(params(6), params(0));
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("lockstep/params.json")).expect("written"),
    )
    .expect("json");
    assert_eq!(json["snapshots"], serde_json::json!([0, 1, 2, 3, 4, 6]));
    assert_eq!(json["tensors"][18]["name"], "qf_target.w1");
}

/// Every parameter of `td3`, in [`Td3::named_parameters`] order.
fn td3_flat(td3: &Td3) -> Vec<f32> {
    td3.named_parameters()
        .into_iter()
        .flat_map(|t| t.values)
        .collect()
}
