//! Wall time and arithmetic of the convolution kernels, per pass, for `garm bench`.
//!
//! Each kernel call is timed on the calling thread (the call itself runs on all cores), so
//! the sums are the wall-clock share of the convolutions in a step.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The three passes of a convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    /// `y = x * w`.
    Forward,
    /// `dx` from `dy` and `w`.
    InputGrad,
    /// `dw` from `x` and `dy`.
    WeightGrad,
}

/// Totals of one pass since the last [`reset`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PassTotals {
    /// Kernel calls.
    pub calls: u64,
    /// Floating-point operations of the matrix products (2 per multiply-add).
    pub flops: u64,
    /// Wall time inside the kernel calls.
    pub elapsed_secs: f64,
}

impl PassTotals {
    /// Achieved rate, GFLOP/s of wall time.
    pub fn gflop_per_s(&self) -> f64 {
        if self.elapsed_secs > 0.0 {
            self.flops as f64 / self.elapsed_secs / 1e9
        } else {
            0.0
        }
    }
}

struct Counters {
    calls: AtomicU64,
    flops: AtomicU64,
    nanos: AtomicU64,
}

impl Counters {
    const fn new() -> Self {
        Self {
            calls: AtomicU64::new(0),
            flops: AtomicU64::new(0),
            nanos: AtomicU64::new(0),
        }
    }
}

static COUNTERS: [Counters; 3] = [Counters::new(), Counters::new(), Counters::new()];

fn slot(pass: Pass) -> &'static Counters {
    &COUNTERS[pass as usize]
}

/// Runs `f`, adding its wall time and `flops` to `pass`.
pub fn timed<T>(pass: Pass, flops: u64, f: impl FnOnce() -> T) -> T {
    let start = Instant::now();
    let out = f();
    let c = slot(pass);
    c.calls.fetch_add(1, Ordering::Relaxed);
    c.flops.fetch_add(flops, Ordering::Relaxed);
    c.nanos
        .fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
    out
}

/// The totals of a pass.
pub fn totals(pass: Pass) -> PassTotals {
    let c = slot(pass);
    PassTotals {
        calls: c.calls.load(Ordering::Relaxed),
        flops: c.flops.load(Ordering::Relaxed),
        elapsed_secs: c.nanos.load(Ordering::Relaxed) as f64 / 1e9,
    }
}

/// Sets every total to zero.
pub fn reset() {
    for c in &COUNTERS {
        c.calls.store(0, Ordering::Relaxed);
        c.flops.store(0, Ordering::Relaxed);
        c.nanos.store(0, Ordering::Relaxed);
    }
}
