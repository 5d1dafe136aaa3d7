//! Pascal VOC devkit matching of ranked detections to ground truth, and landmark AP per
//! landmark class.

use std::collections::BTreeMap;

use crate::EvalSet;
use crate::ap::{ap_11pt, ap_all, precision_recall};
use crate::iou::{iou, landmark_box};

/// IoU a landmark box needs with a ground-truth landmark box to be a true positive.
pub const LANDMARK_IOU_THRESHOLD: f64 = 0.5;

/// One detection of one class: the image it is in (an index into the ground-truth
/// images), its score and its box `[x1, y1, x2, y2]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Index of the image in the list of ground-truth boxes.
    pub image: usize,
    /// Confidence; higher ranks first.
    pub score: f64,
    /// Box `[x1, y1, x2, y2]`.
    pub r#box: [f64; 4],
}

/// Matches detections of one class to the ground-truth boxes of that class with the
/// Pascal VOC devkit rule and returns, in ranked order, whether each is a true positive.
///
/// Detections are ranked by descending score with a stable sort (equal scores keep
/// their order in `detections`). For each in turn, take the ground-truth box in the same
/// image (`gt_boxes[image]`) with the highest IoU, matched or not (the first on ties):
/// if that IoU is `>= iou_threshold` and that box is not yet matched, the detection is a
/// true positive and the box becomes matched; otherwise it is a false positive. So a
/// duplicate detection of an already-found object is a false positive, even when another
/// unmatched box also overlaps it enough. A detection in an image with no ground-truth
/// boxes (or `image` out of range) is a false positive.
pub fn voc_match(
    detections: &[Detection],
    gt_boxes: &[Vec<[f64; 4]>],
    iou_threshold: f64,
) -> Vec<bool> {
    let mut ranked: Vec<&Detection> = detections.iter().collect();
    ranked.sort_by(|a, b| {
        b.score
            .partial_cmp(&a.score)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut matched: Vec<Vec<bool>> = gt_boxes.iter().map(|b| vec![false; b.len()]).collect();
    ranked
        .into_iter()
        .map(|det| {
            let Some(boxes) = gt_boxes.get(det.image) else {
                return false;
            };
            let mut best: Option<(usize, f64)> = None;
            for (j, &gt) in boxes.iter().enumerate() {
                let o = iou(det.r#box, gt);
                if best.is_none_or(|(_, b)| o > b) {
                    best = Some((j, o));
                }
            }
            match best {
                Some((j, o)) if o >= iou_threshold && !matched[det.image][j] => {
                    matched[det.image][j] = true;
                    true
                }
                _ => false,
            }
        })
        .collect()
}

/// Landmark detection result of one landmark class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassAp {
    /// Ground-truth landmarks of the class over all images.
    pub n_gt: usize,
    /// Predicted landmarks of the class over all images.
    pub n_pred: usize,
    /// Predictions that matched a ground-truth landmark.
    pub true_positives: usize,
    /// VOC2007 11-point AP ([`ap_11pt`]).
    pub ap_11pt: f64,
    /// VOC2010 all-point AP ([`ap_all`]).
    pub ap_all: f64,
}

/// AP per landmark class: every landmark (ground truth or predicted) becomes the
/// `landmark_box_px` x `landmark_box_px` square centred on it ([`landmark_box`]);
/// the predictions of each class over all images (in file order: image, then landmark)
/// are matched with [`voc_match`] at [`LANDMARK_IOU_THRESHOLD`]; precision and recall
/// come from [`precision_recall`]. Only classes with ground truth appear in the result
/// (keyed by canonical name); a class with ground truth and no predictions has AP 0.
///
/// Expects validated sets; a landmark of an unknown class or a predicted image missing
/// from `gt` is ignored, a predicted landmark without a score ranks as score 0.
pub fn landmark_ap<'a>(
    gt: &'a EvalSet,
    pred: &EvalSet,
    landmark_box_px: f64,
) -> BTreeMap<&'a str, ClassAp> {
    let taxonomy = gt.taxonomy();
    let n_landmarks = taxonomy.n_landmarks();
    let class_index = |name: &str| taxonomy.landmark_id(name).map(|id| id - 1);
    let mut gt_boxes = vec![vec![Vec::new(); gt.images.len()]; n_landmarks];
    let mut image_index = std::collections::HashMap::new();
    for (i, image) in gt.images.iter().enumerate() {
        image_index.insert(image.id.as_str(), i);
        for lm in &image.landmarks {
            if let Some(c) = class_index(&lm.class) {
                gt_boxes[c][i].push(landmark_box(lm.x, lm.y, landmark_box_px));
            }
        }
    }
    let mut detections = vec![Vec::new(); n_landmarks];
    for image in &pred.images {
        let Some(&i) = image_index.get(image.id.as_str()) else {
            continue;
        };
        for lm in &image.landmarks {
            if let Some(c) = class_index(&lm.class) {
                detections[c].push(Detection {
                    image: i,
                    score: lm.score.unwrap_or(0.0),
                    r#box: landmark_box(lm.x, lm.y, landmark_box_px),
                });
            }
        }
    }
    let mut out = BTreeMap::new();
    for (c, name) in taxonomy.landmark_names().into_iter().enumerate() {
        let n_gt: usize = gt_boxes[c].iter().map(Vec::len).sum();
        if n_gt == 0 {
            continue;
        }
        let tp = voc_match(&detections[c], &gt_boxes[c], LANDMARK_IOU_THRESHOLD);
        let (precision, recall) = precision_recall(&tp, n_gt);
        out.insert(
            name,
            ClassAp {
                n_gt,
                n_pred: tp.len(),
                true_positives: tp.iter().filter(|&&t| t).count(),
                ap_11pt: ap_11pt(&precision, &recall),
                ap_all: ap_all(&precision, &recall),
            },
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> EvalSet {
        EvalSet::from_json_str(text, "test").unwrap()
    }

    fn det(image: usize, score: f64, x: f64) -> Detection {
        Detection {
            image,
            score,
            r#box: landmark_box(x, 0.0, 26.0),
        }
    }

    #[test]
    fn ranking_is_by_score_and_stable_on_ties() {
        // One GT at x = 0 in image 0. Detections in input order: far (x=100, score .5),
        // exact (x=0, score .5), exact (x=0, score .9).
        // Ranked: the .9 one first (TP), then the two .5 ones in input order:
        // far (FP, no overlap), exact (FP, its best GT is already matched).
        let gt = vec![vec![landmark_box(0.0, 0.0, 26.0)]];
        let tp = voc_match(
            &[det(0, 0.5, 100.0), det(0, 0.5, 0.0), det(0, 0.9, 0.0)],
            &gt,
            0.5,
        );
        assert_eq!(tp, vec![true, false, false]);
        // Without the .9 one, the far detection ranks first because it comes first.
        let tp = voc_match(&[det(0, 0.5, 100.0), det(0, 0.5, 0.0)], &gt, 0.5);
        assert_eq!(tp, vec![false, true]);
    }

    #[test]
    fn best_overlap_already_matched_is_a_false_positive_even_if_another_gt_fits() {
        // GT crotches at x = 100 and x = 110 in one image (26-px squares).
        // Prediction 1 (x=100, .9): IoU 1 with G1 -> TP, G1 matched.
        // Prediction 2 (x=102, .8): IoU with G1: overlap 24*26 = 624, union 1352-624 = 728,
        //   0.857; with G2 (8 px away): overlap 18*26 = 468, union 884, 0.529 >= 0.5.
        //   The highest-IoU GT is G1, already matched -> FP (VOC devkit rule).
        let gt = vec![vec![
            landmark_box(100.0, 0.0, 26.0),
            landmark_box(110.0, 0.0, 26.0),
        ]];
        let tp = voc_match(&[det(0, 0.9, 100.0), det(0, 0.8, 102.0)], &gt, 0.5);
        assert_eq!(tp, vec![true, false]);
    }

    #[test]
    fn iou_of_exactly_the_threshold_is_a_true_positive() {
        // 6-px squares 2 px apart: overlap 4*6 = 24, union 36+36-24 = 48, IoU exactly 0.5.
        let gt = vec![vec![landmark_box(0.0, 0.0, 6.0)]];
        let d = Detection {
            image: 0,
            score: 1.0,
            r#box: landmark_box(2.0, 0.0, 6.0),
        };
        assert_eq!(voc_match(&[d], &gt, 0.5), vec![true]);
        // 3 px apart: overlap 3*6 = 18, union 54, IoU 1/3 -> FP.
        let d = Detection {
            image: 0,
            score: 1.0,
            r#box: landmark_box(3.0, 0.0, 6.0),
        };
        assert_eq!(voc_match(&[d], &gt, 0.5), vec![false]);
    }

    #[test]
    fn perfect_predictions_give_ap_one() {
        let gt = set(r#"{"images":[
            {"id":"a","landmarks":[{"class":"crotch","x":10,"y":10},{"class":"top-left","x":50,"y":5}]},
            {"id":"b","landmarks":[{"class":"crotch","x":90,"y":40}]}]}"#);
        let mut pred = gt.clone();
        for im in &mut pred.images {
            for lm in &mut im.landmarks {
                lm.score = Some(0.7);
            }
        }
        let ap = landmark_ap(&gt, &pred, 26.0);
        assert_eq!(
            ap.keys().copied().collect::<Vec<_>>(),
            vec!["crotch", "top-left"]
        );
        for c in ap.values() {
            assert_eq!((c.ap_11pt, c.ap_all, c.true_positives), (1.0, 1.0, c.n_gt));
        }
    }

    #[test]
    fn duplicate_landmark_is_a_false_positive() {
        // GT: one crotch in image a (100, 50), one in image b (30, 30).
        // Predictions: a (100,50) .9 -> TP; a (103,50) .8 duplicate -> FP (best GT matched);
        // b (30,30) .7 -> TP. Ranked TP, FP, TP with 2 GT:
        // precision 1, 1/2, 2/3; recall 1/2, 1/2, 1.
        // ap_11pt = (6*1 + 5*2/3)/11 = 28/33, ap_all = 0.5*1 + 0.5*2/3 = 5/6
        // (derivation in ap.rs). Without the duplicate both would be 1.
        let gt = set(r#"{"images":[
            {"id":"a","landmarks":[{"class":"crotch","x":100,"y":50}]},
            {"id":"b","landmarks":[{"class":"crotch","x":30,"y":30}]}]}"#);
        let pred = set(r#"{"images":[
            {"id":"a","landmarks":[{"class":"crotch","x":100,"y":50,"score":0.9},
                                   {"class":"crotch","x":103,"y":50,"score":0.8}]},
            {"id":"b","landmarks":[{"class":"crotch","x":30,"y":30,"score":0.7}]}]}"#);
        let c = landmark_ap(&gt, &pred, 26.0)["crotch"];
        assert_eq!((c.n_gt, c.n_pred, c.true_positives), (2, 3, 2));
        assert!((c.ap_11pt - 28.0 / 33.0).abs() < 1e-12, "{}", c.ap_11pt);
        assert!((c.ap_all - 5.0 / 6.0).abs() < 1e-12, "{}", c.ap_all);
    }

    #[test]
    fn class_with_gt_and_no_predictions_is_zero_and_class_without_gt_is_absent() {
        // crotch: GT, no predictions -> AP 0. hood-top: predicted, no GT -> left out.
        let gt = set(r#"{"images":[{"id":"a","landmarks":[{"class":"crotch","x":1,"y":1}]}]}"#);
        let pred = set(
            r#"{"images":[{"id":"a","landmarks":[{"class":"hood-top","x":1,"y":1,"score":0.9}]}]}"#,
        );
        let ap = landmark_ap(&gt, &pred, 26.0);
        assert_eq!(ap.len(), 1);
        let c = ap["crotch"];
        assert_eq!((c.n_pred, c.ap_11pt, c.ap_all), (0, 0.0, 0.0));
    }

    #[test]
    fn landmark_box_size_changes_matching() {
        // Points 10 px apart. Side 26: overlap 16*26 = 416, union 1352-416 = 936, IoU 0.444 -> FP.
        // Side 60: overlap 50*60 = 3000, union 7200-3000 = 4200, IoU 0.714 -> TP.
        let gt = set(r#"{"images":[{"id":"a","landmarks":[{"class":"crotch","x":0,"y":0}]}]}"#);
        let pred = set(
            r#"{"images":[{"id":"a","landmarks":[{"class":"crotch","x":10,"y":0,"score":1}]}]}"#,
        );
        assert_eq!(landmark_ap(&gt, &pred, 26.0)["crotch"].ap_all, 0.0);
        assert_eq!(landmark_ap(&gt, &pred, 60.0)["crotch"].ap_all, 1.0);
    }
}
