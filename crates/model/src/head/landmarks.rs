//! The RPN-like landmark detector: 3x3 conv (valid padding), ReLU, then a 1x1
//! classification head (`n_landmarks + 1` logits, background first) and a 1x1 regression
//! head (the `(dx, dy)` offset in landmark-box units, no activation).
//!
//! # Shapes
//!
//! - input `conv4_x`: `[batch, c4, S/16, S/16]`
//! - `class_logits`: `[batch, n_landmarks + 1, G, G]`, `G = S/16 - 2`
//! - `offsets_box`: `[batch, 2, G, G]`

use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Initializer, PaddingConfig2d};
use burn::prelude::*;

use crate::init::InitRng;
use garm_kernels::conv::{self, Activation};

/// Initialiser pair of the paper's heads: normal kernels, constant biases.
#[derive(Debug, Clone, Copy)]
pub struct HeadInit {
    /// Standard deviation of the kernel initialiser.
    pub std: f64,
    /// Value of every bias.
    pub bias: f64,
}

/// Landmark detector head.
#[derive(Module, Debug)]
pub struct LandmarkDetector {
    /// 3x3 intermediate convolution, valid padding.
    pub inter: Conv2d,
    /// 1x1 classification head.
    pub cls: Conv2d,
    /// 1x1 offset regression head.
    pub reg: Conv2d,
}

fn head_conv(
    c_in: usize,
    c_out: usize,
    k: usize,
    init: HeadInit,
    rng: &mut InitRng,
    device: &Device,
) -> Conv2d {
    let mut conv = Conv2dConfig::new([c_in, c_out], [k, k])
        .with_padding(PaddingConfig2d::Valid)
        .with_initializer(Initializer::Zeros)
        .init(device);
    conv.weight = rng.normal([c_out, c_in, k, k], init.std, device);
    // A new trainable parameter (mapping the old one's value would leave it without
    // `require_grad`, silently frozen).
    conv.bias = Some(Param::from_tensor(Tensor::full([c_out], init.bias, device)));
    conv
}

impl LandmarkDetector {
    /// A detector on `c4` input channels with `filters` intermediate filters.
    pub fn new(
        c4: usize,
        filters: usize,
        n_landmarks: usize,
        init: HeadInit,
        rng: &mut InitRng,
        device: &Device,
    ) -> Self {
        Self {
            inter: head_conv(c4, filters, 3, init, rng, device),
            cls: head_conv(filters, n_landmarks + 1, 1, init, rng, device),
            reg: head_conv(filters, 2, 1, init, rng, device),
        }
    }

    /// `conv4_x` -> `(class_logits, offsets_box)`.
    pub fn forward(&self, conv4: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        // At inference on the CPU the bias and the ReLU run inside the convolution's pass.
        let h = conv::forward_act(&self.inter, conv4, Activation::Relu);
        (
            conv::forward(&self.cls, h.clone()),
            conv::forward(&self.reg, h),
        )
    }
}
