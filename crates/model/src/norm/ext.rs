//! Training-mode batch norm as a burn backend extension: [`kernels`](super::kernels) on the
//! flex CPU backend, a hand-written backward pass on burn's autodiff decorator.

use burn::backend::autodiff::NodeId;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::ops::ModuleOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::{Bytes, DType, Shape};

use burn::backend::AutodiffBackend;

use super::kernels::{self, NormShape};

/// Batch norm with batch statistics, and its gradient, as backend operations. The default
/// bodies are burn's own; flex overrides them with [`kernels`].
#[backend_extension(Flex, Autodiff)]
pub trait GarmNormOps: Backend {
    /// `x [n, c, ...]`, `gamma`, `beta [c]` -> (output `[n, c, ...]`, mean `[c]`, biased
    /// variance `[c]`).
    fn garm_batch_norm_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let r = Self::batch_norm_train(x, gamma, beta, epsilon);
        (r.output, r.mean, r.variance)
    }

    /// Gradients of `<grad, output>` with respect to (x, gamma, beta).
    fn garm_batch_norm_train_backward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let r = Self::batch_norm_train_backward(x, gamma, mean, variance, epsilon, grad);
        (r.x_grad, r.gamma_grad, r.beta_grad)
    }
}

fn flex_f32(values: Vec<f32>, shape: Shape) -> FlexTensor {
    FlexTensor::new(
        Bytes::from_elems(values),
        Layout::contiguous(shape),
        DType::F32,
    )
}

fn norm_shape(x: &Shape) -> Option<NormShape> {
    if x.num_dims() < 2 {
        return None;
    }
    Some(NormShape {
        n: x[0],
        c: x[1],
        plane: (2..x.num_dims()).map(|d| x[d]).product(),
    })
}

impl GarmNormOps for Flex {
    fn garm_batch_norm_train(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        epsilon: f64,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let shape = x.shape();
        let all_f32 = [&x, &gamma, &beta].iter().all(|t| t.dtype() == DType::F32);
        let Some(s) = norm_shape(&shape).filter(|s| all_f32 && s.n * s.plane > 0) else {
            let r = Self::batch_norm_train(x, gamma, beta, epsilon);
            return (r.output, r.mean, r.variance);
        };
        let (x, gamma, beta) = (
            x.to_contiguous(),
            gamma.to_contiguous(),
            beta.to_contiguous(),
        );
        let r = kernels::forward_train(&s, x.storage(), gamma.storage(), beta.storage(), epsilon);
        let c = Shape::from(vec![s.c]);
        (
            flex_f32(r.output, shape),
            flex_f32(r.mean, c.clone()),
            flex_f32(r.variance, c),
        )
    }

    fn garm_batch_norm_train_backward(
        x: FlexTensor,
        gamma: FlexTensor,
        mean: FlexTensor,
        variance: FlexTensor,
        epsilon: f64,
        grad: FlexTensor,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let shape = x.shape();
        let all_f32 = [&x, &gamma, &mean, &variance, &grad]
            .iter()
            .all(|t| t.dtype() == DType::F32);
        let Some(s) = norm_shape(&shape).filter(|s| all_f32 && s.n * s.plane > 0) else {
            let r = Self::batch_norm_train_backward(x, gamma, mean, variance, epsilon, grad);
            return (r.x_grad, r.gamma_grad, r.beta_grad);
        };
        let [x, gamma, mean, variance, grad] =
            [x, gamma, mean, variance, grad].map(|t| t.to_contiguous());
        let r = kernels::backward_train(
            &s,
            x.storage(),
            gamma.storage(),
            mean.storage(),
            variance.storage(),
            epsilon,
            grad.storage(),
        );
        let c = Shape::from(vec![s.c]);
        (
            flex_f32(r.x_grad, shape),
            flex_f32(r.gamma_grad, c.clone()),
            flex_f32(r.beta_grad, c),
        )
    }
}

/// The backward step recorded by [`GarmNormOps::garm_batch_norm_train`] on autodiff.
#[derive(Debug)]
struct GarmNormBackward;

impl<B: Backend + GarmNormOps> Backward<B, 3> for GarmNormBackward {
    type State = (NodeId, NodeId, FloatTensor<B>, FloatTensor<B>, f64);

    fn backward(
        self,
        ops: Ops<Self::State, 3>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let [node_x, node_gamma, node_beta] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x_state, gamma_state, mean, variance, epsilon) = ops.state;
        let x = checkpointer.retrieve_node_output::<FloatTensor<B>>(x_state);
        let gamma = checkpointer.retrieve_node_output::<FloatTensor<B>>(gamma_state);
        let (dx, dgamma, dbeta) =
            B::garm_batch_norm_train_backward(x, gamma, mean, variance, epsilon, grad);
        if let Some(node) = node_x {
            grads.register::<B>(node.id, dx);
        }
        if let Some(node) = node_gamma {
            grads.register::<B>(node.id, dgamma);
        }
        if let Some(node) = node_beta {
            grads.register::<B>(node.id, dbeta);
        }
    }
}

impl<B: Backend + GarmNormOps, C: CheckpointStrategy> GarmNormOps for Autodiff<B, C> {
    fn garm_batch_norm_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        match GarmNormBackward
            .prepare::<C>([x.node(), gamma.node(), beta.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let gamma_state = prep.checkpoint(&gamma);
                let (y, mean, variance) = B::garm_batch_norm_train(
                    x.into_primitive(),
                    gamma.into_primitive(),
                    beta.into_primitive(),
                    epsilon,
                );
                let state = (
                    x_state,
                    gamma_state,
                    mean.clone(),
                    variance.clone(),
                    epsilon,
                );
                (
                    prep.finish(state, y),
                    <Self as AutodiffBackend>::from_inner(mean),
                    <Self as AutodiffBackend>::from_inner(variance),
                )
            }
            OpsKind::UnTracked(prep) => {
                let (y, mean, variance) = B::garm_batch_norm_train(
                    x.into_primitive(),
                    gamma.into_primitive(),
                    beta.into_primitive(),
                    epsilon,
                );
                (
                    prep.finish(y),
                    <Self as AutodiffBackend>::from_inner(mean),
                    <Self as AutodiffBackend>::from_inner(variance),
                )
            }
        }
    }
}
