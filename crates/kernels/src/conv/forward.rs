//! The forward pass: direct where it applies, else im2col + gemm per image (optionally in
//! row blocks, optionally keeping the columns for the weight gradient), with the inference
//! epilogue.

use std::mem::MaybeUninit;
use std::ops::Range;

use super::direct;
use super::gemm::*;
use super::im2col::*;
use super::shape::ConvShape;
use super::timing::{self, Pass};
use crate::buffer::Uninit;
use crate::par;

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
    pub(super) fn apply(&self, s: &ConvShape, img: usize, y: &mut [f32], parallel: bool) {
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
pub(super) fn forward_direct(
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
pub(super) fn forward_into(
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
pub(super) const ROW_BLOCKS_FROM_BYTES: usize = 1 << 20;

/// The im2col columns one row block aims at, in bytes: a few hundred kilobytes, which stay
/// in the L2 cache from im2col to the product.
pub(super) const ROW_BLOCK_BYTES: usize = 256 << 10;

/// The fewest output columns of a row block. gemm takes another code path for products
/// of at most 64 columns (another `kc` for `K > 512`, so other sums); above that its
/// blocking of the shared dimension depends on `K` and the caches alone, so every
/// element is summed as in the whole product. With blocks of equal rows (see
/// [`row_block`]) the narrowest is more than half this wide.
pub(super) const ROW_BLOCK_MIN_COLUMNS: usize = 256;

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
pub(super) fn row_block(oh: usize, count: usize, b: usize) -> Range<usize> {
    b * oh / count..(b + 1) * oh / count
}

/// The forward product of one image, `y_img [co, P] = W · col(x_img)`, in blocks of about
/// `rows` output rows: each block's im2col columns are built and multiplied at once.
/// Into `kept [K, P]` when given (its blocks one after another), else into scratch
/// matrices `[K, block columns]` (the blocks spread over the pool when `parallel`).
pub(super) fn forward_in_row_blocks(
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
