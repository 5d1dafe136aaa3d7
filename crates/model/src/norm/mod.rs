//! Batch norm for GarmNet: in training on the CPU (flex) backend, this crate's fused,
//! multi-threaded kernels with a hand-written backward pass; everything else (inference,
//! GPU backends) is burn's `BatchNorm::forward`. [`forward`] is a drop-in for it and updates
//! the running statistics exactly as burn does.
//!
//! # Shapes
//!
//! `x`: `[batch, channels, h, w]`; γ, β, running mean and variance: `[channels]`.

pub mod ext;
pub mod kernels;

use burn::backend::Dispatch;
use burn::nn::BatchNorm;
use burn::prelude::*;

pub use ext::GarmNormOps;

use crate::conv::{ConvImpl, current_impl, on_flex};

/// `bn.forward(x)`, with the training path on flex through [`GarmNormOps`].
pub fn forward(bn: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    let device = x.device();
    let training = device.is_autodiff() && bn.training.is_enabled();
    if !training || current_impl() != ConvImpl::Garm || !on_flex(&device) {
        return bn.forward(x);
    }
    let (y, mean, variance) = <Dispatch as GarmNormOps>::garm_batch_norm_train(
        x.into_dispatch(),
        bn.gamma.val().into_dispatch(),
        bn.beta.val().into_dispatch(),
        bn.epsilon,
    );
    let (mean, variance) = (
        Tensor::<1>::from_dispatch(mean),
        Tensor::<1>::from_dispatch(variance),
    );
    // burn's update: running = (1 - momentum)·running + momentum·batch statistic.
    let momentum = bn.momentum;
    let running_mean = bn.running_mean.value_sync().to_device(&device);
    let running_var = bn.running_var.value_sync().to_device(&device);
    bn.running_mean.update(
        (running_mean.mul_scalar(1.0 - momentum) + mean.detach().mul_scalar(momentum)).detach(),
    );
    bn.running_var.update(
        (running_var.mul_scalar(1.0 - momentum) + variance.detach().mul_scalar(momentum)).detach(),
    );
    Tensor::from_dispatch(y)
}
