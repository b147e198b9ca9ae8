//! A per-run cache of decoded inputs, which stage kinds opt into through
//! [`StageContext::decoded`](crate::StageContext::decoded).
//!
//! Many instances of a run read the same bytes (every item of a 1,100-way matrix reads the
//! same task file); a kind that parses them can ask the context to decode them once per run.
//! An entry is keyed by the *decoder type* (a type the kind names, so two ways of decoding the
//! same bytes never share an entry), the type of the value, and the content digest of every
//! input the decoding reads, in order. The value is a pure function of those bytes, so a
//! result is the same with and without the cache; only successful decodings are kept (a
//! failing one is decoded again by the next instance, which reports its own error).
//!
//! The same cache holds [`StageContext::memo`](crate::StageContext::memo) values: results
//! of a pure computation keyed by the digest of bytes the kind writes down (everything the
//! computation depends on), for work that instances with different params share.
//!
//! The cache lives as long as one executor (one run, or one SLURM job in `pipeline worker`)
//! and holds only what kinds put in it. Two threads asking for the same entry at once decode
//! it once: the second waits for the first.

use crate::base::canonical::Digest;
use std::any::{Any, TypeId};
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

type Value = Arc<dyn Any + Send + Sync>;
type Slot = Arc<Mutex<Option<Value>>>;

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Key {
    decoder: TypeId,
    value: TypeId,
    digests: Vec<Digest>,
}

/// Decoded values shared by the instances of one run (see the module docs).
#[derive(Default)]
pub struct DecodeCache {
    slots: Mutex<HashMap<Key, Slot>>,
    decodes: AtomicUsize,
    hits: AtomicUsize,
}

impl std::fmt::Debug for DecodeCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DecodeCache")
            .field("decodes", &self.decodes())
            .field("hits", &self.hits())
            .finish()
    }
}

impl DecodeCache {
    pub fn new() -> Self {
        Self::default()
    }

    /// The value decoder `D` made of the inputs with these digests, decoding it with `decode`
    /// if this cache does not hold it yet. An error is returned as is and not kept.
    pub fn get_or_decode<D: 'static, T: Send + Sync + 'static, E>(
        &self,
        digests: Vec<Digest>,
        decode: impl FnOnce() -> Result<T, E>,
    ) -> Result<Arc<T>, E> {
        let slot = self.slot::<D, T>(digests);
        // Only this entry is held while decoding: a decoder may read other entries.
        let mut value = slot.lock().unwrap_or_else(|p| p.into_inner());
        self.fill(&mut value, decode)
    }

    /// [`Self::get_or_decode`], unless another thread holds the entry at this moment (it is
    /// decoding it, or reading it): then `None` at once, and nothing is decoded.
    pub fn try_get_or_decode<D: 'static, T: Send + Sync + 'static, E>(
        &self,
        digests: Vec<Digest>,
        decode: impl FnOnce() -> Result<T, E>,
    ) -> Option<Result<Arc<T>, E>> {
        let slot = self.slot::<D, T>(digests);
        let mut value = match slot.try_lock() {
            Ok(value) => value,
            Err(std::sync::TryLockError::Poisoned(p)) => p.into_inner(),
            Err(std::sync::TryLockError::WouldBlock) => return None,
        };
        Some(self.fill(&mut value, decode))
    }

    /// The entry of decoder `D`, value type `T` and these digests (created empty).
    fn slot<D: 'static, T: 'static>(&self, digests: Vec<Digest>) -> Slot {
        let key = Key {
            decoder: TypeId::of::<D>(),
            value: TypeId::of::<T>(),
            digests,
        };
        let mut slots = self.slots.lock().unwrap_or_else(|p| p.into_inner());
        Arc::clone(slots.entry(key).or_default())
    }

    /// The value in a locked slot, decoding it first if the slot is empty.
    fn fill<T: Send + Sync + 'static, E>(
        &self,
        value: &mut Option<Value>,
        decode: impl FnOnce() -> Result<T, E>,
    ) -> Result<Arc<T>, E> {
        if let Some(v) = value.as_ref() {
            self.hits.fetch_add(1, Ordering::Relaxed);
            return Ok(Arc::clone(v)
                .downcast::<T>()
                .expect("the key holds the value's type"));
        }
        let decoded = Arc::new(decode()?);
        self.decodes.fetch_add(1, Ordering::Relaxed);
        *value = Some(Arc::clone(&decoded) as Value);
        Ok(decoded)
    }

    /// How many values were decoded (and kept) so far.
    pub fn decodes(&self) -> usize {
        self.decodes.load(Ordering::Relaxed)
    }
    /// How many requests were answered from the cache.
    pub fn hits(&self) -> usize {
        self.hits.load(Ordering::Relaxed)
    }
    /// How many entries the cache holds.
    pub fn len(&self) -> usize {
        self.slots
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .values()
            .filter(|s| s.lock().unwrap_or_else(|p| p.into_inner()).is_some())
            .count()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Upper;
    struct Lower;

    fn d(bytes: &[u8]) -> Digest {
        Digest::of(bytes)
    }

    #[test]
    fn one_digest_is_decoded_once() {
        let cache = DecodeCache::new();
        let mut calls = 0;
        for _ in 0..5 {
            let v = cache
                .get_or_decode::<Upper, String, ()>(vec![d(b"abc")], || {
                    calls += 1;
                    Ok("ABC".to_string())
                })
                .unwrap();
            assert_eq!(*v, "ABC");
        }
        assert_eq!(calls, 1);
        assert_eq!((cache.decodes(), cache.hits(), cache.len()), (1, 4, 1));
    }

    #[test]
    fn other_digests_decoders_and_types_are_separate_entries() {
        let cache = DecodeCache::new();
        let a = cache
            .get_or_decode::<Upper, String, ()>(vec![d(b"a")], || Ok("A".into()))
            .unwrap();
        let b = cache
            .get_or_decode::<Upper, String, ()>(vec![d(b"b")], || Ok("B".into()))
            .unwrap();
        let lower = cache
            .get_or_decode::<Lower, String, ()>(vec![d(b"a")], || Ok("a".into()))
            .unwrap();
        let len = cache
            .get_or_decode::<Upper, usize, ()>(vec![d(b"a")], || Ok(1))
            .unwrap();
        let pair = cache
            .get_or_decode::<Upper, String, ()>(vec![d(b"a"), d(b"b")], || Ok("AB".into()))
            .unwrap();
        assert_eq!(
            (a.as_str(), b.as_str(), lower.as_str(), *len, pair.as_str()),
            ("A", "B", "a", 1, "AB")
        );
        assert_eq!((cache.decodes(), cache.hits()), (5, 0));
    }

    #[test]
    fn errors_are_not_kept() {
        let cache = DecodeCache::new();
        let e = cache.get_or_decode::<Upper, String, String>(vec![d(b"x")], || Err("bad".into()));
        assert_eq!(e.unwrap_err(), "bad");
        let v = cache
            .get_or_decode::<Upper, String, String>(vec![d(b"x")], || Ok("X".into()))
            .unwrap();
        assert_eq!(*v, "X");
        assert_eq!(cache.decodes(), 1);
    }

    #[test]
    fn threads_asking_at_once_decode_once() {
        let cache = DecodeCache::new();
        let calls = AtomicUsize::new(0);
        std::thread::scope(|s| {
            for _ in 0..8 {
                s.spawn(|| {
                    let v = cache
                        .get_or_decode::<Upper, u64, ()>(vec![d(b"slow")], || {
                            calls.fetch_add(1, Ordering::SeqCst);
                            std::thread::sleep(std::time::Duration::from_millis(20));
                            Ok(42)
                        })
                        .unwrap();
                    assert_eq!(*v, 42);
                });
            }
        });
        assert_eq!(calls.load(Ordering::SeqCst), 1);
    }

    #[test]
    fn a_decoder_may_read_another_entry() {
        let cache = DecodeCache::new();
        let outer = cache
            .get_or_decode::<Upper, String, ()>(vec![d(b"o")], || {
                let inner = cache
                    .get_or_decode::<Lower, String, ()>(vec![d(b"i")], || Ok("i".to_string()))?;
                Ok(format!("O{inner}"))
            })
            .unwrap();
        assert_eq!(*outer, "Oi");
    }

    #[test]
    fn try_returns_none_while_another_thread_decodes() {
        use std::sync::mpsc::channel;
        use std::time::Duration;
        let cache = DecodeCache::new();
        let (inside_tx, inside_rx) = channel();
        let (release_tx, release_rx) = channel::<()>();
        let cache = &cache;
        std::thread::scope(|s| {
            let holder = s.spawn(move || {
                cache
                    .get_or_decode::<Upper, u64, ()>(vec![d(b"k")], || {
                        inside_tx.send(()).unwrap();
                        release_rx.recv_timeout(Duration::from_secs(30)).unwrap();
                        Ok(7)
                    })
                    .unwrap()
            });
            inside_rx.recv_timeout(Duration::from_secs(30)).unwrap();
            let busy = cache.try_get_or_decode::<Upper, u64, ()>(vec![d(b"k")], || Ok(8));
            assert!(busy.is_none(), "the entry being decoded is reported busy");
            // Another entry is free meanwhile.
            let other = cache.try_get_or_decode::<Upper, u64, ()>(vec![d(b"j")], || Ok(9));
            assert_eq!(*other.unwrap().unwrap(), 9);
            release_tx.send(()).unwrap();
            assert_eq!(*holder.join().unwrap(), 7);
        });
        let done = cache.try_get_or_decode::<Upper, u64, ()>(vec![d(b"k")], || Ok(8));
        assert_eq!(
            *done.unwrap().unwrap(),
            7,
            "a decoded entry is found, not decoded again"
        );
        assert_eq!((cache.decodes(), cache.hits()), (2, 1));
    }
}
