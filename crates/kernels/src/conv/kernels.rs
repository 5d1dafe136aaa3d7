//! CPU convolution kernels on plain `f32` slices: forward, input gradient and weight
//! gradient of a 2-D convolution (NCHW, groups 1, dilation 1), as im2col + gemm.
//!
//! burn-flex computes the weight gradient of a convolution as another convolution whose
//! kernel is the output gradient (a 56x56 "kernel" for ResNet's first stage), which turns
//! into thousands of narrow matrix-vector products. Here every pass is one wide matrix
//! product per image:
//!
//! ```text
//! forward      out[n]  [co, P]  = W [co, K] · col(x[n]) [K, P]
//! input grad   dcol    [K, P]   = Wᵀ [K, co] · dy[n] [co, P]      then col2im(dcol) -> dx[n]
//! weight grad  dW      [co, K]  = Σₙ dy[n] [co, P] · col(x[n])ᵀ [P, K]
//! ```
//!
//! with `K = ci·kh·kw` and `P = oh·ow`. A 1x1 stride-1 convolution without padding skips
//! im2col: `col(x[n])` is `x[n]` itself.
//!
//! # Determinism
//!
//! Images are independent in the forward pass and the input gradient, so they run in
//! parallel freely. The weight gradient sums over images: the batch is cut into
//! [`weight_grad_chunks`] contiguous chunks, a number that depends on the batch size only,
//! each chunk accumulates its own partial sum in image order, and the partials are added in
//! chunk order. A single image's forward product is cut into `Blocks` chosen by its
//! shape. Every product runs on the thread that calls gemm, under flush-to-zero
//! ([`super::flush`]). The result is therefore the same bits whatever the number of
//! threads.
//!
//! Inference convolutions can apply an [`Epilogue`] (bias, residual, ReLU) while each
//! image's output is still in cache.

use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::ops::Range;

use super::direct;
use super::flush::flushing_subnormals;
use super::timing::{self, Pass};
use crate::buffer::{self, Uninit};
use crate::par;

/// Geometry of one 2-D convolution (groups 1, dilation 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ConvShape {
    /// Batch size.
    pub n: usize,
    /// Input channels.
    pub ci: usize,
    /// Input height (px).
    pub h: usize,
    /// Input width (px).
    pub w: usize,
    /// Output channels.
    pub co: usize,
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride `[vertical, horizontal]`.
    pub stride: [usize; 2],
    /// Zero padding `[top, bottom, left, right]`.
    pub pad: [usize; 4],
}

impl ConvShape {
    /// A square `k x k` convolution of a square `hw x hw` input, stride `stride` both ways,
    /// with "same"-style padding `k / 2` on every side (none for a 1x1 kernel).
    pub fn square(n: usize, ci: usize, hw: usize, co: usize, k: usize, stride: usize) -> Self {
        ConvShape {
            n,
            ci,
            h: hw,
            w: hw,
            co,
            kh: k,
            kw: k,
            stride: [stride, stride],
            pad: [k / 2; 4],
        }
    }

    /// Output height.
    pub fn oh(&self) -> usize {
        (self.h + self.pad[0] + self.pad[1] - self.kh) / self.stride[0] + 1
    }

    /// Output width.
    pub fn ow(&self) -> usize {
        (self.w + self.pad[2] + self.pad[3] - self.kw) / self.stride[1] + 1
    }

    /// Rows of the im2col matrix: `ci·kh·kw`.
    pub fn k(&self) -> usize {
        self.ci * self.kh * self.kw
    }

    /// Output pixels per channel: `oh·ow`.
    pub fn p(&self) -> usize {
        self.oh() * self.ow()
    }

    /// Whether `col(x[n])` is `x[n]` itself (1x1, stride 1, no padding).
    pub fn is_pointwise(&self) -> bool {
        self.kh == 1 && self.kw == 1 && self.stride == [1, 1] && self.pad == [0; 4]
    }

    /// Whether the geometry is valid (non-empty, kernel fits the padded input).
    pub fn is_valid(&self) -> bool {
        self.n > 0
            && self.ci > 0
            && self.co > 0
            && self.kh > 0
            && self.kw > 0
            && self.stride[0] > 0
            && self.stride[1] > 0
            && self.h + self.pad[0] + self.pad[1] >= self.kh
            && self.w + self.pad[2] + self.pad[3] >= self.kw
    }

    /// Floating-point operations of one pass (each pass is one `co x K x P` product per
    /// image, 2 operations per multiply-add).
    pub fn flops(&self) -> u64 {
        2 * (self.n * self.co * self.k() * self.p()) as u64
    }

    /// Length of one image's im2col matrix `[K, P]` (none for a 1x1 stride-1 convolution,
    /// which multiplies the input itself).
    pub fn col_len(&self) -> usize {
        if self.is_pointwise() {
            0
        } else {
            self.k() * self.p()
        }
    }

    fn x_len(&self) -> usize {
        self.ci * self.h * self.w
    }

    fn y_len(&self) -> usize {
        self.co * self.p()
    }
}

/// Number of partial sums of the weight gradient for a batch of `n` images (a function of
/// `n` alone, so that the summation order never depends on the thread count).
pub fn weight_grad_chunks(n: usize) -> usize {
    n.clamp(1, 8)
}

/// `dst[m, n] = lhs[m, k] · rhs[k, n]` with explicit row/column strides, into a buffer
/// that need not be initialised (every element of the `m x n` block is written).
///
/// Strides are in elements: `(row stride, column stride)`.
#[allow(clippy::too_many_arguments)]
fn gemm_into(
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
fn gemm_add(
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
unsafe fn gemm_raw(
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

/// The valid output columns `[lo, hi)` of kernel column `kx` for one input row: those
/// `ox` with `0 <= ox·s + kx - pad < w`.
fn valid_range(out: usize, s: usize, k_off: usize, pad: usize, w: usize) -> (usize, usize) {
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
fn im2col(s: &ConvShape, x: &[f32], col: &mut [f32], parallel: bool) {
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
fn with_phases<T>(f: impl FnOnce(&mut Vec<f32>) -> T) -> T {
    PHASES.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => f(&mut buf),
        Err(_) => f(&mut Vec::new()),
    })
}

/// Width of each column phase of an input row under horizontal stride `sw`.
fn phase_width(s: &ConvShape) -> usize {
    s.w.div_ceil(s.stride[1])
}

/// Splits the planes `x [c, h, w]` into their `sw` column phases, `phases [c, sw, h, pw]`:
/// phase `r` of a row holds its columns `r, r + sw, r + 2·sw, ...`.
fn split_phases(s: &ConvShape, x: &[f32], phases: &mut Vec<f32>) {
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
fn im2col_channel(s: &ConvShape, plane: &[f32], col: &mut [f32]) {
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
fn im2col_rows(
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
fn im2col_rows_same_width(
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
fn col2im(s: &ConvShape, col: &[f32], dx: &mut [f32]) {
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
fn with_scratch<T>(len: usize, f: impl FnOnce(&mut [f32]) -> T) -> T {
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
fn parallel_inside(n: usize) -> bool {
    n == 1
}

/// What an inference convolution applies to its output in the same pass, while the
/// image's block is still in cache: `y = act(x * w + bias [+ residual])`.
#[derive(Debug, Clone, Copy)]
pub struct Epilogue<'a> {
    /// Per output channel, `[co]`.
    pub bias: &'a [f32],
    /// Added before the activation, `[n, co, oh, ow]` (a residual connection).
    pub residual: Option<&'a [f32]>,
    /// Clamps the result at zero.
    pub relu: bool,
}

impl Epilogue<'_> {
    /// Applies it to the output block `y [co, P]` of image `img`, in parallel over channels
    /// when `parallel`.
    fn apply(&self, s: &ConvShape, img: usize, y: &mut [f32], parallel: bool) {
        let p = s.p();
        let residual = self
            .residual
            .map(|r| &r[img * s.y_len()..(img + 1) * s.y_len()]);
        let row = |(o, row): (usize, &mut [f32])| {
            let b = self.bias[o];
            match residual {
                Some(r) => {
                    for (v, r) in row.iter_mut().zip(&r[o * p..(o + 1) * p]) {
                        *v += b + r;
                    }
                }
                None => row.iter_mut().for_each(|v| *v += b),
            }
            if self.relu {
                row.iter_mut().for_each(|v| *v = v.max(0.0));
            }
        };
        if parallel {
            par::for_each_part([y], [p], |o, [r]| row((o, r)));
        } else {
            y.chunks_mut(p).enumerate().for_each(row);
        }
    }
}

/// How the product of a single image is cut into independent blocks, so that both cores
/// work without gemm's own threading: by output columns when `P` is wide, else by output
/// channels. The cut depends on the shape alone (never on the thread count), so the result
/// does too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Blocks {
    /// `count` ranges of output columns.
    Columns(usize),
    /// `count` ranges of output channels.
    Channels(usize),
}

impl Blocks {
    /// Narrowest column range and smallest channel range worth a task of their own.
    const MIN_COLUMNS: usize = 256;
    const MIN_CHANNELS: usize = 64;

    fn of(co: usize, p: usize) -> Self {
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
struct SharedOut(*mut f32);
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
    unsafe fn at(self, offset: usize) -> *mut f32 {
        // SAFETY: the caller keeps `offset` inside the allocation.
        unsafe { self.0.add(offset) }
    }
}

/// `dst[co, P] = weight[co, K] · rhs[K, P]` (both row-major) in [`Blocks`] on the pool.
fn gemm_into_blocks(s: &ConvShape, dst: &mut [MaybeUninit<f32>], weight: &[f32], rhs: &[f32]) {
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

/// Forward pass: `x [n, ci, h, w]`, `weight [co, ci, kh, kw]` -> `[n, co, oh, ow]`.
///
/// Direct ([`super::direct`]) where it applies, else im2col + gemm: the same bits.
pub fn forward(s: &ConvShape, x: &[f32], weight: &[f32]) -> Vec<f32> {
    if goes_direct(s) {
        return timing::timed(Pass::Forward, s.flops(), || {
            forward_direct(s, x, weight, None)
        });
    }
    forward_in(s, x, weight, forward_block_rows(s))
}

/// Whether the forward of `s` runs [`super::direct`]'s kernel: for batches (one image
/// keeps im2col + gemm, whose blocks spread it over the pool).
pub fn goes_direct(s: &ConvShape) -> bool {
    s.n >= 2 && direct::applies(s)
}

/// The direct forward, images spread over the pool, each followed by `epilogue`.
fn forward_direct(
    s: &ConvShape,
    x: &[f32],
    weight: &[f32],
    epilogue: Option<&Epilogue<'_>>,
) -> Vec<f32> {
    assert_eq!(x.len(), s.n * s.x_len(), "conv forward: input length");
    assert_eq!(weight.len(), s.co * s.k(), "conv forward: weight length");
    let weight_t = direct::transpose_weight(s, weight);
    let mut y = Uninit::new(s.n * s.y_len());
    par::for_each_part([y.as_mut_slice()], [s.y_len()], |img, [y_img]| {
        // SAFETY: f32 has no invalid bit patterns, and the kernel writes every element
        // of the image's block (every row, column and channel) before anything reads it.
        let y_img = unsafe { &mut *(y_img as *mut [MaybeUninit<f32>] as *mut [f32]) };
        let x_img = &x[img * s.x_len()..(img + 1) * s.x_len()];
        direct::forward_image(s, x_img, &weight_t, y_img, 0..s.oh());
        if let Some(e) = epilogue {
            e.apply(s, img, y_img, false);
        }
    });
    // SAFETY: every image's block was written by the kernel.
    unsafe { y.assume_init() }
}

/// [`forward`] by im2col + gemm, in blocks of `block_rows` output rows, or each image's
/// matrix whole for `None` (for the benchmarks and tests; the same bits either way, and
/// as the direct kernel's).
pub fn forward_in(s: &ConvShape, x: &[f32], weight: &[f32], block_rows: Option<usize>) -> Vec<f32> {
    timing::timed(Pass::Forward, s.flops(), || {
        forward_into(s, x, weight, None, None, block_rows)
    })
}

/// [`forward`] followed by `epilogue` on each image's output.
pub fn forward_with(s: &ConvShape, x: &[f32], weight: &[f32], epilogue: &Epilogue<'_>) -> Vec<f32> {
    assert_eq!(epilogue.bias.len(), s.co, "conv epilogue: bias length");
    if let Some(r) = epilogue.residual {
        assert_eq!(r.len(), s.n * s.y_len(), "conv epilogue: residual length");
    }
    timing::timed(Pass::Forward, s.flops(), || {
        if goes_direct(s) {
            forward_direct(s, x, weight, Some(epilogue))
        } else {
            forward_into(s, x, weight, Some(epilogue), None, forward_block_rows(s))
        }
    })
}

/// [`forward`] that also returns every image's im2col matrix, `cols [n, K, P]`, for
/// [`backward_weight_from_cols`] to reuse instead of building it again. The output is the
/// same bits as [`forward`]'s (the product reads the same matrix, only from another
/// buffer).
///
/// # Panics
///
/// On a 1x1 stride-1 convolution, which builds no im2col matrix (see
/// [`ConvShape::col_len`]).
pub fn forward_keeping_cols(s: &ConvShape, x: &[f32], weight: &[f32]) -> (Vec<f32>, Vec<f32>) {
    forward_keeping_cols_in(s, x, weight, forward_block_rows(s))
}

/// [`forward_keeping_cols`] with the row blocks given, as [`forward_in`].
pub fn forward_keeping_cols_in(
    s: &ConvShape,
    x: &[f32],
    weight: &[f32],
    block_rows: Option<usize>,
) -> (Vec<f32>, Vec<f32>) {
    assert!(
        !s.is_pointwise(),
        "conv forward: a 1x1 convolution has no im2col to keep"
    );
    timing::timed(Pass::Forward, s.flops(), || {
        let mut cols = Uninit::new(s.n * s.col_len());
        let y = forward_into(s, x, weight, None, Some(cols.as_mut_slice()), block_rows);
        // SAFETY: im2col wrote every element of each image's matrix.
        (y, unsafe { cols.assume_init() })
    })
}

/// The forward pass, building each image's im2col matrix in this thread's scratch buffer,
/// or in its slot of `kept [n, K, P]` when given; in blocks of `block_rows` output rows
/// when given (see [`forward_block_rows`]).
fn forward_into(
    s: &ConvShape,
    x: &[f32],
    weight: &[f32],
    epilogue: Option<&Epilogue<'_>>,
    kept: Option<&mut [MaybeUninit<f32>]>,
    block_rows: Option<usize>,
) -> Vec<f32> {
    assert_eq!(x.len(), s.n * s.x_len(), "conv forward: input length");
    assert_eq!(weight.len(), s.co * s.k(), "conv forward: weight length");
    let (k, p) = (s.k(), s.p());
    let mut y = Uninit::new(s.n * s.y_len());
    let inside = parallel_inside(s.n);
    // A single image keeping its matrix (a training batch of one) spreads im2col over
    // channels and the product over blocks instead of taking row blocks one by one.
    let block_rows = block_rows.filter(|_| !(inside && kept.is_some()));
    let one = |(img, (x_img, y_img)): (usize, (&[f32], &mut [MaybeUninit<f32>])),
               kept_col: Option<&mut [f32]>| {
        if s.is_pointwise() {
            if inside {
                gemm_into_blocks(s, y_img, weight, x_img);
            } else {
                gemm_into(s.co, p, k, y_img, p, weight, (k, 1), x_img, (p, 1));
            }
        } else if let Some(rows) = block_rows {
            forward_in_row_blocks(s, x_img, y_img, weight, kept_col, rows, inside);
        } else {
            let mut product = |col: &mut [f32]| {
                im2col(s, x_img, col, inside);
                if inside {
                    gemm_into_blocks(s, y_img, weight, col);
                } else {
                    gemm_into(s.co, p, k, y_img, p, weight, (k, 1), col, (p, 1));
                }
            };
            match kept_col {
                Some(col) => product(col),
                None => with_scratch(s.col_len(), product),
            }
        }
        if let Some(e) = epilogue {
            // SAFETY: the product has just written every element of the block.
            let y_img = unsafe { &mut *(y_img as *mut [MaybeUninit<f32>] as *mut [f32]) };
            e.apply(s, img, y_img, inside);
        }
    };
    let col_len = s.col_len();
    let x_img = |img: usize| &x[img * s.x_len()..(img + 1) * s.x_len()];
    match kept {
        None => par::for_each_part([y.as_mut_slice()], [s.y_len()], |img, [y_img]| {
            one((img, (x_img(img), y_img)), None)
        }),
        Some(kept) => {
            assert_eq!(
                kept.len(),
                s.n * col_len,
                "conv forward: kept im2col length"
            );
            par::for_each_part(
                [y.as_mut_slice(), kept],
                [s.y_len(), col_len],
                |img, [y_img, col]| {
                    // SAFETY: im2col writes every element of `col` before the product reads
                    // it (`im2col_equals_its_definition_bit_for_bit`), and f32 has no
                    // invalid bit patterns.
                    let col = unsafe { &mut *(col as *mut [MaybeUninit<f32>] as *mut [f32]) };
                    one((img, (x_img(img), y_img)), Some(col))
                },
            );
        }
    }
    // SAFETY: each image's block of `co x P` outputs was written by its matrix product.
    unsafe { y.assume_init() }
}

/// An image's im2col matrix above this size is built and multiplied in row blocks (the
/// quick stem's is 2.4 MB, ResNet stems' at 224 px 7.4 MB; an L2 cache holds 1-2 MB).
const ROW_BLOCKS_FROM_BYTES: usize = 1 << 20;

/// The im2col columns one row block aims at, in bytes: a few hundred kilobytes, which stay
/// in the L2 cache from im2col to the product.
const ROW_BLOCK_BYTES: usize = 256 << 10;

/// The fewest output columns of a row block. gemm takes another code path for products
/// of at most 64 columns (another `kc` for `K > 512`, so other sums); above that its
/// blocking of the shared dimension depends on `K` and the caches alone, so every
/// element is summed as in the whole product. With blocks of equal rows (see
/// [`row_block`]) the narrowest is more than half this wide.
const ROW_BLOCK_MIN_COLUMNS: usize = 256;

/// Output rows per block of the forward pass of `s`, or `None` to build and multiply each
/// image's im2col matrix whole.
///
/// A large matrix written whole has left the cache by the time gemm packs it, so the
/// product reads it back from memory; built and multiplied a few output rows at a time,
/// it is read while still in cache. Each block's output columns are summed over the same
/// `K` as in the whole product, so the result is the same bits (tested).
pub fn forward_block_rows(s: &ConvShape) -> Option<usize> {
    let bytes = s.col_len() * std::mem::size_of::<f32>();
    if bytes <= ROW_BLOCKS_FROM_BYTES {
        return None;
    }
    let columns =
        (ROW_BLOCK_BYTES / (s.k() * std::mem::size_of::<f32>())).max(ROW_BLOCK_MIN_COLUMNS);
    let rows = columns.div_ceil(s.ow());
    (rows < s.oh()).then_some(rows)
}

/// Block `b` of the `oh` output rows cut into `count` blocks of equal rows (within one).
fn row_block(oh: usize, count: usize, b: usize) -> Range<usize> {
    b * oh / count..(b + 1) * oh / count
}

/// The forward product of one image, `y_img [co, P] = W · col(x_img)`, in blocks of about
/// `rows` output rows: each block's im2col columns are built and multiplied at once.
/// Into `kept [K, P]` when given (its blocks one after another), else into scratch
/// matrices `[K, block columns]` (the blocks spread over the pool when `parallel`).
fn forward_in_row_blocks(
    s: &ConvShape,
    x_img: &[f32],
    y_img: &mut [MaybeUninit<f32>],
    weight: &[f32],
    kept: Option<&mut [f32]>,
    rows: usize,
    parallel: bool,
) {
    let (oh, ow, k, p) = (s.oh(), s.ow(), s.k(), s.p());
    let taps = s.kh * s.kw;
    let count = oh.div_ceil(rows.max(1));
    // Blocks of equal rows are at most `rows` high.
    let widest = rows.max(1) * ow;
    assert_eq!(y_img.len(), s.co * p, "conv forward: output length");
    let out = SharedOut(y_img.as_mut_ptr().cast::<f32>());
    // `phases` holds every channel's column phases (`pw` wide, `plane` floats each), or
    // the planes themselves for stride 1.
    let blocks = |phases: &[f32], pw: usize, plane: usize| {
        // Output rows `oys` into `col`, whose rows are `col_rs` apart.
        let block = |oys: Range<usize>, col: &mut [f32], col_rs: usize| {
            for c in 0..s.ci {
                let rows = &mut col[c * taps * col_rs..];
                im2col_rows(s, &phases[c * plane..], pw, rows, col_rs, oys.clone());
            }
            let (q0, width) = (oys.start * ow, oys.len() * ow);
            // SAFETY: columns q0..q0 + width of every output row, `(co - 1)·P + width`
            // elements from offset q0, inside `y_img`; blocks own disjoint column ranges,
            // and gemm does not read the destination when it does not accumulate.
            unsafe {
                gemm_raw(
                    s.co,
                    width,
                    k,
                    (out.at(q0), (s.co - 1) * p + width, p),
                    false,
                    weight,
                    (k, 1),
                    col,
                    (col_rs, 1),
                )
            }
        };
        match kept {
            Some(kept) => {
                assert_eq!(kept.len(), s.col_len(), "conv forward: kept im2col length");
                for b in 0..count {
                    let oys = row_block(oh, count, b);
                    block(oys.clone(), &mut kept[oys.start * ow..], p);
                }
            }
            None => {
                let scratch = |b: usize| {
                    let oys = row_block(oh, count, b);
                    let width = oys.len() * ow;
                    with_scratch(k * widest, |col| block(oys, &mut col[..k * width], width));
                };
                if parallel {
                    par::for_each_index(count, scratch);
                } else {
                    (0..count).for_each(scratch);
                }
            }
        }
    };
    if s.stride[1] == 1 {
        blocks(x_img, s.w, s.h * s.w);
    } else {
        with_phases(|phases| {
            split_phases(s, x_img, phases);
            let pw = phase_width(s);
            blocks(phases, pw, s.stride[1] * s.h * pw);
        });
    }
}

/// Input gradient: `weight [co, ci, kh, kw]`, `dy [n, co, oh, ow]` -> `dx [n, ci, h, w]`.
pub fn backward_input(s: &ConvShape, weight: &[f32], dy: &[f32]) -> Vec<f32> {
    timing::timed(Pass::InputGrad, s.flops(), || {
        backward_input_untimed(s, weight, dy)
    })
}

fn backward_input_untimed(s: &ConvShape, weight: &[f32], dy: &[f32]) -> Vec<f32> {
    assert_eq!(weight.len(), s.co * s.k(), "conv input grad: weight length");
    assert_eq!(
        dy.len(),
        s.n * s.y_len(),
        "conv input grad: output grad length"
    );
    let (k, p) = (s.k(), s.p());
    let mut dx = Uninit::new(s.n * s.x_len());
    // Wᵀ [K, co]: element (r, o) of Wᵀ is weight[o·K + r], so row stride 1, column stride K.
    let one = |(dy_img, dx_img): (&[f32], &mut [MaybeUninit<f32>]), dcol: &mut [f32]| {
        if s.is_pointwise() {
            // A 1x1 stride-1 convolution has K = ci and P = h·w: dx is the product itself.
            gemm_into(k, p, s.co, dx_img, p, weight, (1, k), dy_img, (p, 1));
        } else {
            // SAFETY: the view is only written, with floats, by gemm_into.
            let dcol_out = unsafe { &mut *(dcol as *mut [f32] as *mut [MaybeUninit<f32>]) };
            gemm_into(k, p, s.co, dcol_out, p, weight, (1, k), dy_img, (p, 1));
            col2im(s, dcol, buffer::fill(dx_img, 0.0));
        }
    };
    let col_len = s.col_len();
    par::for_each_part([dx.as_mut_slice()], [s.x_len()], |img, [dx_img]| {
        let dy_img = &dy[img * s.y_len()..(img + 1) * s.y_len()];
        with_scratch(col_len, |dcol| one((dy_img, dx_img), dcol))
    });
    // SAFETY: each image's block was written by its product (1x1) or zeroed before col2im.
    unsafe { dx.assume_init() }
}

/// Operand order of the weight gradient's per-image product. Both sum each element over
/// the same `P` positions in the same order (gemm blocks the shared dimension alike), so
/// they give the same bits (tested); they differ in which operand gemm packs how, and so
/// in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightGradLayout {
    /// `dW [co, K] += dy [co, P] · colᵀ [P, K]`.
    CoByK,
    /// `dWᵀ [K, co] += col [K, P] · dyᵀ [P, co]`, transposed once at the end.
    KByCo,
}

impl WeightGradLayout {
    /// The faster order for `s`, measured on every layer of the quick model, ResNet-18 and
    /// ResNet-50 (`cargo bench --workspace --bench conv_layers` prints both): `KByCo` when
    /// the kernel volume is at least the output channels and at most twice the positions
    /// (the stem and the thin early layers, where it halves the time), else `CoByK`. A
    /// single output channel stays on `CoByK`: gemm computes a product with one row or
    /// column as a matrix-vector product, whose sums depend on the operand order. gemm
    /// blocks the shared dimension by its length and the CPU's caches alone, never by
    /// which operand is which, so on any CPU the two orders agree for wider products.
    pub fn for_shape(s: &ConvShape) -> Self {
        if s.co > 1 && s.k() >= s.co && 2 * s.p() >= s.k() {
            WeightGradLayout::KByCo
        } else {
            WeightGradLayout::CoByK
        }
    }
}

/// Weight gradient: `x [n, ci, h, w]`, `dy [n, co, oh, ow]` -> `dweight [co, ci, kh, kw]`.
pub fn backward_weight(s: &ConvShape, x: &[f32], dy: &[f32]) -> Vec<f32> {
    backward_weight_in(s, x, dy, WeightGradLayout::for_shape(s))
}

/// [`backward_weight_in`] with the operand order given (for the benchmarks and tests).
pub fn backward_weight_in(
    s: &ConvShape,
    x: &[f32],
    dy: &[f32],
    layout: WeightGradLayout,
) -> Vec<f32> {
    assert_eq!(x.len(), s.n * s.x_len(), "conv weight grad: input length");
    timing::timed(Pass::WeightGrad, s.flops(), || {
        backward_weight_untimed(s, ColSource::Input(x), dy, layout)
    })
}

/// [`backward_weight`] from the im2col matrices `cols [n, K, P]` that
/// [`forward_keeping_cols`] kept: the same bits, without building them again.
pub fn backward_weight_from_cols(s: &ConvShape, cols: &[f32], dy: &[f32]) -> Vec<f32> {
    backward_weight_from_cols_in(s, cols, dy, WeightGradLayout::for_shape(s))
}

/// [`backward_weight_from_cols`] with the operand order given (for the tests).
pub fn backward_weight_from_cols_in(
    s: &ConvShape,
    cols: &[f32],
    dy: &[f32],
    layout: WeightGradLayout,
) -> Vec<f32> {
    assert!(
        !s.is_pointwise(),
        "conv weight grad: a 1x1 convolution has no im2col"
    );
    assert_eq!(
        cols.len(),
        s.n * s.col_len(),
        "conv weight grad: im2col length"
    );
    timing::timed(Pass::WeightGrad, s.flops(), || {
        backward_weight_untimed(s, ColSource::Kept(cols), dy, layout)
    })
}

/// Where the weight gradient reads each image's im2col matrix.
#[derive(Clone, Copy)]
enum ColSource<'a> {
    /// Built from the input `x [n, ci, h, w]` (for a 1x1 stride-1 convolution, `x` itself).
    Input(&'a [f32]),
    /// Kept by the forward pass, `[n, K, P]`.
    Kept(&'a [f32]),
}

fn backward_weight_untimed(
    s: &ConvShape,
    source: ColSource<'_>,
    dy: &[f32],
    layout: WeightGradLayout,
) -> Vec<f32> {
    assert_eq!(
        dy.len(),
        s.n * s.y_len(),
        "conv weight grad: output grad length"
    );
    let (k, p) = (s.k(), s.p());
    let chunks = weight_grad_chunks(s.n);
    let inside = parallel_inside(s.n);
    let partial = |chunk: usize| {
        let (first, last) = (chunk * s.n / chunks, (chunk + 1) * s.n / chunks);
        let mut dw = vec![0f32; s.co * k];
        let col_len = s.col_len();
        let scratch_len = match source {
            ColSource::Kept(_) => 0,
            ColSource::Input(_) => col_len,
        };
        with_scratch(scratch_len, |col| {
            for img in first..last {
                let dy_img = &dy[img * s.y_len()..(img + 1) * s.y_len()];
                // col(x) [K, P], row-major.
                let col: &[f32] = match source {
                    ColSource::Kept(cols) => &cols[img * col_len..(img + 1) * col_len],
                    ColSource::Input(x) => {
                        let x_img = &x[img * s.x_len()..(img + 1) * s.x_len()];
                        if s.is_pointwise() {
                            x_img
                        } else {
                            im2col(s, x_img, col, inside);
                            col
                        }
                    }
                };
                match layout {
                    // colᵀ [P, K]: element (q, r) is col[r·P + q], so row stride 1,
                    // column stride P.
                    WeightGradLayout::CoByK => {
                        gemm_add(s.co, k, p, &mut dw, k, dy_img, (p, 1), col, (1, p))
                    }
                    // dyᵀ [P, co]: element (q, o) is dy[o·P + q].
                    WeightGradLayout::KByCo => {
                        gemm_add(k, s.co, p, &mut dw, s.co, col, (p, 1), dy_img, (1, p))
                    }
                }
            }
        });
        dw
    };
    let partials: Vec<Vec<f32>> = par::map(chunks, partial);
    // Element `o·K + r` of the result, in the partials' own layout.
    let source = |at: usize| match layout {
        WeightGradLayout::CoByK => at,
        WeightGradLayout::KByCo => (at % k) * s.co + at / k,
    };
    // The partials are added in chunk order for every element, whichever thread does it.
    const SPAN: usize = 1 << 14;
    let mut dw = Uninit::new(s.co * k);
    par::for_each_part([dw.as_mut_slice()], [SPAN], |i, [out]| {
        let at = i * SPAN;
        for (j, o) in out.iter_mut().enumerate() {
            let from = source(at + j);
            let mut acc = partials[0][from];
            for part in &partials[1..] {
                acc += part[from];
            }
            o.write(acc);
        }
    });
    // SAFETY: the chunks cover the buffer and each element was written.
    unsafe { dw.assume_init() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The textbook definition, in f64:
    /// `y[n, o, oy, ox] = Σ_{c, ky, kx} w[o, c, ky, kx] · x[n, c, oy·sh + ky - pt, ox·sw + kx - pl]`
    /// with out-of-range input pixels read as zero.
    fn direct(s: &ConvShape, x: &[f32], w: &[f32]) -> Vec<f64> {
        let (oh, ow) = (s.oh(), s.ow());
        let mut y = vec![0f64; s.n * s.co * oh * ow];
        for n in 0..s.n {
            for o in 0..s.co {
                for oy in 0..oh {
                    for ox in 0..ow {
                        let mut acc = 0f64;
                        for c in 0..s.ci {
                            for ky in 0..s.kh {
                                for kx in 0..s.kw {
                                    let iy = (oy * s.stride[0] + ky) as isize - s.pad[0] as isize;
                                    let ix = (ox * s.stride[1] + kx) as isize - s.pad[2] as isize;
                                    if iy < 0 || ix < 0 || iy >= s.h as isize || ix >= s.w as isize
                                    {
                                        continue;
                                    }
                                    let xv =
                                        x[((n * s.ci + c) * s.h + iy as usize) * s.w + ix as usize];
                                    let wv = w[((o * s.ci + c) * s.kh + ky) * s.kw + kx];
                                    acc += xv as f64 * wv as f64;
                                }
                            }
                        }
                        y[((n * s.co + o) * oh + oy) * ow + ox] = acc;
                    }
                }
            }
        }
        y
    }

    fn random(len: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..len).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    fn dot(a: &[f32], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| *x as f64 * y).sum()
    }

    /// The shapes GarmNet uses (3x3 stride 1 and 2, 1x1 stride 1 and 2, the 7x7 stem, the
    /// head's valid 3x3) plus odd sizes and asymmetric padding.
    fn shapes() -> Vec<ConvShape> {
        let c = |n, ci, h, w, co, k: usize, stride: usize, pad: [usize; 4]| ConvShape {
            n,
            ci,
            h,
            w,
            co,
            kh: k,
            kw: k,
            stride: [stride, stride],
            pad,
        };
        vec![
            c(2, 3, 7, 7, 4, 3, 1, [1; 4]),
            c(3, 5, 8, 6, 2, 3, 2, [1; 4]),
            c(2, 4, 5, 5, 3, 1, 1, [0; 4]),
            c(2, 4, 9, 7, 6, 1, 2, [0; 4]),
            c(1, 3, 13, 11, 2, 7, 2, [3; 4]),
            c(2, 3, 6, 6, 5, 3, 1, [0; 4]),
            c(1, 2, 5, 6, 3, 3, 1, [0, 2, 1, 0]),
            c(9, 2, 4, 4, 3, 3, 1, [1; 4]),
            // Single images cut into blocks: P = 24·24 = 576 (two column ranges) and
            // co = 130 with P = 49 (two channel ranges); see `blocks_depend_on_the_shape`.
            c(1, 2, 24, 24, 3, 3, 1, [1; 4]),
            c(1, 3, 7, 7, 130, 3, 1, [1; 4]),
            ConvShape {
                kh: 3,
                kw: 1,
                stride: [2, 1],
                ..c(2, 2, 7, 5, 3, 1, 1, [1, 1, 0, 0])
            },
        ]
    }

    /// im2col by its definition: `col[(c·kh + ky)·kw + kx, oy·ow + ox] = x[c, oy·sh + ky -
    /// pt, ox·sw + kx - pl]`, zero outside the image. The kernel must write exactly these
    /// values (a copy, so bit for bit), strided or not, on one thread or spread over
    /// channels.
    #[test]
    fn im2col_equals_its_definition_bit_for_bit() {
        let mut all = shapes();
        let strided = |h, w, k, stride: usize, pad| ConvShape {
            n: 1,
            ci: 2,
            h,
            w,
            co: 1,
            kh: k,
            kw: k,
            stride: [stride, stride],
            pad,
        };
        // Stride 3, widths that are and are not multiples of the stride, and a pad larger
        // than a phase.
        all.push(strided(10, 9, 3, 3, [1; 4]));
        all.push(strided(11, 13, 5, 3, [2, 0, 4, 1]));
        all.push(strided(16, 16, 7, 2, [3; 4]));
        // Stride 1 with `ow = w` (the one-copy path): a 1x1 image under a 3x3 kernel, taps
        // two columns off the row, a 2-wide kernel padded on one side, and pads that shift
        // the rows (whole rows of zeros above or below).
        all.push(strided(1, 1, 3, 1, [1; 4]));
        all.push(strided(6, 5, 5, 1, [2; 4]));
        all.push(strided(4, 3, 5, 1, [2; 4]));
        all.push(strided(5, 4, 3, 1, [2, 0, 1, 1]));
        all.push(strided(5, 4, 3, 1, [0, 2, 1, 1]));
        all.push(ConvShape {
            kw: 2,
            ..strided(3, 6, 3, 1, [1, 1, 1, 0])
        });
        all.push(strided(2, 3, 5, 1, [4, 0, 2, 2]));
        for s in all {
            let x: Vec<f32> = (0..s.n * s.x_len()).map(|i| i as f32 + 0.5).collect();
            let (oh, ow, kk) = (s.oh(), s.ow(), s.kh * s.kw);
            let x_img = &x[..s.x_len()];
            let mut expect = vec![0f32; s.ci * kk * oh * ow];
            for c in 0..s.ci {
                for ky in 0..s.kh {
                    for kx in 0..s.kw {
                        for oy in 0..oh {
                            for ox in 0..ow {
                                let iy = (oy * s.stride[0] + ky) as isize - s.pad[0] as isize;
                                let ix = (ox * s.stride[1] + kx) as isize - s.pad[2] as isize;
                                let inside = (0..s.h as isize).contains(&iy)
                                    && (0..s.w as isize).contains(&ix);
                                expect[((c * s.kh + ky) * s.kw + kx) * oh * ow + oy * ow + ox] =
                                    if inside {
                                        x_img[(c * s.h + iy as usize) * s.w + ix as usize]
                                    } else {
                                        0.0
                                    };
                            }
                        }
                    }
                }
            }
            for parallel in [false, true] {
                let mut col = vec![f32::NAN; expect.len()];
                im2col(&s, x_img, &mut col, parallel);
                let same = col
                    .iter()
                    .zip(&expect)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{s:?} parallel={parallel}");
            }
        }
    }

    #[test]
    fn forward_matches_the_direct_definition() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for s in shapes() {
            assert!(s.is_valid());
            let x = random(s.n * s.x_len(), &mut rng);
            let w = random(s.co * s.k(), &mut rng);
            let got = forward(&s, &x, &w);
            let want = direct(&s, &x, &w);
            assert_eq!(got.len(), want.len(), "{s:?}");
            for (g, w) in got.iter().zip(&want) {
                assert!((*g as f64 - w).abs() < 1e-4, "{s:?}: {g} vs {w}");
            }
        }
    }

    /// The gradients are checked by the adjoint identities of the linear map
    /// `y = conv(x, w)`: for any `g`, `<g, conv(x, w)> = <dx(g), x> = <dw(g), w>`, where
    /// `dx(g)` and `dw(g)` are the input and weight gradients of `<g, y>`. Both sides are
    /// computed independently (the left one with the f64 direct convolution).
    #[test]
    fn blocks_depend_on_the_shape() {
        // conv1 at 224: P = 112² = 12544, 12544 / 8 = 1568 >= 256 columns per block.
        assert_eq!(Blocks::of(64, 12544), Blocks::Columns(8));
        // P = 784: 784 / 8 = 98 and 784 / 4 = 196 are under 256, 784 / 2 = 392 is not.
        assert_eq!(Blocks::of(128, 784), Blocks::Columns(2));
        // P = 49 is narrow: split the 512 channels, 512 / 8 = 64 per block.
        assert_eq!(Blocks::of(512, 49), Blocks::Channels(8));
        assert_eq!(Blocks::of(130, 49), Blocks::Channels(2));
        assert_eq!(Blocks::of(100, 100), Blocks::Channels(1));
        assert_eq!(Blocks::of(3, 576), Blocks::Columns(2));
    }

    #[test]
    fn the_epilogue_adds_bias_and_residual_and_clamps() {
        // Reference: the direct f64 convolution, then y + b_o (+ r), then max(0, ·),
        // element by element. Shapes with n = 1 take the parallel im2col path.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for s in shapes() {
            let x = random(s.n * s.x_len(), &mut rng);
            let w = random(s.co * s.k(), &mut rng);
            let bias = random(s.co, &mut rng);
            let residual = random(s.n * s.y_len(), &mut rng);
            let conv = direct(&s, &x, &w);
            for (with_residual, relu) in [(false, false), (false, true), (true, true)] {
                let e = Epilogue {
                    bias: &bias,
                    residual: with_residual.then_some(residual.as_slice()),
                    relu,
                };
                let got = forward_with(&s, &x, &w, &e);
                let mut clamped = 0;
                for (i, (g, c)) in got.iter().zip(&conv).enumerate() {
                    let o = (i / s.p()) % s.co;
                    let mut want = c + bias[o] as f64;
                    if with_residual {
                        want += residual[i] as f64;
                    }
                    if relu && want < 0.0 {
                        want = 0.0;
                        clamped += 1;
                    }
                    assert!(
                        (*g as f64 - want).abs() < 1e-4,
                        "{s:?} {e:?}: {g} vs {want}"
                    );
                }
                // Random signs: the clamp really happens.
                assert_eq!(relu, clamped > 0, "{s:?}");
            }
        }
    }

    #[test]
    fn gradients_satisfy_the_adjoint_identities() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for s in shapes() {
            let x = random(s.n * s.x_len(), &mut rng);
            let w = random(s.co * s.k(), &mut rng);
            let g = random(s.n * s.y_len(), &mut rng);
            let y = direct(&s, &x, &w);
            let lhs = dot(&g, &y);
            let dx = backward_input(&s, &w, &g);
            let dw = backward_weight(&s, &x, &g);
            let x64: Vec<f64> = x.iter().map(|v| *v as f64).collect();
            let w64: Vec<f64> = w.iter().map(|v| *v as f64).collect();
            let via_x = dot(&dx, &x64);
            let via_w = dot(&dw, &w64);
            let tol = 1e-4 * (1.0 + lhs.abs());
            assert!((lhs - via_x).abs() < tol, "{s:?}: dx {via_x} vs {lhs}");
            assert!((lhs - via_w).abs() < tol, "{s:?}: dw {via_w} vs {lhs}");
        }
    }

    /// Element-wise: the weight gradient of `Σ y` at `w[o, c, ky, kx]` is the sum over
    /// images and output pixels of the input pixel that tap reads; with an input of all ones
    /// and no padding that is `n·oh·ow` for every tap (here 2·3·3 = 18).
    #[test]
    fn weight_gradient_of_a_sum_over_ones_counts_the_taps() {
        let s = ConvShape {
            n: 2,
            ci: 2,
            h: 5,
            w: 5,
            co: 3,
            kh: 3,
            kw: 3,
            stride: [1, 1],
            pad: [0; 4],
        };
        let x = vec![1f32; s.n * s.x_len()];
        let g = vec![1f32; s.n * s.y_len()];
        let dw = backward_weight(&s, &x, &g);
        assert!(dw.iter().all(|v| *v == 18.0), "{dw:?}");
        // And the input gradient of Σ y with all-ones weights counts, per input pixel, the
        // output pixels that read it times co·1: the centre pixel (2, 2) is read by all 9
        // output pixels, so 9·3 = 27; the corner (0, 0) by one, so 3.
        let w = vec![1f32; s.co * s.k()];
        let dx = backward_input(&s, &w, &g);
        assert_eq!(dx[2 * 5 + 2], 27.0);
        assert_eq!(dx[0], 3.0);
    }

    #[test]
    fn every_pass_is_the_same_bits_on_one_and_three_threads() {
        // Single images (cut into blocks, im2col over channels) and a batch, all passes.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for s in shapes().into_iter().filter(|s| s.n == 1 || s.n == 9) {
            let x = random(s.n * s.x_len(), &mut rng);
            let w = random(s.co * s.k(), &mut rng);
            let g = random(s.n * s.y_len(), &mut rng);
            let run = |threads| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| {
                        [
                            forward(&s, &x, &w),
                            backward_input(&s, &w, &g),
                            backward_weight(&s, &x, &g),
                        ]
                    })
            };
            let (one, three) = (run(1), run(3));
            for (a, b) in one.iter().zip(&three) {
                assert!(
                    a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{s:?}"
                );
            }
        }
    }

    /// The quick profile's convolutions at its batch of 16 (ResNet-18 shape at width 16,
    /// 128 px, the detector on conv3_x): the shapes behind the committed `runs/quick`.
    fn quick_shapes() -> Vec<ConvShape> {
        let c = |ci, side, co, k, stride| ConvShape::square(16, ci, side, co, k, stride);
        vec![
            c(3, 128, 16, 7, 2),
            c(16, 32, 16, 3, 1),
            c(16, 32, 32, 3, 2),
            c(16, 32, 32, 1, 2),
            c(32, 16, 32, 3, 1),
            c(32, 16, 64, 3, 2),
            c(32, 16, 64, 1, 2),
            c(64, 8, 64, 3, 1),
            c(64, 8, 128, 3, 2),
            c(64, 8, 128, 1, 2),
            c(128, 4, 128, 3, 1),
            c(32, 16, 64, 3, 1),
            c(64, 14, 28, 1, 1),
            c(64, 14, 2, 1, 1),
        ]
    }

    /// The two operand orders of the weight gradient sum each element over the same
    /// positions in the same gemm blocks, so they must agree bit for bit: the choice
    /// between them is a matter of speed and leaves every training curve as it was.
    #[test]
    fn both_weight_gradient_layouts_give_the_same_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let all: Vec<ConvShape> = shapes().into_iter().chain(quick_shapes()).collect();
        let chosen: Vec<WeightGradLayout> = all.iter().map(WeightGradLayout::for_shape).collect();
        // Both orders are in use: the stem takes the transposed one, layer4 the other.
        let quick = &chosen[shapes().len()..];
        assert_eq!(quick[0], WeightGradLayout::KByCo);
        assert_eq!(quick[10], WeightGradLayout::CoByK);
        for s in &all {
            let x = random(s.n * s.x_len(), &mut rng);
            let g = random(s.n * s.y_len(), &mut rng);
            let a = backward_weight_in(s, &x, &g, WeightGradLayout::CoByK);
            let b = backward_weight_in(s, &x, &g, WeightGradLayout::KByCo);
            assert_eq!(a.len(), b.len());
            assert!(
                a.iter().zip(&b).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{s:?}"
            );
        }
    }

    /// Row blocks change where each output column is multiplied, not how it is summed.
    /// Every shape of the test set and of the quick model, forced into blocks of 1, 2 and
    /// 3 output rows, and the layers that the default cuts (the quick stem; ResNet-18's
    /// stem, its 56 px 3x3 with `K = 576 > 512`, and a stride-2 3x3, all at 224 px, one
    /// and two images): the forward pass with and without kept matrices, on one and three
    /// threads, is the same bits as the whole-matrix product, and the kept matrices are
    /// im2col's.
    #[test]
    fn row_blocks_give_the_same_bits_as_the_whole_product() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let large = |n| {
            [
                ConvShape::square(n, 3, 224, 64, 7, 2),
                ConvShape::square(n, 64, 56, 64, 3, 1),
                ConvShape::square(n, 128, 56, 128, 3, 2),
            ]
        };
        let quick = quick_shapes();
        assert_eq!(forward_block_rows(&quick[0]), Some(7), "the quick stem");
        assert_eq!(forward_block_rows(&quick[1]), None, "quick layer1: 590 KB");
        let mut cases: Vec<(ConvShape, usize)> = Vec::new();
        for s in shapes()
            .into_iter()
            .chain(quick)
            .filter(|s| !s.is_pointwise())
        {
            for rows in [1, 2, 3].into_iter().filter(|r| *r < s.oh()) {
                cases.push((s, rows));
            }
        }
        for s in large(1).into_iter().chain(large(2)) {
            let rows = forward_block_rows(&s).expect("a matrix over 1 MiB is cut");
            assert!(rows * s.ow() >= ROW_BLOCK_MIN_COLUMNS, "{s:?}");
            cases.push((s, rows));
        }
        let same = |a: &[f32], b: &[f32]| {
            a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
        };
        for (s, rows) in cases {
            let x = random(s.n * s.x_len(), &mut rng);
            let w = random(s.co * s.k(), &mut rng);
            let whole = forward_into(&s, &x, &w, None, None, None);
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (plain, (kept_y, kept)) = pool.install(|| {
                    let plain = forward_into(&s, &x, &w, None, None, Some(rows));
                    let mut cols = Uninit::new(s.n * s.col_len());
                    let y = forward_into(&s, &x, &w, None, Some(cols.as_mut_slice()), Some(rows));
                    // SAFETY: im2col wrote every element of each image's matrix.
                    (plain, (y, unsafe { cols.assume_init() }))
                });
                let case = format!("{s:?}, {rows} rows, {threads} threads");
                assert!(same(&plain, &whole), "{case}");
                assert!(same(&kept_y, &whole), "kept, {case}");
                let mut col = vec![f32::NAN; s.col_len()];
                for img in 0..s.n {
                    im2col(
                        &s,
                        &x[img * s.x_len()..(img + 1) * s.x_len()],
                        &mut col,
                        false,
                    );
                    let slot = &kept[img * s.col_len()..(img + 1) * s.col_len()];
                    assert!(same(slot, &col), "kept matrix of image {img}, {case}");
                }
            }
        }
    }

    /// The forward pass that keeps its im2col matrices writes the same output bits as the
    /// plain one, keeps exactly im2col of each image (a copy, so bit for bit), and the
    /// weight gradient read from them equals the one that builds them again, in both
    /// operand orders: reusing the matrices changes no training curve. Every shape of the
    /// test set and of the quick model that builds a matrix (1x1 stride-1 ones do not).
    #[test]
    fn kept_im2col_matrices_give_the_same_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let all: Vec<ConvShape> = shapes().into_iter().chain(quick_shapes()).collect();
        let building: Vec<&ConvShape> = all.iter().filter(|s| !s.is_pointwise()).collect();
        assert!(
            building.len() >= 20,
            "{} shapes build a matrix",
            building.len()
        );
        let same = |a: &[f32], b: &[f32]| {
            a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
        };
        for s in building {
            let x = random(s.n * s.x_len(), &mut rng);
            let w = random(s.co * s.k(), &mut rng);
            let g = random(s.n * s.y_len(), &mut rng);
            let (y, cols) = forward_keeping_cols(s, &x, &w);
            assert!(same(&y, &forward(s, &x, &w)), "output, {s:?}");
            assert_eq!(cols.len(), s.n * s.col_len());
            for img in 0..s.n {
                let mut col = vec![f32::NAN; s.col_len()];
                im2col(
                    s,
                    &x[img * s.x_len()..(img + 1) * s.x_len()],
                    &mut col,
                    false,
                );
                let kept = &cols[img * s.col_len()..(img + 1) * s.col_len()];
                assert!(same(kept, &col), "image {img}, {s:?}");
            }
            for layout in [WeightGradLayout::CoByK, WeightGradLayout::KByCo] {
                let rebuilt = backward_weight_in(s, &x, &g, layout);
                let reused = backward_weight_from_cols_in(s, &cols, &g, layout);
                assert!(same(&reused, &rebuilt), "weight grad {layout:?}, {s:?}");
            }
        }
    }

    #[test]
    fn weight_gradient_is_the_same_bits_on_one_and_two_threads() {
        let s = ConvShape {
            n: 11,
            ci: 6,
            h: 9,
            w: 9,
            co: 7,
            kh: 3,
            kw: 3,
            stride: [1, 1],
            pad: [1; 4],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let x = random(s.n * s.x_len(), &mut rng);
        let g = random(s.n * s.y_len(), &mut rng);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| backward_weight(&s, &x, &g))
        };
        let one = run(1);
        let two = run(2);
        assert!(
            one.iter()
                .zip(&two)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }

    #[test]
    fn valid_range_brackets_exactly_the_in_bounds_columns() {
        for out in 1..6 {
            for s in 1..4 {
                for k_off in 0..4 {
                    for pad in 0..3 {
                        for w in 1..8 {
                            let (lo, hi) = valid_range(out, s, k_off, pad, w);
                            for ox in 0..out {
                                let ix = (ox * s + k_off) as isize - pad as isize;
                                let inside = ix >= 0 && ix < w as isize;
                                assert_eq!(
                                    inside,
                                    ox >= lo && ox < hi,
                                    "out {out} s {s} k {k_off} pad {pad} w {w} ox {ox}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}
