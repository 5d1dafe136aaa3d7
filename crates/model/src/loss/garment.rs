//! Garment localizer losses: cross-entropy on the class, mean squared error on the box
//! `[x1, y1, w, h]` normalised by the input size.

use burn::prelude::*;
use burn::tensor::activation::log_softmax;

/// `logits`, `onehot`: `[batch, K]`. Mean over the batch, `[1]`.
pub fn cross_entropy(logits: Tensor<2>, onehot: Tensor<2>) -> Tensor<1> {
    -(log_softmax(logits, 1) * onehot)
        .sum_dim(1)
        .mean()
        .reshape([1])
}

/// `pred`, `target`: `[batch, 4]`. Mean over batch and coordinates, `[1]`.
pub fn box_mse(pred: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    (pred - target).powf_scalar(2.0).mean().reshape([1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_entropy_matches_a_hand_computation() {
        let device = Device::default();
        // Row 0: logits (0, 0, 0), target 2: ln 3 = 1.098612.
        // Row 1: logits (ln 4, 0, 0), target 0: p = 4/6, -ln(2/3) = 0.405465.
        // Mean: 0.752039.
        let logits = Tensor::<2>::from_floats([[0.0, 0.0, 0.0], [4f32.ln(), 0.0, 0.0]], &device);
        let onehot = Tensor::<2>::from_floats([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], &device);
        let l = cross_entropy(logits, onehot).into_scalar::<f32>();
        assert!((l - 0.752_039).abs() < 1e-5, "{l}");
    }

    #[test]
    fn box_mse_matches_a_hand_computation() {
        let device = Device::default();
        // Differences 0.1, -0.2, 0, 0.3 and 0, 0, 0, 0: (0.01 + 0.04 + 0.09) / 8 = 0.0175.
        let pred = Tensor::<2>::from_floats([[0.6, 0.3, 0.5, 0.9], [0.1, 0.1, 0.1, 0.1]], &device);
        let target =
            Tensor::<2>::from_floats([[0.5, 0.5, 0.5, 0.6], [0.1, 0.1, 0.1, 0.1]], &device);
        let l = box_mse(pred, target).into_scalar::<f32>();
        assert!((l - 0.0175).abs() < 1e-6, "{l}");
    }
}
