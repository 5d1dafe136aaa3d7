//! Keeps the rayon pool's idle workers spinning for work while a command runs, instead of
//! letting them fall asleep between two parallel kernel calls.
//!
//! A rayon worker that finds no work for a few microseconds goes to sleep on a futex, and
//! every parallel call then wakes it again. On the 2-core virtual machines this project
//! is measured on, a wake-up costs about 300 µs (the idle virtual CPU is halted, and the
//! hypervisor has to run it again), while a training step of the quick model makes some
//! hundred parallel calls of 0.1-1 ms each, with short serial stretches between them: the
//! second worker joined each call late, and the step ran barely faster on two threads
//! than on one. OpenMP runtimes, and so PyTorch, spin for a while before they sleep
//! (`KMP_BLOCKTIME`, `GOMP_SPINCOUNT`); [`with_spinning_workers`] does the same for the
//! global rayon pool.
//!
//! How the work is cut does not change (it depends on shapes alone), so neither do the
//! results: only who picks a piece up, and how soon.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Pause hints between two looks for work of an idle spinning worker (each look reads
/// the other workers' queues, whose cache lines their owners are writing).
pub(crate) const BACKOFF_SPINS: u32 = 32;

/// How long an idle worker spins when no work arrives before it stops spinning for good
/// and sleeps as rayon's workers normally do (what `GARM_SPIN_MS` sets in `garm`).
pub const DEFAULT_IDLE_LIMIT: Duration = Duration::from_millis(1000);

/// Runs `f` on a worker of the current rayon pool while every other worker, whenever it
/// has nothing to do, spins looking for work ([`rayon::yield_now`]) instead of sleeping.
///
/// A worker stops spinning when `f` returns, or once it has found no work for
/// `idle_limit` in a row (from then on it sleeps as usual, so a long serial stretch, say
/// waiting for input, does not keep a core busy). `Duration::ZERO` spins not at all. With
/// one thread this is `f()` on that thread.
///
/// Each worker gets its spinning job from its own broadcast queue, which it reads before
/// it steals: the workers are idle when this is called, so they start spinning before
/// any of `f`'s work exists, and never spin nested inside a piece of that work.
pub fn with_spinning_workers<R: Send>(idle_limit: Duration, f: impl FnOnce() -> R + Send) -> R {
    let stop = AtomicBool::new(false);
    rayon::scope(|s| {
        if !idle_limit.is_zero() {
            let home = rayon::current_thread_index();
            let stop = &stop;
            s.spawn_broadcast(move |_, ctx| {
                if Some(ctx.index()) != home {
                    spin_for_work(stop, idle_limit);
                }
            });
        }
        let out = f();
        stop.store(true, Ordering::Release);
        out
    })
}

/// Why [`spin_for_work`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SpinEnd {
    /// `stop` was set.
    Stopped,
    /// No work came for the idle limit.
    Idle,
    /// Not called on a pool thread.
    NotInPool,
}

/// Executes whatever work the pool has until `stop` is set or none came for `idle_limit`.
fn spin_for_work(stop: &AtomicBool, idle_limit: Duration) -> SpinEnd {
    // The clock is read once every this many idle rounds (a round is a few atomic loads).
    const ROUNDS_PER_CLOCK_READ: u32 = 256;
    let mut idle_since: Option<Instant> = None;
    let mut rounds = 0u32;
    while !stop.load(Ordering::Acquire) {
        match rayon::yield_now() {
            Some(rayon::Yield::Executed) => idle_since = None,
            Some(rayon::Yield::Idle) => {
                rounds = rounds.wrapping_add(1);
                if rounds.is_multiple_of(ROUNDS_PER_CLOCK_READ) {
                    let since = *idle_since.get_or_insert_with(Instant::now);
                    if since.elapsed() >= idle_limit {
                        return SpinEnd::Idle;
                    }
                }
                for _ in 0..BACKOFF_SPINS {
                    std::hint::spin_loop();
                }
            }
            // Not on a pool thread (cannot happen for a broadcast job).
            None => return SpinEnd::NotInPool,
        }
    }
    SpinEnd::Stopped
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::par::test_pool as pool;
    use rayon::prelude::*;

    /// `i` plus a hash of it in `0..=6`, a few microseconds of work.
    fn hash(i: u64) -> u64 {
        (0..2000u64).fold(i, |a, b| a.wrapping_mul(31).wrapping_add(b)) % 7 + i
    }

    /// `f` runs on a worker, its parallel work is complete, another worker takes part in
    /// it, and the call returns `f`'s value once `f` is done (a spinner that did not stop
    /// would hang the scope, and so this test).
    #[test]
    fn work_inside_is_shared_and_complete_and_the_call_returns() {
        for threads in [1, 3] {
            let pool = pool(threads);
            let (sum, shared) = pool.install(|| {
                with_spinning_workers(DEFAULT_IDLE_LIMIT, || {
                    assert!(rayon::current_thread_index().is_some());
                    let sum: u64 = (0..2000usize).into_par_iter().map(|i| hash(i as u64)).sum();
                    // The left half waits (up to 10 s) for the right half to run: only
                    // another worker can run it meanwhile.
                    let shared = threads == 1 || {
                        let other_ran = AtomicBool::new(false);
                        let (seen, ()) = rayon::join(
                            || {
                                let t = Instant::now();
                                while !other_ran.load(Ordering::Acquire)
                                    && t.elapsed() < Duration::from_secs(10)
                                {
                                    std::hint::spin_loop();
                                }
                                other_ran.load(Ordering::Acquire)
                            },
                            || other_ran.store(true, Ordering::Release),
                        );
                        seen
                    };
                    (sum, shared)
                })
            });
            // Σ i for i < 2000 is 1 999 000; each item adds its hash mod 7 (0..=6) on top.
            let expected: u64 = (0..2000u64).map(hash).sum();
            assert_eq!(sum, expected);
            assert!(sum >= 1_999_000);
            assert!(shared, "no other of {threads} workers took part");
        }
    }

    /// A spinner returns once no work came for the idle limit (and not before), at once
    /// when told to stop, and at once off the pool.
    #[test]
    fn a_spinner_stops_when_idle_for_the_limit_or_told_to() {
        let pool = pool(1);
        let limit = Duration::from_millis(20);
        let (end, waited) = pool.install(|| {
            let t = Instant::now();
            (spin_for_work(&AtomicBool::new(false), limit), t.elapsed())
        });
        assert_eq!(end, SpinEnd::Idle);
        assert!(waited >= limit, "gave up after {waited:?}");
        let stopped = pool.install(|| spin_for_work(&AtomicBool::new(true), limit));
        assert_eq!(stopped, SpinEnd::Stopped);
        assert_eq!(
            spin_for_work(&AtomicBool::new(false), limit),
            SpinEnd::NotInPool
        );
    }

    /// With spinning off (`Duration::ZERO`), or an idle limit shorter than a serial
    /// stretch of `f`, the call still returns `f`'s value.
    #[test]
    fn short_or_zero_idle_limits_change_nothing_but_the_waiting() {
        let pool = pool(2);
        for limit in [Duration::ZERO, Duration::from_millis(1)] {
            let out = pool.install(|| {
                with_spinning_workers(limit, || {
                    std::thread::sleep(Duration::from_millis(10));
                    (0..100u32).into_par_iter().map(|i| i * 2).sum::<u32>()
                })
            });
            // 2 · (0 + … + 99) = 9900
            assert_eq!(out, 9900);
        }
    }
}
