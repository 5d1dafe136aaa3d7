//! The spatial "one landmark per class" loss of GarmNet (S.C.), paper section 4.4.
//!
//! A second softmax runs over the `G*G` positions of each landmark channel; its
//! cross-entropy against the ground-truth position distribution `T` (uniform over the
//! positive cells of that class: one cell, or two for the fold points) counts only for the
//! classes present in the image (the paper's `max_{w x h} T` mask):
//!
//! `L = sum_{b,c} present_bc * (-sum_p T_bcp log softmax_p(z_bc)(p)) / max(1, sum present)`.

use burn::prelude::*;
use burn::tensor::activation::log_softmax;

/// `logits`: `[batch, C, G, G]`; `target`: `[batch, C, G*G]` (rows sum to 1 where present,
/// 0 elsewhere); `present`: `[batch, C]`. Returns `[1]`.
pub fn spatial_cross_entropy(
    logits: Tensor<4>,
    target: Tensor<3>,
    present: Tensor<2>,
) -> Tensor<1> {
    let [b, c, g, _] = logits.dims();
    let log_p = log_softmax(logits.reshape([b, c, g * g]), 2);
    let nll = -(log_p * target).sum_dim(2).reshape([b, c]);
    let denom = present.clone().sum().clamp_min(1.0);
    (nll * present).sum() / denom
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computation() {
        let device = Device::default();
        // One image, 2 channels, 2x2 grid (4 positions).
        // Channel 1 logits (ln 2, 0, 0, 0): softmax at p0 = 2/5. Target p0: -ln 0.4 = 0.916291.
        // Channel 0 (absent) contributes nothing whatever its logits.
        let logits = Tensor::<4>::from_floats(
            [[[[5.0, -1.0], [0.0, 2.0]], [[2f32.ln(), 0.0], [0.0, 0.0]]]],
            &device,
        );
        let target = Tensor::<3>::from_floats([[[0.0; 4], [1.0, 0.0, 0.0, 0.0]]], &device);
        let present = Tensor::<2>::from_floats([[0.0, 1.0]], &device);
        let l = spatial_cross_entropy(logits.clone(), target, present.clone()).into_scalar::<f32>();
        assert!((l - 0.916_291).abs() < 1e-5, "{l}");
        // A fold class with two ends: T = (0.5, 0, 0, 0.5), positions p0 (2/5) and p3 (1/5):
        // -(0.5 ln 0.4 + 0.5 ln 0.2) = 0.5 * (0.916291 + 1.609438) = 1.262864.
        let target = Tensor::<3>::from_floats([[[0.0; 4], [0.5, 0.0, 0.0, 0.5]]], &device);
        let l = spatial_cross_entropy(logits, target, present).into_scalar::<f32>();
        assert!((l - 1.262_864).abs() < 1e-5, "{l}");
    }
}
