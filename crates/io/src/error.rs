//! The errors of `garm-io`: lower-case, the path last.

use std::path::PathBuf;

/// What went wrong with an output path or an input's content.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The output exists and `force` was not given.
    #[error("refusing to overwrite (pass --force) {}", path.display())]
    Exists { path: PathBuf },
    /// The output and an input are the same path or one contains the other.
    #[error("output {} overlaps input {}", output.display(), input.display())]
    OverlapsInput { output: PathBuf, input: PathBuf },
    /// Two outputs of one command are the same path or one contains the other.
    #[error("outputs {} and {} overlap", first.display(), second.display())]
    OutputsOverlap { first: PathBuf, second: PathBuf },
    /// The output exists and is of the other kind (file vs directory).
    #[error("cannot replace a {existing} with a {wanted} at {}", path.display())]
    WrongKind {
        existing: &'static str,
        wanted: &'static str,
        path: PathBuf,
    },
    /// Not enough free space for an output whose size is known up front.
    #[error(
        "not enough free disk space: the output needs about {}, {} is free on {}",
        human_bytes(*needed_bytes),
        human_bytes(*free_bytes),
        path.display()
    )]
    NoSpace {
        needed_bytes: u64,
        free_bytes: u64,
        path: PathBuf,
    },
    /// A file system operation failed.
    #[error("cannot {action} {}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Another process is writing the same output ([`crate::OutputLock`]).
    #[error(
        "{holder} is writing this output (lock {}); wait for it to finish, or remove the lock if that process is gone: {}",
        lock.display(),
        path.display()
    )]
    Locked {
        holder: String,
        lock: PathBuf,
        path: PathBuf,
    },
    /// An image file whose bytes are not a format we decode.
    #[error("not a PNG or JPEG image ({found}) {}", path.display())]
    UnsupportedImage { found: String, path: PathBuf },
}

impl IoError {
    /// An [`IoError::Io`] for `action` on `path`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> IoError {
        IoError::Io {
            action,
            path: path.into(),
            source,
        }
    }
}

/// `1536` -> `1.5 KiB`, binary units, one decimal.
pub fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn human_bytes_uses_binary_units() {
        assert_eq!(human_bytes(0), "0 B");
        assert_eq!(human_bytes(1023), "1023 B");
        // 1536 / 1024 = 1.5
        assert_eq!(human_bytes(1536), "1.5 KiB");
        // 4.3e9 / 1024^3 = 4.0047 -> 4.0 GiB
        assert_eq!(human_bytes(4_300_000_000), "4.0 GiB");
    }
}
