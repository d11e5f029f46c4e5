//! Caching a candidate set on disk, keyed by a stable hash of what produced it.
//!
//! The key is FNV-1a (64-bit) over a format tag, the serialized config, the cloud's exact
//! coordinates (little-endian f64 bits), the seed and any caller bytes. Unlike
//! `DefaultHasher`, FNV-1a is fixed, so keys are stable across Rust versions and machines.

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use garla_support::hash::Fnv1a;
use serde::{Deserialize, Serialize};

use crate::candidate::CandidateSet;
use crate::cloud::PointCloud;
use crate::config::GenConfig;

/// Bumped whenever the file layout or the meaning of a candidate changes.
const FORMAT: u32 = 1;

/// The key a cache file is valid for; written as 16 hex digits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub struct CacheKey(pub u64);

impl CacheKey {
    /// The FNV-1a hash of `bytes` (e.g. the JSON of every setting a cached result depends
    /// on): stable across runs and platforms.
    pub fn of(bytes: &[u8]) -> Self {
        CacheKey(Fnv1a::of(bytes))
    }
}

impl fmt::Display for CacheKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

impl From<CacheKey> for String {
    fn from(k: CacheKey) -> Self {
        k.to_string()
    }
}

impl TryFrom<String> for CacheKey {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        u64::from_str_radix(&s, 16)
            .map(CacheKey)
            .map_err(|e| format!("bad cache key {s:?}: {e}"))
    }
}

/// The key for candidates generated from `cloud` with `config` and `seed`; `extra` lets the
/// caller mix in anything else the set depends on (e.g. the env config or IK settings).
pub fn cache_key(config: &GenConfig, cloud: &PointCloud, seed: u64, extra: &[u8]) -> CacheKey {
    let mut h = Fnv1a::new();
    h.write(b"garla-grasps candidates");
    h.write_u64(u64::from(FORMAT));
    let config_bytes = serde_json::to_vec(config).expect("a GenConfig always serializes");
    h.write_u64(config_bytes.len() as u64);
    h.write(&config_bytes);
    for list in [&cloud.points, &cloud.viewpoints] {
        h.write_u64(list.len() as u64);
        for p in list {
            p.iter().for_each(|c| h.write(&c.to_le_bytes()));
        }
    }
    h.write_u64(seed);
    h.write_u64(extra.len() as u64);
    h.write(extra);
    CacheKey(h.finish())
}

/// Why a cache file could not be written or used.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// There is no file at the path (generate the set and save it).
    #[error("no grasp candidate cache at {}", .path.display())]
    Missing {
        /// The path looked at.
        path: PathBuf,
    },
    /// Reading or writing failed.
    #[error("grasp candidate cache {}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a candidate cache of this format.
    #[error("grasp candidate cache {} is unreadable ({reason}); delete it to regenerate", .path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The file was written for another config, cloud or seed.
    #[error(
        "grasp candidate cache {} is from another config (its key is {found}, this config's is \
         {expected}); delete it or point the cache elsewhere to regenerate", .path.display()
    )]
    KeyMismatch {
        /// The file.
        path: PathBuf,
        /// The key asked for.
        expected: CacheKey,
        /// The key in the file.
        found: CacheKey,
    },
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CacheFile {
    format: u32,
    key: CacheKey,
    set: CandidateSet,
}

/// Writes `set` with `key` to `path` atomically ([`garla_support::fs::write_atomic`]: a
/// temporary file in the same folder, fsynced, renamed, the folder fsynced), creating the
/// folder if needed.
pub fn save_cache(path: &Path, key: CacheKey, set: &CandidateSet) -> Result<(), CacheError> {
    let io = |source| CacheError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(io)?;
    }
    let body = serde_json::to_vec_pretty(&CacheFile {
        format: FORMAT,
        key,
        set: set.clone(),
    })
    .expect("a CandidateSet always serializes");
    garla_support::fs::write_atomic(path, &body).map_err(io)
}

/// Reads the set at `path`, refusing it unless it was saved with `key`.
pub fn load_cache(path: &Path, key: CacheKey) -> Result<CandidateSet, CacheError> {
    let bytes = fs::read(path).map_err(|source| match source.kind() {
        std::io::ErrorKind::NotFound => CacheError::Missing {
            path: path.to_path_buf(),
        },
        _ => CacheError::Io {
            path: path.to_path_buf(),
            source,
        },
    })?;
    let corrupt = |reason: String| CacheError::Corrupt {
        path: path.to_path_buf(),
        reason,
    };
    let file: CacheFile = serde_json::from_slice(&bytes).map_err(|e| corrupt(e.to_string()))?;
    if file.format != FORMAT {
        return Err(corrupt(format!(
            "format {} where {FORMAT} is expected",
            file.format
        )));
    }
    if file.key != key {
        return Err(CacheError::KeyMismatch {
            path: path.to_path_buf(),
            expected: key,
            found: file.key,
        });
    }
    if file.set.candidates.is_empty() {
        return Err(corrupt("it holds no candidate".into()));
    }
    if let Some(w) = file.set.candidates.windows(2).find(|w| w[0].id >= w[1].id) {
        return Err(corrupt(format!(
            "ids are not increasing ({} then {})",
            w[0].id, w[1].id
        )));
    }
    Ok(file.set)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::generate_candidates;
    use crate::synthetic::noisy_cylinder;

    #[test]
    fn key_depends_on_every_input() {
        let (cloud, _) = noisy_cylinder(0.012, 0.13, 200, 0.0005, 1);
        let c = GenConfig::default();
        let k = cache_key(&c, &cloud, 3, b"");
        assert_eq!(k, cache_key(&c, &cloud, 3, b""));
        assert_ne!(k, cache_key(&c, &cloud, 4, b""));
        assert_ne!(k, cache_key(&c, &cloud, 3, b"door"));
        let c2 = GenConfig {
            grasp_depth: 0.011,
            ..c.clone()
        };
        assert_ne!(k, cache_key(&c2, &cloud, 3, b""));
        let mut cloud2 = cloud.clone();
        cloud2.points[7].x += 1e-12;
        assert_ne!(k, cache_key(&c, &cloud2, 3, b""));
    }

    #[test]
    fn cache_round_trips_and_refuses_another_key() {
        let (cloud, _) = noisy_cylinder(0.012, 0.13, 3000, 0.0005, 2);
        let config = GenConfig {
            num_centroids: 50,
            ..GenConfig::default()
        };
        let set = generate_candidates(&cloud, &config, 9).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub").join("door.json");
        let key = cache_key(&config, &cloud, 9, b"");
        save_cache(&path, key, &set).unwrap();
        assert_eq!(load_cache(&path, key).unwrap(), set, "exact round trip");
        // A set thinned by IK keeps its ids and round-trips too.
        let mut thinned = set.clone();
        thinned.retain(|c| c.id % 3 != 1);
        let ik_key = cache_key(&config, &cloud, 9, b"ik v1");
        save_cache(&path, ik_key, &thinned).unwrap();
        assert_eq!(load_cache(&path, ik_key).unwrap(), thinned);
        save_cache(&path, key, &set).unwrap();
        let other = cache_key(&config, &cloud, 10, b"");
        let err = load_cache(&path, other).unwrap_err();
        assert!(matches!(err, CacheError::KeyMismatch { .. }), "{err}");
        let msg = err.to_string();
        assert!(
            msg.contains("door.json") && msg.contains("another config"),
            "{msg}"
        );
        // No temp file is left behind.
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("door.json")]);
    }

    #[test]
    fn missing_and_corrupt_files_are_typed_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("none.json");
        assert!(matches!(
            load_cache(&path, CacheKey(1)),
            Err(CacheError::Missing { .. })
        ));
        std::fs::write(&path, b"{\"format\": 1}").unwrap();
        assert!(matches!(
            load_cache(&path, CacheKey(1)),
            Err(CacheError::Corrupt { .. })
        ));
    }
}
