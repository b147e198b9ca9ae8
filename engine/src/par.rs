//! An order-preserving parallel map for the engine's bulk bookkeeping (planning sweep
//! members, probing the cache of a large matrix stage): the items are split into one
//! contiguous chunk per thread and the results come back in item order, so what is built
//! from them does not depend on thread scheduling.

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
}
