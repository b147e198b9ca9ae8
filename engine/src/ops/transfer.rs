//! `pipeline push` and `pipeline pull`: copy what locks refer to between the local store and
//! a remote ([`crate::remote`]), and the upload behind `pipeline run --push`.
//!
//! Both directions take the set of [`crate::store::references::referenced`] (the same walk gc keeps), move
//! only what the other side lacks, in parallel (at most [`RemoteCache::parallelism`] requests
//! in flight), and can be interrupted at any moment and run again to finish:
//! - push asks first (`HEAD`), uploads objects before run-cache entries, and uploads an entry
//!   only once every object it names is on the remote, so a remote never holds an entry whose
//!   outputs it lacks; local objects are re-hashed on the way out (a corrupt one is not sent);
//! - pull fetches the items objects of matrix stages first (they name the rest), then the
//!   objects, re-hashing every one and refusing a mismatch (named, counted, never stored),
//!   then the run-cache entries whose outputs are all present and equal what the lock records.
//!   Everything lands through the store's atomic writes, under the workspace lock.

use crate::base::canonical::{Digest, canonical_json};
use crate::base::par::parallel_map;
use crate::remote::{
    Breaker, FetchError, Fetched, RemoteCache, RemoteError, RemoteKey, fetch_object,
};
use crate::store::error::EngineError;
use crate::store::lock::Lock;
use crate::store::references::{References, referenced};
use crate::store::runs::RunEntry;
use crate::store::workspace::Workspace;
use crate::store::wslock::lock_workspace;
use crate::store::{ObjectState, Store, StoreError};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// Progress of a transfer, called from several threads. Phases are `objects` and `entries`
/// (and `items` for a pull).
pub trait Progress: Sync {
    /// A phase starts with this many entries to look at.
    fn begin(&self, phase: &str, total: u64);
    /// `n` more entries were looked at, `bytes` of them were transferred.
    fn advance(&self, n: u64, bytes: u64);
    /// The phase is over.
    fn end(&self);
}

/// No progress display.
pub struct NoProgress;

impl Progress for NoProgress {
    fn begin(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64, _: u64) {}
    fn end(&self) {}
}

/// Counts for one kind of entry (objects or run-cache entries).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Entries the locks refer to.
    pub total: usize,
    /// Already on the receiving side.
    pub present: usize,
    /// Copied now.
    pub transferred: usize,
    /// Refused: a hash mismatch, or an entry that disagrees with the lock.
    pub refused: usize,
    /// The sending side does not have it.
    pub missing: usize,
    /// The transfer failed (an error, or the remote was given up).
    pub failed: usize,
    /// Bytes copied.
    pub bytes: u64,
}

/// What a push, a pull or a write-through did (`--json` prints this).
#[derive(Debug, Clone, Default, Serialize)]
pub struct TransferReport {
    /// `push` or `pull`.
    pub direction: String,
    /// The remote, redacted.
    pub remote: String,
    /// The locks whose references were transferred.
    pub locks: Vec<String>,
    pub objects: Counts,
    pub entries: Counts,
    /// Objects plus entries.
    pub bytes: u64,
    pub seconds: f64,
    /// What was refused, named (`stage.output (cas/ab12…): the remote's bytes hash to …`).
    pub refused: Vec<String>,
    /// Everything else worth saying (missing entries, local corruption, failed requests).
    pub problems: Vec<String>,
    /// Why the remote was given up, if it was (the transfer stopped there; run it again).
    pub unavailable: Option<String>,
    /// The remote refused us (credentials, or a read-only remote), rather than not answering.
    pub forbidden: bool,
    /// Everything the locks refer to is now on the receiving side.
    pub complete: bool,
}

/// The outcome of one entry.
enum Outcome {
    Present,
    Transferred(u64),
    Refused(String),
    Missing(String),
    Failed(String),
}

/// Missing entries named one by one in the report (a clone that never ran lacks them all).
const MISSING_NAMED: usize = 5;

/// One transfer's shared state: the remote, the breaker that gives it up, the display.
struct Session<'a> {
    remote: &'a dyn RemoteCache,
    breaker: Breaker,
    progress: &'a dyn Progress,
}

impl Session<'_> {
    /// Maps a remote error to a failed outcome; the breaker keeps the first one that gave the
    /// remote up, for the report.
    fn remote_failed(&self, what: &str, e: &RemoteError) -> Outcome {
        self.breaker.record(e);
        Outcome::Failed(format!("{what}: {e}"))
    }

    /// Runs `f` over `items` in parallel with progress and adds the outcomes to `counts`;
    /// returns which items are now on the receiving side.
    fn phase<T: Sync>(
        &self,
        name: &str,
        items: &[T],
        counts: &mut Counts,
        report: &mut TransferReport,
        f: impl Fn(&T) -> Outcome + Sync,
    ) -> Vec<bool> {
        self.progress.begin(name, items.len() as u64);
        let outcomes = parallel_map(items, self.remote.parallelism(), |item| {
            let o = if self.breaker.is_down() {
                Outcome::Failed("remote given up".into())
            } else {
                f(item)
            };
            let bytes = match &o {
                Outcome::Transferred(b) => *b,
                _ => 0,
            };
            self.progress.advance(1, bytes);
            o
        });
        self.progress.end();
        counts.total += items.len();
        let mut done = Vec::with_capacity(items.len());
        let mut failures = 0usize;
        let mut missing = 0usize;
        for o in outcomes {
            done.push(matches!(o, Outcome::Present | Outcome::Transferred(_)));
            match o {
                Outcome::Present => counts.present += 1,
                Outcome::Transferred(b) => {
                    counts.transferred += 1;
                    counts.bytes += b;
                }
                Outcome::Refused(why) => {
                    counts.refused += 1;
                    report.refused.push(why);
                }
                Outcome::Missing(why) => {
                    counts.missing += 1;
                    missing += 1;
                    if missing <= MISSING_NAMED {
                        report.problems.push(why);
                    }
                }
                Outcome::Failed(why) => {
                    counts.failed += 1;
                    // One line per failure would bury the message when a remote dies mid-way.
                    if failures < 3 && !self.breaker.is_down() {
                        report.problems.push(why);
                    }
                    failures += 1;
                }
            }
        }
        if missing > MISSING_NAMED {
            report.problems.push(format!(
                "… and {} more {name} missing (the counts are exact)",
                missing - MISSING_NAMED
            ));
        }
        done
    }

    fn finish(&self, report: &mut TransferReport, t0: Instant) {
        let reason = self.breaker.reason();
        report.forbidden = matches!(reason, Some(RemoteError::Forbidden(_)));
        report.unavailable = reason.map(|e| e.to_string());
        report.bytes = report.objects.bytes + report.entries.bytes;
        report.seconds = t0.elapsed().as_secs_f64();
        let c = |c: &Counts| c.present + c.transferred == c.total;
        report.complete = c(&report.objects) && c(&report.entries) && report.unavailable.is_none();
    }

    /// Uploads object `d` (named `name` in messages), re-hashed on the way out (a corrupt
    /// one is not sent); with `ask_first`, not if the remote has it.
    fn push_object(&self, store: &Store, d: &Digest, name: &str, ask_first: bool) -> Outcome {
        let key = RemoteKey::Object(*d);
        if ask_first {
            match self.remote.contains(&key) {
                Ok(true) => return Outcome::Present,
                Ok(false) => {}
                Err(e) => return self.remote_failed(&key.short(), &e),
            }
        }
        let bytes = match store.get(d) {
            Ok(b) => b,
            Err(StoreError::Corrupt { .. }) => {
                return Outcome::Missing(format!(
                    "{name} ({}) is corrupt in the local store (moved to artifacts/corrupt/); not sent; \
                 `pipeline run` recomputes it",
                    key.short()
                ));
            }
            Err(e) => return Outcome::Missing(format!("{name}: {e}")),
        };
        match self.remote.put(&key, &bytes) {
            Ok(()) => Outcome::Transferred(bytes.len() as u64),
            Err(e) => self.remote_failed(&key.short(), &e),
        }
    }

    /// Uploads the run-cache entry of key `k`; with `ask_first`, not if the remote has it.
    fn push_entry(&self, store: &Store, k: &Digest, name: &str, ask_first: bool) -> Outcome {
        let key = RemoteKey::Run(*k);
        if ask_first {
            match self.remote.contains(&key) {
                Ok(true) => return Outcome::Present,
                Ok(false) => {}
                Err(e) => return self.remote_failed(&key.short(), &e),
            }
        }
        let Some(entry) = store.run_entry(k) else {
            return Outcome::Missing(format!(
                "{name} ({}): no run-cache entry in the local store",
                key.short()
            ));
        };
        let bytes = match canonical_json(&entry) {
            Ok(b) => b,
            Err(e) => return Outcome::Failed(format!("{name}: {e}")),
        };
        match self.remote.put(&key, &bytes) {
            Ok(()) => Outcome::Transferred(bytes.len() as u64),
            Err(e) => self.remote_failed(&key.short(), &e),
        }
    }

    /// Downloads object `d` unless the local store has it intact; re-hashed, a mismatch
    /// refused.
    fn pull_object(&self, store: &Store, d: &Digest, name: &str) -> Outcome {
        if store.check(d, false) == ObjectState::Ok {
            return Outcome::Present;
        }
        let key = RemoteKey::Object(*d);
        match fetch_object(self.remote, store, d) {
            Ok(Fetched::Stored(n)) => Outcome::Transferred(n),
            Ok(Fetched::Absent) => {
                Outcome::Missing(format!("{name} ({}): not on the remote", key.short()))
            }
            Ok(Fetched::Refused { actual }) => Outcome::Refused(format!(
                "{name} ({}): the remote's bytes hash to {}",
                key.short(),
                &actual.hex()[..12]
            )),
            Err(FetchError::Remote(RemoteError::TooLarge(why))) => {
                Outcome::Refused(format!("{name}: {why}"))
            }
            Err(FetchError::Remote(e)) => self.remote_failed(&key.short(), &e),
            Err(FetchError::Store(e)) => Outcome::Failed(format!("{name}: {e}")),
        }
    }

    /// Downloads the run-cache entry of key `k` once every output it names (`outputs`, as
    /// the lock records them) is in the local store; an entry naming other outputs than the
    /// lock is refused.
    fn pull_entry(
        &self,
        store: &Store,
        k: &Digest,
        outputs: &BTreeMap<String, Digest>,
        name: &str,
    ) -> Outcome {
        let key = RemoteKey::Run(*k);
        if store.run_entry(k).is_some_and(|e| e.outputs == *outputs) {
            return Outcome::Present;
        }
        if let Some(d) = outputs
            .values()
            .find(|d| store.check(d, false) != ObjectState::Ok)
        {
            return Outcome::Failed(format!(
                "{name}: entry not pulled, its output {} is not in the local store",
                RemoteKey::Object(*d).short()
            ));
        }
        let bytes = match self.remote.get(&key) {
            Ok(Some(b)) => b,
            Ok(None) => {
                return Outcome::Missing(format!("{name} ({}): not on the remote", key.short()));
            }
            Err(e) => return self.remote_failed(&key.short(), &e),
        };
        let entry = match serde_json::from_slice::<RunEntry>(&bytes) {
            Ok(e) => e,
            Err(e) => {
                return Outcome::Refused(format!(
                    "{name} ({}): not a run-cache entry ({e})",
                    key.short()
                ));
            }
        };
        if entry.outputs != *outputs {
            return Outcome::Refused(format!(
                "{name} ({}): the remote's entry names other outputs than the lock",
                key.short()
            ));
        }
        // Its outputs are the lock's and in the store: its names and metrics must be theirs.
        if let Err(why) = entry
            .check_names()
            .and_then(|()| entry.check_metrics(store))
        {
            return Outcome::Refused(format!("{name} ({}): {why}", key.short()));
        }
        match store.put_run_entry(k, &entry) {
            Ok(()) => Outcome::Transferred(bytes.len() as u64),
            Err(e) => Outcome::Failed(format!("{name}: {e}")),
        }
    }
}

fn lock_names(locks: &[(String, Lock)]) -> Vec<String> {
    locks.iter().map(|(n, _)| n.clone()).collect()
}

/// Uploads every object and run-cache entry that `locks` refer to and the remote lacks.
/// The locks' items objects must be in the local store (they are after any run that wrote
/// the lock); a missing one is reported and what it names is skipped.
pub fn push(
    store: &Store,
    remote: &dyn RemoteCache,
    locks: &[(String, Lock)],
    progress: &dyn Progress,
) -> TransferReport {
    let t0 = Instant::now();
    let refs = referenced(locks, &mut |d| store.get(d).map_err(|e| e.to_string()));
    let mut report = TransferReport {
        direction: "push".into(),
        remote: remote.url().to_string(),
        locks: lock_names(locks),
        ..Default::default()
    };
    report.problems.extend(
        refs.unresolved
            .iter()
            .map(|u| format!("{u}; its stage is not pushed (run `pipeline run` to restore it)")),
    );
    let objects: Vec<Digest> = refs.objects.iter().copied().collect();
    let runs: Vec<Digest> = refs.runs.keys().copied().collect();
    let mut report = upload(
        store, remote, &refs, &objects, &runs, true, progress, t0, report,
    );
    // What an unreadable items object names was not even looked at.
    report.complete &= refs.unresolved.is_empty();
    report
}

/// Uploads `objects`, then those of the `runs` entries whose outputs all made it. With
/// `ask_first`, a `HEAD` skips what the remote has (resumable); without it (the write-through
/// of freshly computed results, which the remote rarely has), everything is `PUT`.
#[allow(clippy::too_many_arguments)]
fn upload(
    store: &Store,
    remote: &dyn RemoteCache,
    refs: &References,
    objects: &[Digest],
    runs: &[Digest],
    ask_first: bool,
    progress: &dyn Progress,
    t0: Instant,
    mut report: TransferReport,
) -> TransferReport {
    let s = Session {
        remote,
        breaker: Breaker::default(),
        progress,
    };
    let name = |d: &Digest| {
        refs.names
            .get(d)
            .cloned()
            .unwrap_or_else(|| d.hex()[..12].into())
    };
    let mut counts = Counts::default();
    let ok = s.phase("objects", objects, &mut counts, &mut report, |d| {
        s.push_object(store, d, &name(d), ask_first)
    });
    report.objects = counts;
    let on_remote: BTreeSet<Digest> = objects
        .iter()
        .zip(ok)
        .filter_map(|(d, ok)| ok.then_some(*d))
        .collect();
    let mut counts = Counts::default();
    s.phase("entries", runs, &mut counts, &mut report, |k| {
        // An entry goes only once every output it names is on the remote.
        let missing = refs
            .runs
            .get(k)
            .into_iter()
            .flat_map(|o| o.values())
            .find(|d| !on_remote.contains(d));
        match missing {
            Some(d) => Outcome::Failed(format!(
                "{}: not pushed, its output {} is not on the remote",
                name(k),
                RemoteKey::Object(*d).short()
            )),
            None => s.push_entry(store, k, &name(k), ask_first),
        }
    });
    report.entries = counts;
    s.finish(&mut report, t0);
    report
}

/// The write-through of `pipeline run --push`: uploads what this run computed (each key with
/// its outputs) and the lock's items objects, without asking first.
pub fn push_computed(
    store: &Store,
    remote: &dyn RemoteCache,
    computed: &[(Digest, String, BTreeMap<String, Digest>)],
    items: &[Digest],
) -> TransferReport {
    let t0 = Instant::now();
    let mut refs = References::default();
    for (key, label, outputs) in computed {
        for (o, d) in outputs {
            refs.objects.insert(*d);
            refs.names
                .entry(*d)
                .or_insert_with(|| format!("{label}.{o}"));
        }
        refs.names.insert(*key, label.clone());
        refs.runs.insert(*key, outputs.clone());
    }
    refs.objects.extend(items.iter().copied());
    let objects: Vec<Digest> = refs.objects.iter().copied().collect();
    let runs: Vec<Digest> = refs.runs.keys().copied().collect();
    let report = TransferReport {
        direction: "push".into(),
        remote: remote.url().to_string(),
        ..Default::default()
    };
    upload(
        store,
        remote,
        &refs,
        &objects,
        &runs,
        false,
        &NoProgress,
        t0,
        report,
    )
}

/// Downloads into the workspace's store every object and run-cache entry that `locks` refer
/// to and the store lacks, so that the next `pipeline run` restores instead of computing.
pub fn pull(
    ws: &Workspace,
    remote: &dyn RemoteCache,
    locks: &[(String, Lock)],
    progress: &dyn Progress,
    notice: &mut dyn FnMut(&str),
) -> Result<TransferReport, EngineError> {
    let _lock = lock_workspace(ws, notice)?;
    let store = Store::open(&ws.store_dir);
    store.clear_tmp();
    let t0 = Instant::now();
    let mut report = TransferReport {
        direction: "pull".into(),
        remote: remote.url().to_string(),
        locks: lock_names(locks),
        ..Default::default()
    };
    let s = Session {
        remote,
        breaker: Breaker::default(),
        progress,
    };
    // Items objects first: they name the matrix instances.
    let items: Vec<(Digest, String)> = locks
        .iter()
        .flat_map(|(_, l)| l.stages.iter())
        .filter_map(|(stage, st)| st.items.map(|d| (d, format!("{stage} (items)"))))
        .collect::<BTreeMap<_, _>>()
        .into_iter()
        .collect();
    let mut counts = Counts::default();
    // In rounds: a sweep group's object names the items objects of its members' matrix
    // stages, which can be read only once the group's object is here.
    let mut round = items;
    let mut asked: BTreeSet<Digest> = BTreeSet::new();
    let refs = loop {
        s.phase("items", &round, &mut counts, &mut report, |(d, n)| {
            s.pull_object(&store, d, n)
        });
        asked.extend(round.iter().map(|(d, _)| *d));
        let refs = referenced(locks, &mut |d| store.get(d).map_err(|e| e.to_string()));
        round = refs
            .items
            .iter()
            .filter(|d| !asked.contains(d))
            .map(|d| (*d, refs.names.get(d).cloned().unwrap_or_default()))
            .collect();
        if round.is_empty() {
            break refs;
        }
    };
    report.problems.extend(
        refs.unresolved
            .iter()
            .map(|u| format!("{u}; its stage is not pulled")),
    );
    let objects: Vec<(Digest, String)> = refs
        .objects
        .iter()
        .filter(|d| !refs.items.contains(d))
        .map(|d| (*d, refs.names.get(d).cloned().unwrap_or_default()))
        .collect();
    s.phase("objects", &objects, &mut counts, &mut report, |(d, n)| {
        s.pull_object(&store, d, n)
    });
    report.objects = counts;
    let runs: Vec<(&Digest, &BTreeMap<String, Digest>)> = refs.runs.iter().collect();
    let mut counts = Counts::default();
    s.phase(
        "entries",
        &runs,
        &mut counts,
        &mut report,
        |(k, outputs)| {
            let name = refs.names.get(*k).cloned().unwrap_or_default();
            s.pull_entry(&store, k, outputs, &name)
        },
    );
    report.entries = counts;
    store.save_stat_cache()?;
    s.finish(&mut report, t0);
    report.complete &= refs.unresolved.is_empty();
    Ok(report)
}
