//! The fused Adam step as a burn backend extension: [`super::kernels`] on flex, burn's
//! own tensor operations (in burn's order) on any other backend.

use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::{Bytes, DType, Shape};

use super::kernels::{self, AdamStep};

/// One Adam step of a parameter tensor, as a backend operation.
#[backend_extension(Flex, Autodiff)]
pub trait GarmAdamOps: Backend {
    /// `(param', m', v')` from the parameter, its gradient and the moments `(m, v)` of
    /// the step before (`first`: there are none; `moment_1` and `moment_2` are then not
    /// read). All shaped alike.
    fn garm_adam_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        step: AdamStep,
        first: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        composed::<Self>(param, grad, moment_1, moment_2, step, first)
    }
}

/// The step from burn's operations, in burn's `Adam` order.
pub(crate) fn composed<B: Backend>(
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

fn flex_f32(values: Vec<f32>, shape: Shape) -> FlexTensor {
    FlexTensor::new(
        Bytes::from_elems(values),
        Layout::contiguous(shape),
        DType::F32,
    )
}

impl GarmAdamOps for Flex {
    fn garm_adam_step(
        param: FlexTensor,
        grad: FlexTensor,
        moment_1: FlexTensor,
        moment_2: FlexTensor,
        step: AdamStep,
        first: bool,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let shape = param.shape();
        let mut tensors = vec![&param, &grad];
        if !first {
            tensors.extend([&moment_1, &moment_2]);
        }
        let fits = tensors
            .iter()
            .all(|t| t.dtype() == DType::F32 && t.shape() == shape);
        if !fits {
            return composed::<Self>(param, grad, moment_1, moment_2, step, first);
        }
        let (param, grad) = (param.to_contiguous(), grad.to_contiguous());
        let update = if first {
            kernels::adam_step(&step, param.storage(), grad.storage(), None)
        } else {
            let (m, v) = (moment_1.to_contiguous(), moment_2.to_contiguous());
            kernels::adam_step(
                &step,
                param.storage(),
                grad.storage(),
                Some((m.storage(), v.storage())),
            )
        };
        (
            flex_f32(update.param, shape.clone()),
            flex_f32(update.moment_1, shape.clone()),
            flex_f32(update.moment_2, shape),
        )
    }
}

impl<B: Backend + GarmAdamOps, C: CheckpointStrategy> GarmAdamOps for Autodiff<B, C> {}
