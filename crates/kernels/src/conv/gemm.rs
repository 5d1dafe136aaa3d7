//! The matrix products of the convolution kernels: strided gemm into uninitialised or
//! accumulated outputs, and one image's product cut into shape-chosen blocks on the pool.

use std::mem::MaybeUninit;

use super::flush::flushing_subnormals;
use super::shape::ConvShape;
use crate::{buffer, par};

/// `dst[m, n] = lhs[m, k] · rhs[k, n]` with explicit row/column strides, into a buffer
/// that need not be initialised (every element of the `m x n` block is written).
///
/// Strides are in elements: `(row stride, column stride)`.
#[allow(clippy::too_many_arguments)]
pub(super) fn gemm_into(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [MaybeUninit<f32>],
    dst_rs: usize,
    lhs: &[f32],
    lhs_strides: (usize, usize),
    rhs: &[f32],
    rhs_strides: (usize, usize),
) {
    if k == 0 {
        // No products: the block is zero (gemm would leave it unwritten).
        for row in dst.chunks_mut(dst_rs.max(1)).take(m) {
            buffer::fill(&mut row[..n], 0.0);
        }
        return;
    }
    let (ptr, len) = (dst.as_mut_ptr().cast::<f32>(), dst.len());
    // SAFETY: `ptr` addresses `len` elements borrowed mutably; gemm does not read the
    // destination when it does not accumulate.
    unsafe {
        gemm_raw(
            m,
            n,
            k,
            (ptr, len, dst_rs),
            false,
            lhs,
            lhs_strides,
            rhs,
            rhs_strides,
        )
    }
}

/// `dst[m, n] += lhs[m, k] · rhs[k, n]`, strides as in [`gemm_into`].
#[allow(clippy::too_many_arguments)]
pub(super) fn gemm_add(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    lhs: &[f32],
    lhs_strides: (usize, usize),
    rhs: &[f32],
    rhs_strides: (usize, usize),
) {
    let (ptr, len) = (dst.as_mut_ptr(), dst.len());
    // SAFETY: `ptr` addresses `len` initialised elements borrowed mutably.
    unsafe {
        gemm_raw(
            m,
            n,
            k,
            (ptr, len, dst_rs),
            true,
            lhs,
            lhs_strides,
            rhs,
            rhs_strides,
        )
    }
}

/// The one call into `gemm`.
///
/// # Safety
///
/// `dst = (ptr, len, row stride)` must address `len` elements that nothing else borrows,
/// initialised when `accumulate` is set.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn gemm_raw(
    m: usize,
    n: usize,
    k: usize,
    (dst, dst_len, dst_rs): (*mut f32, usize, usize),
    accumulate: bool,
    lhs: &[f32],
    (lhs_rs, lhs_cs): (usize, usize),
    rhs: &[f32],
    (rhs_rs, rhs_cs): (usize, usize),
) {
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    assert!(dst_len >= (m - 1) * dst_rs + n, "gemm: dst too short");
    assert!(
        lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs,
        "gemm: lhs too short"
    );
    assert!(
        rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs,
        "gemm: rhs too short"
    );
    // SAFETY: the asserts above check that every element the strides address lies inside
    // its slice; the caller guarantees that `dst` aliases nothing.
    flushing_subnormals(|| unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            // dst = alpha·dst + beta·lhs·rhs (alpha is read only when accumulating).
            1.0,
            1.0,
            false,
            false,
            false,
            // Always on the calling thread: it holds the flush-to-zero mode, and the
            // callers cut the work into tasks themselves.
            gemm::Parallelism::None,
        );
    })
}

/// How the product of a single image is cut into independent blocks, so that both cores
/// work without gemm's own threading: by output columns when `P` is wide, else by output
/// channels. The cut depends on the shape alone (never on the thread count), so the result
/// does too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Blocks {
    /// `count` ranges of output columns.
    Columns(usize),
    /// `count` ranges of output channels.
    Channels(usize),
}

impl Blocks {
    /// Narrowest column range and smallest channel range worth a task of their own.
    const MIN_COLUMNS: usize = 256;
    const MIN_CHANNELS: usize = 64;

    pub(super) fn of(co: usize, p: usize) -> Self {
        let count =
            |len: usize, min: usize| [8, 4, 2].into_iter().find(|c| len / c >= min).unwrap_or(1);
        if p >= 2 * Self::MIN_COLUMNS {
            Blocks::Columns(count(p, Self::MIN_COLUMNS))
        } else {
            Blocks::Channels(count(co, Self::MIN_CHANNELS))
        }
    }
}

/// A pointer that may cross threads: each task writes a disjoint block through it.
#[derive(Clone, Copy)]
pub(super) struct SharedOut(pub(super) *mut f32);
// SAFETY: the tasks of [`gemm_into_blocks`] write disjoint elements and the caller waits
// for all of them before reading.
unsafe impl Send for SharedOut {}
unsafe impl Sync for SharedOut {}

impl SharedOut {
    /// The pointer `offset` elements on (a method, so closures capture the whole wrapper).
    ///
    /// # Safety
    ///
    /// `offset` must lie inside the allocation.
    pub(super) unsafe fn at(self, offset: usize) -> *mut f32 {
        // SAFETY: the caller keeps `offset` inside the allocation.
        unsafe { self.0.add(offset) }
    }
}

/// `dst[co, P] = weight[co, K] · rhs[K, P]` (both row-major) in [`Blocks`] on the pool.
pub(super) fn gemm_into_blocks(
    s: &ConvShape,
    dst: &mut [MaybeUninit<f32>],
    weight: &[f32],
    rhs: &[f32],
) {
    let (co, k, p) = (s.co, s.k(), s.p());
    assert_eq!(dst.len(), co * p, "gemm blocks: dst length");
    let out = SharedOut(dst.as_mut_ptr().cast::<f32>());
    match Blocks::of(co, p) {
        Blocks::Columns(count) => par::for_each_index(count, |b| {
            let (q0, q1) = (b * p / count, (b + 1) * p / count);
            // SAFETY: columns q0..q1 of every row: `(co - 1)·P + (q1 - q0)` elements from
            // offset q0 stay inside `dst`; tasks own disjoint column ranges, and gemm does
            // not read the destination when it does not accumulate.
            unsafe {
                gemm_raw(
                    co,
                    q1 - q0,
                    k,
                    (out.at(q0), (co - 1) * p + (q1 - q0), p),
                    false,
                    weight,
                    (k, 1),
                    &rhs[q0..],
                    (p, 1),
                )
            }
        }),
        Blocks::Channels(count) => par::for_each_index(count, |b| {
            let (o0, o1) = (b * co / count, (b + 1) * co / count);
            // SAFETY: rows o0..o1 are the contiguous elements o0·P..o1·P of `dst`, owned by
            // this task alone.
            unsafe {
                gemm_raw(
                    o1 - o0,
                    p,
                    k,
                    (out.at(o0 * p), (o1 - o0) * p, p),
                    false,
                    &weight[o0 * k..],
                    (k, 1),
                    rhs,
                    (p, 1),
                )
            }
        }),
    }
}
