//! Cache files of built data (ATOG's stability cylinders and task domains, MMGPD's labelled
//! objects): a bincode file holding its layout version, the hash of the config that made it,
//! and the data. A file of another config or layout, or one that cannot be decoded, is an
//! error naming it; a missing file is `None` (build it).

use std::io::BufReader;
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A cache file that cannot be used, and what to do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CacheFileError {
    /// The file.
    pub path: std::path::PathBuf,
    /// What is wrong and what to do.
    pub problem: String,
}

impl std::fmt::Display for CacheFileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.problem)
    }
}

impl std::error::Error for CacheFileError {}

fn failure(path: &Path) -> impl Fn(String) -> CacheFileError + '_ {
    |problem| CacheFileError {
        path: path.to_path_buf(),
        problem,
    }
}

#[derive(Serialize)]
struct Written<'a, T> {
    format: u32,
    key: &'a str,
    data: &'a T,
}

#[derive(serde::Deserialize)]
struct Read<T> {
    format: u32,
    key: String,
    data: T,
}

/// Reads `path` if it exists; it must hold layout `format` and config hash `key`. `what`
/// names the data in the error's advice ("delete it to rebuild {what}").
pub fn read_cache<T: DeserializeOwned>(
    path: &Path,
    format: u32,
    key: &str,
    what: &str,
) -> Result<Option<T>, CacheFileError> {
    let Ok(file) = std::fs::File::open(path) else {
        return Ok(None);
    };
    let fail = failure(path);
    let cache: Read<T> = bincode::serde::decode_from_std_read(
        &mut BufReader::new(file),
        bincode::config::standard(),
    )
    .map_err(|e| {
        fail(format!(
            "cannot be decoded ({e}); delete it to rebuild {what}"
        ))
    })?;
    if cache.format != format || cache.key != key {
        return Err(fail(
            "was written for another config or format; delete it to rebuild".into(),
        ));
    }
    Ok(Some(cache.data))
}

/// Writes `data` to `path` (its folder created) whole, with [`crate::fs::write_atomic`]:
/// a killed build or a crash never leaves half a file under the name.
pub fn write_cache<T: Serialize>(
    path: &Path,
    format: u32,
    key: &str,
    data: &T,
) -> Result<(), CacheFileError> {
    let fail = failure(path);
    let bytes =
        bincode::serde::encode_to_vec(Written { format, key, data }, bincode::config::standard())
            .map_err(|e| fail(format!("cannot be encoded: {e}")))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| fail(format!("cannot be written: {e}")))?;
    }
    crate::fs::write_atomic(path, &bytes).map_err(|e| fail(format!("cannot be written: {e}")))
}

/// The data of `path` if it holds layout `format` and config hash `key` (`true`: from the
/// cache), else `build()`'s, written there before it is returned (`false`). `what` names the
/// data in a bad file's error.
pub fn load_or_build<T, E>(
    path: &Path,
    format: u32,
    key: &str,
    what: &str,
    build: impl FnOnce() -> Result<T, E>,
) -> Result<(T, bool), E>
where
    T: Serialize + DeserializeOwned,
    E: From<CacheFileError>,
{
    if let Some(data) = read_cache(path, format, key, what)? {
        return Ok((data, true));
    }
    let data = build()?;
    write_cache(path, format, key, &data)?;
    Ok((data, false))
}
