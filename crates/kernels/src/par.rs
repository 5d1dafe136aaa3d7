//! The kernels' parallel loops: items handed out one at a time over the rayon pool, with
//! a caller that spins, never sleeps, while the last items finish elsewhere.
//!
//! A rayon parallel iterator ends in a join, and a thread that waits in a join for the
//! other half sleeps on a futex after a few microseconds: on the 2-core VMs here the
//! wake-up took about 300 µs, and in a quick training step the command's own thread fell
//! asleep that way some 30 times per step, in every convolution pass, the optimizer step
//! and batch norm (BENCHMARKS.md, 2026-12-18 evening). [`for_each_index`] waits for the
//! others by spinning (running any rayon work it finds meanwhile), so a late worker costs
//! the caller the remainder of one item, not a wake-up.
//!
//! Which thread runs which item depends on timing; the items are cut by the caller from
//! shapes alone and each writes its own output, so the results do not.

use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs `body(i)` once for every `i` in `0..n`, spread over the current rayon pool, and
/// returns when all have run.
///
/// Items go one at a time from a shared counter to whichever thread is free: the
/// calling thread and up to `threads - 1` helpers it offers the pool. When the counter
/// runs out, the caller spins (running rayon work meanwhile) until the items still
/// running elsewhere are done. Called off the pool, it runs on one of the pool's
/// workers while the caller waits; on one thread or for one item, it is a plain loop on
/// the calling thread. A panic in `body` is raised again on the caller
/// once every started item has finished.
pub fn for_each_index(n: usize, body: impl Fn(usize) + Sync) {
    let threads = rayon::current_num_threads().min(n);
    if threads <= 1 {
        (0..n).for_each(body);
        return;
    }
    if rayon::current_thread_index().is_none() {
        // Off the pool (a library caller's own thread): run on one of its workers, the
        // caller blocking meanwhile, as a rayon parallel iterator would.
        rayon::scope(|_| on_pool(n, threads, &body));
    } else {
        on_pool(n, threads, &body);
    }
}

/// [`for_each_index`] from a pool thread, with `threads` of them taking part.
fn on_pool(n: usize, threads: usize, body: &(impl Fn(usize) + Sync)) {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let panicked = AtomicBool::new(false);
    let payload = std::sync::Mutex::new(None);
    let work = || {
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= n {
                return;
            }
            if let Err(p) = catch_unwind(AssertUnwindSafe(|| body(i))) {
                panicked.store(true, Ordering::Relaxed);
                // Let no other item start; keep the first payload.
                next.store(n, Ordering::Relaxed);
                payload
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .get_or_insert(p);
            }
            done.fetch_add(1, Ordering::Release);
        }
    };
    rayon::scope(|s| {
        for _ in 1..threads {
            s.spawn(|_| work());
        }
        work();
        // Every item has been taken: wait for those still running elsewhere (after a
        // panic, for none: the scope waits for its helpers anyway).
        while done.load(Ordering::Acquire) < n && !panicked.load(Ordering::Relaxed) {
            if rayon::yield_now() != Some(rayon::Yield::Executed) {
                for _ in 0..crate::spin::BACKOFF_SPINS {
                    std::hint::spin_loop();
                }
            }
        }
    });
    if panicked.load(Ordering::Relaxed)
        && let Some(p) = payload.into_inner().unwrap_or_else(|e| e.into_inner())
    {
        resume_unwind(p);
    }
}

/// Runs `body(i, [part i of each output])` for every part `i`: `outs[k]` is cut into
/// parts of `part_lens[k]` elements (its last part may be shorter), and every output
/// must have the same number of parts. Spread over the pool as [`for_each_index`].
///
/// # Panics
///
/// When a part length is zero or the outputs' part counts differ.
pub fn for_each_part<T: Send, const N: usize>(
    outs: [&mut [T]; N],
    part_lens: [usize; N],
    body: impl Fn(usize, [&mut [T]; N]) + Sync,
) {
    assert!(part_lens.iter().all(|&l| l > 0), "par: zero part length");
    let counts: [usize; N] = std::array::from_fn(|k| outs[k].len().div_ceil(part_lens[k]));
    let n = counts.first().copied().unwrap_or(0);
    assert!(counts.iter().all(|&c| c == n), "par: part counts differ");
    let bases = outs.map(|o| Base(o.as_mut_ptr(), o.len()));
    let bases = &bases;
    for_each_index(n, |i| {
        let parts = std::array::from_fn(|k| {
            let Base(ptr, len) = bases[k];
            let start = i * part_lens[k];
            let len = part_lens[k].min(len - start);
            // SAFETY: part `i` of output `k` is `[start, start + len)` of a slice borrowed
            // mutably for this call; `for_each_index` runs each `i` exactly once, so no
            // two live references overlap.
            unsafe { std::slice::from_raw_parts_mut(ptr.add(start), len) }
        });
        body(i, parts)
    });
}

/// `[f(0), …, f(n - 1)]`, the items spread over the pool as [`for_each_index`].
pub fn map<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    for_each_part([&mut out[..]], [1], |i, [slot]| slot[0] = Some(f(i)));
    // Every index ran once (a panicking item would have panicked the call).
    out.into_iter()
        .map(|v| v.expect("par: every item ran"))
        .collect()
}

/// An output's start and length, shared by the threads that write its disjoint parts.
struct Base<T>(*mut T, usize);

impl<T> Clone for Base<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Base<T> {}

// SAFETY: the threads only ever form disjoint `&mut` parts of the output, and `T: Send`.
unsafe impl<T: Send> Send for Base<T> {}
unsafe impl<T: Send> Sync for Base<T> {}

/// A private pool of `threads` threads, for the tests of this crate.
#[cfg(test)]
pub(crate) fn test_pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[cfg(test)]
mod tests {
    use super::test_pool as pool;
    use super::*;

    /// Every index runs exactly once, on and off the pool, for every thread count.
    #[test]
    fn every_index_runs_once() {
        for threads in [1, 2, 3] {
            for n in [0, 1, 2, 7, 100] {
                let hits: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
                pool(threads).install(|| {
                    for_each_index(n, |i| {
                        hits[i].fetch_add(1, Ordering::Relaxed);
                    })
                });
                assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1));
            }
        }
        let hits: Vec<AtomicUsize> = (0..5).map(|_| AtomicUsize::new(0)).collect();
        for_each_index(5, |i| {
            hits[i].fetch_add(1, Ordering::Relaxed);
        });
        assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1));
    }

    /// Items run on two threads at once, called on or off the pool: item 0 waits (up to
    /// 10 s) until item 1 has run, which only another thread can do meanwhile.
    #[test]
    fn items_run_on_more_than_one_thread_on_and_off_the_pool() {
        let both = || {
            let other_ran = AtomicBool::new(false);
            let waited = AtomicBool::new(false);
            for_each_index(2, |i| {
                if i == 1 {
                    other_ran.store(true, Ordering::Release);
                    return;
                }
                let t = std::time::Instant::now();
                while !other_ran.load(Ordering::Acquire)
                    && t.elapsed() < std::time::Duration::from_secs(10)
                {
                    std::hint::spin_loop();
                }
                waited.store(other_ran.load(Ordering::Acquire), Ordering::Relaxed);
            });
            waited.load(Ordering::Relaxed)
        };
        assert!(pool(2).install(both), "on a pool of 2");
        if rayon::current_num_threads() > 1 {
            assert!(both(), "off the pool");
        }
    }

    /// `map` gives `f(i)` at index `i`, on and off a pool: squares of 0..50.
    #[test]
    fn map_keeps_the_order() {
        let want: Vec<usize> = (0..50).map(|i| i * i).collect();
        assert_eq!(pool(3).install(|| map(50, |i| i * i)), want);
        assert_eq!(map(50, |i| i * i), want);
        assert!(map(0, |i| i).is_empty());
    }

    /// Parts of 3 and 2 elements of outputs of 10 and 7: 4 parts each, the last ones
    /// short (1 element), written with the part's index: `0 0 0 1 1 1 2 2 2 3` and
    /// `0 0 1 1 2 2 3`.
    #[test]
    fn parts_cover_the_outputs() {
        let (mut a, mut b) = (vec![9usize; 10], vec![9usize; 7]);
        pool(3).install(|| {
            for_each_part([&mut a[..], &mut b[..]], [3, 2], |i, [pa, pb]| {
                pa.fill(i);
                pb.fill(i);
            })
        });
        assert_eq!(a, [0, 0, 0, 1, 1, 1, 2, 2, 2, 3]);
        assert_eq!(b, [0, 0, 1, 1, 2, 2, 3]);
    }

    #[test]
    #[should_panic(expected = "part counts differ")]
    fn outputs_must_have_as_many_parts() {
        let (mut a, mut b) = (vec![0u8; 10], vec![0u8; 10]);
        for_each_part([&mut a[..], &mut b[..]], [5, 3], |_, _| {});
    }

    /// A panic on any thread reaches the caller, after the items already started.
    #[test]
    fn a_panicking_item_panics_the_caller() {
        let ran = AtomicUsize::new(0);
        let result = pool(2).install(|| {
            catch_unwind(AssertUnwindSafe(|| {
                for_each_index(64, |i| {
                    ran.fetch_add(1, Ordering::Relaxed);
                    if i == 5 {
                        panic!("item 5");
                    }
                })
            }))
        });
        let message = result.expect_err("the panic was lost");
        assert_eq!(message.downcast_ref::<&str>(), Some(&"item 5"));
        assert!(ran.load(Ordering::Relaxed) >= 6);
    }
}
