//! Remote caches: a store shared between machines ([`RemoteCache`]), how a run reads through
//! one ([`read_through`]) and which remote a command uses ([`config`]).
//!
//! A remote holds two kinds of entries, in the layout of Bazel's HTTP remote cache:
//! `cas/<hex>` is the object whose BLAKE3 digest is `<hex>`, and `ac/<hex>` is the run-cache
//! entry (canonical JSON of [`RunEntry`]) of the cache key `<hex>`. Implementations of
//! [`RemoteCache`] (HTTP, S3, GCS, Azure, `file://`) live in the `remote` crate, so that the
//! engine needs no network stack; `push` and `pull` are operations (`ops::transfer`).
//!
//! Nothing that comes from a remote is trusted: every object is re-hashed and refused on a
//! mismatch (named and counted, never stored), streamed into a temp file of the local store
//! and renamed into place only after the hash check, so an interrupted download leaves
//! nothing behind. A run-cache entry is a proposal: for a key the lock records, it must
//! agree with the lock (`store::locked`); its names and metrics are checked for any key. A remote never enters a
//! cache key, a lock or a run record. A remote that stops answering is given up for the rest
//! of the command with one notice ([`Breaker`]); the run then computes locally.

pub mod config;
pub mod read_through;

use crate::base::canonical::Digest;
use crate::store::runs::RunEntry;
use crate::store::{Store, StoreError};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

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
    /// The answer is larger than the remote's size cap: refused before it was all read.
    #[error("{0}")]
    TooLarge(String),
}

/// A shared cache in the Bazel HTTP remote-cache layout. Calls block; they may be made from
/// many threads at once (the engine bounds how many, see [`RemoteCache::parallelism`]).
pub trait RemoteCache: Send + Sync {
    /// The remote's address for messages, with credentials removed (see [`redact_url`](crate::base::url::redact_url)).
    fn url(&self) -> &str;
    /// The entry's bytes, or `None` when the remote does not have it.
    fn get(&self, key: &RemoteKey) -> Result<Option<Vec<u8>>, RemoteError>;
    /// Writes the entry's bytes into `sink` as they arrive (never held whole), and returns
    /// how many there were, or `None` when the remote does not have it. An answer over the
    /// remote's size cap fails as [`RemoteError::TooLarge`] part-way; what was written by
    /// then is the caller's to discard. The default goes through [`RemoteCache::get`].
    fn get_into(
        &self,
        key: &RemoteKey,
        sink: &mut dyn std::io::Write,
    ) -> Result<Option<u64>, RemoteError> {
        let Some(bytes) = self.get(key)? else {
            return Ok(None);
        };
        sink.write_all(&bytes)
            .map_err(|e| RemoteError::Other(format!("{}: {e}", key.short())))?;
        Ok(Some(bytes.len() as u64))
    }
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
            RemoteError::Other(_) | RemoteError::TooLarge(_) => {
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

/// Downloads object `d`, streamed into the hasher and a temp file of the local store, and
/// stores it only if it hashes to `d` (else the temp file is removed): memory stays flat
/// whatever the remote sends, within the remote's size cap.
pub fn fetch_object(
    remote: &dyn RemoteCache,
    store: &Store,
    d: &Digest,
) -> Result<Fetched, FetchError> {
    let mut writer = store.object_writer()?;
    if remote
        .get_into(&RemoteKey::Object(*d), &mut writer)?
        .is_none()
    {
        return Ok(Fetched::Absent);
    }
    match writer.finish(d)? {
        Ok(n) => Ok(Fetched::Stored(n)),
        Err(actual) => Ok(Fetched::Refused { actual }),
    }
}

/// Whether a run-cache entry is one that `kind` (at its version) could have written: the
/// same check the local cache applies (see `runner::probe_cache`).
pub fn entry_fits(kind: &dyn crate::kind::StageKind, entry: &RunEntry) -> bool {
    entry.kind == kind.name()
        && entry.version == kind.version()
        && kind
            .outputs()
            .iter()
            .all(|o| entry.outputs.contains_key(o.name))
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
