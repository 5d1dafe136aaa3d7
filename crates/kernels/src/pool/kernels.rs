//! CPU max-pooling kernels on plain `f32` slices in NCHW layout, parallel over planes.
//!
//! burn-flex runs a 2-D max pool as a 3-D one and recomputes each window's valid range
//! with integer divisions for every output element; here the valid rows and columns of
//! every window are tabulated once per call, so the inner loop only compares.
//!
//! The semantics are burn-flex's, element for element, so that training takes the same
//! gradient path: windows are scanned row by row, left to right, starting from `-inf`;
//! a value replaces the maximum when it is greater or NaN (so the first of equal maxima
//! wins, and the last NaN); the index is the position within the input plane,
//! `ih * w + iw`.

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

/// The maximum of `x [n, c, h, w]` over each window, `[n, c, oh, ow]`, and where it
/// was when `indices` is asked for (`ih * w + iw` in its plane).
fn pool(s: &PoolShape, x: &[f32], with_indices: bool) -> (Vec<f32>, Vec<i64>) {
    assert_eq!(x.len(), s.n * s.c * s.h * s.w, "max pool: input length");
    let [oh, ow] = s.out_hw();
    let rows = windows(oh, s.h, s.kernel[0], s.stride[0], s.pad[0]);
    let cols = windows(ow, s.w, s.kernel[1], s.stride[1], s.pad[1]);
    let (plane_in, plane_out) = (s.h * s.w, oh * ow);
    let mut out = Uninit::new(s.out_len());
    let mut idx = Uninit::new(if with_indices { s.out_len() } else { 0 });
    let one_plane = |p: usize, out: &mut [MaybeUninit<f32>], idx: &mut [MaybeUninit<i64>]| {
        let xs = &x[p * plane_in..][..plane_in];
        for (r, rows_r) in rows.iter().enumerate() {
            for (c, cols_c) in cols.iter().enumerate() {
                let (mut best, mut at) = (f32::NEG_INFINITY, -1i64);
                for ih in rows_r.clone() {
                    let line = &xs[ih * s.w..][..s.w];
                    for iw in cols_c.clone() {
                        let v = line[iw];
                        if at < 0 || v > best || v.is_nan() {
                            best = v;
                            at = (ih * s.w + iw) as i64;
                        }
                    }
                }
                out[r * ow + c].write(best);
                if let Some(slot) = idx.get_mut(r * ow + c) {
                    slot.write(at);
                }
            }
        }
    };
    if plane_out > 0 {
        if with_indices {
            out.as_mut_slice()
                .par_chunks_mut(plane_out)
                .zip(idx.as_mut_slice().par_chunks_mut(plane_out))
                .enumerate()
                .for_each(|(p, (o, i))| one_plane(p, o, i));
        } else {
            out.as_mut_slice()
                .par_chunks_mut(plane_out)
                .enumerate()
                .for_each(|(p, o)| one_plane(p, o, &mut []));
        }
    }
    // SAFETY: every plane's loop writes each of its `oh * ow` outputs (and indices, when
    // asked for) once, and the planes cover both buffers.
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
}
