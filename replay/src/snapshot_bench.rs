//! Benchmark (ignored by default): snapshot of 10^6 door-task transitions, its size, write
//! and read times, and the restored buffer checked field by field against the original.
//!
//! Run with `cargo test --release -p garla-replay snapshot -- --ignored --nocapture`.

use std::time::Instant;

use garla_types::{Episode, GoalReward, Transition};

use super::*;

/// Episode `id` of the door task: observation 34, goal 2, action 6.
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

/// A 2-D door goal (hinge angle, handle), met within 0.1 on both.
struct Door;

impl GoalReward for Door {
    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
        let met = achieved
            .iter()
            .zip(desired)
            .all(|(a, d)| (a - d).abs() < 0.1);
        if met { 1.0 } else { 0.0 }
    }
    fn goal_dim(&self) -> usize {
        2
    }
}

#[test]
#[ignore = "benchmark: writes and reads a ~187 MB snapshot in the temporary directory"]
fn snapshot_of_a_million_door_transitions() {
    let door = ReplayDims {
        obs_dim: 34,
        goal_dim: 2,
        action_dim: 6,
    };
    let config = ReplayConfig {
        capacity: 1_010_000,
        her: GoalStrategy::Future { k: 4 },
        seed: 3,
    };
    let mut buf = ReplayBuffer::new(config, door).expect("valid config");
    for id in 0..10_000 {
        buf.insert_episode(&door_episode(id, 100))
            .expect("valid episode");
    }
    assert_eq!(buf.len(), 1_000_000);
    buf.sample(256, &Door).expect("enough");

    let path = std::env::temp_dir().join(format!(
        "garla-replay-snapshot-bench-{}.bin",
        std::process::id()
    ));
    let start = Instant::now();
    let mut file = std::fs::File::create(&path).expect("temporary file");
    buf.write_snapshot(&mut file).expect("written");
    let write = start.elapsed();
    file.sync_all().expect("synced");
    let write_synced = start.elapsed();
    drop(file);
    let size = std::fs::metadata(&path).expect("written file").len();

    let start = Instant::now();
    let mut file = std::fs::File::open(&path).expect("written file");
    let mut restored = ReplayBuffer::read_snapshot(&mut file).expect("complete");
    let read = start.elapsed();
    drop(file);
    std::fs::remove_file(&path).expect("removable");

    println!(
        "snapshot of {} door transitions ({} rows, {} episodes): {} bytes ({:.1} MB); \
         write {:.3} s ({:.3} s with sync_all), read {:.3} s (from the page cache), \
         write + read {:.3} s",
        buf.len(),
        buf.filled_rows,
        buf.num_episodes(),
        size,
        size as f64 / 1e6,
        write.as_secs_f64(),
        write_synced.as_secs_f64(),
        read.as_secs_f64(),
        (write + read).as_secs_f64()
    );
    assert_eq!(size, 165 + 16 * 10_000 + 1_010_000 * 185);
    assert_same_state(&buf, &restored);
    for _ in 0..3 {
        let a = buf.sample(256, &Door).expect("enough");
        let b = restored.sample(256, &Door).expect("enough");
        assert_eq!(batch_bits(&a), batch_bits(&b));
    }
}
