//! Max pooling for GarmNet's stem: this crate's kernels on the CPU (flex) backend, in
//! training and at inference; burn's `MaxPool2d::forward` everywhere else (see [`forward`]).
//!
//! # Shapes
//!
//! `x`: `[batch, channels, h, w]`; output `[batch, channels, oh, ow]`,
//! `oh = (h + 2 pad - kernel) / stride + 1`.

pub mod ext;
pub mod kernels;

use burn::backend::Dispatch;
use burn::nn::PaddingConfig2d;
use burn::nn::pool::MaxPool2d;
use burn::prelude::*;

pub use ext::{GarmPoolOps, PoolGeom};

use crate::conv::{ConvImpl, current_impl, on_flex};

/// The geometry of `pool` when this crate's kernel can run it: dilation 1, floor
/// rounding, no padding or the same explicit padding on opposite sides.
fn geom(pool: &MaxPool2d) -> Option<PoolGeom> {
    let pad = match pool.padding {
        PaddingConfig2d::Valid => [0, 0],
        PaddingConfig2d::Explicit(top, left, bottom, right) if top == bottom && left == right => {
            [top, left]
        }
        _ => return None,
    };
    (pool.dilation == [1, 1] && !pool.ceil_mode).then_some(PoolGeom {
        kernel: pool.kernel_size,
        stride: pool.stride,
        pad,
    })
}

/// `pool.forward(x)`: on flex through [`GarmPoolOps`] (this crate's kernels, and on
/// autodiff its backward scatter) when the module is one [`kernels`] runs, else burn's
/// own forward. The maxima, the indices and so the gradients are burn's, bit for bit.
pub fn forward(pool: &MaxPool2d, x: Tensor<4>) -> Tensor<4> {
    match geom(pool) {
        Some(g) if current_impl() == ConvImpl::Garm && on_flex(&x.device()) => {
            Tensor::from_dispatch(<Dispatch as GarmPoolOps>::garm_max_pool2d(
                x.into_dispatch(),
                g,
            ))
        }
        _ => pool.forward(x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::tensor::Distribution;

    fn stem_pool() -> MaxPool2d {
        MaxPool2dConfig::new([3, 3])
            .with_strides([2, 2])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init()
    }

    fn bits(t: Tensor<4>) -> Vec<u32> {
        t.into_data()
            .try_to_vec::<f32>()
            .unwrap()
            .iter()
            .map(|v| v.to_bits())
            .collect()
    }

    /// Output and input gradient against burn's own module through autodiff, bit for
    /// bit: the same maxima, the same indices, so the same scatter. The input repeats
    /// values (rounded to a coarse grid) so that windows hold ties.
    #[test]
    fn output_and_gradient_match_burns_max_pool_bit_for_bit() {
        let device = Device::default().autodiff();
        let pool = stem_pool();
        let x = Tensor::<4>::random([2, 3, 9, 10], Distribution::Uniform(-2.0, 2.0), &device)
            .mul_scalar(2.0)
            .round();
        let weight = Tensor::<4>::random([2, 3, 5, 5], Distribution::Default, &device);
        let run = |ours: bool| {
            let x = x.clone().detach().require_grad();
            let y = if ours {
                forward(&pool, x.clone())
            } else {
                pool.forward(x.clone())
            };
            let loss = (y.clone() * weight.clone()).sum();
            let grads = loss.backward();
            (y.detach(), x.grad(&grads).unwrap())
        };
        let (y_ours, g_ours) = run(true);
        let (y_burn, g_burn) = run(false);
        assert_eq!(y_ours.dims(), [2, 3, 5, 5]);
        assert_eq!(bits(y_ours), bits(y_burn));
        let g_burn = Tensor::<4>::from_data(g_burn.into_data(), &Device::default());
        let g_ours = Tensor::<4>::from_data(g_ours.into_data(), &Device::default());
        // Each output passes its weight to exactly one input: the gradient sums to Σ w.
        let (total, want) = (
            g_ours.clone().sum().into_scalar::<f32>(),
            weight.clone().sum().into_scalar::<f32>(),
        );
        assert!((total - want).abs() < 1e-3, "{total} vs {want}");
        assert_eq!(bits(g_ours), bits(g_burn));
    }

    #[test]
    fn inference_matches_burns_max_pool() {
        let device = Device::default();
        let pool = stem_pool();
        let x = Tensor::<4>::random([1, 4, 16, 16], Distribution::Default, &device);
        assert_eq!(bits(forward(&pool, x.clone())), bits(pool.forward(x)));
    }

    #[test]
    fn asymmetric_padding_and_ceil_mode_stay_with_burn() {
        let asym = MaxPool2dConfig::new([3, 3])
            .with_padding(PaddingConfig2d::Explicit(1, 0, 1, 1))
            .init();
        assert_eq!(geom(&asym), None);
        let ceil = MaxPool2dConfig::new([3, 3]).with_ceil_mode(true).init();
        assert_eq!(geom(&ceil), None);
        assert_eq!(
            geom(&stem_pool()),
            Some(PoolGeom {
                kernel: [3, 3],
                stride: [2, 2],
                pad: [1, 1]
            })
        );
    }
}
