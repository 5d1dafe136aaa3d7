//! Exclusive claims on an output path, so that two commands writing the same output cannot
//! mix their files or delete each other's: `NAME.lock` beside the output, created
//! atomically (`create_new`) and holding the owner's process id. A lock whose process is
//! gone (killed, crashed) is stale and taken over; dropping the claim removes it, and so
//! does Ctrl-C once [`crate::interrupt::install`] has run.
//!
//! The same module cleans up after dead writers: [`remove_dead_siblings`] removes the
//! `NAME.tmp-PID` leftovers of processes that no longer exist.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::IoError;
use crate::interrupt;

/// A held claim on one output path; released when dropped.
#[derive(Debug)]
pub struct OutputLock {
    lock: PathBuf,
    pid: u32,
}

/// The lock file of `target`: `NAME.lock` beside it.
pub fn lock_path(target: &Path) -> PathBuf {
    let mut name = target.file_name().unwrap_or_default().to_os_string();
    name.push(".lock");
    target.with_file_name(name)
}

impl OutputLock {
    /// Claims `target` for this process, taking over a stale lock. The parent folder must
    /// exist. Another live process's claim is an [`IoError::Locked`] naming it.
    pub fn acquire(target: &Path) -> Result<OutputLock, IoError> {
        let lock = lock_path(target);
        let pid = std::process::id();
        // Two tries: the second after removing a stale lock.
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&lock)
            {
                Ok(mut file) => {
                    interrupt::register(&lock);
                    let claim = OutputLock {
                        lock: lock.clone(),
                        pid,
                    };
                    file.write_all(format!("{pid}\n").as_bytes())
                        .map_err(|e| IoError::io("write lock", &lock, e))?;
                    return Ok(claim);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    match holder(&lock) {
                        // Being written by its creator this very moment, or held.
                        Holder::Unknown => return Err(locked(None, target, &lock)),
                        Holder::Process(owner) if owner == pid || alive(owner) => {
                            return Err(locked(Some(owner), target, &lock));
                        }
                        Holder::Process(_) => {
                            std::fs::remove_file(&lock)
                                .map_err(|e| IoError::io("remove stale lock", &lock, e))?;
                        }
                    }
                }
                Err(e) => return Err(IoError::io("create lock", &lock, e)),
            }
        }
        Err(locked(None, target, &lock))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.lock
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Only a lock that is still ours: never one a later process took over.
        if matches!(holder(&self.lock), Holder::Process(p) if p == self.pid) {
            let _ = std::fs::remove_file(&self.lock);
        }
        interrupt::unregister(&self.lock);
    }
}

fn locked(pid: Option<u32>, target: &Path, lock: &Path) -> IoError {
    IoError::Locked {
        holder: pid.map_or_else(|| "another process".to_string(), |p| format!("process {p}")),
        lock: lock.to_path_buf(),
        path: target.to_path_buf(),
    }
}

enum Holder {
    Process(u32),
    Unknown,
}

fn holder(lock: &Path) -> Holder {
    // A pid is a few bytes; anything longer is not one of our locks.
    crate::read::read_text_bounded(lock, 64)
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .map_or(Holder::Unknown, Holder::Process)
}

/// Whether a process with this id exists (on other systems than Unix: always true, so
/// that nothing is taken over or removed there).
pub fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        // SAFETY: signal 0 checks that the process exists and sends nothing.
        let status = unsafe { libc::kill(pid, 0) };
        status == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// The process id in a temporary sibling's name of `target`: `NAME.tmp-PID`,
/// `NAME.tmp-PID.old` or `STEM.tmp-PID.EXT` (the names [`crate::Staged`] uses).
fn temp_pid(target: &Path, sibling: &str) -> Option<u32> {
    let name = target.file_name()?.to_string_lossy().into_owned();
    let stem = target
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.clone());
    let ext = target.extension().map(|e| e.to_string_lossy().into_owned());
    let digits = |rest: &str| -> Option<u32> {
        let rest = rest.strip_suffix(".old").unwrap_or(rest);
        (!rest.is_empty() && rest.chars().all(|c| c.is_ascii_digit()))
            .then(|| rest.parse().ok())
            .flatten()
    };
    if let Some(rest) = sibling.strip_prefix(&format!("{name}.tmp-")) {
        return digits(rest);
    }
    let ext = ext?;
    let rest = sibling.strip_prefix(&format!("{stem}.tmp-"))?;
    digits(rest.strip_suffix(&format!(".{ext}"))?)
}

/// Removes the temporary siblings of `target` that processes which no longer exist left
/// behind (a `kill -9` mid-write), and returns what it removed. Call it while holding the
/// target's [`OutputLock`], so that no live writer's files can be among them.
pub fn remove_dead_siblings(target: &Path) -> Vec<PathBuf> {
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let Ok(entries) = std::fs::read_dir(&parent) else {
        return Vec::new();
    };
    let own = std::process::id();
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = temp_pid(target, &name) else {
            continue;
        };
        if pid != own && !alive(pid) {
            // Spelled as the target is (no `./` for a relative one).
            let path = target.with_file_name(&name);
            if crate::staged::remove_path(&path).is_ok() {
                removed.push(path);
            }
        }
    }
    removed.sort();
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pid no process has: above Linux's pid_max (4194304 at most).
    const DEAD_PID: u32 = 99_999_999;

    #[test]
    fn a_second_claim_is_refused_naming_the_holder_and_a_released_one_is_free() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("bundle");
        let first = OutputLock::acquire(&target).unwrap();
        assert_eq!(first.path(), dir.path().join("bundle.lock"));
        let err = OutputLock::acquire(&target).unwrap_err();
        assert!(matches!(err, IoError::Locked { .. }), "{err}");
        let text = err.to_string();
        assert!(
            text.contains(&format!("process {}", std::process::id())),
            "{text}"
        );
        assert!(text.ends_with("bundle"), "{text}");
        drop(first);
        assert!(!dir.path().join("bundle.lock").exists());
        OutputLock::acquire(&target).unwrap();
    }

    #[test]
    fn a_lock_of_a_dead_process_is_taken_over_and_not_removed_by_it() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.json");
        std::fs::write(lock_path(&target), format!("{DEAD_PID}\n")).unwrap();
        assert!(!alive(DEAD_PID));
        assert!(alive(std::process::id()));
        let claim = OutputLock::acquire(&target).unwrap();
        let text = std::fs::read_to_string(claim.path()).unwrap();
        assert_eq!(text.trim(), std::process::id().to_string());
        // A lock file being written by its creator (empty) is held, never taken over.
        drop(claim);
        std::fs::write(lock_path(&target), "").unwrap();
        let err = OutputLock::acquire(&target).unwrap_err();
        assert!(err.to_string().contains("another process"), "{err}");
    }

    #[test]
    fn temporary_names_give_their_pid() {
        let dir = Path::new("/x/bundle");
        assert_eq!(temp_pid(dir, "bundle.tmp-42"), Some(42));
        assert_eq!(temp_pid(dir, "bundle.tmp-42.old"), Some(42));
        assert_eq!(temp_pid(dir, "bundle.tmp-"), None);
        assert_eq!(temp_pid(dir, "bundle.tmp-4x"), None);
        assert_eq!(temp_pid(dir, "bundles.tmp-42"), None);
        let file = Path::new("/x/gt.json");
        assert_eq!(temp_pid(file, "gt.tmp-7.json"), Some(7));
        assert_eq!(temp_pid(file, "gt.tmp-7.png"), None);
    }

    #[test]
    fn leftovers_of_dead_processes_are_removed_and_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("bundle");
        let dead = dir.path().join(format!("bundle.tmp-{DEAD_PID}"));
        std::fs::create_dir_all(dead.join("images")).unwrap();
        let live = dir
            .path()
            .join(format!("bundle.tmp-{}", std::process::id()));
        std::fs::create_dir_all(&live).unwrap();
        let other = dir.path().join(format!("other.tmp-{DEAD_PID}"));
        std::fs::write(&other, "x").unwrap();
        assert_eq!(remove_dead_siblings(&target), vec![dead.clone()]);
        assert!(!dead.exists());
        assert!(live.exists(), "this process's own temporary is kept");
        assert!(
            other.exists(),
            "another output's temporary is not this target's"
        );
    }
}
