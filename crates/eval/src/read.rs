//! Reading an input file with a size limit, so that an endless or absurd input (`/dev/zero`,
//! a wrong path to a disk image) is refused instead of filling the memory.

use std::path::Path;

use crate::error::EvalError;

/// The largest input file read, bytes (1 GiB: the per-anchor file of 10 000 images at
/// the paper's 12 x 12 grid is about 150 MB).
pub const MAX_INPUT_BYTES: u64 = 1 << 30;

/// The text of `path`, refused beyond `limit` bytes (read, not trusted from metadata, so
/// that pipes and devices are bounded too).
pub fn read_bounded(path: &Path, limit: u64) -> Result<String, EvalError> {
    garm_io::read::read_text_bounded(path, limit).map_err(|source| {
        if source.kind() == std::io::ErrorKind::FileTooLarge {
            EvalError::TooLarge {
                limit_bytes: limit,
                path: path.to_path_buf(),
            }
        } else {
            EvalError::Read {
                path: path.to_path_buf(),
                source,
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_over_the_limit_is_refused_and_one_at_it_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gt.json");
        std::fs::write(&path, "0123456789").unwrap();
        assert_eq!(read_bounded(&path, 10).unwrap(), "0123456789");
        let err = read_bounded(&path, 9).unwrap_err();
        assert!(
            matches!(err, EvalError::TooLarge { limit_bytes: 9, .. }),
            "{err}"
        );
        assert!(err.to_string().ends_with("gt.json"), "{err}");
    }

    #[cfg(unix)]
    #[test]
    fn an_endless_input_stops_at_the_limit() {
        let err = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert!(matches!(err, EvalError::TooLarge { .. }), "{err}");
    }
}
