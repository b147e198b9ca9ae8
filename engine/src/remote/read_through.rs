//! Read-through: during a run, the local cache misses of each stage are looked up on the
//! remote, in bounded parallel, before they execute. Every entry is checked against the kind
//! (name, version, outputs), its names and metrics, and the lock (for a key the lock
//! records, only the lock's outputs are accepted), and every object re-hashed; what is refused or fails is named,
//! and a remote that stops answering is given up for the rest of the run ([`Breaker`]).

use super::{
    Breaker, FetchError, Fetched, Remote, RemoteError, RemoteKey, entry_fits, fetch_object,
};
use crate::base::canonical::Digest;
use crate::base::par::parallel_map;
use crate::plan::Plan;
use crate::store::locked::{LockedResults, Verdict};
use crate::store::runs::RunEntry;
use crate::store::{ObjectState, Store};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

/// What read-through did during one run, for the report.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ReadThroughReport {
    /// The remote (redacted).
    pub url: String,
    /// Keys looked up remotely (local misses).
    pub looked_up: usize,
    /// Of those, found, verified and restored.
    pub hits: usize,
    pub objects_fetched: usize,
    pub bytes_fetched: u64,
    /// Objects or entries refused (hash mismatch, malformed entry), named.
    pub refused: Vec<String>,
    /// Why the remote was given up, if it was.
    pub unavailable: Option<String>,
    /// Instances restored from this remote for keys the lock did not record (so nothing
    /// vouched for them but the remote), in plan order.
    pub unlocked: Vec<String>,
    /// Time spent in remote lookups (wall clock, summed over stages).
    pub lookup_ms: f64,
}

/// Read-through for one run: local misses are looked up on the remote before they execute.
pub struct ReadThrough {
    remote: Remote,
    breaker: Breaker,
    looked_up: AtomicUsize,
    hits: AtomicUsize,
    objects: AtomicUsize,
    bytes: AtomicU64,
    lookup_us: AtomicU64,
    refused: Mutex<Vec<String>>,
    notes: Mutex<Vec<String>>,
    /// Instances restored from remote entries for keys the lock does not record.
    unlocked: Mutex<Vec<String>>,
}

impl std::fmt::Debug for ReadThrough {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ReadThrough({})", self.remote.url())
    }
}

impl ReadThrough {
    pub fn new(remote: Remote) -> ReadThrough {
        ReadThrough {
            remote,
            breaker: Breaker::default(),
            looked_up: AtomicUsize::new(0),
            hits: AtomicUsize::new(0),
            objects: AtomicUsize::new(0),
            bytes: AtomicU64::new(0),
            lookup_us: AtomicU64::new(0),
            refused: Mutex::new(Vec::new()),
            notes: Mutex::new(Vec::new()),
            unlocked: Mutex::new(Vec::new()),
        }
    }

    fn note(&self, s: String) {
        self.notes.lock().unwrap_or_else(|p| p.into_inner()).push(s);
    }

    fn refuse(&self, s: String) {
        self.note(format!("refused from the remote: {s}"));
        self.refused
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(s);
    }

    fn failed(&self, e: &RemoteError) {
        if self.breaker.record(e) {
            self.note(format!(
                "remote {} is not usable ({e}); computing locally for the rest of this run",
                self.remote.url()
            ));
        }
    }

    /// Looks up `(instance, key)` pairs (local misses of one stage) on the remote, in
    /// parallel; for each, the entry once its outputs are verified and stored locally (the
    /// entry too), or `None` (not there, refused, or the remote is given up).
    pub fn lookup(
        &self,
        plan: &Plan,
        store: &Store,
        wanted: &[(usize, Digest)],
        locked: Option<&LockedResults>,
    ) -> Vec<Option<RunEntry>> {
        if wanted.is_empty() || self.breaker.is_down() {
            return wanted.iter().map(|_| None).collect();
        }
        let t0 = Instant::now();
        self.looked_up.fetch_add(wanted.len(), Ordering::Relaxed);
        let found = parallel_map(wanted, self.remote.cache().parallelism(), |(i, key)| {
            self.lookup_one(plan, store, *i, key, locked)
        });
        self.lookup_us
            .fetch_add(t0.elapsed().as_micros() as u64, Ordering::Relaxed);
        found
    }

    fn lookup_one(
        &self,
        plan: &Plan,
        store: &Store,
        inst: usize,
        key: &Digest,
        locked: Option<&LockedResults>,
    ) -> Option<RunEntry> {
        if self.breaker.is_down() {
            return None;
        }
        let remote = self.remote.cache();
        let label = &plan.instances[inst].label;
        let kind = plan.stages[plan.instances[inst].stage].kind;
        let rk = RemoteKey::Run(*key);
        let bytes = match remote.get(&rk) {
            Ok(Some(b)) => b,
            Ok(None) => return None,
            Err(e) => {
                self.failed(&e);
                return None;
            }
        };
        let entry = match serde_json::from_slice::<RunEntry>(&bytes) {
            Ok(e) if entry_fits(kind, &e) => e,
            Ok(_) => {
                self.refuse(format!(
                    "{} for {label}: names another kind, version or outputs than `{}` v{}",
                    rk.short(),
                    kind.name(),
                    kind.version()
                ));
                return None;
            }
            Err(e) => {
                self.refuse(format!(
                    "{} for {label}: not a run-cache entry ({e})",
                    rk.short()
                ));
                return None;
            }
        };
        // The lock wins: for a key it records, only its outputs are accepted (checked
        // before anything is fetched).
        let verdict = locked.map_or(Verdict::Unknown, |l| l.verdict(key, &entry));
        if let Err(why) = entry.check_names().and_then(|()| match &verdict {
            Verdict::Disagrees(why) => Err(why.clone()),
            _ => Ok(()),
        }) {
            self.refuse(format!("{} for {label}: {why}; computing it", rk.short()));
            return None;
        }
        if !self.fetch_outputs(store, &entry, label, &rk) {
            return None;
        }
        if let Err(why) = entry.check_metrics(store) {
            self.refuse(format!("{} for {label}: {why}; computing it", rk.short()));
            return None;
        }
        if let Err(e) = store.put_run_entry(key, &entry) {
            self.note(format!("{label}: storing a fetched run-cache entry: {e}"));
            return None;
        }
        if verdict == Verdict::Unknown {
            self.unlocked
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push(label.clone());
        }
        self.hits.fetch_add(1, Ordering::Relaxed);
        Some(entry)
    }

    /// Fetches the entry's outputs the local store lacks, re-hashed; false (noted) when one
    /// is missing on the remote, refused or fails.
    fn fetch_outputs(&self, store: &Store, entry: &RunEntry, label: &str, rk: &RemoteKey) -> bool {
        let remote = self.remote.cache();
        for (name, d) in &entry.outputs {
            if store.check(d, false) == ObjectState::Ok {
                continue;
            }
            match fetch_object(remote, store, d) {
                Ok(Fetched::Stored(n)) => {
                    self.objects.fetch_add(1, Ordering::Relaxed);
                    self.bytes.fetch_add(n, Ordering::Relaxed);
                }
                Ok(Fetched::Absent) => {
                    self.note(format!(
                        "remote has {} for {label} but not its output `{name}` ({}); computing it",
                        rk.short(),
                        RemoteKey::Object(*d).short()
                    ));
                    return false;
                }
                Ok(Fetched::Refused { actual }) => {
                    self.refuse(format!(
                        "{label}.{name} ({}): the remote's bytes hash to {}",
                        RemoteKey::Object(*d).short(),
                        &actual.hex()[..12]
                    ));
                    return false;
                }
                Err(FetchError::Remote(RemoteError::TooLarge(why))) => {
                    self.refuse(format!("{label}.{name}: {why}; computing it"));
                    return false;
                }
                Err(FetchError::Remote(e)) => {
                    self.failed(&e);
                    return false;
                }
                Err(FetchError::Store(e)) => {
                    self.note(format!("{label}: storing a fetched output: {e}"));
                    return false;
                }
            }
        }
        true
    }

    /// Notes gathered so far (refusals, the remote given up), emptied.
    pub fn take_notes(&self) -> Vec<String> {
        std::mem::take(&mut *self.notes.lock().unwrap_or_else(|p| p.into_inner()))
    }

    pub fn report(&self) -> ReadThroughReport {
        ReadThroughReport {
            url: self.remote.url().to_string(),
            looked_up: self.looked_up.load(Ordering::Relaxed),
            hits: self.hits.load(Ordering::Relaxed),
            objects_fetched: self.objects.load(Ordering::Relaxed),
            bytes_fetched: self.bytes.load(Ordering::Relaxed),
            refused: self
                .refused
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .clone(),
            unavailable: self.breaker.reason().map(|e| e.to_string()),
            unlocked: {
                let mut u = self
                    .unlocked
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .clone();
                u.sort();
                u
            },
            lookup_ms: self.lookup_us.load(Ordering::Relaxed) as f64 / 1000.0,
        }
    }
}
