//! Box area and intersection-over-union for continuous `[x1, y1, x2, y2]` boxes, and the
//! square box that stands for a landmark point.

/// Area `(x2 - x1) * (y2 - y1)` of a box `[x1, y1, x2, y2]` (continuous coordinates,
/// no "+1 pixel"); 0 for a box with `x2 <= x1` or `y2 <= y1`.
pub fn box_area(b: [f64; 4]) -> f64 {
    (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
}

/// Intersection over union of two boxes `[x1, y1, x2, y2]`: `|A ∩ B| / (|A| + |B| - |A ∩ B|)`,
/// with areas from [`box_area`]. Touching or disjoint boxes give 0; two empty boxes give 0.
pub fn iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    let inter = box_area([
        a[0].max(b[0]),
        a[1].max(b[1]),
        a[2].min(b[2]),
        a[3].min(b[3]),
    ]);
    let union = box_area(a) + box_area(b) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// The `side_px` x `side_px` square centred on the point `(x_px, y_px)`, as `[x1, y1, x2, y2]`.
pub fn landmark_box(x_px: f64, y_px: f64, side_px: f64) -> [f64; 4] {
    let h = side_px / 2.0;
    [x_px - h, y_px - h, x_px + h, y_px + h]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn touching_boxes_have_zero_iou() {
        // Share the edge x = 10: intersection width 10 - 10 = 0.
        assert_eq!(iou([0.0, 0.0, 10.0, 10.0], [10.0, 0.0, 20.0, 10.0]), 0.0);
        // Share only the corner (10, 10).
        assert_eq!(iou([0.0, 0.0, 10.0, 10.0], [10.0, 10.0, 20.0, 20.0]), 0.0);
    }

    #[test]
    fn disjoint_boxes_have_zero_iou() {
        assert_eq!(iou([0.0, 0.0, 10.0, 10.0], [30.0, 40.0, 50.0, 60.0]), 0.0);
    }

    #[test]
    fn nested_box_iou_is_the_area_ratio() {
        // Inner 4x5 = 20 inside outer 10x10 = 100: 20 / (100 + 20 - 20) = 0.2.
        assert_eq!(iou([0.0, 0.0, 10.0, 10.0], [2.0, 3.0, 6.0, 8.0]), 0.2);
        assert_eq!(iou([2.0, 3.0, 6.0, 8.0], [0.0, 0.0, 10.0, 10.0]), 0.2);
        assert_eq!(iou([1.5, 2.5, 7.0, 9.0], [1.5, 2.5, 7.0, 9.0]), 1.0);
    }

    #[test]
    fn partial_overlap_by_hand() {
        // [0,0,10,10] and [5,5,15,15]: intersection 5x5 = 25, union 100 + 100 - 25 = 175.
        assert_eq!(
            iou([0.0, 0.0, 10.0, 10.0], [5.0, 5.0, 15.0, 15.0]),
            25.0 / 175.0
        );
        // No +1 convention: [0,0,1,1] has area 1, not 4.
        assert_eq!(box_area([0.0, 0.0, 1.0, 1.0]), 1.0);
    }

    #[test]
    fn empty_boxes_give_zero_not_nan() {
        assert_eq!(iou([1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]), 0.0);
    }

    #[test]
    fn landmark_squares_shifted_half_a_side() {
        // 26-px squares whose centres differ by 13 px in x: overlap 13 x 26 = 338,
        // union 2 * 676 - 338 = 1014, IoU = 1/3.
        let a = landmark_box(100.0, 50.0, 26.0);
        assert_eq!(a, [87.0, 37.0, 113.0, 63.0]);
        let b = landmark_box(113.0, 50.0, 26.0);
        assert!((iou(a, b) - 1.0 / 3.0).abs() < 1e-15);
    }
}
