//! CPU max-pooling kernels on plain `f32` slices in NCHW layout, parallel over planes.
//!
//! burn-flex runs a 2-D max pool as a 3-D one, recomputes each window's valid range with
//! integer divisions for every output element and keeps the maximum with a branch per
//! element, which on noisy data mispredicts about every other time. Here the windows'
//! rows and columns are tabulated once per call, and [`one_plane`] works in two passes
//! of branch-free selects over contiguous slices, which the compiler vectorises: 7x
//! burn-flex's forward at the quick stem, 2.2x the training step with the scatter
//! ([`max_pool2d_backward`]; `benches/pool_layers.rs`, one thread).
//!
//! The semantics are burn-flex's, element for element, so that training takes the same
//! gradient path: windows are scanned row by row, left to right, starting from `-inf`;
//! a value replaces the maximum when it is greater or NaN (so the first of equal maxima
//! wins, and the last NaN); the index is the position within the input plane,
//! `ih * w + iw`.

use std::hint::select_unpredictable;
use std::mem::MaybeUninit;
use std::ops::Range;

use rayon::prelude::*;

use crate::buffer::Uninit;

/// The geometry of one max pool over `[n, c, h, w]` (dilation 1, floor rounding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolShape {
    /// Batch size.
    pub n: usize,
    /// Channels.
    pub c: usize,
    /// Input height.
    pub h: usize,
    /// Input width.
    pub w: usize,
    /// Window `[height, width]`.
    pub kernel: [usize; 2],
    /// `[vertical, horizontal]`.
    pub stride: [usize; 2],
    /// Implicit `-inf` padding on each side, `[vertical, horizontal]`.
    pub pad: [usize; 2],
}

impl PoolShape {
    /// Output `[height, width]`: `(in + 2 pad - kernel) / stride + 1`, or 0 when the
    /// padded input is smaller than the window.
    pub fn out_hw(&self) -> [usize; 2] {
        let out = |len: usize, k: usize, s: usize, p: usize| {
            (len + 2 * p).checked_sub(k).map_or(0, |span| span / s + 1)
        };
        [
            out(self.h, self.kernel[0], self.stride[0], self.pad[0]),
            out(self.w, self.kernel[1], self.stride[1], self.pad[1]),
        ]
    }

    /// Elements of the output, `n * c * oh * ow`.
    pub fn out_len(&self) -> usize {
        let [oh, ow] = self.out_hw();
        self.n * self.c * oh * ow
    }
}

/// For each output position along one axis, the input positions its window covers
/// (the window clipped to `0..len`).
fn windows(out: usize, len: usize, kernel: usize, stride: usize, pad: usize) -> Vec<Range<usize>> {
    (0..out)
        .map(|o| {
            let start = (o * stride).saturating_sub(pad).min(len);
            let end = (o * stride + kernel).saturating_sub(pad).min(len);
            start..end.max(start)
        })
        .collect()
}

/// Per-thread scratch of [`one_plane`]: each input row's window maxima (`[h, ow]`) and
/// their columns, and one output row's running maxima and indices (`[ow]`).
#[derive(Default)]
struct Scratch {
    row_max: Vec<f32>,
    row_col: Vec<u32>,
    best: Vec<f32>,
    at: Vec<u32>,
    taps: Vec<f32>,
}

/// `take` replaces the running maximum: greater, or NaN (burn-flex's rule; a NaN running
/// maximum is replaced only by a later NaN, since no comparison with it is true).
#[inline(always)]
fn takes(v: f32, best: f32) -> bool {
    // `|`, not `||`: a short circuit is a branch on the data.
    (v > best) | v.is_nan()
}

/// `new` if `take`, else `old`, chosen on the bits as integers: LLVM turns a float
/// select into a branch, which on noisy data mispredicts about every other element.
#[inline(always)]
fn pick(take: bool, new: f32, old: f32) -> f32 {
    f32::from_bits(select_unpredictable(take, new.to_bits(), old.to_bits()))
}

/// Merges `new` into the running maxima `best`, lane by lane, by [`takes`]; with
/// `INDICES`, `at[i]` becomes `new_at(i)` where `new[i]` wins (`at` is empty without).
/// Plain slices and selects, so the compiler vectorises the loop.
#[inline(always)]
fn merge<const INDICES: bool>(
    best: &mut [f32],
    at: &mut [u32],
    new: &[f32],
    new_at: impl Fn(usize) -> u32,
) {
    let new = &new[..best.len()];
    if INDICES {
        let at = &mut at[..best.len()];
        for i in 0..best.len() {
            let take = takes(new[i], best[i]);
            best[i] = pick(take, new[i], best[i]);
            at[i] = select_unpredictable(take, new_at(i), at[i]);
        }
    } else {
        for (b, &v) in best.iter_mut().zip(new) {
            *b = pick(takes(v, *b), v, *b);
        }
    }
}

/// One plane, in two passes that give the row-major scan's answer: along each input row,
/// the maximum of every window's columns (first of equal values, last NaN); then down
/// each window's rows, the same rule over those row maxima, so the first row holding the
/// maximum wins and, within it, the first column. The second pass runs over whole output
/// rows with selects instead of branches, which the compiler vectorises.
fn one_plane<const INDICES: bool>(
    xs: &[f32],
    s: &PoolShape,
    rows: &[Range<usize>],
    cols: &[Range<usize>],
    out: &mut [MaybeUninit<f32>],
    idx: &mut [MaybeUninit<i64>],
    sc: &mut Scratch,
) {
    let (w, ow) = (s.w, cols.len());
    let ([kernel_w, stride_w, pad_w], h) = ([s.kernel[1], s.stride[1], s.pad[1]], s.h);
    sc.row_max.resize(h * ow, 0.0);
    sc.row_col.resize(if INDICES { h * ow } else { 0 }, 0);
    sc.best.resize(ow, 0.0);
    sc.at.resize(if INDICES { ow } else { 0 }, 0);
    sc.taps.resize(ow, 0.0);
    // The windows that lie wholly inside the row: a run of output columns in the middle.
    let full = |c: &usize| cols[*c].len() == kernel_w;
    let lo = (0..ow).find(full).unwrap_or(ow);
    let hi = (lo..ow).find(|c| !full(c)).unwrap_or(ow);
    for (ih, line) in xs.chunks_exact(w).enumerate() {
        let row_max = &mut sc.row_max[ih * ow..][..ow];
        let row_col = if INDICES {
            &mut sc.row_col[ih * ow..][..ow]
        } else {
            &mut [][..]
        };
        // The clipped windows at both ends, one at a time.
        for c in (0..lo).chain(hi..ow) {
            let win = cols[c].clone();
            let (mut best, mut at) = (line[win.start], win.start as u32);
            for iw in win.skip(1) {
                let take = takes(line[iw], best);
                best = pick(take, line[iw], best);
                at = select_unpredictable(take, iw as u32, at);
            }
            row_max[c] = best;
            if INDICES {
                row_col[c] = at;
            }
        }
        // The full windows, one window offset at a time across all of them: the offset's
        // column of every window is copied into a contiguous row first, so that the
        // selects run over plain slices, which the compiler vectorises (a strided or
        // scalar select becomes a branch, which mispredicts on noisy data).
        let row_max = &mut row_max[lo..hi];
        let row_col = &mut row_col[if INDICES { lo..hi } else { 0..0 }];
        let taps = &mut sc.taps[..hi - lo];
        for kx in 0..kernel_w {
            let first_iw = lo * stride_w + kx - pad_w;
            let iw = |i: usize| (first_iw + i * stride_w) as u32;
            for (i, t) in taps.iter_mut().enumerate() {
                *t = line[iw(i) as usize];
            }
            if kx == 0 {
                row_max.copy_from_slice(taps);
                for (i, col) in row_col.iter_mut().enumerate() {
                    *col = iw(i);
                }
            } else {
                merge::<INDICES>(row_max, row_col, taps, iw);
            }
        }
    }
    for (r, win) in rows.iter().enumerate() {
        let first = win.start;
        sc.best.copy_from_slice(&sc.row_max[first * ow..][..ow]);
        if INDICES {
            let base = (first * w) as u32;
            for (a, &col) in sc.at.iter_mut().zip(&sc.row_col[first * ow..][..ow]) {
                *a = base + col;
            }
        }
        for ih in win.clone().skip(1) {
            let row_col = &sc.row_col[if INDICES {
                ih * ow..(ih + 1) * ow
            } else {
                0..0
            }];
            let base = (ih * w) as u32;
            merge::<INDICES>(
                &mut sc.best,
                &mut sc.at,
                &sc.row_max[ih * ow..][..ow],
                |c| base + row_col[c],
            );
        }
        for (o, &b) in out[r * ow..][..ow].iter_mut().zip(&sc.best) {
            o.write(b);
        }
        if INDICES {
            for (o, &a) in idx[r * ow..][..ow].iter_mut().zip(&sc.at) {
                o.write(i64::from(a));
            }
        }
    }
}

/// The maximum of `x [n, c, h, w]` over each window, `[n, c, oh, ow]`, and where it
/// was when `indices` is asked for (`ih * w + iw` in its plane).
///
/// # Panics
///
/// When the padding is not smaller than the window on both axes (a window could then
/// hold only padding), or `x` is not `n * c * h * w` long.
fn pool(s: &PoolShape, x: &[f32], with_indices: bool) -> (Vec<f32>, Vec<i64>) {
    assert_eq!(x.len(), s.n * s.c * s.h * s.w, "max pool: input length");
    assert!(
        (0..2).all(|a| s.pad[a] < s.kernel[a]),
        "max pool: padding {:?} must be smaller than the window {:?}",
        s.pad,
        s.kernel
    );
    let [oh, ow] = s.out_hw();
    let rows = windows(oh, s.h, s.kernel[0], s.stride[0], s.pad[0]);
    let cols = windows(ow, s.w, s.kernel[1], s.stride[1], s.pad[1]);
    let (plane_in, plane_out) = (s.h * s.w, oh * ow);
    let mut out = Uninit::new(s.out_len());
    let mut idx = Uninit::new(if with_indices { s.out_len() } else { 0 });
    let xs = |p: usize| &x[p * plane_in..][..plane_in];
    if plane_out > 0 {
        if with_indices {
            out.as_mut_slice()
                .par_chunks_mut(plane_out)
                .zip(idx.as_mut_slice().par_chunks_mut(plane_out))
                .enumerate()
                .for_each_init(Scratch::default, |sc, (p, (o, i))| {
                    one_plane::<true>(xs(p), s, &rows, &cols, o, i, sc)
                });
        } else {
            out.as_mut_slice()
                .par_chunks_mut(plane_out)
                .enumerate()
                .for_each_init(Scratch::default, |sc, (p, o)| {
                    one_plane::<false>(xs(p), s, &rows, &cols, o, &mut [], sc)
                });
        }
    }
    // SAFETY: every plane's second pass writes each of its `oh` output rows of `ow`
    // values (and indices, when asked for) once, and the planes cover both buffers.
    unsafe { (out.assume_init(), idx.assume_init()) }
}

/// The max pool of `x [n, c, h, w]`, `[n, c, oh, ow]`.
pub fn max_pool2d(s: &PoolShape, x: &[f32]) -> Vec<f32> {
    pool(s, x, false).0
}

/// The max pool of `x [n, c, h, w]` and the index of each maximum in its input plane
/// (`ih * w + iw`), both `[n, c, oh, ow]`: what burn's backward pass scatters by.
pub fn max_pool2d_with_indices(s: &PoolShape, x: &[f32]) -> (Vec<f32>, Vec<i64>) {
    pool(s, x, true)
}

/// The gradient of the max pool with respect to its input, `[n, c, h, w]`: each output
/// gradient (`grad [n, c, oh, ow]`) added to the input element its maximum came from
/// (`indices`, as [`max_pool2d_with_indices`] gives them), every other element zero.
///
/// The additions run in output order within each plane, as in burn-flex's scatter, so
/// an input element that is the maximum of several windows sums in the same order and
/// the result has the same bits.
///
/// # Panics
///
/// When `grad` or `indices` is not `n * c * oh * ow` long, or an index leaves its plane.
pub fn max_pool2d_backward(s: &PoolShape, grad: &[f32], indices: &[i64]) -> Vec<f32> {
    let (plane_in, plane_out) = (s.h * s.w, s.out_len() / (s.n * s.c).max(1));
    assert_eq!(
        grad.len(),
        s.out_len(),
        "max pool backward: gradient length"
    );
    assert_eq!(
        indices.len(),
        s.out_len(),
        "max pool backward: indices length"
    );
    let mut dx = Uninit::new(s.n * s.c * plane_in);
    if plane_in > 0 {
        dx.as_mut_slice()
            .par_chunks_mut(plane_in)
            .enumerate()
            .for_each(|(p, plane)| {
                let plane = crate::buffer::fill(plane, 0.0);
                let g = &grad[p * plane_out..][..plane_out];
                let at = &indices[p * plane_out..][..plane_out];
                for (&g, &i) in g.iter().zip(at) {
                    plane[i as usize] += g;
                }
            });
    }
    // SAFETY: `fill` initialises every plane, and the planes cover the buffer.
    unsafe { dx.assume_init() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stem(n: usize, c: usize, h: usize, w: usize) -> PoolShape {
        PoolShape {
            n,
            c,
            h,
            w,
            kernel: [3, 3],
            stride: [2, 2],
            pad: [1, 1],
        }
    }

    /// Hand-worked: the 4 x 4 plane 0..16 (row-major) under ResNet's 3 x 3, stride 2,
    /// padding 1 pool gives a 2 x 2 output. Window (0, 0) covers rows 0-1, columns 0-1
    /// (the padding row and column are -inf): max 5 at index 5. Window (0, 1) covers rows
    /// 0-1, columns 1-3: max 7. Window (1, 0): rows 1-3, columns 0-1: 13. Window (1, 1):
    /// rows 1-3, columns 1-3: 15.
    #[test]
    fn a_hand_worked_stem_pool() {
        let s = stem(1, 1, 4, 4);
        assert_eq!(s.out_hw(), [2, 2]);
        let x: Vec<f32> = (0..16).map(|v| v as f32).collect();
        let (out, idx) = max_pool2d_with_indices(&s, &x);
        assert_eq!(out, [5.0, 7.0, 13.0, 15.0]);
        assert_eq!(idx, [5, 7, 13, 15]);
        assert_eq!(max_pool2d(&s, &x), out);
    }

    /// Ties keep the first maximum in scan order; a NaN wins, and the last NaN is kept.
    #[test]
    fn ties_and_nans_follow_burn() {
        let s = PoolShape {
            n: 1,
            c: 1,
            h: 2,
            w: 2,
            kernel: [2, 2],
            stride: [2, 2],
            pad: [0, 0],
        };
        let (out, idx) = max_pool2d_with_indices(&s, &[1.0, 3.0, 3.0, 2.0]);
        assert_eq!((out[0], idx[0]), (3.0, 1));
        let (out, idx) = max_pool2d_with_indices(&s, &[f32::NAN, 3.0, f32::NAN, 2.0]);
        assert!(out[0].is_nan());
        assert_eq!(idx[0], 2);
        // All -inf: the first element still gives the index.
        let (out, idx) = max_pool2d_with_indices(&s, &[f32::NEG_INFINITY; 4]);
        assert_eq!((out[0], idx[0]), (f32::NEG_INFINITY, 0));
    }

    /// Against a direct definition on several planes and odd sizes: the maximum of the
    /// in-range window elements, found by brute force over the whole plane.
    #[test]
    fn matches_a_brute_force_definition() {
        for (h, w, kernel, stride, pad) in [
            (7, 5, [3, 3], [2, 2], [1, 1]),
            (6, 9, [2, 3], [2, 1], [0, 1]),
            (5, 5, [3, 2], [1, 3], [1, 0]),
        ] {
            let s = PoolShape {
                n: 2,
                c: 3,
                h,
                w,
                kernel,
                stride,
                pad,
            };
            let x: Vec<f32> = (0..s.n * s.c * h * w)
                .map(|i| ((i * 37 + 11) % 23) as f32 - 11.0)
                .collect();
            let (out, idx) = max_pool2d_with_indices(&s, &x);
            let [oh, ow] = s.out_hw();
            assert_eq!(out.len(), s.n * s.c * oh * ow);
            for p in 0..s.n * s.c {
                for r in 0..oh {
                    for c in 0..ow {
                        let inside = |ih: usize, iw: usize| {
                            let (y, xx) = (ih + pad[0], iw + pad[1]);
                            y >= r * stride[0]
                                && y < r * stride[0] + kernel[0]
                                && xx >= c * stride[1]
                                && xx < c * stride[1] + kernel[1]
                        };
                        let want = (0..h * w)
                            .filter(|i| inside(i / w, i % w))
                            .map(|i| x[p * h * w + i])
                            .fold(f32::NEG_INFINITY, f32::max);
                        let at = p * oh * ow + r * ow + c;
                        assert_eq!(out[at], want, "{s:?} plane {p} ({r}, {c})");
                        assert_eq!(x[p * h * w + idx[at] as usize], want);
                    }
                }
            }
        }
    }

    /// The two-pass kernel against the one-pass row-major scan it replaces (burn-flex's
    /// order: each window row by row, left to right, a value taken when greater or NaN),
    /// values and indices, on planes full of ties (values on a grid of 4) and with NaNs
    /// sprinkled in, for strides and windows where full and clipped windows both occur.
    #[test]
    fn two_passes_give_the_row_major_scans_values_and_indices() {
        for (h, w, kernel, stride, pad) in [
            (13, 17, [3, 3], [2, 2], [1, 1]),
            (9, 40, [3, 3], [2, 2], [1, 1]),
            (8, 11, [2, 4], [1, 3], [1, 2]),
            (6, 6, [3, 1], [3, 1], [0, 0]),
        ] {
            let s = PoolShape {
                n: 2,
                c: 2,
                h,
                w,
                kernel,
                stride,
                pad,
            };
            let x: Vec<f32> = (0..s.n * s.c * h * w)
                .map(|i| match (i * 7919 + 13) % 97 {
                    0 | 1 => f32::NAN,
                    r => (r % 4) as f32,
                })
                .collect();
            let (out, idx) = max_pool2d_with_indices(&s, &x);
            assert_eq!(
                max_pool2d(&s, &x)
                    .iter()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>(),
                out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
            let [oh, ow] = s.out_hw();
            let rows = windows(oh, h, kernel[0], stride[0], pad[0]);
            let cols = windows(ow, w, kernel[1], stride[1], pad[1]);
            for p in 0..s.n * s.c {
                let xs = &x[p * h * w..][..h * w];
                for (r, rr) in rows.iter().enumerate() {
                    for (c, cc) in cols.iter().enumerate() {
                        let (mut best, mut at) = (f32::NEG_INFINITY, -1i64);
                        for ih in rr.clone() {
                            for iw in cc.clone() {
                                let v = xs[ih * w + iw];
                                if at < 0 || v > best || v.is_nan() {
                                    (best, at) = (v, (ih * w + iw) as i64);
                                }
                            }
                        }
                        let o = p * oh * ow + r * ow + c;
                        assert_eq!(
                            out[o].to_bits(),
                            best.to_bits(),
                            "{s:?} plane {p} ({r}, {c})"
                        );
                        assert_eq!(idx[o], at, "{s:?} plane {p} ({r}, {c})");
                    }
                }
            }
        }
    }

    /// Hand-worked scatter: the 4 x 4 plane whose maxima sit at 5, 7, 13 and 15 (the stem
    /// pool above) sends each output's gradient there; a second case puts two windows'
    /// maxima on one element (index 5 twice), which receives the sum 1 + 2 = 3.
    #[test]
    fn backward_scatters_each_gradient_to_its_maximum() {
        let s = stem(1, 1, 4, 4);
        let dx = max_pool2d_backward(&s, &[1.0, 2.0, 3.0, 4.0], &[5, 7, 13, 15]);
        let mut want = vec![0.0; 16];
        (want[5], want[7], want[13], want[15]) = (1.0, 2.0, 3.0, 4.0);
        assert_eq!(dx, want);
        let dx = max_pool2d_backward(&s, &[1.0, 2.0, 3.0, 4.0], &[5, 5, 13, 15]);
        (want[5], want[7]) = (3.0, 0.0);
        assert_eq!(dx, want);
    }
}
