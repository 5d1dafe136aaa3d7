//! Ctrl-C (SIGINT), SIGTERM and SIGHUP remove every staged output before the
//! process exits with 130.
//!
//! [`install`] blocks the three signals in the calling thread, which every
//! thread spawned afterwards inherits, and starts one thread that waits for them
//! with `sigwait`: the cleanup then runs as ordinary code, not in a signal
//! handler. Call it first in `main`, before any thread (rayon's pool included)
//! exists; a thread started earlier would still die on the default action and
//! leave the staged paths behind.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

static STAGED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Set by the signal thread before it removes the staged paths.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Whether a signal arrived and the cleanup has started (the process is about to
/// exit with 130).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// For a binary's error path: a command whose staged output the signal thread removed
/// under it fails too (a write into a vanished directory), and must not print that
/// error or exit with 1 before the cleanup ends. If a signal arrived, this waits for the
/// signal thread to exit the process with 130 (and exits with 130 itself after 10 s);
/// otherwise it returns at once.
pub fn exit_if_interrupted() {
    if !interrupted() {
        return;
    }
    std::thread::sleep(std::time::Duration::from_secs(10));
    std::process::exit(130);
}

/// Adds a temporary path to remove on interruption.
pub fn register(path: &Path) {
    let mut staged = STAGED.lock().unwrap_or_else(|e| e.into_inner());
    staged.push(path.to_path_buf());
}

/// Forgets a temporary path (committed or already removed).
pub fn unregister(path: &Path) {
    let mut staged = STAGED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(i) = staged.iter().rposition(|p| p == path) {
        staged.swap_remove(i);
    }
}

/// The registered temporary paths, oldest first (for tests and messages).
pub fn registered() -> Vec<PathBuf> {
    STAGED.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

/// Removes every registered temporary path and returns those removed. Worker
/// threads may still be writing into a staged directory (a file created between the
/// listing and the `rmdir` makes the removal fail), so each removal is retried for up
/// to 2 s; writers that check [`interrupted`] stop within one file.
pub fn remove_registered() -> Vec<PathBuf> {
    let paths = std::mem::take(&mut *STAGED.lock().unwrap_or_else(|e| e.into_inner()));
    let mut removed = Vec::new();
    for path in paths {
        for _ in 0..100 {
            if crate::staged::remove_path(&path).is_ok() && path.symlink_metadata().is_err() {
                removed.push(path.clone());
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
    removed
}

/// Installs the handler (see the module docs). Calling it twice is harmless.
#[cfg(unix)]
pub fn install() {
    use std::sync::Once;
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // SAFETY: plain libc calls on a zeroed, then initialised, signal set
        // owned by this frame; pthread_sigmask only changes this thread's mask.
        let set = unsafe {
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGINT);
            libc::sigaddset(&mut set, libc::SIGTERM);
            libc::sigaddset(&mut set, libc::SIGHUP);
            if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
                return;
            }
            set
        };
        let spawned = std::thread::Builder::new()
            .name("garm-signals".into())
            .spawn(move || {
                let mut signal: libc::c_int = 0;
                // SAFETY: `set` is an initialised signal set; sigwait writes the
                // received signal number into `signal`.
                let rc = unsafe { libc::sigwait(&set, &mut signal) };
                if rc != 0 {
                    return;
                }
                INTERRUPTED.store(true, Ordering::SeqCst);
                for path in remove_registered() {
                    eprintln!("interrupted: removed the unfinished {}", path.display());
                }
                eprintln!("interrupted");
                std::process::exit(130);
            });
        if spawned.is_err() {
            // No waiter thread: unblock again so that the signals still stop us.
            // SAFETY: as above.
            unsafe {
                libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
            }
        }
    });
}

/// Without Unix signals there is nothing to install; staged outputs are still
/// removed on error by their `Drop`.
#[cfg(not(unix))]
pub fn install() {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_signal_means_not_interrupted_and_no_wait() {
        let start = std::time::Instant::now();
        assert!(!interrupted());
        exit_if_interrupted();
        assert!(start.elapsed() < std::time::Duration::from_secs(1));
    }

    #[test]
    fn remove_registered_deletes_staged_directories_and_forgets_them() {
        let dir = tempfile::tempdir().unwrap();
        let staged = crate::Staged::dir(&dir.path().join("out"), false, &[]).unwrap();
        std::fs::write(staged.path().join("a"), b"x").unwrap();
        let temp = staged.path().to_path_buf();
        assert!(registered().contains(&temp));
        let removed = remove_registered();
        assert!(removed.contains(&temp));
        assert!(!temp.exists());
        assert!(!registered().contains(&temp));
        drop(staged); // dropping after the cleanup is harmless
    }
}
