//! Garment classification error and classification + localization error.

use crate::EvalSet;
use crate::iou::iou;

/// IoU a predicted garment box needs with the ground-truth box to count as localized.
pub const GARMENT_IOU_THRESHOLD: f64 = 0.5;

/// The two garment error rates over the ground-truth images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GarmentErrors {
    /// Number of ground-truth images (the denominator).
    pub images: usize,
    /// Share of ground-truth images whose predicted garment class differs from the
    /// ground truth; an image without a predicted garment counts as wrong.
    pub classification_error: f64,
    /// Share of ground-truth images with the wrong class (as above) or a predicted box
    /// whose [`iou`] with the ground-truth box is below [`GARMENT_IOU_THRESHOLD`].
    pub cls_loc_error: f64,
}

/// Computes [`GarmentErrors`]. Ground-truth images without a garment are skipped (they
/// are rejected by [`EvalSet::validate_ground_truth`]); an empty ground truth gives `images: 0`
/// and error rates of 0.
pub fn garment_errors(gt: &EvalSet, pred: &EvalSet) -> GarmentErrors {
    let pred_by_id = pred.by_id();
    let (mut images, mut wrong_class, mut wrong_class_or_box) = (0usize, 0usize, 0usize);
    for image in &gt.images {
        let Some(truth) = &image.garment else {
            continue;
        };
        images += 1;
        let guess = pred_by_id
            .get(image.id.as_str())
            .and_then(|p| p.garment.as_ref());
        match guess {
            Some(g) if g.class == truth.class => {
                if iou(g.r#box, truth.r#box) < GARMENT_IOU_THRESHOLD {
                    wrong_class_or_box += 1;
                }
            }
            _ => {
                wrong_class += 1;
                wrong_class_or_box += 1;
            }
        }
    }
    let share = |n: usize| {
        if images == 0 {
            0.0
        } else {
            n as f64 / images as f64
        }
    };
    GarmentErrors {
        images,
        classification_error: share(wrong_class),
        cls_loc_error: share(wrong_class_or_box),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> EvalSet {
        EvalSet::from_json_str(text, "test").unwrap()
    }

    #[test]
    fn perfect_predictions_have_no_errors() {
        let gt = set(r#"{"images":[
            {"id":"a","garment":{"class":"pants","box":[0,0,10,10]}},
            {"id":"b","garment":{"class":"towel","box":[5,5,20,30]}}]}"#);
        let e = garment_errors(&gt, &gt);
        assert_eq!(
            e,
            GarmentErrors {
                images: 2,
                classification_error: 0.0,
                cls_loc_error: 0.0
            }
        );
    }

    #[test]
    fn wrong_class_missing_prediction_and_poor_box() {
        // a: right class, box IoU 25/175 = 0.14 < 0.5 -> cls_loc error only.
        // b: wrong class -> both errors.
        // c: no predicted garment -> both errors.
        // d: right class, box [0,0,10,8] inside [0,0,10,10]: IoU 80/100 = 0.8 -> correct.
        // classification_error = 2/4, cls_loc_error = 3/4.
        let gt = set(r#"{"images":[
            {"id":"a","garment":{"class":"pants","box":[0,0,10,10]}},
            {"id":"b","garment":{"class":"polo","box":[0,0,10,10]}},
            {"id":"c","garment":{"class":"skirt","box":[0,0,10,10]}},
            {"id":"d","garment":{"class":"hoody","box":[0,0,10,10]}}]}"#);
        let pred = set(r#"{"images":[
            {"id":"a","garment":{"class":"pants","box":[5,5,15,15],"score":0.9}},
            {"id":"b","garment":{"class":"polo-long","box":[0,0,10,10],"score":0.9}},
            {"id":"d","garment":{"class":"hoody","box":[0,0,10,8],"score":0.9}}]}"#);
        let e = garment_errors(&gt, &pred);
        assert_eq!(
            e,
            GarmentErrors {
                images: 4,
                classification_error: 0.5,
                cls_loc_error: 0.75
            }
        );
    }

    #[test]
    fn iou_of_exactly_one_half_is_localized() {
        // [0,0,10,10] vs [0,0,10,5]: IoU 50/100 = 0.5, not below the threshold.
        let gt = set(r#"{"images":[{"id":"a","garment":{"class":"bluse","box":[0,0,10,10]}}]}"#);
        let pred = set(r#"{"images":[{"id":"a","garment":{"class":"bluse","box":[0,0,10,5]}}]}"#);
        assert_eq!(garment_errors(&gt, &pred).cls_loc_error, 0.0);
    }
}
