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

use crate::buffer::Uninit;
use crate::conv::on_flex;
use crate::par;

/// Elements per parallel chunk (a constant, so the work is cut the same way whatever the
/// threads; each element is independent anyway).
pub(crate) const SPAN: usize = 1 << 14;

/// Three outputs as long as the `N` equally long `inputs`, written in parallel chunks of
/// [`SPAN`], never zeroed first: `element` maps element `i` of each input to element `i`
/// of each output (an optimizer step's parameter and its two running averages).
///
/// Each chunk works on its own subslices, so the loop has no bounds checks and the
/// compiler vectorizes it; `element` is pure per element, so the bits are those of a
/// scalar loop (IEEE division and square root are exact in every lane).
///
/// # Panics
///
/// When the inputs differ in length.
pub(crate) fn map3<const N: usize>(
    inputs: [&[f32]; N],
    element: impl Fn([f32; N]) -> (f32, f32, f32) + Sync,
) -> [Vec<f32>; 3] {
    let len = inputs.first().map_or(0, |x| x.len());
    assert!(
        inputs.iter().all(|x| x.len() == len),
        "optimizer step: input lengths differ"
    );
    let mut out = [Uninit::new(len), Uninit::new(len), Uninit::new(len)];
    let [a, b, c] = &mut out;
    let outs = [a.as_mut_slice(), b.as_mut_slice(), c.as_mut_slice()];
    par::for_each_part(outs, [SPAN; 3], |chunk, [a, b, c]| {
        let (start, n) = (chunk * SPAN, a.len());
        let ins = inputs.map(|x| &x[start..start + n]);
        let (b, c) = (&mut b[..n], &mut c[..n]);
        for j in 0..n {
            let (x, y, z) = element(ins.map(|x| x[j]));
            a[j].write(x);
            b[j].write(y);
            c[j].write(z);
        }
    });
    // SAFETY: the chunks cover the three buffers, and every element of each was written.
    out.map(|buf| unsafe { buf.assume_init() })
}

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

#[cfg(test)]
mod tests {
    use burn::tensor::TensorData;

    use super::*;

    fn values(seed: usize, scale: f32, device: &Device) -> Tensor<2> {
        let v: Vec<f32> = (0..40 * 1000)
            .map(|i| (((i * 31 + seed * 97) % 199) as f32 - 99.0) / 99.0 * scale)
            .collect();
        Tensor::from_data(TensorData::new(v, [40, 1000]), device)
    }

    fn bits(t: Tensor<2>) -> Vec<u32> {
        let v = t.to_data().try_to_vec::<f32>().unwrap();
        v.iter().map(|x| x.to_bits()).collect()
    }

    type Step = (Tensor<2>, Tensor<2>, Tensor<2>);

    fn same(a: Step, b: Step) -> bool {
        bits(a.0) == bits(b.0) && bits(a.1) == bits(b.1) && bits(a.2) == bits(b.2)
    }

    /// The tensor-operation fallback that every non-CPU backend runs
    /// ([`ext::adam_composed`], [`ext::adadelta_composed`]), evaluated here with flex's
    /// own operations, gives the fused pass's bits: first and later Adam steps, and an
    /// Adadelta step from non-zero running averages.
    #[test]
    fn the_fallback_for_other_backends_is_the_fused_step() {
        let device = Device::flex();
        let (p, g) = (values(1, 1.0, &device), values(2, 0.01, &device));
        let (m, v) = (values(3, 0.001, &device), values(4, 1e-4, &device).abs());
        let composed = |m: Tensor<2>, v: Tensor<2>, s: AdamStep, first: bool| -> Step {
            let [p, g, m, v] = [p.clone(), g.clone(), m, v].map(Tensor::into_dispatch);
            let (p, m, v) = ext::adam_composed::<Dispatch>(p, g, m, v, s, first);
            (
                Tensor::from_dispatch(p),
                Tensor::from_dispatch(m),
                Tensor::from_dispatch(v),
            )
        };
        let first = AdamStep::new(0.9, 0.999, 1e-8, 1, 2e-3);
        let fused = adam(p.clone(), g.clone(), None, first);
        assert!(same(fused, composed(p.clone(), p.clone(), first, true)));
        let later = AdamStep::new(0.9, 0.999, 1e-8, 7, 1e-3);
        let fused = adam(p.clone(), g.clone(), Some((m.clone(), v.clone())), later);
        assert!(same(fused, composed(m.clone(), v.clone(), later, false)));

        let s = AdadeltaStep::new(0.95, 1e-6, 1.0);
        let fused = adadelta(p.clone(), g.clone(), v.clone(), m.clone().abs(), s);
        let [pd, gd, vd, ud] = [p, g, v, m.abs()].map(Tensor::into_dispatch);
        let (cp, cv, cu) = ext::adadelta_composed::<Dispatch>(pd, gd, vd, ud, s);
        let composed = (
            Tensor::from_dispatch(cp),
            Tensor::from_dispatch(cv),
            Tensor::from_dispatch(cu),
        );
        assert!(same(fused, composed));
    }
}
