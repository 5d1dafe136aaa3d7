//! The backward passes: the input gradient (gemm then col2im) and the weight gradient
//! (partial sums over fixed image chunks, added in chunk order).

use std::mem::MaybeUninit;

use super::gemm::*;
use super::im2col::*;
use super::shape::ConvShape;
use super::timing::{self, Pass};
use crate::buffer::{self, Uninit};
use crate::par;

/// Number of partial sums of the weight gradient for a batch of `n` images (a function of
/// `n` alone, so that the summation order never depends on the thread count).
pub fn weight_grad_chunks(n: usize) -> usize {
    n.clamp(1, 8)
}

/// Input gradient: `weight [co, ci, kh, kw]`, `dy [n, co, oh, ow]` -> `dx [n, ci, h, w]`.
pub fn backward_input(s: &ConvShape, weight: &[f32], dy: &[f32]) -> Vec<f32> {
    timing::timed(Pass::InputGrad, s.flops(), || {
        backward_input_untimed(s, weight, dy)
    })
}

pub(super) fn backward_input_untimed(s: &ConvShape, weight: &[f32], dy: &[f32]) -> Vec<f32> {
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
pub(super) enum ColSource<'a> {
    /// Built from the input `x [n, ci, h, w]` (for a 1x1 stride-1 convolution, `x` itself).
    Input(&'a [f32]),
    /// Kept by the forward pass, `[n, K, P]`.
    Kept(&'a [f32]),
}

pub(super) fn backward_weight_untimed(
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
