//! What the fuzz targets share: the receiver's side of each decoder (the small shapes a run
//! of the targets expects) and the valid encodings that seed each target's corpus.
//!
//! Seeds are made by the code that writes the format, not committed as binaries: when
//! `GARLA_FUZZ_SEEDS` names a folder, a target's libFuzzer initialisation ([`write_seeds`])
//! writes its seeds there before the corpus is read (scripts/fuzz.sh passes the corpus
//! folder), so they follow every change of a format.

pub mod envelope;
#[cfg(feature = "learner")]
pub mod learner;
pub mod replay;
#[cfg(feature = "runtime")]
pub mod text;

use std::path::Path;

/// The environment variable naming the folder a target writes its seeds into.
pub const SEEDS_ENV: &str = "GARLA_FUZZ_SEEDS";

/// Writes `seeds()` as files `seed-<i>` into the folder named by [`SEEDS_ENV`], if it is set
/// (the folder is created). Called from each target's `init`; does nothing otherwise, so a
/// crash's reproduction (`target artifact`) does not touch the corpus.
pub fn write_seeds(seeds: impl FnOnce() -> Vec<Vec<u8>>) {
    let Some(dir) = std::env::var_os(SEEDS_ENV) else {
        return;
    };
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir).expect("the seed folder can be created");
    for (i, seed) in seeds().into_iter().enumerate() {
        std::fs::write(dir.join(format!("seed-{i}")), seed).expect("a seed can be written");
    }
}
