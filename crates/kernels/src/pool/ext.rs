//! Max pooling as a burn backend extension: [`kernels`] on the flex CPU backend, burn's
//! own operations everywhere else, and on burn's autodiff decorator a backward pass that
//! scatters by the kept indices ([`kernels::max_pool2d_backward`] on flex, burn's own
//! `max_pool2d_with_indices_backward` elsewhere).

use burn::backend::autodiff::NodeId;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::ops::ModuleOps;
use burn::backend::tensor::{FloatTensor, IntTensor};
use burn::backend::{Autodiff, Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::{Bytes, DType, IntDType, Shape};

use super::kernels::{self, PoolShape};

/// Window, stride and symmetric padding of a max pool (dilation 1, floor rounding).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PoolGeom {
    /// Window `[height, width]`.
    pub kernel: [usize; 2],
    /// `[vertical, horizontal]`.
    pub stride: [usize; 2],
    /// Padding on each side, `[vertical, horizontal]`.
    pub pad: [usize; 2],
}

impl PoolGeom {
    fn shape(&self, x: &Shape) -> PoolShape {
        PoolShape {
            n: x[0],
            c: x[1],
            h: x[2],
            w: x[3],
            kernel: self.kernel,
            stride: self.stride,
            pad: self.pad,
        }
    }
}

/// Max pooling as backend operations. The default bodies are burn's own; flex overrides
/// them with [`kernels`], autodiff records the backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait GarmPoolOps: Backend {
    /// `x [n, c, h, w]` -> `[n, c, oh, ow]`.
    fn garm_max_pool2d(x: FloatTensor<Self>, geom: PoolGeom) -> FloatTensor<Self> {
        Self::max_pool2d(x, geom.kernel, geom.stride, geom.pad, [1, 1], false)
    }

    /// `x [n, c, h, w]` -> (output `[n, c, oh, ow]`, `i64` index of each maximum in its
    /// input plane, `[n, c, oh, ow]`).
    fn garm_max_pool2d_with_indices(
        x: FloatTensor<Self>,
        geom: PoolGeom,
    ) -> (FloatTensor<Self>, IntTensor<Self>) {
        burn_with_indices::<Self>(x, geom)
    }

    /// The input gradient `[n, c, h, w]` of a max pool over `x`, from the output gradient
    /// and the indices of [`GarmPoolOps::garm_max_pool2d_with_indices`].
    fn garm_max_pool2d_backward(
        x: FloatTensor<Self>,
        geom: PoolGeom,
        grad: FloatTensor<Self>,
        indices: IntTensor<Self>,
    ) -> FloatTensor<Self> {
        burn_backward::<Self>(x, geom, grad, indices)
    }
}

/// burn's own max pool with `i64` indices (the default body, and flex's fallback).
fn burn_with_indices<B: Backend>(
    x: FloatTensor<B>,
    geom: PoolGeom,
) -> (FloatTensor<B>, IntTensor<B>) {
    let r = B::max_pool2d_with_indices(
        x,
        geom.kernel,
        geom.stride,
        geom.pad,
        [1, 1],
        false,
        IntDType::I64,
    );
    (r.output, r.indices)
}

/// burn's own max-pool backward scatter (the default body, and flex's fallback).
fn burn_backward<B: Backend>(
    x: FloatTensor<B>,
    geom: PoolGeom,
    grad: FloatTensor<B>,
    indices: IntTensor<B>,
) -> FloatTensor<B> {
    B::max_pool2d_with_indices_backward(
        x,
        geom.kernel,
        geom.stride,
        geom.pad,
        [1, 1],
        false,
        grad,
        indices,
    )
    .x_grad
}

/// The kernel's shape when flex's kernels take `x` (f32, four dimensions, a window that
/// the padding does not swallow); `None` sends the call to burn.
fn kernel_shape(x: &FlexTensor, geom: &PoolGeom) -> Option<PoolShape> {
    let shape = x.shape();
    let fits = x.dtype() == DType::F32
        && shape.num_dims() == 4
        && (0..2).all(|a| geom.pad[a] < geom.kernel[a] && geom.stride[a] > 0);
    fits.then(|| geom.shape(&shape))
}

fn out_shape(s: &PoolShape) -> Shape {
    let [oh, ow] = s.out_hw();
    Shape::from(vec![s.n, s.c, oh, ow])
}

impl GarmPoolOps for Flex {
    fn garm_max_pool2d(x: FlexTensor, geom: PoolGeom) -> FlexTensor {
        let Some(s) = kernel_shape(&x, &geom) else {
            return Self::max_pool2d(x, geom.kernel, geom.stride, geom.pad, [1, 1], false);
        };
        let x = x.to_contiguous();
        let out = kernels::max_pool2d(&s, x.storage());
        FlexTensor::new(
            Bytes::from_elems(out),
            Layout::contiguous(out_shape(&s)),
            DType::F32,
        )
    }

    fn garm_max_pool2d_with_indices(x: FlexTensor, geom: PoolGeom) -> (FlexTensor, FlexTensor) {
        let Some(s) = kernel_shape(&x, &geom) else {
            return burn_with_indices::<Self>(x, geom);
        };
        let x = x.to_contiguous();
        let (out, idx) = kernels::max_pool2d_with_indices(&s, x.storage());
        let shape = out_shape(&s);
        (
            FlexTensor::new(
                Bytes::from_elems(out),
                Layout::contiguous(shape.clone()),
                DType::F32,
            ),
            FlexTensor::new(
                Bytes::from_elems(idx),
                Layout::contiguous(shape),
                DType::I64,
            ),
        )
    }

    fn garm_max_pool2d_backward(
        x: FlexTensor,
        geom: PoolGeom,
        grad: FlexTensor,
        indices: FlexTensor,
    ) -> FlexTensor {
        let fits = kernel_shape(&x, &geom)
            .filter(|_| grad.dtype() == DType::F32 && indices.dtype() == DType::I64);
        let Some(s) = fits else {
            return burn_backward::<Self>(x, geom, grad, indices);
        };
        let (grad, indices) = (grad.to_contiguous(), indices.to_contiguous());
        let dx = kernels::max_pool2d_backward(&s, grad.storage(), indices.storage());
        FlexTensor::new(
            Bytes::from_elems(dx),
            Layout::contiguous(x.shape()),
            DType::F32,
        )
    }
}

/// The backward step recorded by [`GarmPoolOps::garm_max_pool2d`] on autodiff: the kept
/// input (for its shape), the indices and the geometry.
#[derive(Debug)]
struct GarmMaxPoolBackward;

impl<B: Backend + GarmPoolOps> Backward<B, 1> for GarmMaxPoolBackward {
    type State = (NodeId, IntTensor<B>, PoolGeom);

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let [parent] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x_state, indices, geom) = ops.state;
        let x = checkpointer.retrieve_node_output::<FloatTensor<B>>(x_state);
        if let Some(node) = parent {
            let dx = B::garm_max_pool2d_backward(x, geom, grad, indices);
            grads.register::<B>(node.id, dx);
        }
    }
}

impl<B: Backend + GarmPoolOps, C: CheckpointStrategy> GarmPoolOps for Autodiff<B, C> {
    fn garm_max_pool2d(x: FloatTensor<Self>, geom: PoolGeom) -> FloatTensor<Self> {
        match GarmMaxPoolBackward
            .prepare::<C>([x.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let (y, indices) = B::garm_max_pool2d_with_indices(x.into_primitive(), geom);
                prep.finish((x_state, indices, geom), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::garm_max_pool2d(x.into_primitive(), geom)),
        }
    }
}
