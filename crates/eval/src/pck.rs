//! Percentage of correct keypoints (PCK) relative to the ground-truth garment box size.

use crate::EvalSet;

/// PCK at `threshold`: the share of ground-truth landmarks for which the highest-scoring
/// predicted landmark of the same class in the same image (the first in file order on
/// equal scores) lies within Euclidean distance `threshold * max(w, h)`, inclusive, where
/// `w` and `h` are the width and height of that image's ground-truth garment box. A
/// landmark with no prediction of its class counts as missed. `None` when the ground
/// truth has no landmarks (in images with a garment; others are skipped).
pub fn pck(gt: &EvalSet, pred: &EvalSet, threshold: f64) -> Option<f64> {
    let pred_by_id = pred.by_id();
    let (mut total, mut hits) = (0usize, 0usize);
    for image in &gt.images {
        let Some(garment) = &image.garment else {
            continue;
        };
        let [x1, y1, x2, y2] = garment.r#box;
        let radius_px = threshold * (x2 - x1).max(y2 - y1);
        let predicted = pred_by_id
            .get(image.id.as_str())
            .map_or(&[][..], |p| &p.landmarks[..]);
        for truth in &image.landmarks {
            total += 1;
            let mut best: Option<(f64, f64, f64)> = None;
            for p in predicted.iter().filter(|p| p.class == truth.class) {
                let score = p.score.unwrap_or(0.0);
                if best.is_none_or(|(s, _, _)| score > s) {
                    best = Some((score, p.x, p.y));
                }
            }
            if let Some((_, x, y)) = best
                && (x - truth.x).hypot(y - truth.y) <= radius_px
            {
                hits += 1;
            }
        }
    }
    (total > 0).then(|| hits as f64 / total as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> EvalSet {
        EvalSet::from_json_str(text, "test").unwrap()
    }

    #[test]
    fn pck_by_hand() {
        // GT box 200 x 100 -> max side 200: radius 10 px at 0.05, 20 px at 0.1.
        // crotch (50,50): best prediction (56,58) score .9, distance sqrt(36+64) = 10
        //   -> hit at both (a closer, lower-scoring one at (50,50) is not used).
        // top-left (0,0): prediction (15,0), distance 15 -> hit at 0.1 only.
        // top-right (200,0): no prediction -> miss.
        // fold_1 (100,50): prediction (130,50), distance 30 -> miss.
        // PCK@0.05 = 1/4, PCK@0.1 = 2/4.
        let gt = set(
            r#"{"images":[{"id":"a","garment":{"class":"pants","box":[0,0,200,100]},
            "landmarks":[{"class":"crotch","x":50,"y":50},{"class":"top-left","x":0,"y":0},
                         {"class":"top-right","x":200,"y":0},{"class":"fold_1","x":100,"y":50}]}]}"#,
        );
        let pred = set(r#"{"images":[{"id":"a","landmarks":[
            {"class":"crotch","x":50,"y":50,"score":0.5},{"class":"crotch","x":56,"y":58,"score":0.9},
            {"class":"top-left","x":15,"y":0,"score":0.3},{"class":"fold_1","x":130,"y":50,"score":0.9}]}]}"#);
        assert_eq!(pck(&gt, &pred, 0.05), Some(0.25));
        assert_eq!(pck(&gt, &pred, 0.1), Some(0.5));
    }

    #[test]
    fn missing_prediction_image_misses_everything_and_no_gt_is_none() {
        let gt = set(
            r#"{"images":[{"id":"a","garment":{"class":"towel","box":[0,0,10,10]},
            "landmarks":[{"class":"top-left","x":0,"y":0}]}]}"#,
        );
        assert_eq!(pck(&gt, &EvalSet::default(), 0.1), Some(0.0));
        assert_eq!(pck(&gt, &gt, 0.1), Some(1.0));
        let bare = set(r#"{"images":[{"id":"a","garment":{"class":"towel","box":[0,0,10,10]}}]}"#);
        assert_eq!(pck(&bare, &gt, 0.1), None);
    }
}
