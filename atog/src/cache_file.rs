//! The crate's cache files (stability-dataset cylinders, task domains): a bincode file holding
//! its layout version, the hash of the config that made it, and the data. A file of another
//! config or layout, or one that cannot be decoded, is an error naming it; a missing file is
//! `None` (build it).

use std::io::{BufReader, BufWriter};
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
    let cache: Read<T> = bincode::serde::decode_from_std_read(
        &mut BufReader::new(file),
        bincode::config::standard(),
    )
    .map_err(|e| AtogError::Cache {
        path: path.to_path_buf(),
        problem: format!("cannot be decoded ({e}); delete it to rebuild {what}"),
    })?;
    if cache.format != format || cache.key != key {
        return Err(AtogError::Cache {
            path: path.to_path_buf(),
            problem: "was written for another config or format; delete it to rebuild".into(),
        });
    }
    Ok(Some(cache.data))
}

/// Writes `data` to `path` (its folder created), beside it first and then renamed, so a killed
/// build never leaves half a file under the name.
pub(crate) fn write_cache<T: Serialize>(
    path: &Path,
    format: u32,
    key: &str,
    data: &T,
) -> Result<(), AtogError> {
    let io = |e: std::io::Error| AtogError::Cache {
        path: path.to_path_buf(),
        problem: format!("cannot be written: {e}"),
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let partial = path.with_extension("partial");
    let file = std::fs::File::create(&partial).map_err(io)?;
    bincode::serde::encode_into_std_write(
        Written { format, key, data },
        &mut BufWriter::new(file),
        bincode::config::standard(),
    )
    .map_err(|e| AtogError::Cache {
        path: partial.clone(),
        problem: format!("cannot be encoded: {e}"),
    })?;
    std::fs::rename(&partial, path).map_err(io)
}
