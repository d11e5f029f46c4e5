use std::collections::BTreeSet;

use garla_types::{Episode, GoalReward, Transition};

use super::*;
use crate::Batch;

/// A 2-D goal, met within 0.15 in x and 0.05 in y.
struct Plane;

impl GoalReward for Plane {
    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
        let met =
            (achieved[0] - desired[0]).abs() < 0.15 && (achieved[1] - desired[1]).abs() < 0.05;
        if met { 1.0 } else { 0.0 }
    }
    fn goal_dim(&self) -> usize {
        2
    }
}

const DIMS: ReplayDims = ReplayDims {
    obs_dim: 3,
    goal_dim: 2,
    action_dim: 2,
};

/// Stored desired goals have x = 9, which no achieved goal reaches: a sampled goal with
/// x < 9 is a relabeled one.
const DESIRED_X: f32 = 9.0;

/// Byte offsets of header fields (after the 8-byte magic).
const OFF_CAPACITY: usize = 8;
const OFF_HER: usize = 16;
const OFF_OBS_DIM: usize = 29;
const OFF_WRITE: usize = 53;
const OFF_FILLED: usize = 69;
const OFF_TRANSITIONS: usize = 77;
const OFF_NUM_EPISODES: usize = 101;
const OFF_WORD_POS: usize = 149;
const HEADER_END: usize = 165;

const SECTIONS: [&str; 10] = [
    "magic",
    "header",
    "episodes",
    "observation",
    "achieved_goal",
    "desired_goal",
    "action",
    "reward",
    "terminated",
    "remaining",
];

const STRATEGIES: [GoalStrategy; 3] = [
    GoalStrategy::Final,
    GoalStrategy::Future { k: 4 },
    GoalStrategy::None,
];

/// Episode `id` of `steps` steps with distinct values everywhere.
fn episode(id: u32, steps: usize) -> Episode {
    let idf = id as f32;
    let obs = |t: usize| vec![idf, t as f32, (idf * 0.37 + t as f32).sin()];
    let achieved = |t: usize| vec![t as f32 * 0.1, idf * 0.01];
    let terminates = id.is_multiple_of(3);
    Episode {
        transitions: (0..steps)
            .map(|t| Transition {
                observation: obs(t),
                achieved_goal: achieved(t),
                desired_goal: vec![DESIRED_X, idf * 0.01],
                action: vec![(t as f32).cos(), -0.5 * idf],
                reward: -0.25 * t as f32,
                next_observation: obs(t + 1),
                next_achieved_goal: achieved(t + 1),
                terminated: terminates && t + 1 == steps,
                truncated: !terminates && t + 1 == steps,
                policy_version: u64::from(id),
            })
            .collect(),
    }
}

fn steps_of(id: u32) -> usize {
    2 + (id as usize * 7) % 5
}

fn buffer(capacity: usize, her: GoalStrategy) -> ReplayBuffer {
    ReplayBuffer::new(
        ReplayConfig {
            capacity,
            her,
            seed: 11,
        },
        DIMS,
    )
    .expect("valid config")
}

/// A 23-row buffer after 20 episodes of 3 to 7 rows (≈100 rows: it wrapped and evicted
/// several times), sampled in between so the RNG sits mid-block.
fn wrapped(her: GoalStrategy) -> ReplayBuffer {
    let mut buf = buffer(23, her);
    for id in 0..20 {
        buf.insert_episode(&episode(id, steps_of(id)))
            .expect("valid episode");
        if id % 3 == 2 {
            buf.sample(3, &Plane).expect("enough transitions");
        }
    }
    assert_eq!(buf.filled_rows, buf.capacity, "the ring wrapped");
    assert!(buf.episodes_inserted() > buf.num_episodes() as u64 + 5);
    assert_ne!(buf.write, 0);
    buf
}

fn snapshot(buf: &ReplayBuffer) -> Vec<u8> {
    let mut bytes = Vec::new();
    buf.write_snapshot(&mut bytes).expect("a Vec does not fail");
    bytes
}

fn restore(bytes: &[u8]) -> ReplayBuffer {
    ReplayBuffer::read_snapshot(&mut &bytes[..]).expect("a complete snapshot")
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn batch_bits(b: &Batch) -> Vec<u32> {
    let mut out = vec![b.size as u32, b.obs_width as u32, b.action_width as u32];
    for part in [&b.obs, &b.action, &b.reward, &b.next_obs, &b.terminated] {
        out.extend(bits(part));
    }
    out
}

/// Every field, arrays bit for bit (over the full capacity), and the RNG state.
fn assert_same_state(a: &ReplayBuffer, b: &ReplayBuffer) {
    assert_eq!(a.config, b.config);
    assert_eq!(a.dims, b.dims);
    assert_eq!(a.capacity, b.capacity);
    assert_eq!(bits(&a.observation), bits(&b.observation), "observation");
    assert_eq!(
        bits(&a.achieved_goal),
        bits(&b.achieved_goal),
        "achieved_goal"
    );
    assert_eq!(bits(&a.desired_goal), bits(&b.desired_goal), "desired_goal");
    assert_eq!(bits(&a.action), bits(&b.action), "action");
    assert_eq!(bits(&a.reward), bits(&b.reward), "reward");
    assert_eq!(a.terminated, b.terminated, "terminated");
    assert_eq!(a.remaining, b.remaining, "remaining");
    assert_eq!(a.episodes, b.episodes, "episode index");
    assert_eq!(
        (a.write, a.used_rows, a.filled_rows, a.transitions),
        (b.write, b.used_rows, b.filled_rows, b.transitions),
        "ring positions"
    );
    assert_eq!(a.len(), b.len());
    assert_eq!(a.num_episodes(), b.num_episodes());
    assert_eq!(a.episodes_inserted(), b.episodes_inserted());
    assert_eq!(a.transitions_inserted(), b.transitions_inserted());
    assert!(a.rng == b.rng, "RNG state");
    assert_eq!(a.rng.get_word_pos(), b.rng.get_word_pos());
    assert_eq!(
        a.memory_bytes(),
        b.memory_bytes(),
        "full capacity allocated"
    );
}

/// Samples `sizes` from both and checks the batches are bit-identical; returns how many
/// sampled transitions had a relabeled goal.
fn assert_same_samples(a: &mut ReplayBuffer, b: &mut ReplayBuffer, sizes: &[usize]) -> usize {
    let mut relabeled = 0;
    for (i, &n) in sizes.iter().enumerate() {
        let x = a.sample(n, &Plane).expect("enough transitions");
        let y = b.sample(n, &Plane).expect("enough transitions");
        assert_eq!(batch_bits(&x), batch_bits(&y), "sample {i} of {n}");
        relabeled += (0..n).filter(|r| x.obs[r * 5 + 3] < DESIRED_X).count();
    }
    relabeled
}

fn patched(bytes: &[u8], offset: usize, value: &[u8]) -> ReplayError {
    let mut b = bytes.to_vec();
    b[offset..offset + value.len()].copy_from_slice(value);
    ReplayBuffer::read_snapshot(&mut b.as_slice()).expect_err("a corrupt snapshot")
}

fn assert_inconsistent(err: &ReplayError, needle: &str) {
    let ReplayError::SnapshotInconsistent { problem } = err else {
        panic!("expected an inconsistent snapshot, got {err:?}");
    };
    assert!(problem.contains(needle), "`{needle}` not in: {problem}");
    assert!(err.to_string().contains("replay snapshot is inconsistent"));
}

#[test]
fn round_trip_after_wrap_around_restores_every_field() {
    for her in STRATEGIES {
        let buf = wrapped(her);
        let restored = restore(&snapshot(&buf));
        assert_same_state(&buf, &restored);
        assert_eq!(restored.len(), buf.len());
        assert_eq!(restored.num_episodes(), buf.num_episodes());
        assert_eq!(restored.episodes_inserted(), 20);
        assert_eq!(
            restored.transitions_inserted(),
            (0..20).map(|id| steps_of(id) as u64).sum::<u64>()
        );
    }
}

#[test]
fn restored_buffer_samples_identical_batches() {
    for her in STRATEGIES {
        let mut original = wrapped(her);
        let mut restored = restore(&snapshot(&original));
        let relabeled = assert_same_samples(&mut original, &mut restored, &[5, 8, 1, 8, 3, 8, 8]);
        if her == GoalStrategy::None {
            assert_eq!(relabeled, 0);
        } else {
            assert!(relabeled > 5, "{her:?}: only {relabeled} relabeled");
        }
        assert_same_state(&original, &restored);
    }
}

#[test]
fn restored_buffer_accepts_inserts_identically() {
    for her in [GoalStrategy::Final, GoalStrategy::Future { k: 2 }] {
        let mut original = wrapped(her);
        let mut restored = restore(&snapshot(&original));
        for id in 100..106 {
            let ep = episode(id, 2 + id as usize % 5);
            let a = original.insert_episode(&ep).expect("valid");
            let b = restored.insert_episode(&ep).expect("valid");
            assert_eq!(a, b, "episode index");
            assert_same_state(&original, &restored);
            assert_same_samples(&mut original, &mut restored, &[4, 7]);
        }
        // A snapshot of the restored buffer is byte-identical to the original's.
        assert_eq!(snapshot(&original), snapshot(&restored));
    }
}

#[test]
fn partly_filled_and_empty_buffers_round_trip() {
    let mut buf = buffer(50, GoalStrategy::Future { k: 4 });
    buf.insert_episode(&episode(1, 4)).expect("valid");
    buf.insert_episode(&episode(2, 6)).expect("valid");
    buf.sample(2, &Plane).expect("enough");
    let bytes = snapshot(&buf);
    // Only the 12 filled rows are stored: 4 × (3 + 2 + 2 + 2 + 1) + 1 + 4 bytes each.
    assert_eq!(bytes.len(), HEADER_END + 16 * 2 + 12 * 45);
    let mut restored = restore(&bytes);
    assert_same_state(&buf, &restored);
    assert_eq!(
        restored.memory_bytes(),
        buffer(50, GoalStrategy::Final).memory_bytes()
    );
    assert_same_samples(&mut buf, &mut restored, &[6, 10, 1]);

    let mut empty = buffer(50, GoalStrategy::Final);
    let bytes = snapshot(&empty);
    assert_eq!(bytes.len(), HEADER_END);
    let mut restored = restore(&bytes);
    assert_same_state(&empty, &restored);
    assert!(restored.is_empty());
    assert_eq!(
        restored.sample(1, &Plane).expect_err("empty"),
        empty.sample(1, &Plane).expect_err("empty")
    );
    for id in 0..3 {
        let ep = episode(id, 5);
        assert_eq!(empty.insert_episode(&ep), restored.insert_episode(&ep));
    }
    assert_same_samples(&mut empty, &mut restored, &[3, 9]);
    assert_same_state(&empty, &restored);
}

#[test]
fn slow_interrupted_readers_restore_the_same_buffer_and_leave_what_follows() {
    /// Hands out 1 to 7 bytes per call and is interrupted every third call.
    struct Trickle<'a> {
        data: &'a [u8],
        calls: usize,
    }
    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            self.calls += 1;
            if self.calls.is_multiple_of(3) {
                return Err(ErrorKind::Interrupted.into());
            }
            let n = buf.len().min(self.calls % 7 + 1).min(self.data.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }
    let buf = wrapped(GoalStrategy::Future { k: 4 });
    let mut bytes = snapshot(&buf);
    bytes.extend_from_slice(b"next record");
    let mut reader = Trickle {
        data: &bytes,
        calls: 0,
    };
    let restored = ReplayBuffer::read_snapshot(&mut reader).expect("complete");
    assert_same_state(&buf, &restored);
    assert_eq!(reader.data, b"next record");
}

#[test]
fn rate_limiter_counters_round_trip_and_restore_the_same_decisions() {
    let config = RateLimiterConfig {
        samples_per_insert: 8.0,
        min_size_to_sample: 100,
        error_buffer: 64.0,
    };
    let drive = |limiter: &mut SampleToInsertRatio, ticks: u64| {
        for tick in 0..ticks {
            let n = 1 + tick % 4;
            if limiter.can_insert(n) {
                limiter.record_insert(n);
            }
            if tick.is_multiple_of(2) && limiter.can_sample(16) {
                limiter.record_sample(16);
            }
        }
    };
    let mut limiter = SampleToInsertRatio::new(config.clone()).expect("valid");
    drive(&mut limiter, 301);
    let counters = limiter.counters();
    assert_eq!(
        counters,
        RateLimiterCounters {
            inserts: limiter.inserts(),
            samples: limiter.samples(),
        }
    );
    assert!(counters.inserts > 100 && counters.samples > 0);

    let json = serde_json::to_string(&counters).expect("serializable");
    assert_eq!(
        json,
        format!(
            "{{\"inserts\":{},\"samples\":{}}}",
            counters.inserts, counters.samples
        )
    );
    let back: RateLimiterCounters = serde_json::from_str(&json).expect("deserializable");
    assert_eq!(back, counters);

    let mut restored = SampleToInsertRatio::restore(config.clone(), back).expect("valid");
    assert_eq!(restored, limiter);
    let ns = [0, 1, 3, 4, 16, 64, 256, 4096];
    let decisions = |l: &SampleToInsertRatio| -> Vec<(bool, bool)> {
        ns.iter()
            .map(|&n| (l.can_insert(n), l.can_sample(n)))
            .collect()
    };
    let d = decisions(&limiter);
    assert_eq!(decisions(&restored), d);
    assert!(d.iter().any(|p| p.0) && d.iter().any(|p| !p.0), "{d:?}");
    assert!(d.iter().any(|p| p.1) && d.iter().any(|p| !p.1), "{d:?}");
    drive(&mut limiter, 200);
    drive(&mut restored, 200);
    assert_eq!(restored, limiter);

    assert_eq!(
        SampleToInsertRatio::restore(config.clone(), RateLimiterCounters::default()),
        SampleToInsertRatio::new(config.clone())
    );
    let err = SampleToInsertRatio::restore(
        RateLimiterConfig {
            samples_per_insert: -1.0,
            ..config
        },
        counters,
    )
    .expect_err("invalid config");
    assert!(err.to_string().contains("samples_per_insert"), "{err}");
    assert!(serde_json::from_str::<RateLimiterCounters>("{\"inserts\":1}").is_err());
}

/// The ignored benchmark of a million-transition snapshot, with its door-task fixtures.
#[path = "snapshot_bench.rs"]
mod bench;

#[test]
fn mutated_snapshots_are_refused_or_restored_never_a_panic() {
    // 3,000 seeded mutations of a wrapped buffer's snapshot (forged lengths, counts, ring
    // positions, cuts, splices): each restores a buffer or is an error, and a restored one
    // passes the same consistency checks as any other (it samples without panicking).
    let valid = snapshot(&wrapped(GoalStrategy::Final));
    let mut mutator = garla_protocol::fuzz::Mutator::new(5);
    let mut refused = 0;
    for _ in 0..3_000 {
        let bytes = mutator.mutate(&valid);
        match ReplayBuffer::read_snapshot(&mut bytes.as_slice()) {
            Err(_) => refused += 1,
            Ok(mut restored) => {
                let _ = restored.sample(8, &Plane);
            }
        }
    }
    assert!(refused >= 1_000, "{refused} of 3,000 refused");
}

#[path = "snapshot_refusal_tests.rs"]
mod refused;
