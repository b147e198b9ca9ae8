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
//! directory would hold: nothing but the empty directories it asked for ([`ScratchPool::take`]),
//! and the read-only input files it asked for, which are kept from the stage before only
//! when they are still exactly what a fresh copy would be ([`ScratchPool::take_holding`]).

use std::collections::BTreeSet;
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
    /// The wanted files (see [`ScratchPool::take_holding`]) already in place, by path.
    held: BTreeSet<PathBuf>,
}

impl ScratchLease<'_> {
    pub fn path(&self) -> &Path {
        self.dir.as_ref().map_or(Path::new(""), |d| d.dir.path())
    }

    /// Whether the wanted file at `rel` is already there, read-only, with its bytes.
    pub fn holds(&self, rel: &Path) -> bool {
        self.held.contains(rel)
    }
}

/// A read-only file a stage wants in its scratch directory: its path there and its bytes.
pub type Wanted<'b> = (&'b Path, &'b [u8]);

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
        self.take_holding(prefix, dirs, &[])
    }

    /// [`ScratchPool::take`], keeping what the stage before left of the read-only files
    /// `files` the stage wants: a file at a wanted path is kept only if it is still a
    /// regular file of mode 0444 with one link and this user's, holding exactly the wanted bytes (read back
    /// and compared), so the stage finds what a fresh copy would hold; the lease says which
    /// ([`ScratchLease::holds`]) and the caller writes the others. The stages of a matrix
    /// read the same upstream output: each is then read, not unlinked and made again.
    pub fn take_holding(
        &self,
        prefix: &str,
        dirs: &[PathBuf],
        files: &[Wanted<'_>],
    ) -> std::io::Result<ScratchLease<'_>> {
        let reused = self.free.lock().unwrap_or_else(|p| p.into_inner()).pop();
        let (dir, held) = match reused.and_then(|d| emptied(d, dirs, files)) {
            Some(kept) => kept,
            None => (fresh(prefix, dirs)?, Default::default()),
        };
        Ok(ScratchLease {
            pool: Some(self),
            dir: Some(dir),
            held,
        })
    }
}

/// A new directory holding only `dirs`, removed when the lease is dropped (no pool).
pub fn take_unpooled(prefix: &str, dirs: &[PathBuf]) -> std::io::Result<ScratchLease<'static>> {
    Ok(ScratchLease {
        pool: None,
        dir: Some(fresh(prefix, dirs)?),
        held: Default::default(),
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

/// `d` emptied but for the empty directories `dirs` and the wanted `files` found intact (see
/// [`ScratchPool::take_holding`]; returned by path), or None when that failed (something in
/// it could not be removed, or it is no longer the directory the pool made): such a
/// directory is dropped (removed as far as it can be) and never lent again.
fn emptied(
    d: Pooled,
    dirs: &[PathBuf],
    files: &[Wanted<'_>],
) -> Option<(Pooled, BTreeSet<PathBuf>)> {
    if identity_of(d.dir.path()) != Some(d.identity) {
        // Not ours any more: leave whatever is at the path alone.
        let _ = d.dir.keep();
        return None;
    }
    let mut keep = Keep::default();
    for dir in dirs {
        // Every ancestor of a kept directory is kept too.
        for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
            keep.dirs.insert(a.to_path_buf());
        }
    }
    keep.files = files.iter().map(|(rel, _)| rel.to_path_buf()).collect();
    let mut found = Found::default();
    empty_keeping(d.dir.path(), Path::new(""), &keep, &mut found).ok()?;
    // In path order, so a parent is made before its children.
    for missing in keep.dirs.difference(&found.dirs) {
        std::fs::create_dir(d.dir.path().join(missing)).ok()?;
    }
    // Only now, with every other entry gone (a second link inside included), is a file
    // judged; one that is not intact goes too.
    let mut held = BTreeSet::new();
    for (rel, bytes) in files {
        if found.files.contains(*rel) {
            let path = d.dir.path().join(rel);
            if intact(&path, bytes) {
                held.insert(rel.to_path_buf());
            } else {
                std::fs::remove_file(&path).ok()?;
            }
        }
    }
    Some((d, held))
}

/// What emptying a scratch directory keeps: directories, and regular files to be judged.
#[derive(Default)]
struct Keep {
    dirs: BTreeSet<PathBuf>,
    files: BTreeSet<PathBuf>,
}

/// What emptying found of what it keeps.
#[derive(Default)]
struct Found {
    dirs: BTreeSet<PathBuf>,
    files: BTreeSet<PathBuf>,
}

/// Whether `path` is (not through a symlink) a regular file of mode 0444 with one link,
/// owned by this process's user, holding exactly `bytes`: one `fstat` of what was opened
/// and one read of one byte more than `bytes` (a regular file's read comes up short only at
/// its end), then one more only when that read filled the buffer.
fn intact(path: &Path, bytes: &[u8]) -> bool {
    use std::io::Read;
    use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
    let Ok(mut f) = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
    else {
        return false;
    };
    let Ok(m) = f.metadata() else {
        return false;
    };
    if !m.is_file() || m.mode() & 0o7777 != 0o444 || m.nlink() != 1 || m.uid() != euid() {
        return false;
    }
    if m.len() != bytes.len() as u64 {
        return false;
    }
    let mut held = vec![0u8; bytes.len() + 1];
    let mut filled = 0;
    while filled < held.len() {
        match f.read(&mut held[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return false,
        }
        if filled < held.len() {
            // Short: the end of the file (or of what it held when read).
            break;
        }
    }
    filled == bytes.len() && held[..filled] == *bytes
}

/// This process's effective user id (asked once: it does not change while a run goes on).
fn euid() -> u32 {
    static EUID: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    // SAFETY: geteuid(2) cannot fail.
    *EUID.get_or_init(|| unsafe { libc::geteuid() })
}

/// Removes everything under `dir` (at `rel` inside the scratch directory) except the
/// directories in `keep`, which are emptied the same way, and its regular files, both
/// recorded in `found`. Entries are judged by their own type (`d_type`, no `stat`): a
/// symlink is removed, never followed.
fn empty_keeping(dir: &Path, rel: &Path, keep: &Keep, found: &mut Found) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        let child = rel.join(entry.file_name());
        let t = entry.file_type()?;
        if t.is_dir() {
            if keep.dirs.contains(&child) {
                empty_keeping(&path, &child, keep, found)?;
                found.dirs.insert(child);
            } else {
                std::fs::remove_dir_all(&path)?;
            }
        } else if t.is_file() && keep.files.contains(&child) {
            found.files.insert(child);
        } else {
            std::fs::remove_file(&path)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Held by every test that makes registered directories: [`remove_all`] (tested below)
    /// removes every registered directory of the process, another test's included.
    static SERIAL: Mutex<()> = Mutex::new(());

    fn serial() -> std::sync::MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(|p| p.into_inner())
    }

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
        let _serial = serial();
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
    fn a_wanted_file_is_kept_only_if_intact() {
        let _serial = serial();
        use std::os::unix::fs::PermissionsExt;
        let pool = ScratchPool::new();
        let dirs = vec![PathBuf::from("outputs"), PathBuf::from("in")];
        let names = [
            "in/same",
            "in/edited",
            "in/writable",
            "in/linked",
            "in/link",
            "gone",
        ];
        let first = pool.take("pool-test-", &dirs).unwrap();
        let root = first.path().to_path_buf();
        let outside = tempfile::tempdir().unwrap();
        for n in &names[..4] {
            std::fs::write(root.join(n), b"abc").unwrap();
        }
        std::fs::write(root.join("in/edited"), b"abd").unwrap();
        std::fs::write(outside.path().join("t"), b"abc").unwrap();
        std::os::unix::fs::symlink(outside.path().join("t"), root.join("in/link")).unwrap();
        for n in ["in/same", "in/edited", "in/linked"] {
            let ro = std::fs::Permissions::from_mode(0o444);
            std::fs::set_permissions(root.join(n), ro).unwrap();
        }
        std::fs::hard_link(root.join("in/linked"), outside.path().join("second")).unwrap();
        drop(first);
        let wanted: Vec<Wanted<'_>> = names.iter().map(|n| (Path::new(*n), &b"abc"[..])).collect();
        let second = pool.take_holding("pool-test-", &dirs, &wanted).unwrap();
        assert_eq!(second.path(), root);
        let held: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| second.holds(Path::new(n)))
            .collect();
        assert_eq!(held, ["in/same"]);
        // What is not held is gone, for the stage to write; the symlink's target is untouched.
        assert_eq!(listing(&root), ["in/", "in/same", "outputs/"]);
        assert_eq!(std::fs::read(outside.path().join("t")).unwrap(), b"abc");
        assert_eq!(std::fs::read(root.join("in/same")).unwrap(), b"abc");
        drop(second);
        // A fresh directory holds nothing.
        let (a, b) = (
            pool.take("pool-test-", &dirs).unwrap(),
            pool.take_holding("pool-test-", &dirs, &wanted).unwrap(),
        );
        assert!(
            !b.holds(Path::new("in/same")),
            "{:?} {:?}",
            a.path(),
            b.path()
        );
    }

    #[test]
    fn a_directory_replaced_by_a_symlink_is_left_alone_and_not_reused() {
        let _serial = serial();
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
        let _serial = serial();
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
