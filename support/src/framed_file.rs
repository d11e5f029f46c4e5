//! Files of a network and what it was built with (ATOG's pre-trained branch, MMGPD's
//! detector): a magic string naming the kind of file, the header's length (u64, little
//! endian), the header (JSON: the shape and settings a loader checks) and the body (burn's
//! record bytes). Written whole or not at all.

use std::path::Path;

/// Writes `magic`, `header` and `body` to `path` (its folder created) atomically; the error
/// says what failed.
pub fn write_framed(path: &Path, magic: &[u8], header: &[u8], body: &[u8]) -> Result<(), String> {
    let mut bytes = Vec::with_capacity(magic.len() + 8 + header.len() + body.len());
    bytes.extend_from_slice(magic);
    bytes.extend_from_slice(&(header.len() as u64).to_le_bytes());
    bytes.extend_from_slice(header);
    bytes.extend_from_slice(body);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create its folder: {e}"))?;
    }
    crate::fs::write_atomic(path, &bytes).map_err(|e| format!("cannot be written: {e}"))
}

/// Splits a file's `bytes` into its header and body; `Err` says why they are not a file of
/// `magic`'s kind (`kind` names it: "is not {kind}").
pub fn split_framed<'a>(
    bytes: &'a [u8],
    magic: &[u8],
    kind: &str,
) -> Result<(&'a [u8], &'a [u8]), String> {
    let rest = bytes
        .strip_prefix(magic)
        .ok_or_else(|| format!("is not {kind}"))?;
    let (length, rest) = rest.split_at_checked(8).ok_or("is truncated")?;
    let length = u64::from_le_bytes(length.try_into().expect("8 bytes"));
    let length = usize::try_from(length).map_err(|_| "is truncated".to_string())?;
    rest.split_at_checked(length)
        .ok_or_else(|| "is truncated".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_reads_back_and_a_foreign_or_cut_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/f.bin");
        write_framed(&path, b"kind\n", b"{\"a\":1}", b"body").unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(
            split_framed(&bytes, b"kind\n", "a kind file").unwrap(),
            (&b"{\"a\":1}"[..], &b"body"[..])
        );
        assert_eq!(
            split_framed(&bytes, b"other", "an other file").unwrap_err(),
            "is not an other file"
        );
        assert_eq!(
            split_framed(&bytes[..10], b"kind\n", "a kind file").unwrap_err(),
            "is truncated"
        );
    }
}
