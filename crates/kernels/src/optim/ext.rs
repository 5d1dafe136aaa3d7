//! The fused optimizer steps as a burn backend extension: [`super::adam`] and
//! [`super::adadelta`] on flex, the tensor operations (in the same order) on any other
//! backend.

use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::{Bytes, DType, Shape};

use super::adadelta::{self, AdadeltaStep};
use super::adam::{self, AdamStep};

/// Optimizer steps of one parameter tensor, as backend operations.
#[backend_extension(Flex, Autodiff)]
pub trait GarmOptimOps: Backend {
    /// Adam: `(param', m', v')` from the parameter, its gradient and the moments `(m, v)`
    /// of the step before (`first`: there are none; `moment_1` and `moment_2` are then
    /// not read). All shaped alike.
    fn garm_adam_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        step: AdamStep,
        first: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        adam_composed::<Self>(param, grad, moment_1, moment_2, step, first)
    }

    /// Adadelta: `(param', v', u')` from the parameter, its gradient and the running
    /// averages `(v, u)` of the step before. All shaped alike.
    fn garm_adadelta_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        square_avg: FloatTensor<Self>,
        acc_delta: FloatTensor<Self>,
        step: AdadeltaStep,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        adadelta_composed::<Self>(param, grad, square_avg, acc_delta, step)
    }
}

/// Adam from burn's operations, in burn's `Adam` order.
pub(crate) fn adam_composed<B: Backend>(
    param: FloatTensor<B>,
    grad: FloatTensor<B>,
    moment_1: FloatTensor<B>,
    moment_2: FloatTensor<B>,
    step: AdamStep,
    first: bool,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let (f1, f2) = (1.0 - step.beta_1, 1.0 - step.beta_2);
    let g_sq = B::float_mul(grad.clone(), grad.clone());
    let m_new = B::float_mul_scalar(grad, f1.into());
    let v_new = B::float_mul_scalar(g_sq, f2.into());
    let (m, v) = if first {
        (m_new, v_new)
    } else {
        (
            B::float_add(B::float_mul_scalar(moment_1, step.beta_1.into()), m_new),
            B::float_add(B::float_mul_scalar(moment_2, step.beta_2.into()), v_new),
        )
    };
    let update = B::float_div(
        B::float_mul_scalar(m.clone(), step.combined_factor.into()),
        B::float_add_scalar(B::float_sqrt(v.clone()), step.epsilon_scaled.into()),
    );
    let delta = B::float_mul_scalar(update, step.learning_rate.into());
    (B::float_sub(param, delta), m, v)
}

/// Adadelta from tensor operations, in the order of [`super::adadelta::adadelta_step`].
pub(crate) fn adadelta_composed<B: Backend>(
    param: FloatTensor<B>,
    grad: FloatTensor<B>,
    square_avg: FloatTensor<B>,
    acc_delta: FloatTensor<B>,
    step: AdadeltaStep,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let decayed = |t: FloatTensor<B>, x: FloatTensor<B>| {
        let x_sq = B::float_mul(x.clone(), x);
        B::float_add(
            B::float_mul_scalar(t, step.rho.into()),
            B::float_mul_scalar(x_sq, step.one_minus_rho.into()),
        )
    };
    let v = decayed(square_avg, grad.clone());
    let delta = B::float_mul(
        B::float_div(
            B::float_sqrt(B::float_add_scalar(acc_delta.clone(), step.epsilon.into())),
            B::float_sqrt(B::float_add_scalar(v.clone(), step.epsilon.into())),
        ),
        grad,
    );
    let u = decayed(acc_delta, delta.clone());
    let p = B::float_sub(param, B::float_mul_scalar(delta, step.learning_rate.into()));
    (p, v, u)
}

fn flex_f32(values: Vec<f32>, shape: Shape) -> FlexTensor {
    FlexTensor::new(
        Bytes::from_elems(values),
        Layout::contiguous(shape),
        DType::F32,
    )
}

/// Whether every tensor is f32 and shaped as the first.
fn all_f32_alike(tensors: &[&FlexTensor]) -> bool {
    let shape = tensors[0].shape();
    tensors
        .iter()
        .all(|t| t.dtype() == DType::F32 && t.shape() == shape)
}

impl GarmOptimOps for Flex {
    fn garm_adam_step(
        param: FlexTensor,
        grad: FlexTensor,
        moment_1: FlexTensor,
        moment_2: FlexTensor,
        step: AdamStep,
        first: bool,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let fits = if first {
            all_f32_alike(&[&param, &grad])
        } else {
            all_f32_alike(&[&param, &grad, &moment_1, &moment_2])
        };
        if !fits {
            return adam_composed::<Self>(param, grad, moment_1, moment_2, step, first);
        }
        let shape = param.shape();
        let (param, grad) = (param.to_contiguous(), grad.to_contiguous());
        let update = if first {
            adam::adam_step(&step, param.storage(), grad.storage(), None)
        } else {
            let (m, v) = (moment_1.to_contiguous(), moment_2.to_contiguous());
            let moments = Some((m.storage(), v.storage()));
            adam::adam_step(&step, param.storage(), grad.storage(), moments)
        };
        (
            flex_f32(update.param, shape.clone()),
            flex_f32(update.moment_1, shape.clone()),
            flex_f32(update.moment_2, shape),
        )
    }

    fn garm_adadelta_step(
        param: FlexTensor,
        grad: FlexTensor,
        square_avg: FlexTensor,
        acc_delta: FlexTensor,
        step: AdadeltaStep,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        if !all_f32_alike(&[&param, &grad, &square_avg, &acc_delta]) {
            return adadelta_composed::<Self>(param, grad, square_avg, acc_delta, step);
        }
        let shape = param.shape();
        let [p, g, v, u] = [param, grad, square_avg, acc_delta].map(|t| t.to_contiguous());
        let update =
            adadelta::adadelta_step(&step, p.storage(), g.storage(), v.storage(), u.storage());
        (
            flex_f32(update.param, shape.clone()),
            flex_f32(update.square_avg, shape.clone()),
            flex_f32(update.acc_delta, shape),
        )
    }
}

impl<B: Backend + GarmOptimOps, C: CheckpointStrategy> GarmOptimOps for Autodiff<B, C> {}
