//! Adam's step as one fused parallel pass per parameter tensor on the CPU (flex)
//! backend, the same bits as burn's `Adam` (see [`kernels`]); every other backend keeps
//! burn's operations.

pub mod ext;
pub mod kernels;

pub use ext::GarmAdamOps;
pub use kernels::{AdamStep, AdamUpdate, adam_step};

use burn::backend::Dispatch;
use burn::prelude::*;

use crate::conv::on_flex;

/// One Adam step of `param` with gradient `grad` and the moments `(m, v)` of the step
/// before (`None` on the first): `(param', m', v')`. On flex one fused pass
/// ([`kernels::adam_step`]); elsewhere burn's operations in burn's order.
pub fn step<const D: usize>(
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
        <Dispatch as GarmAdamOps>::garm_adam_step(param, grad, m, v, scalars, first)
    } else {
        ext::composed::<Dispatch>(param, grad, m, v, scalars, first)
    };
    (
        Tensor::from_dispatch(p),
        Tensor::from_dispatch(m),
        Tensor::from_dispatch(v),
    )
}
