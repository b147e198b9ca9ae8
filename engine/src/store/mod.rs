//! What a workspace keeps on disk, below everything that plans or runs: the content-addressed
//! store of objects (this module), the run cache ([`runs`]), the stat cache ([`statcache`]),
//! the lock's format ([`lock`], [`key`]) and the lock files ([`locks`], [`references`]), the
//! workspace's layout ([`workspace`]) and its lock ([`wslock`]), and [`error::EngineError`],
//! the error every operation from here up ends with.
//!
//! The store under `<ws>/artifacts/`:
//!
//! - `objects/ab/cdef…`: artifact bytes by BLAKE3 digest, written to a temp file and renamed,
//!   so a kill at any moment leaves either nothing or a complete object. Every read re-hashes;
//!   a corrupt object is moved to `corrupt/` and reported, never used.
//! - `runs/ab/cdef….json`: the run cache, cache key → output digests and metrics, for every
//!   result ever computed (so reverting a param is a restore, not a recompute).
//! - `statcache`: (dev, inode, size, mtime_ns) → digest for input files and objects, so a
//!   no-op run costs a `stat` per file instead of a read.
//! - `tmp/`: temp files of interrupted writes, cleared at the start of each run.

pub mod error;
pub mod key;
pub mod lock;
pub mod locked;
pub mod locks;
pub mod references;
pub mod runs;
pub mod statcache;
pub mod tree;
pub mod workspace;
pub mod wslock;

use crate::base::canonical::Digest;
use statcache::{StatCache, StatKey};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("store object {digest} is missing ({path})")]
    Missing { digest: Digest, path: PathBuf },
    #[error(
        "store object {digest} is corrupt (its bytes hash to {actual}); moved to {quarantined}"
    )]
    Corrupt {
        digest: Digest,
        actual: Digest,
        quarantined: PathBuf,
    },
}

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The state of a store object as far as a cheap check can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectState {
    Ok,
    Missing,
    /// The object was re-hashed, did not match, and was quarantined.
    Corrupt,
}

/// An object being written piece by piece ([`Store::object_writer`]). Dropped without
/// [`ObjectWriter::finish`], or finished with the wrong bytes, it leaves nothing behind.
pub struct ObjectWriter<'a> {
    store: &'a Store,
    file: std::io::BufWriter<tempfile::NamedTempFile>,
    hasher: blake3::Hasher,
    len: u64,
}

impl Write for ObjectWriter<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.hasher.update(&buf[..n]);
        self.len += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl ObjectWriter<'_> {
    /// Stores what was written as object `expected` if it hashes to it, returning its
    /// length; else removes it and returns the digest it has.
    pub fn finish(self, expected: &Digest) -> Result<Result<u64, Digest>, StoreError> {
        let actual = Digest(*self.hasher.finalize().as_bytes());
        if actual != *expected {
            return Ok(Err(actual));
        }
        let tmp = self.file.into_inner().map_err(|e| StoreError::Io {
            path: self.store.root.join("tmp"),
            source: e.into_error(),
        })?;
        let path = self.store.object_path(expected);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        tmp.persist(&path).map_err(|e| StoreError::Io {
            path: path.clone(),
            source: e.error,
        })?;
        self.store.remember_size(expected, self.len);
        if let Ok(m) = std::fs::metadata(&path) {
            self.store
                .stat_cache()
                .remember(&path, &m, *expected, false);
        }
        Ok(Ok(self.len))
    }
}

/// The store of one workspace (or a temporary one for `verify --rerun`).
pub struct Store {
    root: PathBuf,
    /// Loaded on first use: a command that needs no content hash never reads it.
    stat: std::sync::OnceLock<std::sync::Mutex<StatCache>>,
    /// Object sizes seen in this process (objects are immutable: a digest has one size);
    /// its keys are also the objects a command's outcome rested on (see `crate::record::noop`).
    sizes: std::sync::Mutex<std::collections::HashMap<Digest, u64>>,
}

impl Store {
    /// Opens (without creating anything yet) the store rooted at `root`.
    pub fn open(root: &Path) -> Store {
        Store {
            root: root.to_path_buf(),
            stat: std::sync::OnceLock::new(),
            sizes: Default::default(),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn object_path(&self, d: &Digest) -> PathBuf {
        self.sharded_path("objects", d, "")
    }

    /// `ROOT/DIR/ab/cdef…SUFFIX` for digest `d` (`ab` its first two hex digits), built in
    /// one string (a run checks thousands of these).
    pub(crate) fn sharded_path(&self, dir: &str, d: &Digest, suffix: &str) -> PathBuf {
        let root = self.root.as_os_str();
        let mut buf = [0; 64];
        let hex = d.hex_str(&mut buf);
        let mut p = std::ffi::OsString::with_capacity(root.len() + dir.len() + 68 + suffix.len());
        p.push(root);
        if !root.is_empty() && !root.as_encoded_bytes().ends_with(b"/") {
            p.push("/");
        }
        p.push(dir);
        p.push("/");
        p.push(&hex[..2]);
        p.push("/");
        p.push(&hex[2..]);
        p.push(suffix);
        PathBuf::from(p)
    }

    /// [`Store::object_path`] relative to `objects/`.
    #[cfg(test)]
    pub(crate) fn object_rel(d: &Digest) -> String {
        let mut hex = d.hex();
        hex.insert(2, '/');
        hex
    }

    fn stat_cache(&self) -> std::sync::MutexGuard<'_, StatCache> {
        // A panic elsewhere cannot leave the cache logically broken; keep using it.
        self.stat
            .get_or_init(|| std::sync::Mutex::new(StatCache::load(&self.root.join("statcache"))))
            .lock()
            .unwrap_or_else(|p| p.into_inner())
    }

    /// Writes `bytes` to `path` atomically (temp file in the store's tmp/, then rename).
    pub fn write_atomic(&self, path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
        let tmp_dir = self.root.join("tmp");
        // The directories are made only when missing (a write into existing ones, the usual
        // case, costs no mkdir and stat of each).
        let temp = || {
            // 0666 filtered by the umask (tempfile's default 0600 would hide a shared store).
            tempfile::Builder::new()
                .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
                .tempfile_in(&tmp_dir)
        };
        let mut tmp = match temp() {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                std::fs::create_dir_all(&tmp_dir).map_err(io_err(&tmp_dir))?;
                temp()
            }
            r => r,
        }
        .map_err(io_err(&tmp_dir))?;
        tmp.write_all(bytes).map_err(io_err(tmp.path()))?;
        let tmp = match tmp.persist(path) {
            Err(e) if e.error.kind() == std::io::ErrorKind::NotFound => {
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent).map_err(io_err(parent))?;
                }
                e.file
            }
            Err(e) => {
                return Err(StoreError::Io {
                    path: path.to_path_buf(),
                    source: e.error,
                });
            }
            Ok(_) => return Ok(()),
        };
        tmp.persist(path).map_err(|e| StoreError::Io {
            path: path.to_path_buf(),
            source: e.error,
        })?;
        Ok(())
    }

    /// Stores `bytes`; returns their digest. An existing intact object is left alone.
    pub fn put(&self, bytes: &[u8]) -> Result<Digest, StoreError> {
        let d = Digest::of(bytes);
        let path = self.object_path(&d);
        if let Ok(m) = std::fs::metadata(&path)
            && m.len() == bytes.len() as u64
            && self.stat_cache().lookup(&path, &m) == Some(d)
        {
            self.remember_size(&d, m.len());
            return Ok(d);
        }
        self.write_atomic(&path, bytes)?;
        self.remember_size(&d, bytes.len() as u64);
        if let Ok(m) = std::fs::metadata(&path) {
            self.stat_cache().remember(&path, &m, d, false);
        }
        Ok(d)
    }

    /// A writer for an object whose bytes arrive in pieces (a download): they are hashed
    /// and written to a temp file in the store's tmp/ as they come, and become an object
    /// only through [`ObjectWriter::finish`], if they hash to what was expected.
    pub fn object_writer(&self) -> Result<ObjectWriter<'_>, StoreError> {
        let tmp_dir = self.root.join("tmp");
        std::fs::create_dir_all(&tmp_dir).map_err(io_err(&tmp_dir))?;
        let tmp = tempfile::Builder::new()
            .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
            .tempfile_in(&tmp_dir)
            .map_err(io_err(&tmp_dir))?;
        Ok(ObjectWriter {
            store: self,
            file: std::io::BufWriter::new(tmp),
            hasher: blake3::Hasher::new(),
            len: 0,
        })
    }

    /// Reads an object and re-hashes it; a corrupt object is quarantined and reported.
    pub fn get(&self, d: &Digest) -> Result<Vec<u8>, StoreError> {
        let path = self.object_path(d);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(StoreError::Missing { digest: *d, path });
            }
            Err(e) => return Err(StoreError::Io { path, source: e }),
        };
        let actual = Digest::of(&bytes);
        if actual != *d {
            let quarantined = self.quarantine(&path, d);
            return Err(StoreError::Corrupt {
                digest: *d,
                actual,
                quarantined,
            });
        }
        self.remember_size(d, bytes.len() as u64);
        if let Ok(m) = std::fs::metadata(&path) {
            self.stat_cache().remember(&path, &m, *d, false);
        }
        Ok(bytes)
    }

    fn quarantine(&self, path: &Path, d: &Digest) -> PathBuf {
        let dir = self.root.join("corrupt");
        let target = dir.join(d.hex());
        let _ = std::fs::create_dir_all(&dir);
        if std::fs::rename(path, &target).is_err() {
            let _ = std::fs::remove_file(path);
        }
        self.stat_cache().forget(path);
        target
    }

    /// Cheap check: present, and either its stat identity matches the last verified one or a
    /// re-hash succeeds. `full` always re-hashes.
    pub fn check(&self, d: &Digest, full: bool) -> ObjectState {
        let path = self.object_path(d);
        let Ok(m) = std::fs::metadata(&path) else {
            return ObjectState::Missing;
        };
        self.remember_size(d, m.len());
        if !full && self.stat_cache().lookup(&path, &m) == Some(*d) {
            return ObjectState::Ok;
        }
        match self.get(d) {
            Ok(_) => ObjectState::Ok,
            Err(StoreError::Corrupt { .. }) => ObjectState::Corrupt,
            Err(_) => ObjectState::Missing,
        }
    }

    /// The stat identity of object `d` if it is present with the identity it was last
    /// verified at (no re-hash, no quarantine: anything else is for [`Store::check`] to
    /// judge).
    pub(crate) fn verified_stat(&self, d: &Digest) -> Option<StatKey> {
        let path = self.object_path(d);
        let m = std::fs::metadata(&path).ok()?;
        (self.stat_cache().lookup(&path, &m) == Some(*d)).then(|| StatKey::of(&m))
    }

    /// The size of object `d` in bytes: as last seen by [`Store::check`] or [`Store::put`]
    /// in this process (a run record lists thousands of outputs, each checked moments
    /// before), else from the file system; `None` if it is not there.
    pub fn object_size(&self, d: &Digest) -> Option<u64> {
        let known = self
            .sizes
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get(d)
            .copied();
        known.or_else(|| std::fs::metadata(self.object_path(d)).ok().map(|m| m.len()))
    }

    /// Every object this process has checked, read or stored through this store, sorted.
    pub(crate) fn seen_objects(&self) -> Vec<Digest> {
        let mut out: Vec<Digest> = self
            .sizes
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .keys()
            .copied()
            .collect();
        out.sort();
        out
    }

    fn remember_size(&self, d: &Digest, size: u64) {
        self.sizes
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(*d, size);
    }

    pub fn contains(&self, d: &Digest) -> bool {
        self.object_path(d).exists()
    }

    /// The stat identity of a file outside the store whose content the stat cache knows to
    /// be `d` (None: absent, changed since, or never hashed).
    pub(crate) fn known_stat(&self, path: &Path, d: &Digest) -> Option<StatKey> {
        let m = std::fs::metadata(path).ok()?;
        (self.stat_cache().lookup(path, &m) == Some(*d)).then(|| StatKey::of(&m))
    }

    /// The content digest of a file outside the store (an input file or a published result),
    /// through the stat cache; a directory or glob is hashed as a tree ([`tree`]).
    pub fn hash_file(&self, path: &Path) -> Result<Digest, std::io::Error> {
        if tree::is_tree_path(path) {
            return self.hash_tree(path);
        }
        let m = std::fs::metadata(path)?;
        if !m.is_file() {
            return Err(std::io::Error::other("not a regular file"));
        }
        if let Some(d) = self.stat_cache().lookup(path, &m) {
            return Ok(d);
        }
        // Streamed: a large dataset is hashed without being held in memory.
        let mut hasher = blake3::Hasher::new();
        hasher.update_reader(std::fs::File::open(path)?)?;
        let d = Digest(*hasher.finalize().as_bytes());
        // Re-stat: remember only if nothing changed while we read.
        if let Ok(m2) = std::fs::metadata(path)
            && StatKey::of(&m2) == StatKey::of(&m)
        {
            self.stat_cache().remember(path, &m2, d, true);
        }
        Ok(d)
    }

    /// Persists the stat cache if it changed (atomically; losing it only costs re-hashing).
    pub fn save_stat_cache(&self) -> Result<(), StoreError> {
        if self.stat.get().is_none() {
            return Ok(());
        }
        let bytes = {
            let mut c = self.stat_cache();
            if !c.dirty {
                return Ok(());
            }
            c.dirty = false;
            c.render()
        };
        self.write_atomic(&self.root.join("statcache"), &bytes)
    }

    /// Removes temp files left by interrupted writes (call only while holding the workspace lock).
    pub fn clear_tmp(&self) {
        let dir = self.root.join("tmp");
        if let Ok(rd) = std::fs::read_dir(&dir) {
            for e in rd.flatten() {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }

    /// Every object digest in the store.
    pub fn list_objects(&self) -> Vec<(Digest, PathBuf, u64)> {
        self.list_sharded("objects", "")
    }

    /// Every file `FOLDER/PREFIX/REST{suffix}` whose `PREFIX` + `REST` is a digest (the
    /// store's two-level layout), with its path and size, in digest order.
    pub(crate) fn list_sharded(&self, folder: &str, suffix: &str) -> Vec<(Digest, PathBuf, u64)> {
        let mut out = Vec::new();
        let dir = self.root.join(folder);
        for sub in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let prefix = sub.file_name().to_string_lossy().into_owned();
            for f in std::fs::read_dir(sub.path())
                .into_iter()
                .flatten()
                .flatten()
            {
                let name = f.file_name().to_string_lossy().into_owned();
                if let Some(stem) = name.strip_suffix(suffix)
                    && let Some(d) = Digest::parse(&format!("{prefix}{stem}"))
                {
                    let size = f.metadata().map(|m| m.len()).unwrap_or(0);
                    out.push((d, f.path(), size));
                }
            }
        }
        out.sort();
        out
    }

    /// Removes a file of the store (for gc) and forgets its stat entry.
    pub fn remove(&self, path: &Path) -> Result<(), StoreError> {
        std::fs::remove_file(path).map_err(io_err(path))?;
        self.stat_cache().forget(path);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sharded_paths_are_the_joined_paths() {
        for root in ["", "/", "/a/store", "rel/store/", "x"] {
            let store = Store::open(Path::new(root));
            for d in [Digest([0; 32]), Digest::of(b"one"), Digest([255; 32])] {
                let hex = d.hex();
                let objects = Path::new(root)
                    .join("objects")
                    .join(&hex[..2])
                    .join(&hex[2..]);
                assert_eq!(store.object_path(&d), objects);
                let runs = Path::new(root).join("runs").join(Store::run_rel(&d));
                assert_eq!(store.run_path(&d), runs);
            }
        }
    }
    use statcache::StatDir;

    #[test]
    fn put_get_round_trip_and_corruption_is_caught() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let d = store.put(b"hello").unwrap();
        assert_eq!(d, Digest::of(b"hello"));
        assert_eq!(store.get(&d).unwrap(), b"hello");
        assert_eq!(store.check(&d, false), ObjectState::Ok);
        std::fs::write(store.object_path(&d), b"jello").unwrap();
        assert_eq!(store.check(&d, false), ObjectState::Corrupt);
        assert!(!store.contains(&d), "corrupt object must be moved away");
        assert!(matches!(store.get(&d), Err(StoreError::Missing { .. })));
        // Writing it again repairs it.
        store.put(b"hello").unwrap();
        assert_eq!(store.get(&d).unwrap(), b"hello");
    }

    #[test]
    fn stat_cache_survives_a_reload_and_notices_changes() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.txt");
        std::fs::write(&input, b"one").unwrap();
        let old = std::time::SystemTime::now() - std::time::Duration::from_secs(10);
        std::fs::File::options()
            .write(true)
            .open(&input)
            .unwrap()
            .set_modified(old)
            .unwrap();
        let store = Store::open(&dir.path().join("artifacts"));
        assert_eq!(store.hash_file(&input).unwrap(), Digest::of(b"one"));
        store.save_stat_cache().unwrap();
        let store = Store::open(&dir.path().join("artifacts"));
        assert_eq!(store.stat_cache().entries.len(), 1);
        std::fs::write(&input, b"two!").unwrap();
        assert_eq!(store.hash_file(&input).unwrap(), Digest::of(b"two!"));
    }

    #[test]
    fn a_stat_relative_to_an_open_directory_is_the_stat_of_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path());
        let d = store.put(b"some bytes").unwrap();
        let objects = StatDir::open(&dir.path().join("objects")).unwrap();
        let at = objects.stat(&Store::object_rel(&d));
        assert!(at.is_some());
        assert_eq!(at, StatKey::of_path(&store.object_path(&d)));
        assert_eq!(at, store.verified_stat(&d), "put verified it");
        assert_eq!(objects.stat("no/such-file"), None);
        assert_eq!(objects.stat_fanned(&d, ""), at);
        assert_eq!(objects.stat_fanned(&d, ".json"), None);
        let runs = dir.path().join("runs");
        let entry = runs.join(Store::run_rel(&d));
        std::fs::create_dir_all(entry.parent().unwrap()).unwrap();
        std::fs::write(&entry, b"{}").unwrap();
        let runs = StatDir::open(&runs).unwrap();
        assert!(runs.stat_fanned(&d, ".json").is_some());
        assert_eq!(runs.stat_fanned(&d, ".json"), StatKey::of_path(&entry));
        assert_eq!(runs.stat_fanned(&d, "x".repeat(40).as_str()), None);
        // Stored as an array, and read back the same.
        let json = serde_json::to_string(&at.unwrap()).unwrap();
        assert!(json.starts_with('[') && json.ends_with(']'), "{json}");
        assert_eq!(serde_json::from_str::<StatKey>(&json).ok(), at);
        assert_eq!(
            dir.path().join("runs").join(Store::run_rel(&d)),
            store.run_path(&d)
        );
    }
}
