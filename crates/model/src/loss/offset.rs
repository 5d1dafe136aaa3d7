//! Masked smooth-L1 (Faster R-CNN's robust loss, `beta = 1`) on the landmark offsets.
//!
//! `sl1(d) = 0.5 d^2` if `|d| < 1`, else `|d| - 0.5`, summed over `(dx, dy)` and averaged
//! over the positive anchors: `L = sum m * (sl1(dx) + sl1(dy)) / max(1, sum m)`.
//! Offsets are in landmark-box units, so `|d| = 1` is one box side (26 px at 224).

use burn::prelude::*;

/// `pred`, `target`: `[batch, 2, G, G]`; `mask`: `[batch, 1, G, G]`. Returns `[1]`.
pub fn masked_smooth_l1(pred: Tensor<4>, target: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    let d = (pred - target).abs();
    let quadratic = d.clone().clamp_max(1.0);
    // 0.5 q^2 + (d - q): equals 0.5 d^2 below 1 and d - 0.5 above.
    let per = quadratic.clone().powf_scalar(2.0).mul_scalar(0.5) + (d - quadratic);
    let denom = mask.clone().sum().clamp_min(1.0);
    (per.sum_dim(1) * mask).sum() / denom
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computation() {
        let device = Device::default();
        // Two cells. Cell 0: d = (0.5, -2): 0.5*0.25 + (2 - 0.5) = 1.625.
        // Cell 1: d = (3, 0) but masked out. Mean over one positive: 1.625.
        let pred = Tensor::<4>::from_floats([[[[0.5, 3.0]], [[-2.0, 0.0]]]], &device);
        let target = Tensor::<4>::zeros([1, 2, 1, 2], &device);
        let mask = Tensor::<4>::from_floats([[[[1.0, 0.0]]]], &device);
        let l = masked_smooth_l1(pred.clone(), target.clone(), mask).into_scalar::<f32>();
        assert!((l - 1.625).abs() < 1e-6, "{l}");
        // Cell 1 too: (1.625 + 2.5) / 2 = 2.0625.
        let mask = Tensor::<4>::ones([1, 1, 1, 2], &device);
        let l = masked_smooth_l1(pred, target, mask).into_scalar::<f32>();
        assert!((l - 2.0625).abs() < 1e-6, "{l}");
    }

    #[test]
    fn empty_mask_gives_zero() {
        let device = Device::default();
        let pred = Tensor::<4>::ones([1, 2, 2, 2], &device);
        let l = masked_smooth_l1(
            pred,
            Tensor::zeros([1, 2, 2, 2], &device),
            Tensor::zeros([1, 1, 2, 2], &device),
        );
        assert_eq!(l.into_scalar::<f32>(), 0.0);
    }
}
