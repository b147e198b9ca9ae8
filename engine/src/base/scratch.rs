//! Temporary directories that an interrupt must not leave behind. The CLI's SIGINT/SIGTERM
//! handler ends the process at once (every workspace write is atomic, so that is safe), which
//! skips the destructors of `tempfile::TempDir`: directories registered here (the fresh store
//! of `verify --rerun`, the restore directory of `run --from-archive`, the scratch directory
//! of a running `command` stage) are removed by [`remove_all`] before it exits.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

static REGISTERED: Mutex<Vec<(u64, PathBuf)>> = Mutex::new(Vec::new());
static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Records that an interrupt arrived (the handler calls it first): a command that finishes
/// while the handler is still cleaning up then ends with the interrupt's exit code too.
pub fn mark_interrupted() {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Whether [`mark_interrupted`] was called.
pub fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// Keeps `dir` registered until dropped (drop it before the directory itself goes, or
/// together with it: removing it twice is harmless).
#[must_use = "the directory is unregistered when the guard is dropped"]
pub struct Registered(u64);

/// Registers `dir` for removal by [`remove_all`].
pub fn register(dir: &Path) -> Registered {
    let id = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut r = REGISTERED.lock().unwrap_or_else(|p| p.into_inner());
    r.push((id, dir.to_path_buf()));
    Registered(id)
}

impl Drop for Registered {
    fn drop(&mut self) {
        let mut r = REGISTERED.lock().unwrap_or_else(|p| p.into_inner());
        r.retain(|(id, _)| *id != self.0);
    }
}

/// Removes every registered directory (best effort) and forgets them. Called from the
/// interrupt handler just before the process exits (and by a command ending after an
/// interrupt: the lock is held while removing, so that call returns only once the
/// directories are gone).
pub fn remove_all() {
    let mut r = REGISTERED.lock().unwrap_or_else(|p| p.into_inner());
    for (_, d) in r.drain(..) {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registered_directories_are_removed_and_dropped_ones_are_not() {
        let kept = tempfile::tempdir().unwrap();
        let gone = tempfile::tempdir().unwrap();
        std::fs::write(gone.path().join("object"), b"x").unwrap();
        let g = register(kept.path());
        drop(g);
        let _h = register(gone.path());
        remove_all();
        assert!(kept.path().is_dir());
        assert!(!gone.path().exists());
    }
}
