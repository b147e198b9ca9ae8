//! The plan and `status` of the workspace ([`Snapshot`]), kept between requests
//! ([`StampedCache`]): planning the paper's workspace and judging every stage takes seconds,
//! and a page reload should not pay it when nothing it read has changed.
//!
//! What the plan and status read, and how a change to it is seen (a [`Stamp`]):
//! - the pipeline file (the only file planning reads), the lock, the run record: their stat
//!   identity (device, inode, size, modification time; a file written by rename is a new
//!   inode);
//! - every file input of the plan: its stat identity, as the stat cache the status consults
//!   judges it; a directory input is walked (every entry under it), a glob is not kept at
//!   all (what it matches cannot be told by stat), and neither is a plan whose files were
//!   modified within the last two seconds (a second write in the same tick keeps the stat);
//! - the newest run event log: its name and whether its run still goes. A run that ends
//!   (or is found dead) re-plans once; while it goes its events colour the stages, and the
//!   run cache entries it writes are judged after it ends, with the lock and record it
//!   rewrites.
//!
//! This is the no-op record's idea (`engine::record::noop`: facts checked by stat) applied to
//! any state of the workspace, not only "everything up to date", which is the one state the
//! engine's record is written for. The binary and its kinds cannot change under a running
//! server; what a `command` stage's planning reads from `PATH` is not watched.

use crate::state::UiError;
use engine::ops::status::StatusReport;
use engine::plan::Plan;
use std::collections::BTreeMap;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A file's stat identity: device, inode, size, modification time in nanoseconds.
pub type FileId = (u64, u64, u64, i128);

/// A file modified this recently may change again within its mtime tick.
const RACY_NS: i128 = 2_000_000_000;

/// The stat identity of `path` (None: it does not exist).
pub fn file_id(path: &Path) -> Option<FileId> {
    let m = std::fs::metadata(path).ok()?;
    let mtime = i128::from(m.mtime()) * 1_000_000_000 + i128::from(m.mtime_nsec());
    Some((m.dev(), m.ino(), m.size(), mtime))
}

/// Now, in nanoseconds since the epoch.
fn now_ns() -> i128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i128)
        .unwrap_or(0)
}

/// What the plan and status of a workspace rested on (see the module doc).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stamp {
    files: Vec<(PathBuf, Option<FileId>)>,
    /// The newest run's log and whether the run was still going.
    newest_run: Option<(PathBuf, bool)>,
}

impl Stamp {
    /// The stamp of `watched` (the workspace's own files, then the plan's inputs) and the
    /// newest run, for what was read at or after `read_at` (ns since the epoch); None when
    /// it cannot be trusted: a glob input, or a file modified less than two seconds before
    /// `read_at` or after it (while it was being read).
    pub fn of(
        watched: &[PathBuf],
        newest_run: Option<(PathBuf, bool)>,
        read_at: i128,
    ) -> Option<Stamp> {
        let is_racy = |id: &FileId| id.3 > read_at - RACY_NS;
        let mut files = Vec::with_capacity(watched.len());
        for p in watched {
            if p.to_str().is_some_and(|s| s.contains(['*', '?', '['])) {
                return None;
            }
            let id = file_id(p);
            if id.as_ref().is_some_and(is_racy) {
                return None;
            }
            files.push((p.clone(), id));
            if p.is_dir() {
                for entry in entries_under(p) {
                    let id = file_id(&entry);
                    if id.as_ref().is_some_and(is_racy) {
                        return None;
                    }
                    files.push((entry, id));
                }
            }
        }
        Some(Stamp { files, newest_run })
    }
}

/// Every entry under `dir`, directories included, sorted (links not followed).
pub(crate) fn entries_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                todo.push(e.path());
            }
            out.push(e.path());
        }
    }
    out.sort();
    out
}

/// A plan with the status of every stage.
pub struct Snapshot<'r> {
    pub plan: Plan<'r>,
    pub status: StatusReport,
}

impl<'r> Snapshot<'r> {
    /// The file inputs of the plan: what its stamp watches besides the workspace's files.
    pub fn inputs(&self) -> Vec<PathBuf> {
        plan_inputs(&self.plan)
    }
}

/// The file inputs of every stage of `plan`.
pub fn plan_inputs(plan: &Plan) -> Vec<PathBuf> {
    let every: Vec<usize> = (0..plan.stages.len()).collect();
    engine::plan::inputs::file_inputs(plan, &every)
        .into_iter()
        .map(|f| f.path)
        .collect()
}

/// A value with the stamp of what it was made from.
pub struct Kept<T> {
    value: T,
    inputs: Vec<PathBuf>,
    stamp: Option<Stamp>,
}

impl<T> std::ops::Deref for Kept<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.value
    }
}

/// The newest value (a [`Snapshot`]), made again only when its stamp no longer holds.
/// Requests that find it stale wait for one re-make rather than each making their own.
pub struct StampedCache<T> {
    slot: Mutex<Option<Arc<Kept<T>>>>,
}

impl<T> Default for StampedCache<T> {
    fn default() -> Self {
        StampedCache {
            slot: Mutex::new(None),
        }
    }
}

impl<T> StampedCache<T> {
    /// The value for the current state: the kept one if its stamp (taken with `own_files`,
    /// the workspace's files, and `newest_run`) still holds, else a fresh one from `make`
    /// (the value and the further files it read).
    pub fn get(
        &self,
        own_files: &[PathBuf],
        newest_run: Option<(PathBuf, bool)>,
        make: impl FnOnce() -> Result<(T, Vec<PathBuf>), UiError>,
    ) -> Result<Arc<Kept<T>>, UiError> {
        let mut slot = self.slot.lock().unwrap_or_else(|e| e.into_inner());
        let watched = |inputs: &[PathBuf]| -> Vec<PathBuf> {
            own_files.iter().chain(inputs).cloned().collect()
        };
        if let Some(kept) = slot.as_ref() {
            let now = Stamp::of(&watched(&kept.inputs), newest_run.clone(), now_ns());
            if kept.stamp.is_some() && now == kept.stamp {
                return Ok(Arc::clone(kept));
            }
        }
        // A file modified while `make` reads it is newer than this: its stamp is not
        // trusted, and the next request makes the value again rather than miss the change.
        let started = now_ns();
        let (value, inputs) = make()?;
        let stamp = Stamp::of(&watched(&inputs), newest_run, started);
        let fresh = Arc::new(Kept {
            value,
            inputs,
            stamp,
        });
        *slot = Some(Arc::clone(&fresh));
        Ok(fresh)
    }
}

/// How many keys a [`StampedMap`] keeps before it forgets them all (each a page's query:
/// the metric columns asked for, a pair diffed), so that a client naming ever new ones
/// cannot grow the server's memory without bound.
const MAX_KEYS: usize = 64;

/// One [`StampedCache`] per key: the same page asked with other parameters (the experiments
/// with other metric columns, another pair to diff) keeps a value of its own.
pub struct StampedMap<K, T> {
    caches: Mutex<BTreeMap<K, Arc<StampedCache<T>>>>,
}

impl<K, T> Default for StampedMap<K, T> {
    fn default() -> Self {
        StampedMap {
            caches: Mutex::new(BTreeMap::new()),
        }
    }
}

impl<K: Ord, T> StampedMap<K, T> {
    /// The value of `key` for the current state (see [`StampedCache::get`]). Requests for
    /// distinct keys make their values at the same time; for one key, once.
    pub fn get(
        &self,
        key: K,
        own_files: &[PathBuf],
        newest_run: Option<(PathBuf, bool)>,
        make: impl FnOnce() -> Result<(T, Vec<PathBuf>), UiError>,
    ) -> Result<Arc<Kept<T>>, UiError> {
        let cache = {
            let mut caches = self.caches.lock().unwrap_or_else(|e| e.into_inner());
            if caches.len() >= MAX_KEYS && !caches.contains_key(&key) {
                caches.clear();
            }
            Arc::clone(caches.entry(key).or_default())
        };
        cache.get(own_files, newest_run, make)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_sees_a_rewrite_and_a_file_added_under_a_directory() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("a.txt");
        let sub = dir.path().join("d");
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(&f, "1").unwrap();
        // Backdate so that the stamp is not racy.
        let old = std::time::SystemTime::now() - std::time::Duration::from_secs(10);
        let set_old = |p: &Path| {
            std::fs::File::options()
                .write(true)
                .open(p)
                .or_else(|_| std::fs::File::open(p))
                .unwrap()
                .set_modified(old)
                .unwrap()
        };
        set_old(&f);
        set_old(&sub);
        let watched = [f.clone(), sub.clone()];
        let s1 = Stamp::of(&watched, None, now_ns()).expect("not racy");
        assert_eq!(Stamp::of(&watched, None, now_ns()), Some(s1.clone()));
        assert_ne!(
            Stamp::of(&watched, Some((f.clone(), true)), now_ns()),
            Some(s1.clone()),
            "a run starting or ending changes the stamp"
        );
        std::fs::write(sub.join("new.txt"), "x").unwrap();
        assert_eq!(
            Stamp::of(&watched, None, now_ns()),
            None,
            "just written: racy"
        );
        set_old(&sub.join("new.txt"));
        set_old(&sub);
        let s2 = Stamp::of(&watched, None, now_ns()).expect("not racy");
        assert_ne!(s1, s2, "a file added under a directory input");
        std::fs::write(&f, "22").unwrap();
        set_old(&f);
        assert_ne!(Stamp::of(&watched, None, now_ns()), Some(s2), "a rewrite");
        assert_eq!(
            Stamp::of(&[dir.path().join("*.txt")], None, now_ns()),
            None,
            "a glob"
        );
    }

    #[test]
    fn the_cache_makes_again_only_when_what_it_read_changed() {
        let dir = tempfile::tempdir().unwrap();
        let own = dir.path().join("pipeline.yaml");
        let input = dir.path().join("input.txt");
        let old = |p: &Path, secs: u64| {
            let t = std::time::SystemTime::now() - std::time::Duration::from_secs(secs);
            std::fs::File::options()
                .write(true)
                .open(p)
                .unwrap()
                .set_modified(t)
                .unwrap();
        };
        std::fs::write(&own, "a").unwrap();
        std::fs::write(&input, "1").unwrap();
        old(&own, 100);
        old(&input, 100);
        let cache = StampedCache::default();
        let made = std::cell::Cell::new(0);
        let get = |run: Option<(PathBuf, bool)>| {
            let kept = cache
                .get(std::slice::from_ref(&own), run, || {
                    made.set(made.get() + 1);
                    Ok((made.get(), vec![input.clone()]))
                })
                .unwrap();
            **kept
        };
        assert_eq!(get(None), 1);
        assert_eq!(get(None), 1, "nothing changed: kept");
        std::fs::write(&input, "2").unwrap();
        old(&input, 50);
        assert_eq!(get(None), 2, "an input the value read changed");
        assert_eq!(get(None), 2);
        let log = dir.path().join("run.jsonl");
        assert_eq!(get(Some((log.clone(), true))), 3, "a run started");
        assert_eq!(get(Some((log.clone(), true))), 3, "while it goes: kept");
        assert_eq!(get(Some((log, false))), 4, "it ended");
        std::fs::write(&own, "b").unwrap();
        assert_eq!(get(None), 5, "the pipeline file changed");
        assert_eq!(get(None), 6, "modified just now: not trusted yet");
    }

    #[test]
    fn a_map_keeps_a_value_per_key_and_forgets_them_past_its_bound() {
        let dir = tempfile::tempdir().unwrap();
        let own = dir.path().join("pipeline.yaml");
        std::fs::write(&own, "a").unwrap();
        let old = std::time::SystemTime::now() - std::time::Duration::from_secs(100);
        std::fs::File::options()
            .write(true)
            .open(&own)
            .unwrap()
            .set_modified(old)
            .unwrap();
        let map: StampedMap<usize, usize> = StampedMap::default();
        let made = std::cell::Cell::new(0);
        let get = |key: usize| {
            let kept = map
                .get(key, std::slice::from_ref(&own), None, || {
                    made.set(made.get() + 1);
                    Ok((key * 10, vec![]))
                })
                .unwrap();
            **kept
        };
        assert_eq!((get(1), get(2)), (10, 20));
        assert_eq!((get(1), get(2), made.get()), (10, 20, 2), "both kept");
        for key in 3..=MAX_KEYS + 1 {
            get(key);
        }
        let before = made.get();
        get(1);
        assert_eq!(
            made.get(),
            before + 1,
            "past the bound the map forgot key 1"
        );
    }
}
