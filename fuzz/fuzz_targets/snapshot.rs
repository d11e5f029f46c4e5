//! Replay snapshots (`ReplayBuffer::read_snapshot_for`), what a resume streams from
//! `replay.bin`. A snapshot that loads must write one that loads and writes the same bytes.
#![no_main]

use garla_fuzz::replay::{config, dims, seeds};
use garla_replay::ReplayBuffer;
use libfuzzer_sys::fuzz_target;

/// The snapshot `buffer` writes.
fn snapshot(buffer: &ReplayBuffer) -> Vec<u8> {
    let mut bytes = Vec::new();
    buffer
        .write_snapshot(&mut bytes)
        .expect("a restored buffer writes");
    bytes
}

fuzz_target!(init: garla_fuzz::write_seeds(seeds), |data: &[u8]| {
    let mut reader = data;
    let Ok(buffer) = ReplayBuffer::read_snapshot_for(&mut reader, &config(), dims()) else {
        return;
    };
    let written = snapshot(&buffer);
    let again = ReplayBuffer::read_snapshot_for(&mut &written[..], &config(), dims())
        .expect("a written snapshot reads");
    assert_eq!(snapshot(&again), written, "a snapshot changed through a restore");
});
