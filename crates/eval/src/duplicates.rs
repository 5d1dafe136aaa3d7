//! Duplicate landmarks: predictions of a landmark class beyond what the ground truth of that
//! image can account for, the failure the paper's spatial constraint is meant to remove.

use std::collections::{BTreeMap, HashMap};

use crate::EvalSet;

/// Duplicate landmark predictions of `pred` against `gt`, summed over images and classes.
///
/// For every ground-truth image and every landmark class, the predicted landmarks of that
/// class in that image in excess of `max(1, n)`, `n` being the number of ground-truth
/// landmarks of the class in the image, count as duplicates:
/// `max(0, predicted - max(1, n))`. The allowance is at least one so that a single
/// prediction of a class the image does not show is a false positive for AP but not a
/// duplicate; it is `n` when the ground truth itself has the class several times (`fold_1`
/// and `fold_2` of a folded garment legitimately appear twice).
///
/// Every predicted landmark counts, whatever its score: the predictions given to the
/// evaluation are the decoded landmarks the model kept, i.e. already filtered by its score
/// threshold (`score_threshold` of the training config). A predicted image missing from `gt`
/// is ignored (validation rejects it before this is called).
pub fn duplicates(gt: &EvalSet, pred: &EvalSet) -> usize {
    let pred_by_id = pred.by_id();
    gt.images
        .iter()
        .map(|image| {
            let Some(p) = pred_by_id.get(image.id.as_str()) else {
                return 0;
            };
            let mut allowed: HashMap<&str, usize> = HashMap::new();
            for lm in &image.landmarks {
                *allowed.entry(lm.class.as_str()).or_default() += 1;
            }
            let mut predicted: BTreeMap<&str, usize> = BTreeMap::new();
            for lm in &p.landmarks {
                *predicted.entry(lm.class.as_str()).or_default() += 1;
            }
            predicted
                .into_iter()
                .map(|(class, n)| {
                    let allowance = allowed.get(class).copied().unwrap_or(0).max(1);
                    n.saturating_sub(allowance)
                })
                .sum::<usize>()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> EvalSet {
        EvalSet::from_json_str(text, "test").unwrap()
    }

    fn lm(class: &str, x: f64) -> String {
        format!(r#"{{"class":"{class}","x":{x},"y":0,"score":0.9}}"#)
    }

    fn image(id: &str, landmarks: &[String]) -> String {
        format!(r#"{{"id":"{id}","landmarks":[{}]}}"#, landmarks.join(","))
    }

    fn images(list: &[String]) -> EvalSet {
        set(&format!(r#"{{"images":[{}]}}"#, list.join(",")))
    }

    #[test]
    fn counts_excess_over_one_per_class_and_image() {
        // GT a: crotch, top-left. GT b: top-left.
        // Pred a: crotch x3 -> 3 - max(1, 1) = 2; top-left x1 -> 0;
        //         hood-top x2 (no GT) -> 2 - max(1, 0) = 1.
        // Pred b: top-left x2 -> 2 - 1 = 1; crotch x1 (no GT) -> 1 - 1 = 0.
        // Total 2 + 1 + 1 = 4.
        let gt = images(&[
            image("a", &[lm("crotch", 0.0), lm("top-left", 5.0)]),
            image("b", &[lm("top-left", 5.0)]),
        ]);
        let pred = images(&[
            image(
                "a",
                &[
                    lm("crotch", 0.0),
                    lm("crotch", 40.0),
                    lm("crotch", 80.0),
                    lm("top-left", 5.0),
                    lm("hood-top", 1.0),
                    lm("hood-top", 2.0),
                ],
            ),
            image(
                "b",
                &[lm("top-left", 5.0), lm("top-left", 9.0), lm("crotch", 1.0)],
            ),
        ]);
        assert_eq!(duplicates(&gt, &pred), 4);
    }

    #[test]
    fn a_class_twice_in_the_ground_truth_allows_two_predictions() {
        // GT: fold_1 twice. Pred: fold_1 twice -> 2 - max(1, 2) = 0; three times -> 1.
        let gt = images(&[image("a", &[lm("fold_1", 0.0), lm("fold_1", 50.0)])]);
        let two = images(&[image("a", &[lm("fold_1", 0.0), lm("fold_1", 50.0)])]);
        assert_eq!(duplicates(&gt, &two), 0);
        let three = images(&[image(
            "a",
            &[lm("fold_1", 0.0), lm("fold_1", 50.0), lm("fold_1", 90.0)],
        )]);
        assert_eq!(duplicates(&gt, &three), 1);
    }

    #[test]
    fn perfect_or_missing_predictions_have_no_duplicates() {
        let gt = images(&[image("a", &[lm("crotch", 0.0)]), image("b", &[])]);
        assert_eq!(duplicates(&gt, &gt), 0);
        assert_eq!(duplicates(&gt, &EvalSet::default()), 0);
    }
}
