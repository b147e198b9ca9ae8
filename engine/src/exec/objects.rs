//! The input objects one run has already read and verified, kept in memory for the instances
//! after ([`VerifiedObjects`]): the 198 instances of a matrix that read the same upstream
//! output then read it from the store and re-hash it once, not 198 times.
//!
//! An object enters only after the store has read it and found that its bytes hash to its
//! digest ([`crate::store::Store::get`]), so what an instance is given for a digest is exactly
//! what a read of an intact object would give; an object that failed that check (corrupt,
//! missing) is never kept, and the next instance reads it again and fails the same way. Only
//! small objects are kept ([`MAX_OBJECT_BYTES`]), up to [`MAX_TOTAL_BYTES`] for the run: a
//! large input is read per instance as before, so the cache never holds a run's datasets.

use crate::base::canonical::Digest;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// The largest object kept.
pub const MAX_OBJECT_BYTES: usize = 256 * 1024;

/// The most bytes kept for one run; objects read after that are not kept.
pub const MAX_TOTAL_BYTES: usize = 64 << 20;

/// Verified input objects of one run, by digest (shared by its executor's threads).
#[derive(Default)]
pub struct VerifiedObjects {
    held: Mutex<Held>,
}

#[derive(Default)]
struct Held {
    by_digest: HashMap<Digest, Arc<[u8]>>,
    bytes: usize,
}

impl VerifiedObjects {
    pub fn new() -> VerifiedObjects {
        VerifiedObjects::default()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Held> {
        self.held.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The bytes of object `d`, if this run read and verified it.
    pub fn get(&self, d: &Digest) -> Option<Arc<[u8]>> {
        self.lock().by_digest.get(d).cloned()
    }

    /// Keeps `bytes` as object `d`'s. The caller has just verified that they hash to `d`
    /// (the store's read does); too large an object, or one past the run's budget, is not kept.
    pub fn keep_verified(&self, d: Digest, bytes: &Arc<[u8]>) {
        if bytes.len() > MAX_OBJECT_BYTES {
            return;
        }
        let mut held = self.lock();
        if held.bytes + bytes.len() > MAX_TOTAL_BYTES || held.by_digest.contains_key(&d) {
            return;
        }
        held.bytes += bytes.len();
        held.by_digest.insert(d, Arc::clone(bytes));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_objects_are_kept_within_the_budget_and_large_ones_are_not() {
        let cache = VerifiedObjects::new();
        let small: Arc<[u8]> = Arc::from(&b"prep\n"[..]);
        let d = Digest::of(&small);
        assert!(cache.get(&d).is_none());
        cache.keep_verified(d, &small);
        assert_eq!(cache.get(&d).as_deref(), Some(&b"prep\n"[..]));
        let large: Arc<[u8]> = Arc::from(vec![7u8; MAX_OBJECT_BYTES + 1]);
        let dl = Digest::of(&large);
        cache.keep_verified(dl, &large);
        assert!(cache.get(&dl).is_none());
        // Past the run's budget nothing more is kept.
        let mut i = 0u32;
        while cache.lock().bytes + MAX_OBJECT_BYTES <= MAX_TOTAL_BYTES {
            let b: Arc<[u8]> =
                Arc::from([i.to_le_bytes().to_vec(), vec![0u8; MAX_OBJECT_BYTES - 4]].concat());
            cache.keep_verified(Digest::of(&b), &b);
            i += 1;
        }
        let last: Arc<[u8]> = Arc::from(vec![1u8; MAX_OBJECT_BYTES]);
        let dlast = Digest::of(&last);
        cache.keep_verified(dlast, &last);
        assert!(cache.get(&dlast).is_none());
        assert!(cache.lock().bytes <= MAX_TOTAL_BYTES);
        assert!(cache.get(&d).is_some());
    }
}
