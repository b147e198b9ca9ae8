//! Temporary directories that an interrupt must not leave behind. The CLI's SIGINT/SIGTERM
//! handler ends the process at once (every workspace write is atomic, so that is safe), which
//! skips the destructors of `tempfile::TempDir`: directories registered here (the fresh store
//! of `verify --rerun`, the restore directory of `run --from-archive`, the scratch directory
//! of a running `command` stage) are removed by [`remove_all`] before it exits.
//!
//! A run's stages take their scratch directories from a [`ScratchPool`]: a directory is made
//! once per worker (or once for the instances run inline) and emptied between stages instead
//! of being created and removed for each (on ext4 a `mkdir` and `rmdir` pair per directory
//! cost more than the unlinks of the files in it). What a stage sees is what a fresh
//! directory would hold: nothing but the empty directories it asked for ([`ScratchPool::take`]).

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

/// Scratch directories reused by the stages of one run: each is emptied when it is taken
/// again, and all are removed when the pool is dropped (and by [`remove_all`] on an
/// interrupt, since each stays registered while the pool holds it).
#[derive(Default)]
pub struct ScratchPool {
    free: Mutex<Vec<Pooled>>,
}

/// A pooled directory and what it held when it was given back.
struct Pooled {
    dir: tempfile::TempDir,
    _registered: Registered,
    /// Its device and inode when it was made: a directory found at its path with another
    /// identity (a command replaced it, or put a symlink there) is never emptied or reused.
    identity: (u64, u64),
}

/// A scratch directory lent to one stage: given back to its pool when dropped (or removed,
/// when it came from no pool).
pub struct ScratchLease<'p> {
    pool: Option<&'p ScratchPool>,
    dir: Option<Pooled>,
}

impl ScratchLease<'_> {
    pub fn path(&self) -> &Path {
        self.dir.as_ref().map_or(Path::new(""), |d| d.dir.path())
    }
}

impl Drop for ScratchLease<'_> {
    fn drop(&mut self) {
        if let (Some(pool), Some(dir)) = (self.pool, self.dir.take()) {
            pool.free
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push(dir);
        }
    }
}

impl ScratchPool {
    pub fn new() -> ScratchPool {
        ScratchPool::default()
    }

    /// A directory holding nothing but the empty directories `dirs` (relative paths; a
    /// parent before its children is not required): one of the pool's, emptied, or a new
    /// one named `PREFIX…` in the temp directory.
    pub fn take(&self, prefix: &str, dirs: &[PathBuf]) -> std::io::Result<ScratchLease<'_>> {
        let reused = self.free.lock().unwrap_or_else(|p| p.into_inner()).pop();
        let dir = match reused {
            Some(d) => match emptied(d, dirs) {
                Some(d) => d,
                None => fresh(prefix, dirs)?,
            },
            None => fresh(prefix, dirs)?,
        };
        Ok(ScratchLease {
            pool: Some(self),
            dir: Some(dir),
        })
    }
}

/// A new directory holding only `dirs`, removed when the lease is dropped (no pool).
pub fn take_unpooled(prefix: &str, dirs: &[PathBuf]) -> std::io::Result<ScratchLease<'static>> {
    Ok(ScratchLease {
        pool: None,
        dir: Some(fresh(prefix, dirs)?),
    })
}

fn fresh(prefix: &str, dirs: &[PathBuf]) -> std::io::Result<Pooled> {
    let dir = tempfile::Builder::new().prefix(prefix).tempdir()?;
    let registered = register(dir.path());
    let identity = identity_of(dir.path())
        .ok_or_else(|| std::io::Error::other("the scratch directory vanished as it was made"))?;
    for d in dirs {
        std::fs::create_dir_all(dir.path().join(d))?;
    }
    Ok(Pooled {
        dir,
        _registered: registered,
        identity,
    })
}

/// The device and inode of `path` if it is a directory itself (not a symlink to one).
fn identity_of(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::symlink_metadata(path).ok()?;
    m.is_dir().then(|| (m.dev(), m.ino()))
}

/// `d` emptied but for the empty directories `dirs`, or None when that failed (something in
/// it could not be removed, or it is no longer the directory the pool made): such a
/// directory is dropped (removed as far as it can be) and never lent again.
fn emptied(d: Pooled, dirs: &[PathBuf]) -> Option<Pooled> {
    if identity_of(d.dir.path()) != Some(d.identity) {
        // Not ours any more: leave whatever is at the path alone.
        let _ = d.dir.keep();
        return None;
    }
    let mut keep: std::collections::BTreeSet<PathBuf> = std::collections::BTreeSet::new();
    for dir in dirs {
        // Every ancestor of a kept directory is kept too.
        for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
            keep.insert(a.to_path_buf());
        }
    }
    let mut found = std::collections::BTreeSet::new();
    empty_keeping(d.dir.path(), Path::new(""), &keep, &mut found).ok()?;
    // In path order, so a parent is made before its children.
    for missing in keep.difference(&found) {
        std::fs::create_dir(d.dir.path().join(missing)).ok()?;
    }
    Some(d)
}

/// Removes everything under `dir` (at `rel` inside the scratch directory) except the
/// directories in `keep`, which are emptied the same way and recorded in `found`. Entries
/// are judged by their own type (`d_type`, no `stat`): a symlink is removed, never followed.
fn empty_keeping(
    dir: &Path,
    rel: &Path,
    keep: &std::collections::BTreeSet<PathBuf>,
    found: &mut std::collections::BTreeSet<PathBuf>,
) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        let child = rel.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            if keep.contains(&child) {
                empty_keeping(&path, &child, keep, found)?;
                found.insert(child);
            } else {
                std::fs::remove_dir_all(&path)?;
            }
        } else {
            std::fs::remove_file(&path)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn listing(root: &Path) -> Vec<String> {
        let mut v: Vec<String> = walk(root, root);
        v.sort();
        v
    }

    fn walk(root: &Path, dir: &Path) -> Vec<String> {
        let mut v = Vec::new();
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let rel = e.path().strip_prefix(root).unwrap().display().to_string();
            if e.file_type().unwrap().is_dir() {
                v.push(format!("{rel}/"));
                v.extend(walk(root, &e.path()));
            } else {
                v.push(rel);
            }
        }
        v
    }

    #[test]
    fn a_reused_directory_holds_nothing_of_the_stage_before() {
        let pool = ScratchPool::new();
        let dirs = |v: &[&str]| v.iter().map(PathBuf::from).collect::<Vec<_>>();
        let first = pool
            .take("pool-test-", &dirs(&["outputs", "inputs/a"]))
            .unwrap();
        let root = first.path().to_path_buf();
        assert_eq!(listing(&root), ["inputs/", "inputs/a/", "outputs/"]);
        // What a stage leaves: inputs (read-only), outputs, files and directories of its
        // own, a symlink to a directory outside that must not be followed.
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(outside.path().join("keep.txt"), b"x").unwrap();
        std::fs::write(root.join("inputs/a/in.txt"), b"1").unwrap();
        let mut ro = std::fs::metadata(root.join("inputs/a/in.txt"))
            .unwrap()
            .permissions();
        ro.set_readonly(true);
        std::fs::set_permissions(root.join("inputs/a/in.txt"), ro).unwrap();
        std::fs::write(root.join("outputs/out.txt"), b"2").unwrap();
        std::fs::create_dir_all(root.join(".cache/deep/er")).unwrap();
        std::fs::write(root.join(".cache/deep/er/f"), b"3").unwrap();
        std::fs::write(root.join("loose"), b"4").unwrap();
        std::os::unix::fs::symlink(outside.path(), root.join("outputs/link")).unwrap();
        drop(first);
        // Taken again with other directories: the same directory, holding only those.
        let second = pool
            .take("pool-test-", &dirs(&["outputs", "inputs/b"]))
            .unwrap();
        assert_eq!(second.path(), root);
        assert_eq!(listing(&root), ["inputs/", "inputs/b/", "outputs/"]);
        assert!(outside.path().join("keep.txt").exists());
        drop(second);
        let third = pool.take("pool-test-", &[]).unwrap();
        assert!(listing(&root).is_empty());
        // A second lease while one is out is another directory.
        let other = pool.take("pool-test-", &[]).unwrap();
        assert_ne!(other.path(), root);
        let other_root = other.path().to_path_buf();
        drop((third, other));
        drop(pool);
        assert!(!root.exists() && !other_root.exists());
    }

    #[test]
    fn a_directory_replaced_by_a_symlink_is_left_alone_and_not_reused() {
        let pool = ScratchPool::new();
        let lease = pool.take("pool-test-", &[]).unwrap();
        let root = lease.path().to_path_buf();
        drop(lease);
        let elsewhere = tempfile::tempdir().unwrap();
        std::fs::write(elsewhere.path().join("precious"), b"x").unwrap();
        std::fs::remove_dir(&root).unwrap();
        std::os::unix::fs::symlink(elsewhere.path(), &root).unwrap();
        let next = pool.take("pool-test-", &[]).unwrap();
        assert_ne!(next.path(), root);
        assert!(elsewhere.path().join("precious").exists());
        std::fs::remove_file(&root).unwrap();
        // Without a pool the directory goes when the lease does.
        let alone = take_unpooled("pool-test-", &[PathBuf::from("outputs")]).unwrap();
        let p = alone.path().to_path_buf();
        assert!(p.join("outputs").is_dir());
        drop(alone);
        assert!(!p.exists());
    }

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
