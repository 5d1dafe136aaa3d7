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

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::nn::BatchNormConfig;

    use super::*;
    use crate::conv::tests::{assert_close, tensor};

    fn as4(t: Tensor<1>) -> Tensor<4> {
        let c = t.dims()[0];
        t.reshape([1, c, 1, 1])
    }

    /// The fused training batch norm against burn's own `BatchNorm::forward` on the same
    /// module: output, gradients of `sum(y · r)` with respect to x, γ and β, and the
    /// running statistics after the step (burn's path never reaches the extension).
    #[test]
    fn training_forward_gradients_and_running_stats_match_burns_batch_norm() {
        let device = Device::flex().autodiff();
        // A fresh module per path: clones of a BatchNorm share their running state.
        let make = || {
            let mut bn = BatchNormConfig::new(5).with_momentum(0.3).init(&device);
            bn.gamma = Param::from_tensor(tensor([5], 1, &device).add_scalar(1.5));
            bn.beta = Param::from_tensor(tensor([5], 2, &device));
            bn
        };
        // Inputs with a channel offset and scale, so the batch statistics are not ~(0, 1/3).
        let x = tensor([3, 5, 4, 6], 3, &device)
            .mul_scalar(2.0)
            .add_scalar(0.7);
        let r = tensor([3, 5, 4, 6], 4, &device);
        let run = |ours: bool| {
            let bn = make();
            let x = x.clone().require_grad();
            let y = if ours {
                forward(&bn, x.clone())
            } else {
                bn.forward(x.clone())
            };
            let grads = (y.clone() * r.clone()).sum().backward();
            (
                y.inner(),
                x.grad(&grads).unwrap(),
                as4(bn.gamma.grad(&grads).unwrap()),
                as4(bn.beta.grad(&grads).unwrap()),
                as4(bn.running_mean.value_sync().inner()),
                as4(bn.running_var.value_sync().inner()),
            )
        };
        let ours = run(true);
        let theirs = run(false);
        assert_close(ours.0, theirs.0, "output");
        assert_close(ours.1, theirs.1, "input gradient");
        assert_close(ours.2, theirs.2, "gamma gradient");
        assert_close(ours.3, theirs.3, "beta gradient");
        assert_close(ours.4, theirs.4, "running mean");
        assert_close(ours.5, theirs.5, "running variance");
    }
}
