//! Classification + localization error as the original code computes it
//! (`metrics.iou_accuracy` calling `math.iou`).
//!
//! The original stores the garment box as `[x, y, w, h]` and hands it to an IoU written
//! for corners `(x1, y1, x2, y2)`. So the IoU it computes is the corner IoU of the boxes
//! `(x, y)-(w, h)`, and it is 0 whenever either box has `x >= w` or `y >= h`: a garment
//! whose box starts further right than it is wide scores 0 however well it is found.
//! The ground truth is truncated to whole pixels of the 224 frame (the importer's
//! `int(min(poly_x) / RS_FY)`, ...) before `w = x2 - x1` and `h = y2 - y1`; the
//! prediction (`reg * 224`) is not rounded.

use crate::EvalSet;

/// `math.iou(a, b)` of the original, both arguments read as corners `(x1, y1, x2, y2)`:
/// 0 when either has `x1 >= x2` or `y1 >= y2`, else intersection over union, with a
/// negative intersection width or height giving an empty intersection.
pub fn corner_iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    if a[0] >= a[2] || a[1] >= a[3] || b[0] >= b[2] || b[1] >= b[3] {
        return 0.0;
    }
    let x = a[0].max(b[0]);
    let y = a[1].max(b[1]);
    let w = a[2].min(b[2]) - x;
    let h = a[3].min(b[3]) - y;
    let inter = if w < 0.0 || h < 0.0 { 0.0 } else { w * h };
    let area_a = (a[2] - a[0]) * (a[3] - a[1]);
    let area_b = (b[2] - b[0]) * (b[3] - b[1]);
    inter / (area_a + area_b - inter)
}

/// The original's ground-truth box `[x1, y1, x2 - x1, y2 - y1]` from corners in the 224
/// frame, each corner truncated toward zero first (Python's `int`).
pub fn gt_xywh(corners: [f64; 4]) -> [f64; 4] {
    let [x1, y1, x2, y2] = corners.map(f64::trunc);
    [x1, y1, x2 - x1, y2 - y1]
}

/// The original's predicted box `[x, y, w, h]` (unrounded) from our corners.
///
/// Our decoder clamps a negative predicted width or height to 0 before making corners
/// (`garm_model::decode`), so such a box comes back with `w = 0` (or `h = 0`), which the
/// original's IoU scores 0 unless `x < 0`; the original would have kept the negative
/// width, which it also scores 0 for any `x >= w`.
pub fn pred_xywh(corners: [f64; 4]) -> [f64; 4] {
    let [x1, y1, x2, y2] = corners;
    [x1, y1, x2 - x1, y2 - y1]
}

/// IoU that the original's `iou_accuracy` needs for a localized garment (`>=`).
pub const ORIGINAL_GARMENT_IOU: f64 = 0.5;

/// Share of ground-truth images whose predicted garment has the wrong class (or is
/// missing) or whose [`corner_iou`] of [`pred_xywh`] and [`gt_xywh`] is below
/// [`ORIGINAL_GARMENT_IOU`]. Coordinates in the 224 frame; 0 for an empty ground truth.
pub fn cls_loc_error(gt: &EvalSet, pred: &EvalSet) -> f64 {
    let by_id = pred.by_id();
    let (mut images, mut wrong) = (0usize, 0usize);
    for image in &gt.images {
        let Some(truth) = &image.garment else {
            continue;
        };
        images += 1;
        let guess = by_id
            .get(image.id.as_str())
            .and_then(|p| p.garment.as_ref());
        let right = guess.is_some_and(|g| {
            g.class == truth.class
                && corner_iou(pred_xywh(g.r#box), gt_xywh(truth.r#box)) >= ORIGINAL_GARMENT_IOU
        });
        if !right {
            wrong += 1;
        }
    }
    if images == 0 {
        0.0
    } else {
        wrong as f64 / images as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> EvalSet {
        EvalSet::from_json_str(text, "test").unwrap()
    }

    #[test]
    fn a_perfect_box_that_starts_right_of_its_width_scores_zero() {
        // Ground truth corners (120, 40)-(200, 150): xywh (120, 40, 80, 110). Read as
        // corners, x1 = 120 >= x2 = 80, so the original's IoU is 0 and a perfect
        // prediction of the right class is still an error. VOC IoU is 1.
        let gt =
            set(r#"{"images":[{"id":"a","garment":{"class":"pants","box":[120,40,200,150]}}]}"#);
        let pred = set(
            r#"{"images":[{"id":"a","garment":{"class":"pants","box":[120,40,200,150],"score":1}}]}"#,
        );
        assert_eq!(cls_loc_error(&gt, &pred), 1.0);
        assert_eq!(
            crate::iou::iou([120., 40., 200., 150.], [120., 40., 200., 150.]),
            1.0
        );
    }

    #[test]
    fn a_box_near_the_origin_scores_as_corners() {
        // GT corners (10.7, 20.2)-(150.9, 180.6) truncate to (10, 20)-(150, 180):
        // xywh (10, 20, 140, 160), read as corners (10, 20)-(140, 160): area 130 * 140
        // = 18200. Prediction corners (10, 20)-(160, 190) -> xywh (10, 20, 150, 170),
        // as corners (10, 20)-(150, 170): area 140 * 150 = 21000. Intersection
        // (10, 20)-(140, 160) = 18200; union 21000; IoU 0.8667 >= 0.5: correct.
        assert_eq!(
            gt_xywh([10.7, 20.2, 150.9, 180.6]),
            [10.0, 20.0, 140.0, 160.0]
        );
        let iou = corner_iou([10., 20., 150., 170.], [10., 20., 140., 160.]);
        assert!((iou - 18200.0 / 21000.0).abs() < 1e-12, "{iou}");
        let gt = set(r#"{"images":[
            {"id":"a","garment":{"class":"pants","box":[10.7,20.2,150.9,180.6]}},
            {"id":"b","garment":{"class":"towel","box":[10,20,150,180]}}]}"#);
        // a right; b: class wrong (skirt) -> 1 error in 2.
        let pred = set(r#"{"images":[
            {"id":"a","garment":{"class":"pants","box":[10,20,160,190]}},
            {"id":"b","garment":{"class":"skirt","box":[10,20,150,180]}}]}"#);
        assert_eq!(cls_loc_error(&gt, &pred), 0.5);
    }

    #[test]
    fn corner_iou_is_zero_for_degenerate_and_disjoint_boxes() {
        assert_eq!(corner_iou([5., 5., 5., 10.], [0., 0., 10., 10.]), 0.0);
        assert_eq!(corner_iou([0., 0., 10., 10.], [0., 7., 10., 3.]), 0.0);
        // Disjoint: intersection width 10 - 20 < 0.
        assert_eq!(corner_iou([0., 0., 10., 10.], [20., 0., 30., 10.]), 0.0);
        // Half overlap: (5..10) x (0..10) = 50 over 100 + 100 - 50 = 150.
        assert!((corner_iou([0., 0., 10., 10.], [5., 0., 15., 10.]) - 1.0 / 3.0).abs() < 1e-15);
    }
}
