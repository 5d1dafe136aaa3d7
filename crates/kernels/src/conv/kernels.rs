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
//!
//! The code: [`ConvShape`] in `shape.rs`, the products in `gemm.rs`, im2col and col2im in
//! `im2col.rs`, the passes in `forward.rs` and `backward.rs`; this module is their public
//! face.

pub use super::backward::*;
pub use super::forward::*;
pub use super::shape::ConvShape;

#[cfg(test)]
mod tests;
