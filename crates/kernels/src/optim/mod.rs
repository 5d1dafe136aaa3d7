//! Optimizer steps as one fused parallel pass per parameter tensor on the CPU (flex)
//! backend: Adam ([`adam`], the same bits as burn's `Adam`) and Adadelta ([`adadelta`],
//! the same bits as its tensor-operation form). Every other backend keeps the tensor
//! operations.
//!
//! A tensor-operation step runs about a dozen element-wise passes per parameter and
//! step, each reading and writing the whole tensor; the fused pass reads each element of
//! the parameter, its gradient and its two running averages once and writes the three
//! results once.

pub mod adadelta;
pub mod adam;
pub mod ext;

pub use adadelta::{AdadeltaStep, AdadeltaUpdate, adadelta_step};
pub use adam::{AdamStep, AdamUpdate, adam_step};
pub use ext::GarmOptimOps;

use burn::backend::Dispatch;
use burn::prelude::*;

use crate::conv::on_flex;

/// Elements per parallel chunk (a constant, so the work is cut the same way whatever the
/// threads; each element is independent anyway).
pub(crate) const SPAN: usize = 1 << 14;

/// One Adam step of `param` with gradient `grad` and the moments `(m, v)` of the step
/// before (`None` on the first): `(param', m', v')`. On flex one fused pass
/// ([`adam::adam_step`]); elsewhere burn's operations in burn's order.
pub fn adam<const D: usize>(
    param: Tensor<D>,
    grad: Tensor<D>,
    moments: Option<(Tensor<D>, Tensor<D>)>,
    scalars: AdamStep,
) -> (Tensor<D>, Tensor<D>, Tensor<D>) {
    let first = moments.is_none();
    // On the first step the moments are not read; the parameter stands in for them.
    let (m, v) = moments.unwrap_or_else(|| (param.clone(), param.clone()));
    let on_cpu = on_flex(&param.device());
    let [param, grad, m, v] = [param, grad, m, v].map(Tensor::into_dispatch);
    let (p, m, v) = if on_cpu {
        <Dispatch as GarmOptimOps>::garm_adam_step(param, grad, m, v, scalars, first)
    } else {
        ext::adam_composed::<Dispatch>(param, grad, m, v, scalars, first)
    };
    (
        Tensor::from_dispatch(p),
        Tensor::from_dispatch(m),
        Tensor::from_dispatch(v),
    )
}

/// One Adadelta step of `param` with gradient `grad` and the running averages `(v, u)`
/// of the step before (zeros on the first): `(param', v', u')`. On flex one fused pass
/// ([`adadelta::adadelta_step`]); elsewhere the tensor operations in the same order.
pub fn adadelta<const D: usize>(
    param: Tensor<D>,
    grad: Tensor<D>,
    square_avg: Tensor<D>,
    acc_delta: Tensor<D>,
    scalars: AdadeltaStep,
) -> (Tensor<D>, Tensor<D>, Tensor<D>) {
    let on_cpu = on_flex(&param.device());
    let [param, grad, v, u] = [param, grad, square_avg, acc_delta].map(Tensor::into_dispatch);
    let (p, v, u) = if on_cpu {
        <Dispatch as GarmOptimOps>::garm_adadelta_step(param, grad, v, u, scalars)
    } else {
        ext::adadelta_composed::<Dispatch>(param, grad, v, u, scalars)
    };
    (
        Tensor::from_dispatch(p),
        Tensor::from_dispatch(v),
        Tensor::from_dispatch(u),
    )
}
