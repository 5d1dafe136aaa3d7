//! The garment localizer: FC `hidden` + BatchNorm + ReLU, then FC `n_garments` (class
//! logits) and FC 4 (the box `[x1, y1, w, h]` normalised by the input size).
//!
//! With the bridge (GarmNet-B) its input is the pooled `conv5_x` feature concatenated with
//! the flattened landmark class probabilities.
//!
//! # Shapes
//!
//! - input: `[batch, c5]`, or `[batch, c5 + (n_landmarks + 1) * G * G]` with the bridge
//! - `garment_logits`: `[batch, n_garments]`
//! - `box_norm`: `[batch, 4]`

use burn::module::Param;
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::landmarks::HeadInit;
use crate::init::InitRng;

/// Garment localizer head.
#[derive(Module, Debug)]
pub struct GarmentLocalizer {
    /// Hidden fully connected layer.
    pub inter: Linear,
    /// Batch norm of the hidden layer.
    pub bn: BatchNorm,
    /// Class logits.
    pub cls: Linear,
    /// Normalised box.
    pub reg: Linear,
}

fn head_linear(
    d_in: usize,
    d_out: usize,
    init: HeadInit,
    rng: &mut InitRng,
    device: &Device,
) -> Linear {
    let mut linear = LinearConfig::new(d_in, d_out)
        .with_initializer(Initializer::Zeros)
        .init(device);
    // burn's Linear stores its weight as [d_in, d_out].
    linear.weight = rng.normal([d_in, d_out], init.std, device);
    // A new trainable parameter (see `landmarks::head_conv`).
    linear.bias = Some(Param::from_tensor(Tensor::full([d_out], init.bias, device)));
    linear
}

impl GarmentLocalizer {
    /// A localizer on `d_in` input features.
    pub fn new(
        d_in: usize,
        hidden: usize,
        n_garments: usize,
        init: HeadInit,
        rng: &mut InitRng,
        device: &Device,
    ) -> Self {
        Self {
            inter: head_linear(d_in, hidden, init, rng, device),
            bn: BatchNormConfig::new(hidden).init(device),
            cls: head_linear(hidden, n_garments, init, rng, device),
            reg: head_linear(hidden, 4, init, rng, device),
        }
    }

    /// Number of input features the hidden layer expects.
    pub fn input_features(&self) -> usize {
        self.inter.weight.dims()[0]
    }

    /// `features` -> `(garment_logits, box_norm)`.
    pub fn forward(&self, features: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let z = relu(self.bn.forward(self.inter.forward(features)));
        (self.cls.forward(z.clone()), self.reg.forward(z))
    }
}
