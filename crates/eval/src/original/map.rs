//! The landmark mAP as the original code computes it (`metrics.mean_average_precision`).
//!
//! It works on anchors, not decoded points:
//!
//! 1. per image, the anchors are ranked by their largest class probability
//!    (background included), descending, with no score threshold (ties: by cell
//!    index; the original's `np.argsort` quicksort leaves their order unspecified);
//! 2. a ranked anchor of predicted class `c` is a *hit* when some ground-truth anchor
//!    ([`super::targets::encode`]) of class `c` in the same image has an offset whose
//!    box overlaps the predicted offset's box with [`offset_iou`] `> 0.5`: offsets, not
//!    positions, are compared, so an anchor far from the landmark with the right
//!    offset is a hit;
//! 3. for every rank `r = 1..=G*G`, the top `r` anchors of every image are taken, and
//!    for class `c`: `tp` = the images with at least one hit of class `c` among them,
//!    `retrieved` = the taken anchors predicted `c`, `relevant` = the ground-truth
//!    anchors of class `c` in the whole set. When `retrieved` or `relevant` is 0 the
//!    rank gives no point; otherwise the point is (precision `tp / retrieved`, recall
//!    `tp / relevant`);
//! 4. `AP_c = (1/11) * sum over t in np.arange(0, 1.1, 0.1)` of the largest **recall**
//!    among the points whose **precision** is `>= t` (0 where there is none): precision
//!    and recall swapped. The thresholds are numpy's `i * 0.1`, so `t_3` is
//!    0.30000000000000004 and a precision of exactly 0.3 does not reach it;
//! 5. mAP = the mean of `AP_c` over **all** landmark classes (`aps[1:]`), classes without
//!    ground truth in the set included as 0.
//!
//! Ranks without a point are left out of step 4, as the code behaves under Python 2
//! (which the code was written for: `None >= t` is false there). Under Python 3 the
//! comparison raises inside a bare `except: continue`, so every class with a rank that
//! gave no point (in practice every class) would get AP 0.

use std::collections::BTreeMap;

use crate::original::anchors::{AnchorPrediction, AnchorSet};
use crate::original::targets::{AnchorTarget, GtLandmark, encode};
use crate::{EvalError, EvalSet};

/// `tensor_iou`'s epsilon, added to the denominator.
pub const EPSILON: f64 = 1e-4;
/// Overlap a hit needs (strict `>`).
pub const HIT_IOU: f64 = 0.5;

/// `metrics.tensor_iou` of two offsets: the `d`-px squares at `a` and `b`, intersection
/// over the area of the box that encloses both (not their union), plus [`EPSILON`].
pub fn offset_iou(a: [f64; 2], b: [f64; 2], d: f64) -> f64 {
    let side = |a: f64, b: f64| {
        let i = ((a + d).min(b + d) - a.max(b)).max(0.0);
        let u = ((a + d).max(b + d) - a.min(b)).max(0.0);
        (i, u)
    };
    let (ix, ux) = side(a[0], b[0]);
    let (iy, uy) = side(a[1], b[1]);
    (ix * iy) / (EPSILON + ux * uy)
}

/// The 11 thresholds of `np.arange(0, 1.1, 0.1)`: `i * 0.1` in f64.
pub fn thresholds() -> [f64; 11] {
    std::array::from_fn(|i| i as f64 * 0.1)
}

/// `AP_c` from a class's (precision, recall) points: the mean over [`thresholds`] of the
/// largest recall among points with precision `>= t`, 0 where there is none.
pub fn swapped_ap_11pt(points: &[(f64, f64)]) -> f64 {
    let mut sum = 0.0;
    for t in thresholds() {
        let best = points
            .iter()
            .filter(|(p, _)| *p >= t)
            .map(|(_, r)| *r)
            .fold(None, |m: Option<f64>, r| Some(m.map_or(r, |m| m.max(r))));
        sum += best.unwrap_or(0.0);
    }
    sum / 11.0
}

/// The original mAP and its per-class AP.
#[derive(Debug, Clone, PartialEq)]
pub struct OriginalMap {
    /// Mean of `ap` over all landmark classes.
    pub map: f64,
    /// AP of landmark class `i + 1` at index `i`.
    pub ap: Vec<f64>,
}

impl OriginalMap {
    /// The AP per class keyed by its name in `taxonomy` (the ground truth's).
    pub fn ap_by_name(&self, taxonomy: &garm_taxonomy::Taxonomy) -> BTreeMap<String, f64> {
        self.ap
            .iter()
            .enumerate()
            .map(|(i, ap)| {
                let name = taxonomy.landmark_name(i + 1).unwrap_or("?");
                (name.to_string(), *ap)
            })
            .collect()
    }
}

/// The original mAP of `n_classes` landmark classes (ids `1..=n_classes`) from each
/// image's encoded ground truth and its anchor predictions (same order, same grid);
/// `box_px` is the side of the squares [`offset_iou`] compares.
pub fn map_of_targets(
    targets: &[Vec<AnchorTarget>],
    preds: &[&[AnchorPrediction]],
    n_classes: usize,
    box_px: f64,
) -> OriginalMap {
    let n_cells = preds.first().map_or(0, |p| p.len());
    let mut relevant = vec![0usize; n_classes + 1];
    for t in targets.iter().flatten() {
        relevant[t.class] += 1;
    }
    // Per image: its anchors in rank order, each with whether it is a hit.
    let ranked: Vec<Vec<(usize, bool)>> = targets
        .iter()
        .zip(preds)
        .map(|(truth, pred)| {
            let mut order: Vec<usize> = (0..pred.len()).collect();
            order.sort_by(|&a, &b| pred[b].score.total_cmp(&pred[a].score));
            order
                .into_iter()
                .map(|cell| {
                    let p = &pred[cell];
                    let hit = truth.iter().any(|t| {
                        t.class == p.class && offset_iou(t.offset_px, p.offset_px, box_px) > HIT_IOU
                    });
                    (p.class, hit)
                })
                .collect()
        })
        .collect();
    let mut retrieved = vec![0usize; n_classes + 1];
    let mut tp = vec![0usize; n_classes + 1];
    let mut found = vec![vec![false; n_classes + 1]; ranked.len()];
    let mut points: Vec<Vec<(f64, f64)>> = vec![Vec::new(); n_classes + 1];
    for rank in 0..n_cells {
        for (image, anchors) in ranked.iter().enumerate() {
            let (class, hit) = anchors[rank];
            retrieved[class] += 1;
            if hit && !found[image][class] {
                found[image][class] = true;
                tp[class] += 1;
            }
        }
        for c in 1..=n_classes {
            if retrieved[c] == 0 || relevant[c] == 0 {
                continue;
            }
            let precision = tp[c] as f64 / retrieved[c] as f64;
            let recall = tp[c] as f64 / relevant[c] as f64;
            points[c].push((precision, recall));
        }
    }
    let ap: Vec<f64> = (1..=n_classes)
        .map(|c| swapped_ap_11pt(&points[c]))
        .collect();
    let map = if ap.is_empty() {
        0.0
    } else {
        ap.iter().sum::<f64>() / ap.len() as f64
    };
    OriginalMap { map, ap }
}

/// The original mAP of an anchor file against a ground truth (224 frame): every
/// ground-truth image needs its anchors; the classes are the ground truth's taxonomy's.
pub fn original_map(
    gt: &EvalSet,
    anchors: &AnchorSet,
    file: &str,
) -> Result<OriginalMap, EvalError> {
    anchors.validate(Some(gt), file)?;
    let by_id: std::collections::HashMap<&str, &[AnchorPrediction]> = anchors
        .images
        .iter()
        .map(|im| (im.id.as_str(), im.anchors.as_slice()))
        .collect();
    let mut targets = Vec::with_capacity(gt.images.len());
    let mut preds = Vec::with_capacity(gt.images.len());
    for image in &gt.images {
        let landmarks: Vec<GtLandmark> = image
            .landmarks
            .iter()
            .map(|l| GtLandmark {
                class: gt.taxonomy().landmark_id(&l.class).unwrap_or(0),
                x_px: l.x,
                y_px: l.y,
            })
            .collect();
        targets.push(encode(&landmarks, &anchors.grid));
        preds.push(by_id[image.id.as_str()]);
    }
    Ok(map_of_targets(
        &targets,
        &preds,
        gt.taxonomy().n_landmarks(),
        anchors.grid.box_px,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pred(class: usize, score: f64, dx: f64, dy: f64) -> AnchorPrediction {
        AnchorPrediction {
            class,
            score,
            offset_px: [dx, dy],
        }
    }

    fn target(class: usize, dx: f64, dy: f64) -> AnchorTarget {
        AnchorTarget {
            class,
            offset_px: [dx, dy],
        }
    }

    #[test]
    fn offset_iou_divides_by_the_enclosing_box() {
        // Squares of 26 at 0 and 6 (x) and equal y: intersection 20 * 26 = 520; the
        // enclosing box is 32 * 26 = 832 (the true union would be 832 too in 1-D; in
        // 2-D shift both by 6: intersection 20 * 20 = 400, enclosing 32 * 32 = 1024,
        // union 1352 - 400 = 952).
        let v = offset_iou([0.0, 0.0], [6.0, 0.0], 26.0);
        assert!((v - 520.0 / (832.0 + EPSILON)).abs() < 1e-15);
        let v = offset_iou([0.0, 0.0], [6.0, 6.0], 26.0);
        assert!((v - 400.0 / (1024.0 + EPSILON)).abs() < 1e-15);
        // 0.39 under the original, 0.42 as a true IoU: a miss either way at 0.5.
        assert!(v < HIT_IOU);
        // Identical offsets: 676 / (676 + 1e-4), a hit.
        assert!(offset_iou([3.0, -4.0], [3.0, -4.0], 26.0) > 0.9999);
    }

    #[test]
    fn the_right_offset_at_the_wrong_anchor_is_a_hit() {
        // One image, 2 cells. Ground truth: cell 0 is class 1 with offset (2, 3); cell
        // 1 is background. Prediction: cell 1 (the wrong anchor, far from the landmark)
        // says class 1 with score 0.9 and offset (2, 3); cell 0 says background 0.8.
        // Rank 1 takes cell 1: a hit (same class, same offset) -> tp 1, retrieved 1,
        // relevant 1: point (1, 1). Rank 2 adds cell 0 (background): class 1 unchanged,
        // point (1, 1). AP = 11 * 1 / 11 = 1. Under VOC the same prediction decodes to
        // a point one anchor stride (18 px) from the landmark: IoU of 26-px squares
        // (8 * 26) / (1352 - 208) = 0.18 < 0.5, a false positive, AP 0.
        let targets = vec![vec![target(1, 2.0, 3.0), target(0, -16.0, 3.0)]];
        let p = [pred(0, 0.8, 0.0, 0.0), pred(1, 0.9, 2.0, 3.0)];
        let m = map_of_targets(&targets, &[&p], 1, 26.0);
        assert_eq!(m.ap, vec![1.0]);
    }

    #[test]
    fn precision_and_recall_are_swapped_in_the_interpolation() {
        // Three points (precision, recall): (1, 0.2), (0.5, 0.4), (0.25, 0.6).
        // t = 0, 0.1, 0.2: all points qualify, largest recall 0.6 (3 thresholds);
        // t = 0.3 (0.30000000000000004), 0.4, 0.5: the first two, 0.4 (3 thresholds);
        // t = 0.6 .. 1.0: only the first, 0.2 (5 thresholds).
        // AP = (3 * 0.6 + 3 * 0.4 + 5 * 0.2) / 11 = 4.0 / 11 = 0.3636.
        // VOC 11-point on the same curve (max precision at recall >= t) would be
        // t = 0..0.2: 1 (3); 0.3, 0.4: 0.5 (2); 0.5, 0.6: 0.25 (2); 0.7..1: 0 (4):
        // (3 + 1 + 0.5) / 11 = 0.409.
        let ap = swapped_ap_11pt(&[(1.0, 0.2), (0.5, 0.4), (0.25, 0.6)]);
        assert!((ap - 4.0 / 11.0).abs() < 1e-15, "{ap}");
        // A precision of exactly 0.3 misses numpy's third threshold 0.30000000000000004:
        // thresholds 0, 0.1, 0.2 count (3 * 1.0), the rest find nothing.
        assert_eq!(thresholds()[3], 0.30000000000000004);
        assert!((swapped_ap_11pt(&[(0.3, 1.0)]) - 3.0 / 11.0).abs() < 1e-15);
        assert_eq!(swapped_ap_11pt(&[]), 0.0);
    }

    #[test]
    fn a_class_absent_from_the_set_counts_as_zero() {
        // Two classes; only class 1 has ground truth and it is found perfectly (AP 1).
        // Class 2 has no relevant anchor, so no point and AP 0. The original mAP is
        // (1 + 0) / 2 = 0.5; VOC's mAP leaves class 2 out: 1.
        let targets = vec![vec![target(1, 0.0, 0.0), target(0, 0.0, 0.0)]];
        let p = [pred(1, 0.9, 0.0, 0.0), pred(0, 0.9, 0.0, 0.0)];
        let m = map_of_targets(&targets, &[&p], 2, 26.0);
        assert_eq!(m.ap, vec![1.0, 0.0]);
        assert_eq!(m.map, 0.5);
    }

    #[test]
    fn hits_count_once_per_image_and_ranks_without_points_are_skipped() {
        // Two images, 3 cells each, one class. Image A: GT class 1 at cells 0 and 1
        // (offsets (0,0) and (5,5)). Image B: GT class 1 at cell 2 (offset (0,0)).
        // relevant = 3.
        // Predictions A: cell 0 class 1 (0.9, offset (0,0): hit), cell 1 class 1
        // (0.8, offset (5,5): hit), cell 2 background 0.1.
        // B: cell 0 background 0.95, cell 1 class 1 0.6 with offset (20, 20) (miss),
        // cell 2 class 1 0.5 offset (0, 0) (hit).
        // Rank 1: A cell 0 (hit), B cell 0 (bg): tp 1 (image A), retrieved 1:
        //   (1, 1/3).
        // Rank 2: + A cell 1 (hit, A already counted), B cell 1 (miss): tp 1,
        //   retrieved 3: (1/3, 1/3).
        // Rank 3: + A bg, B cell 2 (hit): tp 2, retrieved 4: (0.5, 2/3).
        // AP: t = 0..0.3 and 0.4, 0.5 (6 thresholds: precision 0.5 passes 0.5) ->
        // max recall 2/3; t = 0.6..1.0 (5): only (1, 1/3) -> 1/3.
        // AP = (6 * 2/3 + 5 * 1/3) / 11 = (4 + 5/3) / 11 = 17/33.
        let targets = vec![
            vec![
                target(1, 0.0, 0.0),
                target(1, 5.0, 5.0),
                target(0, 0.0, 0.0),
            ],
            vec![
                target(0, 0.0, 0.0),
                target(0, 0.0, 0.0),
                target(1, 0.0, 0.0),
            ],
        ];
        let a = [
            pred(1, 0.9, 0.0, 0.0),
            pred(1, 0.8, 5.0, 5.0),
            pred(0, 0.1, 0.0, 0.0),
        ];
        let b = [
            pred(0, 0.95, 0.0, 0.0),
            pred(1, 0.6, 20.0, 20.0),
            pred(1, 0.5, 0.0, 0.0),
        ];
        let m = map_of_targets(&targets, &[&a, &b], 1, 26.0);
        assert!((m.ap[0] - 17.0 / 33.0).abs() < 1e-15, "{:?}", m.ap);
    }
}
