//! Memory benchmark: 10^6 door-task transitions (observation 34, goal 2, action 6).
//!
//! Run with `cargo test --release -p garla-replay --test memory -- --ignored --nocapture`.

use garla_replay::{GoalStrategy, ReplayBuffer, ReplayConfig, ReplayDims};
use garla_types::{Episode, Transition};

fn rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn door_episode(id: usize, steps: usize) -> Episode {
    let obs = |t: usize| -> Vec<f32> { (0..34).map(|i| (id * 1000 + t + i) as f32).collect() };
    let goal = |t: usize| vec![t as f32 * 0.01, 0.0];
    Episode {
        transitions: (0..steps)
            .map(|t| Transition {
                observation: obs(t),
                achieved_goal: goal(t),
                desired_goal: vec![1.57, 0.5],
                action: vec![0.1; 6],
                reward: 0.0,
                next_observation: obs(t + 1),
                next_achieved_goal: goal(t + 1),
                terminated: false,
                truncated: t + 1 == steps,
                policy_version: 0,
            })
            .collect(),
    }
}

#[test]
#[ignore = "benchmark: allocates and fills ~190 MB"]
fn one_million_door_transitions_fit_in_half_a_gigabyte() {
    let steps = 100;
    let before = rss_bytes();
    let mut buf = ReplayBuffer::new(
        ReplayConfig {
            // 10^4 episodes of 100 steps take 101 rows each.
            capacity: 1_010_000,
            her: GoalStrategy::Final,
            seed: 0,
        },
        ReplayDims {
            obs_dim: 34,
            goal_dim: 2,
            action_dim: 6,
        },
    )
    .expect("valid config");
    for id in 0..10_000 {
        buf.insert_episode(&door_episode(id, steps))
            .expect("valid episode");
    }
    let after = rss_bytes();
    assert_eq!(buf.len(), 1_000_000);
    let bytes = buf.memory_bytes();
    println!(
        "replay: {} transitions in {} rows, storage {} bytes ({:.1} MB, {:.1} bytes/transition)",
        buf.len(),
        buf.capacity(),
        bytes,
        bytes as f64 / 1e6,
        bytes as f64 / buf.len() as f64
    );
    if let (Some(b), Some(a)) = (before, after) {
        println!(
            "process RSS grew by {} bytes ({:.1} MB)",
            a - b,
            (a - b) as f64 / 1e6
        );
    }
    assert!(bytes <= 500_000_000, "{bytes} bytes exceed 0.5 GB");
}
