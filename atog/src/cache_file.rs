//! The crate's cache files (stability-dataset cylinders, task domains): a bincode file holding
//! its layout version, the hash of the config that made it, and the data. A file of another
//! config or layout, or one that cannot be decoded, is an error naming it; a missing file is
//! `None` (build it).

use std::io::BufReader;
use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::AtogError;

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
pub(crate) fn read_cache<T: DeserializeOwned>(
    path: &Path,
    format: u32,
    key: &str,
    what: &str,
) -> Result<Option<T>, AtogError> {
    let Ok(file) = std::fs::File::open(path) else {
        return Ok(None);
    };
    let fail = AtogError::file(path);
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

/// Writes `data` to `path` (its folder created) whole, with [`garla_support::fs::write_atomic`]:
/// a killed build or a crash never leaves half a file under the name.
pub(crate) fn write_cache<T: Serialize>(
    path: &Path,
    format: u32,
    key: &str,
    data: &T,
) -> Result<(), AtogError> {
    let fail = AtogError::file(path);
    let bytes =
        bincode::serde::encode_to_vec(Written { format, key, data }, bincode::config::standard())
            .map_err(|e| fail(format!("cannot be encoded: {e}")))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| fail(format!("cannot be written: {e}")))?;
    }
    garla_support::fs::write_atomic(path, &bytes)
        .map_err(|e| fail(format!("cannot be written: {e}")))
}
