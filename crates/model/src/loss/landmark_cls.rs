//! Masked channel-wise cross-entropy of the landmark classification head.
//!
//! `L = sum_{b,i,j} m_bij * (-log softmax_c(z_b..ij)[t_bij]) / max(1, sum m)`
//! with `z` the logits `[batch, C, G, G]`, `t` the one-hot target of the same shape and
//! `m` the mask `[batch, G, G]` (positives plus sampled background).

use burn::prelude::*;
use burn::tensor::activation::log_softmax;

/// `logits`, `onehot`: `[batch, C, G, G]`; `mask`: `[batch, 1, G, G]`. Returns `[1]`.
pub fn masked_cross_entropy(logits: Tensor<4>, onehot: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    let nll = -(log_softmax(logits, 1) * onehot).sum_dim(1); // [b, 1, g, g]
    let denom = mask.clone().sum().clamp_min(1.0);
    (nll * mask).sum() / denom
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computation() {
        let device = Device::default();
        // One image, 2 classes, 1x2 grid. Cell 0: logits (0, ln 3) target 1 -> p = 3/4,
        // loss -ln(3/4) = 0.287682. Cell 1: logits (0, 0) target 0 -> ln 2 = 0.693147,
        // but masked out. Mean over the one masked cell: 0.287682.
        let logits = Tensor::<4>::from_floats([[[[0.0, 0.0]], [[3f32.ln(), 0.0]]]], &device);
        let onehot = Tensor::<4>::from_floats([[[[0.0, 1.0]], [[1.0, 0.0]]]], &device);
        let mask = Tensor::<4>::from_floats([[[[1.0, 0.0]]]], &device);
        let l = masked_cross_entropy(logits.clone(), onehot.clone(), mask).into_scalar::<f32>();
        assert!((l - 0.287_682).abs() < 1e-5, "{l}");
        // Both cells: (0.287682 + 0.693147) / 2 = 0.490415.
        let mask = Tensor::<4>::from_floats([[[[1.0, 1.0]]]], &device);
        let l = masked_cross_entropy(logits, onehot, mask).into_scalar::<f32>();
        assert!((l - 0.490_415).abs() < 1e-5, "{l}");
    }
}
