//! Order-preserving parallel maps. [`ordered_map`] is for the engine's bulk bookkeeping
//! (planning sweep members, probing the cache of a large matrix stage): the items are split
//! into one contiguous chunk per thread. [`parallel_map`] is for blocking requests (a remote
//! cache): each thread takes the next item as it finishes one. Either way the results come
//! back in item order, so what is built from them does not depend on thread scheduling.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// `f` over `items` on up to `threads` scoped threads, in item order. Each result is `Some`,
/// except for the items of a chunk whose thread panicked (it cannot, short of a bug): those
/// are `None`, and the caller decides what a lost result means. With one thread, or fewer
/// than two items, everything runs on the calling thread.
pub fn ordered_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<Option<R>> {
    let threads = threads.min(items.len()).max(1);
    if threads == 1 {
        return items.iter().map(|x| Some(f(x))).collect();
    }
    let chunk = items.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .map(|c| scope.spawn(move || c.iter().map(f).collect::<Vec<R>>()))
            .collect();
        handles
            .into_iter()
            .zip(items.chunks(chunk))
            .flat_map(|(h, c)| match h.join() {
                Ok(v) => v.into_iter().map(Some).collect::<Vec<_>>(),
                Err(_) => c.iter().map(|_| None).collect(),
            })
            .collect()
    })
}

/// `f` over every item on at most `limit` threads; results in the items' order.
pub fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    limit: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let threads = limit.clamp(1, items.len().max(1));
    if threads == 1 {
        return items.iter().map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let slots = Mutex::new(&mut out);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    slots.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(r);
                }
            });
        }
    });
    // Every index below len was taken by exactly one thread; a panicking `f` propagates out of
    // the scope above, so every slot is filled here.
    out.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_item_order_at_any_thread_count() {
        let items: Vec<u64> = (0..1000).collect();
        let want: Vec<Option<u64>> = items.iter().map(|x| Some(x * x + 1)).collect();
        for threads in [0, 1, 2, 3, 7, 64, 5000] {
            assert_eq!(
                ordered_map(&items, threads, |x| x * x + 1),
                want,
                "{threads}"
            );
        }
        assert!(ordered_map(&[] as &[u64], 4, |x| *x).is_empty());
    }

    #[test]
    fn a_panicking_chunk_loses_only_its_own_items() {
        let items: Vec<u32> = (0..8).collect();
        // Two threads: chunks 0..4 and 4..8; the second panics on item 6.
        let out = ordered_map(&items, 2, |&x| {
            if x == 6 {
                panic!("a bug");
            }
            x
        });
        assert_eq!(
            out,
            vec![Some(0), Some(1), Some(2), Some(3), None, None, None, None]
        );
    }

    #[test]
    fn parallel_map_keeps_order_and_bounds_threads() {
        let items: Vec<u64> = (0..1000).collect();
        let live = AtomicUsize::new(0);
        let peak = AtomicUsize::new(0);
        let out = parallel_map(&items, 7, |&x| {
            let n = live.fetch_add(1, Ordering::SeqCst) + 1;
            peak.fetch_max(n, Ordering::SeqCst);
            std::thread::yield_now();
            live.fetch_sub(1, Ordering::SeqCst);
            x * 2
        });
        assert_eq!(out, items.iter().map(|x| x * 2).collect::<Vec<_>>());
        assert!(peak.load(Ordering::SeqCst) <= 7);
        assert!(parallel_map(&[] as &[u8], 4, |_| 0).is_empty());
    }
}
