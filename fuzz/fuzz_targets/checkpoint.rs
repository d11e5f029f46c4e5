//! Checkpoints: the learner's (`restore_bytes`, what `load_checkpoint` runs on a file's
//! bytes) and the classifier's (`restore_classifier_bytes`), both of which a resume reads
//! from a run folder.
#![no_main]

use garla_learner::Device;
use garla_learner::checkpoint::{restore_bytes, restore_classifier_bytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: garla_fuzz::write_seeds(garla_fuzz::learner::checkpoint_seeds), |data: &[u8]| {
    let device = Device::flex();
    let _ = restore_bytes(data, &device);
    let _ = restore_classifier_bytes(data, &device, "fuzz");
});
