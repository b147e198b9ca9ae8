//! Remote caches: a store shared between machines, and how a run reads through one.
//!
//! A remote holds two kinds of entries, in the layout of Bazel's HTTP remote cache:
//! `cas/<hex>` is the object whose BLAKE3 digest is `<hex>`, and `ac/<hex>` is the run-cache
//! entry (canonical JSON of [`RunEntry`]) of the cache key `<hex>`. Implementations of
//! [`RemoteCache`] (HTTP, S3, GCS, Azure, `file://`) live in the `remote` crate, so that the
//! engine needs no network stack; `push` and `pull` are in [`crate::transfer`].
//!
//! Nothing that comes from a remote is trusted: every object is re-hashed and refused on a
//! mismatch (named and counted, never stored), and lands in the local store only through its
//! atomic `put`, so an interrupted download leaves nothing behind. A remote never enters a
//! cache key, a lock or a run record. A remote that stops answering is given up for the rest
//! of the command with one notice ([`Breaker`]); the run then computes locally.

use crate::base::canonical::Digest;
use crate::base::par::parallel_map;
use crate::plan::Plan;
use crate::store::runs::RunEntry;
use crate::store::{ObjectState, Store, StoreError};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

/// One entry of a remote: an object or a run-cache entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RemoteKey {
    /// `cas/<hex>`: the bytes whose digest is this.
    Object(Digest),
    /// `ac/<hex>`: the run-cache entry of this cache key.
    Run(Digest),
}

impl RemoteKey {
    /// The entry's path below the remote's root: `cas/<hex>` or `ac/<hex>`.
    pub fn path(&self) -> String {
        match self {
            RemoteKey::Object(d) => format!("cas/{}", d.hex()),
            RemoteKey::Run(k) => format!("ac/{}", k.hex()),
        }
    }
    /// `cas/<first 12 hex digits>`, for messages.
    pub fn short(&self) -> String {
        match self {
            RemoteKey::Object(d) => format!("cas/{}", &d.hex()[..12]),
            RemoteKey::Run(k) => format!("ac/{}", &k.hex()[..12]),
        }
    }
}

/// Why a remote operation failed. "Not there" is not an error: [`RemoteCache::get`] returns
/// `Ok(None)` and [`RemoteCache::contains`] `Ok(false)`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RemoteError {
    /// No answer: connection refused, name not resolved, timed out, or server errors that
    /// persisted through the retries.
    #[error("{0}")]
    Unreachable(String),
    /// The remote refused: missing or wrong credentials (401/403), or a read-only server
    /// (403/405 on a write).
    #[error("{0}")]
    Forbidden(String),
    /// Anything else (an unexpected status, a malformed answer).
    #[error("{0}")]
    Other(String),
}

/// A shared cache in the Bazel HTTP remote-cache layout. Calls block; they may be made from
/// many threads at once (the engine bounds how many, see [`RemoteCache::parallelism`]).
pub trait RemoteCache: Send + Sync {
    /// The remote's address for messages, with credentials removed (see [`redact_url`](crate::base::url::redact_url)).
    fn url(&self) -> &str;
    /// The entry's bytes, or `None` when the remote does not have it.
    fn get(&self, key: &RemoteKey) -> Result<Option<Vec<u8>>, RemoteError>;
    /// Whether the remote has the entry (an HTTP `HEAD`), without transferring it.
    fn contains(&self, key: &RemoteKey) -> Result<bool, RemoteError>;
    /// Stores the entry; an entry that lands is complete (the servers write atomically).
    fn put(&self, key: &RemoteKey, bytes: &[u8]) -> Result<(), RemoteError>;
    /// How many requests the engine keeps in flight at once.
    fn parallelism(&self) -> usize {
        32
    }
}

/// A remote as the engine passes it around (cheap to clone; `Debug` shows the redacted URL).
#[derive(Clone)]
pub struct Remote(pub Arc<dyn RemoteCache>);

impl Remote {
    pub fn cache(&self) -> &dyn RemoteCache {
        self.0.as_ref()
    }
    pub fn url(&self) -> &str {
        self.0.url()
    }
}

impl std::fmt::Debug for Remote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Remote({})", self.0.url())
    }
}

/// Gives a remote up for the rest of a command after it failed to answer (or refused us),
/// so that a dead remote costs one timeout, not one per request.
#[derive(Default)]
pub struct Breaker {
    down: AtomicBool,
    reason: Mutex<Option<RemoteError>>,
    others: AtomicUsize,
}

/// Unexpected answers tolerated before the remote is given up.
const MAX_OTHER_ERRORS: usize = 5;

impl Breaker {
    pub fn is_down(&self) -> bool {
        self.down.load(Ordering::Relaxed)
    }
    /// Records a failure; returns true if this call gave the remote up.
    pub fn record(&self, e: &RemoteError) -> bool {
        let trip = match e {
            RemoteError::Unreachable(_) | RemoteError::Forbidden(_) => true,
            RemoteError::Other(_) => {
                self.others.fetch_add(1, Ordering::Relaxed) + 1 >= MAX_OTHER_ERRORS
            }
        };
        if trip && !self.down.swap(true, Ordering::Relaxed) {
            *self.reason.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.clone());
            return true;
        }
        false
    }
    /// Why the remote was given up, if it was.
    pub fn reason(&self) -> Option<RemoteError> {
        self.reason
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
}

/// What fetching one object did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fetched {
    /// Re-hashed, matched, and stored locally (this many bytes).
    Stored(u64),
    /// The remote does not have it.
    Absent,
    /// The remote's bytes hash to something else: refused, not stored.
    Refused { actual: Digest },
}

/// Why fetching failed: the remote, or the local store.
#[derive(Debug, thiserror::Error)]
pub enum FetchError {
    #[error(transparent)]
    Remote(#[from] RemoteError),
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Downloads object `d`, re-hashes it and stores it locally only if it matches.
pub fn fetch_object(
    remote: &dyn RemoteCache,
    store: &Store,
    d: &Digest,
) -> Result<Fetched, FetchError> {
    let Some(bytes) = remote.get(&RemoteKey::Object(*d))? else {
        return Ok(Fetched::Absent);
    };
    let actual = Digest::of(&bytes);
    if actual != *d {
        return Ok(Fetched::Refused { actual });
    }
    store.put(&bytes)?;
    Ok(Fetched::Stored(bytes.len() as u64))
}

/// Whether a run-cache entry is one that `kind` (at its version) could have written: the
/// same check the local cache applies (see `runner::probe_cache`).
pub fn entry_fits(kind: &dyn crate::StageKind, entry: &RunEntry) -> bool {
    entry.kind == kind.name()
        && entry.version == kind.version()
        && kind
            .outputs()
            .iter()
            .all(|o| entry.outputs.contains_key(o.name))
}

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
    ) -> Vec<Option<RunEntry>> {
        if wanted.is_empty() || self.breaker.is_down() {
            return wanted.iter().map(|_| None).collect();
        }
        let t0 = Instant::now();
        self.looked_up.fetch_add(wanted.len(), Ordering::Relaxed);
        let found = parallel_map(wanted, self.remote.cache().parallelism(), |(i, key)| {
            self.lookup_one(plan, store, *i, key)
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
                    return None;
                }
                Ok(Fetched::Refused { actual }) => {
                    self.refuse(format!(
                        "{label}.{name} ({}): the remote's bytes hash to {}",
                        RemoteKey::Object(*d).short(),
                        &actual.hex()[..12]
                    ));
                    return None;
                }
                Err(FetchError::Remote(e)) => {
                    self.failed(&e);
                    return None;
                }
                Err(FetchError::Store(e)) => {
                    self.note(format!("{label}: storing a fetched output: {e}"));
                    return None;
                }
            }
        }
        if let Err(e) = store.put_run_entry(key, &entry) {
            self.note(format!("{label}: storing a fetched run-cache entry: {e}"));
            return None;
        }
        self.hits.fetch_add(1, Ordering::Relaxed);
        Some(entry)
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
            lookup_ms: self.lookup_us.load(Ordering::Relaxed) as f64 / 1000.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn breaker_trips_once_on_unreachable_and_after_repeated_oddities() {
        let b = Breaker::default();
        assert!(!b.record(&RemoteError::Other("x".into())));
        assert!(!b.is_down());
        assert!(b.record(&RemoteError::Unreachable("refused".into())));
        assert!(!b.record(&RemoteError::Unreachable("again".into())));
        assert_eq!(b.reason(), Some(RemoteError::Unreachable("refused".into())));
        let b = Breaker::default();
        for _ in 0..MAX_OTHER_ERRORS - 1 {
            assert!(!b.record(&RemoteError::Other("odd".into())));
        }
        assert!(b.record(&RemoteError::Other("odd".into())));
    }
}
