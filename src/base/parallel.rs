//! One parallel map for the crate's embarrassingly parallel loops (the Σ-GIRL cost's column of
//! intervals, the finite-difference stencil of the Lake Como optimiser).
//!
//! [`map`] runs `f(0), …, f(n − 1)` on scoped threads and returns the results in index order.
//! Every `f(i)` is computed exactly once and independently of the others, so the results do not
//! depend on the thread count. Each worker takes the next index not yet taken (one shared
//! counter), so items of uneven cost are shared evenly: a fixed interleave (worker k takes
//! k, k + T, …) gave one worker every even EM restart (all k-means++ starts under `mixed`
//! initialisation) and left the other idle half the time.
//!
//! Why not rayon: these loops have tens to hundreds of coarse items, where a work-stealing pool
//! buys nothing over one shared counter, and a few lines on `std::thread::scope` keep the dependency
//! tree (and the build on small machines) lean.

/// The worker count for a `threads` setting: `0` means all cores (at least 1).
pub fn resolve_threads(threads: usize) -> usize {
    match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    }
}

/// `[f(0), f(1), …, f(n − 1)]`, computed on `threads` scoped workers (`0` = all cores; never
/// more workers than items; a single worker runs on the calling thread, spawning none). The result
/// is in index order and independent of `threads`. A panic in `f` is propagated.
pub fn map<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = resolve_threads(threads).clamp(1, n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    let f = &f;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let next = &next;
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(move || {
                    let mut part = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= n {
                            break part;
                        }
                        part.push((i, f(i)));
                    }
                })
            })
            .collect();
        for h in handles {
            let part = h.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
            for (i, r) in part {
                out[i] = Some(r);
            }
        }
    });
    out.into_iter()
        .map(|x| x.expect("every index computed"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_are_in_index_order_for_any_thread_count() {
        let serial: Vec<u64> = (0..37).map(|i| (i as u64).pow(3) ^ 0x5a5a).collect();
        for threads in [0, 1, 2, 3, 8, 64] {
            assert_eq!(
                map(37, threads, |i| (i as u64).pow(3) ^ 0x5a5a),
                serial,
                "{threads}"
            );
        }
        assert!(map(0, 4, |i| i).is_empty());
        assert_eq!(map(1, 4, |i| i + 1), vec![1]);
    }

    #[test]
    fn every_index_is_computed_once() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let calls = AtomicUsize::new(0);
        let out = map(100, 3, |i| {
            calls.fetch_add(1, Ordering::Relaxed);
            i
        });
        assert_eq!(calls.load(Ordering::Relaxed), 100);
        assert_eq!(out, (0..100).collect::<Vec<_>>());
    }

    #[test]
    #[should_panic(expected = "item 5")]
    fn a_panic_in_a_worker_reaches_the_caller() {
        map(10, 2, |i| {
            if i == 5 {
                panic!("item 5");
            }
            i
        });
    }
}
