//! 2-D convolution for GarmNet: this crate's own im2col + gemm kernels on the CPU (flex)
//! backend, with a hand-written backward pass, and burn's `conv2d` everywhere else.
//!
//! burn-flex runs a convolution's weight gradient as a convolution with the output
//! gradient as its kernel, which degenerates into narrow matrix-vector products; the
//! kernels here make every pass one wide matrix product per image (see [`kernels`]).
//! [`forward`] is a drop-in for `Conv2d::forward`; [`forward_act`] and
//! [`forward_residual_relu`] add the activation and the residual sum inside the pass at
//! inference. `garm bench --conv burn` ([`set_impl`]) switches back to burn's operations.
//!
//! # Shapes
//!
//! - `x`: `[batch, ci, h, w]`
//! - `weight`: `[co, ci, kh, kw]`
//! - output: `[batch, co, oh, ow]`, `oh = (h + top + bottom - kh) / stride + 1`

mod backward;
pub mod direct;
pub mod ext;
pub mod flush;
mod forward;
mod gemm;
mod im2col;
pub mod keep;
pub mod kernels;
mod shape;
pub mod timing;

use std::sync::atomic::{AtomicU8, Ordering};

use burn::backend::Dispatch;
use burn::backend::DispatchDevice;
use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::prelude::*;
use burn::tensor::activation::relu;

pub use ext::{Activation, ConvGeom, GarmConvOps};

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

/// The geometry of a plain convolution module (groups 1, dilation 1, explicit or no
/// padding), the only kind [`GarmConvOps`] runs.
fn plain_geom(conv: &Conv2d) -> Option<ConvGeom> {
    let pad = match conv.padding {
        PaddingConfig2d::Valid => [0; 4],
        PaddingConfig2d::Explicit(top, left, bottom, right) => [top, bottom, left, right],
        PaddingConfig2d::Same => return None,
    };
    (conv.groups == 1 && conv.dilation == [1, 1]).then_some(ConvGeom {
        stride: conv.stride,
        pad,
    })
}

/// `conv.forward(x)` through [`conv2d`] when the module is a plain convolution (groups 1,
/// dilation 1, explicit or no padding); anything else goes to burn's own forward. At
/// inference on the CPU the bias is added inside the convolution's pass.
pub fn forward(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    match fused_route(conv, &x.device()) {
        Some((geom, bias)) => bias_act(conv, x, geom, bias, Activation::Identity),
        None => unfused(conv, x),
    }
}

/// [`forward`] without the inference epilogue: the convolution, then the bias.
fn unfused(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let Some(geom) = plain_geom(conv) else {
        return conv.forward(x);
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

/// The geometry and bias of `conv` when an inference call on `device` can take the fused
/// CPU kernels (no autodiff, flex, this crate's convolution, a plain module with a bias).
fn fused_route(conv: &Conv2d, device: &Device) -> Option<(ConvGeom, Tensor<1>)> {
    if device.is_autodiff() || current_impl() != ConvImpl::Garm || !on_flex(device) {
        return None;
    }
    Some((plain_geom(conv)?, conv.bias.as_ref()?.val()))
}

/// The fused inference call `act(conv(x) + bias)`.
fn bias_act(
    conv: &Conv2d,
    x: Tensor<4>,
    geom: ConvGeom,
    bias: Tensor<1>,
    act: Activation,
) -> Tensor<4> {
    Tensor::from_dispatch(<Dispatch as GarmConvOps>::garm_conv2d_bias_act(
        x.into_dispatch(),
        conv.weight.val().into_dispatch(),
        bias.into_dispatch(),
        geom,
        act,
    ))
}

/// Inference `act(conv.forward(x))`, with the bias and the activation applied inside the
/// convolution's own pass on the CPU (see [`kernels::Epilogue`]).
pub fn forward_act(conv: &Conv2d, x: Tensor<4>, act: Activation) -> Tensor<4> {
    match (fused_route(conv, &x.device()), act) {
        (Some((geom, bias)), _) => bias_act(conv, x, geom, bias, act),
        (None, Activation::Identity) => unfused(conv, x),
        (None, Activation::Relu) => relu(unfused(conv, x)),
    }
}

/// Inference `relu(conv.forward(x) + residual)` (the end of a residual block), in one pass
/// on the CPU.
pub fn forward_residual_relu(conv: &Conv2d, x: Tensor<4>, residual: Tensor<4>) -> Tensor<4> {
    match fused_route(conv, &x.device()) {
        Some((geom, bias)) => {
            Tensor::from_dispatch(<Dispatch as GarmConvOps>::garm_conv2d_bias_residual_relu(
                x.into_dispatch(),
                conv.weight.val().into_dispatch(),
                bias.into_dispatch(),
                residual.into_dispatch(),
                geom,
            ))
        }
        None => relu(unfused(conv, x) + residual),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use burn::nn::conv::Conv2dConfig;
    use burn::tensor::TensorData;

    use super::*;

    /// Deterministic values in [-1, 1) (a 32-bit LCG), so both paths see the same data.
    pub(crate) fn pseudo_random(n: usize, seed: u32) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (s >> 8) as f32 / (1u32 << 23) as f32 - 1.0
            })
            .collect()
    }

    pub(crate) fn tensor<const D: usize>(
        shape: [usize; D],
        seed: u32,
        device: &Device,
    ) -> Tensor<D> {
        let n = shape.iter().product();
        Tensor::from_data(TensorData::new(pseudo_random(n, seed), shape), device)
    }

    pub(crate) fn assert_close(a: Tensor<4>, b: Tensor<4>, what: &str) {
        assert_eq!(a.dims(), b.dims(), "{what}");
        let (a, b) = (
            a.to_data().try_to_vec::<f32>().unwrap(),
            b.to_data().try_to_vec::<f32>().unwrap(),
        );
        let scale = b.iter().fold(0f32, |m, v| m.max(v.abs())).max(1.0);
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!((x - y).abs() <= 1e-5 * scale, "{what}[{i}]: {x} vs {y}");
        }
    }

    fn bits<const D: usize>(t: Tensor<D>) -> Vec<u32> {
        let v = t.to_data().try_to_vec::<f32>().unwrap();
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Through autodiff, a convolution whose forward keeps its im2col matrices for the
    /// weight gradient (the default limit) gives the same output and gradients, bit for
    /// bit, as one that builds them again (limit 0), and the kept path is the one taken.
    /// The flex op keeps `[n, K, P]`: K = 4·3·3 = 36 and, for 9x8 at stride 2 with
    /// padding 1, oh = (9 + 2 - 3) / 2 + 1 = 5, ow = (8 + 2 - 3) / 2 + 1 = 4, so P = 20.
    #[test]
    fn keeping_im2col_changes_no_gradient_bit() {
        let device = Device::flex().autodiff();
        let geom = ConvGeom {
            stride: [2, 2],
            pad: [1; 4],
        };
        let x = tensor([3, 4, 9, 8], 41, &device);
        let w = tensor([5, 4, 3, 3], 42, &device);
        // Other tests may run meanwhile under either limit; their results do not depend
        // on it, which is what this test checks.
        let run = |limit| {
            keep::set_limit_bytes(limit);
            let calls = keep::kept_calls();
            let (x, w) = (x.clone().require_grad(), w.clone().require_grad());
            let y = conv2d(x.clone(), w.clone(), geom);
            let kept = keep::kept_calls() > calls;
            let r = tensor(y.dims(), 43, &device);
            let grads = (y.clone() * r).sum().backward();
            let gx = bits(x.grad(&grads).unwrap());
            let gw = bits(w.grad(&grads).unwrap());
            (kept, (bits(y.inner()), gx, gw))
        };
        let (kept, with_cols) = run(keep::DEFAULT_LIMIT_BYTES);
        let (_, rebuilt) = run(0);
        keep::set_limit_bytes(keep::DEFAULT_LIMIT_BYTES);
        assert!(kept, "the training forward kept its matrices");
        assert_eq!(with_cols, rebuilt);

        let flex = Device::flex();
        let (y, cols) = <Dispatch as GarmConvOps>::garm_conv2d_keeping_cols(
            tensor([3, 4, 9, 8], 41, &flex).into_dispatch(),
            tensor([5, 4, 3, 3], 42, &flex).into_dispatch(),
            geom,
        );
        let cols: Tensor<3> = Tensor::from_dispatch(cols);
        let y: Tensor<4> = Tensor::from_dispatch(y);
        assert_eq!(cols.dims(), [3, 36, 20]);
        assert_eq!(y.dims(), [3, 5, 5, 4]);
    }

    /// This crate's convolution against burn's own `Conv2d::forward` on the same module:
    /// the output and the gradients of `sum(y · r)` (r fixed) with respect to the input,
    /// the weight and the bias. burn's path never reaches the extension, so it is an
    /// independent reference; the geometries cover stride 1 and 2, a 1x1 kernel and
    /// asymmetric padding (burn's order: top, left, bottom, right).
    #[test]
    fn forward_and_gradients_match_burns_conv2d() {
        let device = Device::flex().autodiff();
        let cases = [
            ([3, 3], [1, 1], PaddingConfig2d::Explicit(1, 1, 1, 1)),
            ([3, 3], [2, 2], PaddingConfig2d::Explicit(1, 1, 1, 1)),
            ([1, 1], [2, 2], PaddingConfig2d::Valid),
            ([3, 2], [2, 1], PaddingConfig2d::Explicit(0, 2, 1, 0)),
        ];
        for (seed, (kernel, stride, padding)) in cases.into_iter().enumerate() {
            let seed = seed as u32 * 10;
            let mut conv = Conv2dConfig::new([3, 4], kernel)
                .with_stride(stride)
                .with_padding(padding.clone())
                .init(&device);
            conv.weight = burn::module::Param::from_tensor(tensor(
                [4, 3, kernel[0], kernel[1]],
                seed + 1,
                &device,
            ));
            let x = tensor([2, 3, 7, 6], seed + 2, &device);
            let run = |ours: bool| {
                let x = x.clone().require_grad();
                let y = if ours {
                    forward(&conv, x.clone())
                } else {
                    conv.forward(x.clone())
                };
                let r = tensor(y.dims(), seed + 3, &device);
                let grads = (y.clone() * r).sum().backward();
                let gx = x.grad(&grads).unwrap();
                let gw = conv.weight.grad(&grads).unwrap();
                let gb = conv.bias.as_ref().unwrap().grad(&grads).unwrap();
                (y.inner(), gx, gw, gb)
            };
            let (y, gx, gw, gb) = run(true);
            let (y_ref, gx_ref, gw_ref, gb_ref) = run(false);
            let what = format!("{padding:?} stride {stride:?}");
            assert_close(y, y_ref, &format!("output, {what}"));
            assert_close(gx, gx_ref, &format!("input gradient, {what}"));
            assert_close(gw, gw_ref, &format!("weight gradient, {what}"));
            assert_close(
                gb.reshape([1, 1, 1, 4]),
                gb_ref.reshape([1, 1, 1, 4]),
                &what,
            );
        }
    }
}
