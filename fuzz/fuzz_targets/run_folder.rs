//! A run folder's checkpoint (`RunFolder::read_checkpoint_dir`): the input is its
//! `state.json`, the other files exist (their bytes go to the `checkpoint` target's decoders).
#![no_main]

use std::path::Path;
use std::sync::OnceLock;

use garla_actors::run_folder::RunFolder;
use libfuzzer_sys::fuzz_target;

/// The checkpoint folder, made once in a private temporary folder.
fn folder() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().expect("a temporary folder");
        for name in ["learner.ckpt", "classifier.ckpt", "replay.bin"] {
            std::fs::write(dir.path().join(name), b"").expect("writes");
        }
        dir
    })
    .path()
}

fuzz_target!(init: garla_fuzz::write_seeds(garla_fuzz::text::state_seeds), |data: &[u8]| {
    let dir = folder();
    std::fs::write(dir.join("state.json"), data).expect("writes");
    if let Ok(files) = RunFolder::read_checkpoint_dir(dir) {
        let json = serde_json::to_vec(&files.counters).expect("counters serialize");
        let again: garla_actors::run_folder::RunCounters =
            serde_json::from_slice(&json).expect("written counters parse");
        assert_eq!(again, files.counters, "counters changed through state.json");
    }
});
