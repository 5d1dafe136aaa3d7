//! Reading untrusted files with a size limit, so that an endless or absurd input
//! (`/dev/zero`, a disk image under a metadata file's name) is refused instead of
//! filling the memory.

use std::io::Read;
use std::path::Path;

/// The largest metadata file read (a config, `bundle.json`, a CTU annotation, a
/// checkpoint's `state.json`): 64 MiB, a thousand times the largest one written.
pub const METADATA_LIMIT_BYTES: u64 = 64 << 20;

/// The bytes of `path`, or an error of kind [`std::io::ErrorKind::FileTooLarge`] past
/// `limit` bytes. The size is counted as it is read, not trusted from the metadata, so
/// pipes and devices are bounded too.
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!(
                "larger than {}, the most read from a file of this kind",
                crate::error::human_bytes(limit)
            ),
        ));
    }
    Ok(bytes)
}

/// [`read_bounded`] as UTF-8 text (invalid UTF-8 is an error of kind `InvalidData`).
pub fn read_text_bounded(path: &Path, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, limit)?)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

/// [`read_text_bounded`] at [`METADATA_LIMIT_BYTES`].
pub fn read_metadata(path: &Path) -> std::io::Result<String> {
    read_text_bounded(path, METADATA_LIMIT_BYTES)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_over_the_limit_is_refused_and_one_at_it_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.json");
        std::fs::write(&path, "0123456789").unwrap();
        assert_eq!(read_text_bounded(&path, 10).unwrap(), "0123456789");
        let err = read_bounded(&path, 9).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::FileTooLarge);
        assert_eq!(
            err.to_string(),
            "larger than 9 B, the most read from a file of this kind"
        );
        std::fs::write(&path, [0xFF, 0xFE]).unwrap();
        assert_eq!(
            read_text_bounded(&path, 10).unwrap_err().kind(),
            std::io::ErrorKind::InvalidData
        );
    }

    #[cfg(unix)]
    #[test]
    fn an_endless_input_stops_at_the_limit() {
        let err = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::FileTooLarge);
    }
}
