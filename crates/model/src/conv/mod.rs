//! 2-D convolution for GarmNet: this crate's own im2col + gemm kernels on the CPU (flex)
//! backend, with a hand-written backward pass, and burn's `conv2d` everywhere else.
//!
//! burn-flex runs a convolution's weight gradient as a convolution with the output
//! gradient as its kernel, which degenerates into narrow matrix-vector products; the
//! kernels here make every pass one wide matrix product per image (see [`kernels`]).
//! [`forward`] is a drop-in for `Conv2d::forward`.
//!
//! # Shapes
//!
//! - `x`: `[batch, ci, h, w]`
//! - `weight`: `[co, ci, kh, kw]`
//! - output: `[batch, co, oh, ow]`, `oh = (h + top + bottom - kh) / stride + 1`

pub mod ext;
pub mod kernels;

use std::sync::atomic::{AtomicU8, Ordering};

use burn::backend::Dispatch;
use burn::backend::DispatchDevice;
use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::prelude::*;

pub use ext::{ConvGeom, GarmConvOps};

/// Which convolution implementation [`conv2d`] uses on the CPU backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvImpl {
    /// This crate's kernels (the default).
    Garm,
    /// burn-flex's own `conv2d` (for comparison in `garm bench`).
    Burn,
}

static IMPL: AtomicU8 = AtomicU8::new(0);

/// Chooses the CPU convolution for the whole process (benchmarks compare the two).
pub fn set_impl(choice: ConvImpl) {
    IMPL.store(
        match choice {
            ConvImpl::Garm => 0,
            ConvImpl::Burn => 1,
        },
        Ordering::Relaxed,
    );
}

/// The CPU convolution in use.
pub fn current_impl() -> ConvImpl {
    match IMPL.load(Ordering::Relaxed) {
        0 => ConvImpl::Garm,
        _ => ConvImpl::Burn,
    }
}

/// Whether `device` (autodiff or not) is the flex CPU backend.
pub(crate) fn on_flex(device: &Device) -> bool {
    matches!(
        device.clone().inner().as_dispatch(),
        DispatchDevice::Flex(_)
    )
}

/// `x [n, ci, h, w]` * `weight [co, ci, kh, kw]` -> `[n, co, oh, ow]` (no bias).
pub fn conv2d(x: Tensor<4>, weight: Tensor<4>, geom: ConvGeom) -> Tensor<4> {
    if current_impl() == ConvImpl::Garm && on_flex(&x.device()) {
        let y =
            <Dispatch as GarmConvOps>::garm_conv2d(x.into_dispatch(), weight.into_dispatch(), geom);
        Tensor::from_dispatch(y)
    } else {
        burn::tensor::module::conv2d(x, weight, None, geom.options())
    }
}

/// `conv.forward(x)` through [`conv2d`] when the module is a plain convolution (groups 1,
/// dilation 1, explicit or no padding); anything else goes to burn's own forward.
pub fn forward(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let pad = match conv.padding {
        PaddingConfig2d::Valid => [0; 4],
        PaddingConfig2d::Explicit(top, left, bottom, right) => [top, bottom, left, right],
        PaddingConfig2d::Same => return conv.forward(x),
    };
    if conv.groups != 1 || conv.dilation != [1, 1] {
        return conv.forward(x);
    }
    let geom = ConvGeom {
        stride: conv.stride,
        pad,
    };
    let y = conv2d(x, conv.weight.val(), geom);
    match &conv.bias {
        Some(bias) => {
            let co = bias.dims()[0];
            y + bias.val().reshape([1, co, 1, 1])
        }
        None => y,
    }
}
