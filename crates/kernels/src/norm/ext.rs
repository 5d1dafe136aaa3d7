//! Training-mode batch norm as a burn backend extension: [`kernels`] on the
//! flex CPU backend, a hand-written backward pass on burn's autodiff decorator.

use burn::backend::autodiff::NodeId;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::ops::{ActivationOps, ModuleOps};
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
        composed::<Self>(x, gamma, beta, None, false, epsilon)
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

    /// Gradients of `<grad, relu(bn(x))>` with respect to (x, gamma, beta), given the kept
    /// `output` of the forward (the ReLU mask).
    #[allow(clippy::too_many_arguments)]
    fn garm_batch_norm_relu_train_backward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        grad: FloatTensor<Self>,
        output: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let grad = Self::garm_relu_backward(grad, output);
        Self::garm_batch_norm_train_backward(x, gamma, mean, variance, epsilon, grad)
    }

    /// `relu(bn(x))` with batch statistics: (output, mean, biased variance).
    fn garm_batch_norm_relu_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        composed::<Self>(x, gamma, beta, None, true, epsilon)
    }

    /// `relu(bn(x) + residual)` with batch statistics: (output, mean, biased variance).
    fn garm_batch_norm_add_relu_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        composed::<Self>(x, gamma, beta, Some(residual), true, epsilon)
    }

    /// The gradient through a ReLU given its `output`: `grad` where `output > 0`.
    fn garm_relu_backward(grad: FloatTensor<Self>, output: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::relu_backward(output, grad)
    }
}

/// `act(bn(x) [+ residual])` from burn's own operations on any backend (the default
/// bodies, and flex's fallback for what its kernels do not take).
fn composed<B: Backend>(
    x: FloatTensor<B>,
    gamma: FloatTensor<B>,
    beta: FloatTensor<B>,
    residual: Option<FloatTensor<B>>,
    relu: bool,
    epsilon: f64,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let r = B::batch_norm_train(x, gamma, beta, epsilon);
    let y = match residual {
        Some(res) => B::float_add(r.output, res),
        None => r.output,
    };
    let y = if relu { B::relu(y) } else { y };
    (y, r.mean, r.variance)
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

/// The three training forwards on flex: `act(bn(x) [+ residual])`, falling back on burn's
/// composition for anything the kernels do not take (other dtypes, empty batches).
fn flex_forward(
    x: FlexTensor,
    gamma: FlexTensor,
    beta: FlexTensor,
    residual: Option<FlexTensor>,
    relu: bool,
    epsilon: f64,
) -> (FlexTensor, FlexTensor, FlexTensor) {
    let shape = x.shape();
    let all_f32 = [Some(&x), Some(&gamma), Some(&beta), residual.as_ref()]
        .into_iter()
        .flatten()
        .all(|t| t.dtype() == DType::F32);
    let residual_fits = residual.as_ref().is_none_or(|r| r.shape() == shape);
    let kernel_shape = norm_shape(&shape).filter(|s| all_f32 && residual_fits && s.n * s.plane > 0);
    let Some(s) = kernel_shape else {
        return composed::<Flex>(x, gamma, beta, residual, relu, epsilon);
    };
    let [x, gamma, beta] = [x, gamma, beta].map(|t| t.to_contiguous());
    let residual = residual.map(|r| r.to_contiguous());
    let then = kernels::Then {
        residual: residual.as_ref().map(|r| r.storage::<f32>()),
        relu,
    };
    let r = kernels::forward_train_then(
        &s,
        x.storage(),
        gamma.storage(),
        beta.storage(),
        epsilon,
        then,
    );
    let c = Shape::from(vec![s.c]);
    (
        flex_f32(r.output, shape),
        flex_f32(r.mean, c.clone()),
        flex_f32(r.variance, c),
    )
}

impl GarmNormOps for Flex {
    fn garm_batch_norm_train(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        epsilon: f64,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        flex_forward(x, gamma, beta, None, false, epsilon)
    }

    fn garm_batch_norm_relu_train(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        epsilon: f64,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        flex_forward(x, gamma, beta, None, true, epsilon)
    }

    fn garm_batch_norm_add_relu_train(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        residual: FlexTensor,
        epsilon: f64,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        flex_forward(x, gamma, beta, Some(residual), true, epsilon)
    }

    fn garm_relu_backward(grad: FlexTensor, output: FlexTensor) -> FlexTensor {
        let shape = grad.shape();
        if [&grad, &output].iter().any(|t| t.dtype() != DType::F32) || output.shape() != shape {
            return Self::relu_backward(output, grad);
        }
        let (grad, output) = (grad.to_contiguous(), output.to_contiguous());
        flex_f32(
            kernels::relu_backward(grad.storage(), output.storage()),
            shape,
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
        flex_backward(x, gamma, mean, variance, epsilon, grad, None)
    }

    fn garm_batch_norm_relu_train_backward(
        x: FlexTensor,
        gamma: FlexTensor,
        mean: FlexTensor,
        variance: FlexTensor,
        epsilon: f64,
        grad: FlexTensor,
        output: FlexTensor,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        flex_backward(x, gamma, mean, variance, epsilon, grad, Some(output))
    }
}

/// The batch-norm backward on flex, with the ReLU mask of `relu_output` applied where the
/// gradient is read; burn's own operations for anything the kernels do not take.
fn flex_backward(
    x: FlexTensor,
    gamma: FlexTensor,
    mean: FlexTensor,
    variance: FlexTensor,
    epsilon: f64,
    grad: FlexTensor,
    relu_output: Option<FlexTensor>,
) -> (FlexTensor, FlexTensor, FlexTensor) {
    let shape = x.shape();
    let all_f32 = [
        Some(&x),
        Some(&gamma),
        Some(&mean),
        Some(&variance),
        Some(&grad),
    ]
    .into_iter()
    .chain([relu_output.as_ref()])
    .flatten()
    .all(|t| t.dtype() == DType::F32);
    let shapes_fit =
        grad.shape() == shape && relu_output.as_ref().is_none_or(|o| o.shape() == shape);
    let Some(s) = norm_shape(&shape).filter(|s| all_f32 && shapes_fit && s.n * s.plane > 0) else {
        let grad = match relu_output {
            Some(output) => Flex::garm_relu_backward(grad, output),
            None => grad,
        };
        let r = Flex::batch_norm_train_backward(x, gamma, mean, variance, epsilon, grad);
        return (r.x_grad, r.gamma_grad, r.beta_grad);
    };
    let [x, gamma, mean, variance, grad] =
        [x, gamma, mean, variance, grad].map(|t| t.to_contiguous());
    let relu_output = relu_output.map(|o| o.to_contiguous());
    let r = kernels::backward_train(
        &s,
        x.storage(),
        gamma.storage(),
        mean.storage(),
        variance.storage(),
        epsilon,
        grad.storage(),
        relu_output.as_ref().map(|o| o.storage()),
    );
    let c = Shape::from(vec![s.c]);
    (
        flex_f32(r.x_grad, shape),
        flex_f32(r.gamma_grad, c.clone()),
        flex_f32(r.beta_grad, c),
    )
}

/// What the backward steps keep: the checkpointed input and γ, the batch statistics, ε.
type NormState<B> = (NodeId, NodeId, FloatTensor<B>, FloatTensor<B>, f64);

/// Registers the gradients of x, γ and β given the output gradient `grad`, masked by the
/// ReLU of `relu_output` when there is one (applied inside the backward pass).
fn norm_grads<B: Backend + GarmNormOps>(
    state: NormState<B>,
    [id_x, id_gamma, id_beta]: [Option<NodeId>; 3],
    grad: FloatTensor<B>,
    relu_output: Option<FloatTensor<B>>,
    grads: &mut Gradients,
    checkpointer: &mut Checkpointer,
) {
    let (x_state, gamma_state, mean, variance, epsilon) = state;
    let x = checkpointer.retrieve_node_output::<FloatTensor<B>>(x_state);
    let gamma = checkpointer.retrieve_node_output::<FloatTensor<B>>(gamma_state);
    let (dx, dgamma, dbeta) = match relu_output {
        Some(output) => {
            B::garm_batch_norm_relu_train_backward(x, gamma, mean, variance, epsilon, grad, output)
        }
        None => B::garm_batch_norm_train_backward(x, gamma, mean, variance, epsilon, grad),
    };
    for (id, grad) in [(id_x, dx), (id_gamma, dgamma), (id_beta, dbeta)] {
        if let Some(id) = id {
            grads.register::<B>(id, grad);
        }
    }
}

/// The backward step recorded by [`GarmNormOps::garm_batch_norm_train`] on autodiff.
#[derive(Debug)]
struct GarmNormBackward;

impl<B: Backend + GarmNormOps> Backward<B, 3> for GarmNormBackward {
    type State = NormState<B>;

    fn backward(
        self,
        ops: Ops<Self::State, 3>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let grad = grads.consume::<B>(&ops.node);
        let ids = ops.parents.map(|p| p.map(|n| n.id));
        norm_grads::<B>(ops.state, ids, grad, None, grads, checkpointer);
    }
}

/// The backward step of [`GarmNormOps::garm_batch_norm_relu_train`]: the batch-norm
/// gradients with the ReLU mask of the kept output applied inside the same pass.
#[derive(Debug)]
struct GarmNormReluBackward;

impl<B: Backend + GarmNormOps> Backward<B, 3> for GarmNormReluBackward {
    type State = (NormState<B>, FloatTensor<B>);

    fn backward(
        self,
        ops: Ops<Self::State, 3>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let grad = grads.consume::<B>(&ops.node);
        let (state, output) = ops.state;
        let ids = ops.parents.map(|p| p.map(|n| n.id));
        norm_grads::<B>(state, ids, grad, Some(output), grads, checkpointer);
    }
}

/// The backward step of [`GarmNormOps::garm_batch_norm_add_relu_train`]: the masked
/// gradient goes to the residual as it is and through the batch norm to x, γ, β.
#[derive(Debug)]
struct GarmNormAddReluBackward;

impl<B: Backend + GarmNormOps> Backward<B, 4> for GarmNormAddReluBackward {
    type State = (NormState<B>, FloatTensor<B>);

    fn backward(
        self,
        ops: Ops<Self::State, 4>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let grad = grads.consume::<B>(&ops.node);
        let (state, output) = ops.state;
        let grad = B::garm_relu_backward(grad, output);
        let [id_x, id_gamma, id_beta, id_residual] = ops.parents.map(|p| p.map(|n| n.id));
        if let Some(id) = id_residual {
            grads.register::<B>(id, grad.clone());
        }
        norm_grads::<B>(
            state,
            [id_x, id_gamma, id_beta],
            grad,
            None,
            grads,
            checkpointer,
        );
    }
}

/// The outputs of a training forward: (output, batch mean, biased batch variance).
type NormOut<B> = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>);

/// Records one training forward on autodiff: checkpoints x and γ, runs `compute` on the
/// inner backend, and keeps `keep(statistics, output)` for the backward step when any
/// input is tracked.
fn record_norm<B, C, BO, S, const N: usize>(
    kind: OpsKind<BO, B, S, C, N>,
    x: FloatTensor<Autodiff<B, C>>,
    gamma: FloatTensor<Autodiff<B, C>>,
    epsilon: f64,
    compute: impl FnOnce(FloatTensor<B>, FloatTensor<B>) -> NormOut<B>,
    keep: impl FnOnce(NormState<B>, &FloatTensor<B>) -> S,
) -> NormOut<Autodiff<B, C>>
where
    B: Backend + GarmNormOps,
    C: CheckpointStrategy,
    S: Clone + Send + std::fmt::Debug + 'static,
    BO: Backward<B, N, State = S>,
{
    let inner = <Autodiff<B, C> as AutodiffBackend>::from_inner;
    match kind {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let gamma_state = prep.checkpoint(&gamma);
            let (y, mean, variance) = compute(x.into_primitive(), gamma.into_primitive());
            let stats = (
                x_state,
                gamma_state,
                mean.clone(),
                variance.clone(),
                epsilon,
            );
            let state = keep(stats, &y);
            (prep.finish(state, y), inner(mean), inner(variance))
        }
        OpsKind::UnTracked(prep) => {
            let (y, mean, variance) = compute(x.into_primitive(), gamma.into_primitive());
            (prep.finish(y), inner(mean), inner(variance))
        }
    }
}

impl<B: Backend + GarmNormOps, C: CheckpointStrategy> GarmNormOps for Autodiff<B, C> {
    fn garm_batch_norm_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> NormOut<Self> {
        let kind = GarmNormBackward
            .prepare::<C>([x.node(), gamma.node(), beta.node()])
            .compute_bound()
            .stateful();
        let beta = beta.into_primitive();
        record_norm(
            kind,
            x,
            gamma,
            epsilon,
            |x, gamma| B::garm_batch_norm_train(x, gamma, beta, epsilon),
            |stats, _| stats,
        )
    }

    fn garm_batch_norm_relu_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> NormOut<Self> {
        let kind = GarmNormReluBackward
            .prepare::<C>([x.node(), gamma.node(), beta.node()])
            .compute_bound()
            .stateful();
        let beta = beta.into_primitive();
        record_norm(
            kind,
            x,
            gamma,
            epsilon,
            |x, gamma| B::garm_batch_norm_relu_train(x, gamma, beta, epsilon),
            |stats, y| (stats, y.clone()),
        )
    }

    fn garm_batch_norm_add_relu_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        epsilon: f64,
    ) -> NormOut<Self> {
        let kind = GarmNormAddReluBackward
            .prepare::<C>([x.node(), gamma.node(), beta.node(), residual.node()])
            .compute_bound()
            .stateful();
        let (beta, residual) = (beta.into_primitive(), residual.into_primitive());
        record_norm(
            kind,
            x,
            gamma,
            epsilon,
            |x, gamma| B::garm_batch_norm_add_relu_train(x, gamma, beta, residual, epsilon),
            |stats, y| (stats, y.clone()),
        )
    }
}
