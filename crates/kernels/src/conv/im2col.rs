//! im2col and col2im: the input unrolled into the `[K, P]` matrix of the products, and the
//! column gradient folded back; each thread's scratch buffer for them.

use std::cell::RefCell;
use std::ops::Range;

use super::shape::ConvShape;
use crate::par;

/// The valid output columns `[lo, hi)` of kernel column `kx` for one input row: those
/// `ox` with `0 <= ox·s + kx - pad < w`.
pub(super) fn valid_range(
    out: usize,
    s: usize,
    k_off: usize,
    pad: usize,
    w: usize,
) -> (usize, usize) {
    // ox·s + k_off >= pad  <=>  ox >= ceil((pad - k_off) / s)
    let lo = if k_off >= pad {
        0
    } else {
        (pad - k_off).div_ceil(s)
    };
    // ox·s + k_off - pad <= w - 1  <=>  ox <= (w - 1 + pad - k_off) / s
    let hi = if w + pad > k_off {
        ((w - 1 + pad - k_off) / s + 1).min(out)
    } else {
        0
    };
    (lo.min(hi), hi)
}

/// im2col of one image: `x [ci, h, w]` -> `col [K, P]`, row `(c·kh + ky)·kw + kx`, column
/// `oy·ow + ox` (the layout of a `[co, ci, kh, kw]` weight read as `[co, K]`).
///
/// `parallel` spreads the channels over the thread pool (for a single image).
pub(super) fn im2col(s: &ConvShape, x: &[f32], col: &mut [f32], parallel: bool) {
    let (plane, rows) = (s.h * s.w, s.kh * s.kw * s.p());
    let one = |(plane, rows): (&[f32], &mut [f32])| im2col_channel(s, plane, rows);
    if parallel {
        par::for_each_part([col], [rows], |c, [rows]| {
            one((&x[c * plane..(c + 1) * plane], rows))
        });
    } else {
        x.chunks(plane).zip(col.chunks_mut(rows)).for_each(one);
    }
}

thread_local! {
    /// Each thread's buffer for the column phases of input planes (strided im2col).
    static PHASES: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` on this thread's phase buffer (a fresh one if it is already borrowed).
pub(super) fn with_phases<T>(f: impl FnOnce(&mut Vec<f32>) -> T) -> T {
    PHASES.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => f(&mut buf),
        Err(_) => f(&mut Vec::new()),
    })
}

/// Width of each column phase of an input row under horizontal stride `sw`.
pub(super) fn phase_width(s: &ConvShape) -> usize {
    s.w.div_ceil(s.stride[1])
}

/// Splits the planes `x [c, h, w]` into their `sw` column phases, `phases [c, sw, h, pw]`:
/// phase `r` of a row holds its columns `r, r + sw, r + 2·sw, ...`.
pub(super) fn split_phases(s: &ConvShape, x: &[f32], phases: &mut Vec<f32>) {
    let (sw, pw) = (s.stride[1], phase_width(s));
    let planes = x.len() / (s.h * s.w);
    phases.resize(planes * sw * s.h * pw, 0.0);
    for (c, plane) in x.chunks_exact(s.h * s.w).enumerate() {
        let phases = &mut phases[c * sw * s.h * pw..(c + 1) * sw * s.h * pw];
        for (y, row) in plane.chunks_exact(s.w).enumerate() {
            for r in 0..sw.min(s.w) {
                let dst = &mut phases[(r * s.h + y) * pw..(r * s.h + y + 1) * pw];
                for (d, v) in dst.iter_mut().zip(row[r..].iter().step_by(sw)) {
                    *d = *v;
                }
            }
        }
    }
}

/// The `kh·kw` rows of `col` that one input channel `plane [h, w]` fills.
///
/// With a horizontal stride `sw > 1` the plane's columns are first split into their `sw`
/// phases ([`split_phases`]), so that each output row is one contiguous copy instead of a
/// strided gather (the 7x7 stride-2 stem spent most of its im2col time in that gather).
/// With `sw = 1` the plane is its own single phase. The values written are the gather's,
/// bit for bit.
pub(super) fn im2col_channel(s: &ConvShape, plane: &[f32], col: &mut [f32]) {
    let rows = 0..s.oh();
    if s.stride[1] == 1 {
        return im2col_rows(s, plane, s.w, col, s.p(), rows);
    }
    with_phases(|phases| {
        split_phases(s, plane, phases);
        im2col_rows(s, phases, phase_width(s), col, s.p(), rows);
    });
}

/// Fills output rows `oys` of the `kh·kw` rows of `col` from one plane stored as `sw`
/// column phases of width `pw` (`phases[(r·h + y)·pw + j]` = input `(y, j·sw + r)`; for
/// `sw = 1` the plane). Row `t` of `col` starts at `t·col_rs`, and output row `oy` of the
/// range at column `(oy - oys.start)·ow` of it.
pub(super) fn im2col_rows(
    s: &ConvShape,
    phases: &[f32],
    pw: usize,
    col: &mut [f32],
    col_rs: usize,
    oys: Range<usize>,
) {
    let ow = s.ow();
    let [sh, sw] = s.stride;
    if sh == 1 && sw == 1 && ow == s.w {
        return im2col_rows_same_width(s, phases, col, col_rs, oys);
    }
    let [pt, _, pl, _] = s.pad;
    let width = oys.len() * ow;
    for ky in 0..s.kh {
        for kx in 0..s.kw {
            let row = ky * s.kw + kx;
            let dst = &mut col[row * col_rs..row * col_rs + width];
            let (lo, hi) = valid_range(ow, sw, kx, pl, s.w);
            // Columns ox in [lo, hi) read input columns ix0 + (ox - lo)·sw: phase
            // ix0 % sw, from its column ix0 / sw on.
            let ix0 = (lo * sw + kx).saturating_sub(pl);
            let (r, j0) = (ix0 % sw, ix0 / sw);
            for (out_row, oy) in dst.chunks_exact_mut(ow).zip(oys.clone()) {
                let iy = (oy * sh + ky) as isize - pt as isize;
                if iy < 0 || iy >= s.h as isize || lo >= hi {
                    out_row.fill(0.0);
                    continue;
                }
                out_row[..lo].fill(0.0);
                out_row[hi..].fill(0.0);
                let src = &phases[(r * s.h + iy as usize) * pw..];
                out_row[lo..hi].copy_from_slice(&src[j0..j0 + (hi - lo)]);
            }
        }
    }
}

/// [`im2col_rows`] for stride 1 when the output rows are as wide as the input's (`ow = w`,
/// e.g. 3x3 with pad 1, most of a ResNet): consecutive output rows then read consecutive
/// input rows at one fixed offset `(ky - pt)·w + kx - pl`, so all in-bounds rows of a kernel
/// tap are one copy, after which the `|kx - pl|` columns of each row that the copy took from
/// the neighbouring input row are zeroed. The copy of rows of 8-32 floats one by one spent
/// more in the calls than in the copying. The values are [`im2col_rows`]'s, bit for bit.
pub(super) fn im2col_rows_same_width(
    s: &ConvShape,
    plane: &[f32],
    col: &mut [f32],
    col_rs: usize,
    oys: Range<usize>,
) {
    let (oh, w) = (s.oh(), s.w);
    let [pt, _, pl, _] = s.pad;
    let first = oys.start;
    for ky in 0..s.kh {
        // Output rows of the range whose input row `oy + ky - pt` lies in `[0, h)`.
        let oy_lo = pt.saturating_sub(ky).min(oh).clamp(oys.start, oys.end);
        let oy_hi = (s.h + pt).saturating_sub(ky).min(oh).clamp(oy_lo, oys.end);
        for kx in 0..s.kw {
            let row = ky * s.kw + kx;
            let dst = &mut col[row * col_rs..row * col_rs + oys.len() * w];
            let (lo, hi) = valid_range(w, 1, kx, pl, w);
            if lo >= hi || oy_lo == oy_hi {
                dst.fill(0.0);
                continue;
            }
            dst[..(oy_lo - first) * w].fill(0.0);
            dst[(oy_hi - first) * w..].fill(0.0);
            let block = &mut dst[(oy_lo - first) * w..(oy_hi - first) * w];
            // Source of block[0]; the first (last) block element may fall one `lo` (`w -
            // hi`) before (after) the plane: those are edge columns, zeroed below.
            let start = ((oy_lo + ky) * w + kx) as isize - (pt * w + pl) as isize;
            let end = start + block.len() as isize;
            let lead = (-start).max(0) as usize;
            let tail = (end - plane.len() as isize).max(0) as usize;
            let n = block.len();
            block[lead..n - tail]
                .copy_from_slice(&plane[(start + lead as isize) as usize..end as usize - tail]);
            // Column by column down the rows: a per-row `fill` of one or two floats became a
            // `memset` call per row.
            for c in (0..lo).chain(hi..w) {
                for v in block[c..].iter_mut().step_by(w) {
                    *v = 0.0;
                }
            }
        }
    }
}

/// col2im of one image, the adjoint of [`im2col`]: adds `col [K, P]` into `dx [ci, h, w]`
/// (which the caller zeroes).
pub(super) fn col2im(s: &ConvShape, col: &[f32], dx: &mut [f32]) {
    let (oh, ow) = (s.oh(), s.ow());
    let [sh, sw] = s.stride;
    let [pt, _, pl, _] = s.pad;
    for c in 0..s.ci {
        let plane = &mut dx[c * s.h * s.w..(c + 1) * s.h * s.w];
        for ky in 0..s.kh {
            for kx in 0..s.kw {
                let row = (c * s.kh + ky) * s.kw + kx;
                let src = &col[row * oh * ow..(row + 1) * oh * ow];
                let (lo, hi) = valid_range(ow, sw, kx, pl, s.w);
                if lo >= hi {
                    continue;
                }
                for oy in 0..oh {
                    let iy = (oy * sh + ky) as isize - pt as isize;
                    if iy < 0 || iy >= s.h as isize {
                        continue;
                    }
                    let dst = &mut plane[iy as usize * s.w..(iy as usize + 1) * s.w];
                    let ix0 = lo * sw + kx - pl;
                    let from = &src[oy * ow + lo..oy * ow + hi];
                    if sw == 1 {
                        for (d, v) in dst[ix0..ix0 + (hi - lo)].iter_mut().zip(from) {
                            *d += *v;
                        }
                    } else {
                        for (d, v) in dst[ix0..].iter_mut().step_by(sw).zip(from) {
                            *d += *v;
                        }
                    }
                }
            }
        }
    }
}

thread_local! {
    /// Each thread's im2col buffer, kept between calls (it grows to the largest `K x P`).
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` on `len` floats of this thread's scratch buffer. Their contents are left over
/// from earlier calls: `f` must write before it reads. (A nested call on the same thread
/// gets a fresh buffer instead.)
pub(super) fn with_scratch<T>(len: usize, f: impl FnOnce(&mut [f32]) -> T) -> T {
    SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            if buf.len() < len {
                buf.resize(len, 0.0);
            }
            f(&mut buf[..len])
        }
        Err(_) => f(&mut vec![0.0; len]),
    })
}

/// Whether to parallelise inside each image (im2col over channels, the forward product in
/// [`Blocks`]) instead of across images: for a single image.
pub(super) fn parallel_inside(n: usize) -> bool {
    n == 1
}
