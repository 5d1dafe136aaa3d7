//! The convolution as a burn backend extension: [`kernels`] on the flex
//! CPU backend, and a hand-written backward pass on burn's autodiff decorator.
//!
//! Any other backend (a GPU) keeps burn's own `conv2d`; [`super::conv2d`] only routes
//! flex devices here.

use burn::backend::autodiff::NodeId;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::ops::{ConvOptions, ModuleOps};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::{Bytes, DType, Shape};

use super::keep;
use super::kernels::{self, ConvShape};

/// Stride and zero padding of a convolution (groups 1, dilation 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ConvGeom {
    /// `[vertical, horizontal]`.
    pub stride: [usize; 2],
    /// `[top, bottom, left, right]`.
    pub pad: [usize; 4],
}

impl ConvGeom {
    /// The same geometry as burn's options.
    pub fn options(&self) -> ConvOptions<2> {
        let [t, b, l, r] = self.pad;
        ConvOptions::new_with_padding(self.stride, [(t, b), (l, r)], [1, 1], 1)
    }

    /// The kernel geometry of `x [n, ci, h, w]` convolved with `weight [co, ci, kh, kw]`.
    pub fn shape(&self, x: &Shape, weight: &Shape) -> ConvShape {
        ConvShape {
            n: x[0],
            ci: x[1],
            h: x[2],
            w: x[3],
            co: weight[0],
            kh: weight[2],
            kw: weight[3],
            stride: self.stride,
            pad: self.pad,
        }
    }
}

/// The convolution and its two gradients as backend operations. The default bodies are
/// burn's own (any backend); flex overrides them with [`kernels`], autodiff overrides the
/// forward to record the backward pass.
#[backend_extension(Flex, Autodiff)]
pub trait GarmConvOps: Backend {
    /// `x [n, ci, h, w]` * `weight [co, ci, kh, kw]` -> `[n, co, oh, ow]`.
    fn garm_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        geom: ConvGeom,
    ) -> FloatTensor<Self> {
        Self::conv2d(x, weight, None, geom.options())
    }

    /// The gradient with respect to `x` (only its shape is read) of `<grad, conv(x, weight)>`.
    fn garm_conv2d_x_backward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        geom: ConvGeom,
    ) -> FloatTensor<Self> {
        Self::conv2d_x_backward(x, weight, grad, geom.options())
    }

    /// Training forward: [`Self::garm_conv2d`], plus the im2col matrices `cols [n, K, P]`
    /// for [`Self::garm_conv2d_weight_backward_from_cols`] where this backend keeps them
    /// (flex, under [`super::keep`]'s limit), else an empty `[0]` tensor.
    fn garm_conv2d_keeping_cols(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        geom: ConvGeom,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        let y = Self::garm_conv2d(x, weight, geom);
        let none = no_cols::<Self>(&y);
        (y, none)
    }

    /// [`Self::garm_conv2d_weight_backward`] reading the im2col matrices that
    /// [`Self::garm_conv2d_keeping_cols`] kept instead of `x` (only its shape is read); an
    /// empty `cols` falls back to `x`.
    fn garm_conv2d_weight_backward_from_cols(
        x: FloatTensor<Self>,
        cols: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        geom: ConvGeom,
    ) -> FloatTensor<Self> {
        let _ = cols;
        Self::garm_conv2d_weight_backward(x, weight, grad, geom)
    }

    /// The gradient with respect to `weight` of `<grad, conv(x, weight)>`.
    fn garm_conv2d_weight_backward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        geom: ConvGeom,
    ) -> FloatTensor<Self> {
        Self::conv2d_weight_backward(x, weight, grad, geom.options())
    }

    /// Inference: `act(conv(x, weight) + bias)`, bias `[co]`.
    fn garm_conv2d_bias_act(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        geom: ConvGeom,
        act: Activation,
    ) -> FloatTensor<Self> {
        composed::<Self>(x, weight, bias, None, geom, act)
    }

    /// Inference: `relu(conv(x, weight) + bias + residual)`, residual shaped as the output.
    fn garm_conv2d_bias_residual_relu(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        geom: ConvGeom,
    ) -> FloatTensor<Self> {
        composed::<Self>(x, weight, bias, Some(residual), geom, Activation::Relu)
    }
}

/// The empty `[0]` tensor that stands for "no im2col matrices kept", on `like`'s device
/// and in its float type.
fn no_cols<B: Backend>(like: &FloatTensor<B>) -> FloatTensor<B> {
    B::float_zeros(Shape::new([0]), &like.device(), like.dtype().into())
}

/// The activation an inference convolution applies to its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Activation {
    /// None.
    Identity,
    /// `max(0, y)`.
    Relu,
}

/// `act(conv(x, weight) + bias [+ residual])` from burn's own operations on any backend
/// (the default bodies, and flex's fallback for what its kernels do not take).
fn composed<B: Backend>(
    x: FloatTensor<B>,
    weight: FloatTensor<B>,
    bias: FloatTensor<B>,
    residual: Option<FloatTensor<B>>,
    geom: ConvGeom,
    act: Activation,
) -> FloatTensor<B> {
    let y = B::conv2d(x, weight, Some(bias), geom.options());
    let y = match residual {
        Some(r) => B::float_add(y, r),
        None => y,
    };
    match act {
        Activation::Identity => y,
        Activation::Relu => B::relu(y),
    }
}

/// The kernels' geometry when they take this call: every tensor f32, a valid shape, and
/// a weight whose input channels match `x` (groups 1).
fn kernel_shape(
    geom: ConvGeom,
    x: &FlexTensor,
    weight: &FlexTensor,
    others: &[&FlexTensor],
) -> Option<ConvShape> {
    let s = geom.shape(&x.shape(), &weight.shape());
    let f32s = [x, weight]
        .iter()
        .chain(others)
        .all(|t| t.dtype() == DType::F32);
    (f32s && s.is_valid() && weight.shape()[1] == s.ci).then_some(s)
}

fn flex_f32<const D: usize>(values: Vec<f32>, dims: [usize; D]) -> FlexTensor {
    FlexTensor::new(
        Bytes::from_elems(values),
        Layout::contiguous(Shape::from(dims.to_vec())),
        DType::F32,
    )
}

impl GarmConvOps for Flex {
    fn garm_conv2d(x: FlexTensor, weight: FlexTensor, geom: ConvGeom) -> FlexTensor {
        let Some(s) = kernel_shape(geom, &x, &weight, &[]) else {
            return Self::conv2d(x, weight, None, geom.options());
        };
        let (x, weight) = (x.to_contiguous(), weight.to_contiguous());
        let y = kernels::forward(&s, x.storage::<f32>(), weight.storage::<f32>());
        flex_f32(y, [s.n, s.co, s.oh(), s.ow()])
    }

    fn garm_conv2d_x_backward(
        x: FlexTensor,
        weight: FlexTensor,
        grad: FlexTensor,
        geom: ConvGeom,
    ) -> FlexTensor {
        let Some(s) = kernel_shape(geom, &x, &weight, &[&grad]) else {
            return Self::conv2d_x_backward(x, weight, grad, geom.options());
        };
        let (weight, grad) = (weight.to_contiguous(), grad.to_contiguous());
        let dx = kernels::backward_input(&s, weight.storage::<f32>(), grad.storage::<f32>());
        flex_f32(dx, [s.n, s.ci, s.h, s.w])
    }

    fn garm_conv2d_weight_backward(
        x: FlexTensor,
        weight: FlexTensor,
        grad: FlexTensor,
        geom: ConvGeom,
    ) -> FlexTensor {
        let Some(s) = kernel_shape(geom, &x, &weight, &[&grad]) else {
            return Self::conv2d_weight_backward(x, weight, grad, geom.options());
        };
        let (x, grad) = (x.to_contiguous(), grad.to_contiguous());
        let dw = kernels::backward_weight(&s, x.storage::<f32>(), grad.storage::<f32>());
        flex_f32(dw, [s.co, s.ci, s.kh, s.kw])
    }

    fn garm_conv2d_keeping_cols(
        x: FlexTensor,
        weight: FlexTensor,
        geom: ConvGeom,
    ) -> (FlexTensor, FlexTensor) {
        let Some(s) = kernel_shape(geom, &x, &weight, &[]).filter(keep::keeps) else {
            let y = Self::garm_conv2d(x, weight, geom);
            return (y, flex_f32(Vec::new(), [0]));
        };
        let (x, weight) = (x.to_contiguous(), weight.to_contiguous());
        let (y, cols) = kernels::forward_keeping_cols(&s, x.storage::<f32>(), weight.storage());
        keep::count_kept_call();
        let cols = flex_f32(cols, [s.n, s.k(), s.p()]);
        (flex_f32(y, [s.n, s.co, s.oh(), s.ow()]), cols)
    }

    fn garm_conv2d_weight_backward_from_cols(
        x: FlexTensor,
        cols: FlexTensor,
        weight: FlexTensor,
        grad: FlexTensor,
        geom: ConvGeom,
    ) -> FlexTensor {
        let shape = kernel_shape(geom, &x, &weight, &[&cols, &grad])
            .filter(|s| !s.is_pointwise() && cols.shape().to_vec() == [s.n, s.k(), s.p()]);
        let Some(s) = shape else {
            return Self::garm_conv2d_weight_backward(x, weight, grad, geom);
        };
        let (cols, grad) = (cols.to_contiguous(), grad.to_contiguous());
        let dw = kernels::backward_weight_from_cols(&s, cols.storage(), grad.storage());
        flex_f32(dw, [s.co, s.ci, s.kh, s.kw])
    }

    fn garm_conv2d_bias_act(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        geom: ConvGeom,
        act: Activation,
    ) -> FlexTensor {
        let Some(s) = kernel_shape(geom, &x, &weight, &[&bias]) else {
            return composed::<Self>(x, weight, bias, None, geom, act);
        };
        let [x, weight, bias] = [x, weight, bias].map(|t| t.to_contiguous());
        let epilogue = kernels::Epilogue {
            bias: bias.storage::<f32>(),
            residual: None,
            relu: act == Activation::Relu,
        };
        let y = kernels::forward_with(&s, x.storage(), weight.storage(), &epilogue);
        flex_f32(y, [s.n, s.co, s.oh(), s.ow()])
    }

    fn garm_conv2d_bias_residual_relu(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        residual: FlexTensor,
        geom: ConvGeom,
    ) -> FlexTensor {
        let shape = kernel_shape(geom, &x, &weight, &[&bias, &residual])
            .filter(|s| residual.shape().to_vec() == [s.n, s.co, s.oh(), s.ow()].to_vec());
        let Some(s) = shape else {
            return composed::<Self>(x, weight, bias, Some(residual), geom, Activation::Relu);
        };
        let out_dims = [s.n, s.co, s.oh(), s.ow()];
        let [x, weight, bias, residual] = [x, weight, bias, residual].map(|t| t.to_contiguous());
        let epilogue = kernels::Epilogue {
            bias: bias.storage::<f32>(),
            residual: Some(residual.storage::<f32>()),
            relu: true,
        };
        let y = kernels::forward_with(&s, x.storage(), weight.storage(), &epilogue);
        flex_f32(y, out_dims)
    }
}

/// The backward step recorded by [`GarmConvOps::garm_conv2d`] on autodiff.
#[derive(Debug)]
struct GarmConvBackward;

impl<B: Backend + GarmConvOps> Backward<B, 2> for GarmConvBackward {
    /// The checkpointed input and weight, the geometry, and the im2col matrices the
    /// forward kept (an empty tensor when it kept none).
    type State = (NodeId, NodeId, ConvGeom, FloatTensor<B>);

    fn backward(
        self,
        ops: Ops<Self::State, 2>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let [node_x, node_weight] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x_state, weight_state, geom, cols) = ops.state;
        let x = checkpointer.retrieve_node_output::<FloatTensor<B>>(x_state);
        let weight = checkpointer.retrieve_node_output::<FloatTensor<B>>(weight_state);
        if let Some(node) = node_x {
            let dx = B::garm_conv2d_x_backward(x.clone(), weight.clone(), grad.clone(), geom);
            grads.register::<B>(node.id, dx);
        }
        if let Some(node) = node_weight {
            let dw = if cols.shape().num_elements() > 0 {
                B::garm_conv2d_weight_backward_from_cols(x, cols, weight, grad, geom)
            } else {
                B::garm_conv2d_weight_backward(x, weight, grad, geom)
            };
            grads.register::<B>(node.id, dw);
        }
    }
}

impl<B: Backend + GarmConvOps, C: CheckpointStrategy> GarmConvOps for Autodiff<B, C> {
    fn garm_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        geom: ConvGeom,
    ) -> FloatTensor<Self> {
        match GarmConvBackward
            .prepare::<C>([x.node(), weight.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let weight_state = prep.checkpoint(&weight);
                // The matrices are kept only when the weight gradient will be computed.
                let (y, cols) = if !weight.is_tracked() {
                    let y = B::garm_conv2d(x.into_primitive(), weight.into_primitive(), geom);
                    let none = no_cols::<B>(&y);
                    (y, none)
                } else {
                    B::garm_conv2d_keeping_cols(x.into_primitive(), weight.into_primitive(), geom)
                };
                prep.finish((x_state, weight_state, geom, cols), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::garm_conv2d(
                x.into_primitive(),
                weight.into_primitive(),
                geom,
            )),
        }
    }
}
