//! Free disk space, checked before writing outputs whose size is known up front.

use std::path::Path;

use crate::error::IoError;

/// An upper bound of the size of a PNG of `width x height` pixels of
/// `bytes_per_pixel` bytes, whatever the content: the raw bytes, one filter
/// byte per row, 0.1 % for deflate's stored blocks and 1 KiB of chunks.
pub fn png_size_bound(width: u32, height: u32, bytes_per_pixel: u32) -> u64 {
    let raw = u64::from(width) * u64::from(height) * u64::from(bytes_per_pixel);
    raw + u64::from(height) + raw / 1000 + 1024
}

/// Free bytes available to this user on the file system that holds `path` (or
/// its nearest existing ancestor, as the output usually does not exist yet).
#[cfg(unix)]
pub fn free_bytes(path: &Path) -> Result<u64, IoError> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let abs = crate::staged::absolute(path);
    let mut probe = abs.as_path();
    while !probe.exists() {
        probe = match probe.parent() {
            Some(parent) => parent,
            None => break,
        };
    }
    let c_path = CString::new(probe.as_os_str().as_bytes()).map_err(|_| {
        IoError::io(
            "query free space of",
            probe,
            std::io::Error::from(std::io::ErrorKind::InvalidInput),
        )
    })?;
    // SAFETY: statvfs fills the zeroed struct we own from a NUL-terminated path.
    let mut stat: libc::statvfs = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::statvfs(c_path.as_ptr(), &mut stat) };
    if rc != 0 {
        return Err(IoError::io(
            "query free space of",
            probe,
            std::io::Error::last_os_error(),
        ));
    }
    Ok(stat.f_bavail as u64 * stat.f_frsize as u64)
}

/// Without statvfs the check cannot be made; report unlimited space.
#[cfg(not(unix))]
pub fn free_bytes(_path: &Path) -> Result<u64, IoError> {
    Ok(u64::MAX)
}

/// Refuses with [`IoError::NoSpace`] unless `needed_bytes` plus a margin (5 %
/// of the need and at least 64 MiB, for the file system's own overhead and
/// everything else that runs) is free where `path` will be written.
pub fn ensure_free(path: &Path, needed_bytes: u64) -> Result<(), IoError> {
    let free = free_bytes(path)?;
    if needed_bytes.saturating_add(margin(needed_bytes)) > free {
        return Err(IoError::NoSpace {
            needed_bytes,
            free_bytes: free,
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

fn margin(needed_bytes: u64) -> u64 {
    (needed_bytes / 20).max(64 << 20)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_space_is_found_through_missing_folders() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("a").join("b");
        let free = free_bytes(&missing).unwrap();
        assert!(free > 0);
        ensure_free(&missing, 1).unwrap();
        // More than the whole disk can hold is refused, with both figures.
        let err = ensure_free(&missing, u64::MAX / 2).unwrap_err();
        match &err {
            IoError::NoSpace { free_bytes, .. } => assert!(*free_bytes > 0 && free > 0),
            other => panic!("{other}"),
        }
        // u64::MAX / 2 = 2^63 B = 2^23 TiB
        assert!(
            err.to_string().contains("needs about 8388608.0 TiB"),
            "{err}"
        );
    }

    #[test]
    fn the_margin_is_five_percent_with_a_floor() {
        assert_eq!(margin(0), 64 << 20);
        // 20 GiB * 5 % = 1 GiB
        assert_eq!(margin(20 << 30), 1 << 30);
    }
}
