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
use burn::tensor::activation::relu;

pub use ext::GarmNormOps;

use crate::conv::{ConvImpl, current_impl, on_flex};

/// Whether `bn` on `device` takes this crate's training kernels.
fn fused_training(bn: &BatchNorm, device: &Device) -> bool {
    device.is_autodiff()
        && bn.training.is_enabled()
        && current_impl() == ConvImpl::Garm
        && on_flex(device)
}

/// What follows the batch norm in the same pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum After {
    Nothing,
    Relu,
    AddRelu,
}

/// One training forward through the extension, then burn's running-statistics update.
fn train(bn: &BatchNorm, x: Tensor<4>, residual: Option<Tensor<4>>, after: After) -> Tensor<4> {
    let device = x.device();
    let (x, gamma, beta) = (
        x.into_dispatch(),
        bn.gamma.val().into_dispatch(),
        bn.beta.val().into_dispatch(),
    );
    let (y, mean, variance) = match (after, residual) {
        (After::AddRelu, Some(r)) => <Dispatch as GarmNormOps>::garm_batch_norm_add_relu_train(
            x,
            gamma,
            beta,
            r.into_dispatch(),
            bn.epsilon,
        ),
        (After::Relu, _) => {
            <Dispatch as GarmNormOps>::garm_batch_norm_relu_train(x, gamma, beta, bn.epsilon)
        }
        _ => <Dispatch as GarmNormOps>::garm_batch_norm_train(x, gamma, beta, bn.epsilon),
    };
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

/// `bn.forward(x)`, with the training path on flex through [`GarmNormOps`].
pub fn forward(bn: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    if fused_training(bn, &x.device()) {
        train(bn, x, None, After::Nothing)
    } else {
        bn.forward(x)
    }
}

/// `relu(bn.forward(x))`, fused into one pass (and one backward step) in training on flex.
pub fn forward_relu(bn: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    if fused_training(bn, &x.device()) {
        train(bn, x, None, After::Relu)
    } else {
        relu(bn.forward(x))
    }
}

/// `relu(bn.forward(x) + residual)` (the end of a residual block), fused in training on
/// flex.
pub fn forward_add_relu(bn: &BatchNorm, x: Tensor<4>, residual: Tensor<4>) -> Tensor<4> {
    if fused_training(bn, &x.device()) && x.dims() == residual.dims() {
        train(bn, x, Some(residual), After::AddRelu)
    } else {
        relu(bn.forward(x) + residual)
    }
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

    /// `relu(bn(x))` and `relu(bn(x) + r)` fused, against burn's composition of the same
    /// operations: outputs and the gradients of `sum(y · g)` with respect to x, γ, β and
    /// the residual. The inputs are centred so that about half the outputs are clamped.
    #[test]
    fn fused_relu_and_residual_match_burns_composition() {
        let device = Device::flex().autodiff();
        let make = || {
            let mut bn = BatchNormConfig::new(4).init(&device);
            bn.gamma = Param::from_tensor(tensor([4], 11, &device).add_scalar(1.2));
            bn.beta = Param::from_tensor(tensor([4], 12, &device).mul_scalar(0.3));
            bn
        };
        let x = tensor([2, 4, 5, 3], 13, &device).mul_scalar(3.0);
        let r = tensor([2, 4, 5, 3], 14, &device);
        let g = tensor([2, 4, 5, 3], 15, &device);
        for with_residual in [false, true] {
            let run = |ours: bool| {
                let bn = make();
                let (x, r) = (x.clone().require_grad(), r.clone().require_grad());
                let y = match (ours, with_residual) {
                    (true, false) => forward_relu(&bn, x.clone()),
                    (true, true) => forward_add_relu(&bn, x.clone(), r.clone()),
                    (false, false) => relu(bn.forward(x.clone())),
                    (false, true) => relu(bn.forward(x.clone()) + r.clone()),
                };
                let grads = (y.clone() * g.clone()).sum().backward();
                let gr = if with_residual {
                    r.grad(&grads).unwrap()
                } else {
                    Tensor::zeros([2, 4, 5, 3], &Device::flex())
                };
                (
                    y.inner(),
                    x.grad(&grads).unwrap(),
                    as4(bn.gamma.grad(&grads).unwrap()),
                    as4(bn.beta.grad(&grads).unwrap()),
                    gr,
                )
            };
            let (ours, theirs) = (run(true), run(false));
            let zeros = ours
                .0
                .clone()
                .equal_elem(0.0)
                .int()
                .sum()
                .into_scalar::<i64>();
            assert!(zeros > 20 && zeros < 100, "{zeros} of 120 clamped");
            let what = if with_residual { "add+relu" } else { "relu" };
            assert_close(ours.0, theirs.0, &format!("{what} output"));
            assert_close(ours.1, theirs.1, &format!("{what} input gradient"));
            assert_close(ours.2, theirs.2, &format!("{what} gamma gradient"));
            assert_close(ours.3, theirs.3, &format!("{what} beta gradient"));
            assert_close(ours.4, theirs.4, &format!("{what} residual gradient"));
        }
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
