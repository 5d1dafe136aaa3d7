//! Precision/recall over a ranked list of detections and the two Pascal VOC average
//! precision interpolations (VOC2007 11-point, VOC2010 all-point).

/// Cumulative precision and recall after each detection of a list ranked by descending
/// score. `true_positive[k]` says whether detection `k` is a true positive; `n_gt` is the
/// number of ground-truth objects. After detection `k`, with `tp` true and `fp` false
/// positives so far: precision `tp / (tp + fp)`, recall `tp / n_gt` (0 when `n_gt` is 0).
///
/// Returns `(precision, recall)`, each as long as `true_positive`.
pub fn precision_recall(true_positive: &[bool], n_gt: usize) -> (Vec<f64>, Vec<f64>) {
    let mut tp = 0usize;
    let mut precision = Vec::with_capacity(true_positive.len());
    let mut recall = Vec::with_capacity(true_positive.len());
    for (k, &is_tp) in true_positive.iter().enumerate() {
        tp += usize::from(is_tp);
        precision.push(tp as f64 / (k + 1) as f64);
        recall.push(if n_gt == 0 {
            0.0
        } else {
            tp as f64 / n_gt as f64
        });
    }
    (precision, recall)
}

/// VOC2007 11-point average precision: the mean over recall thresholds
/// `t = 0, 0.1, ..., 1` of the maximum precision among points with recall `>= t`
/// (0 for a threshold that no point reaches). An empty list gives 0.
///
/// # Panics
/// If `precision` and `recall` have different lengths.
pub fn ap_11pt(precision: &[f64], recall: &[f64]) -> f64 {
    assert_eq!(
        precision.len(),
        recall.len(),
        "precision and recall lengths differ"
    );
    let sum: f64 = (0..=10)
        .map(|i| {
            let t = i as f64 / 10.0;
            precision
                .iter()
                .zip(recall)
                .filter(|&(_, &r)| r >= t)
                .map(|(&p, _)| p)
                .fold(0.0, f64::max)
        })
        .sum();
    sum / 11.0
}

/// VOC2010 all-point average precision: the area under the precision envelope. With
/// sentinels, `mrec = [0, recall..., 1]` and `mpre = [0, precision..., 0]`; the envelope
/// replaces each `mpre[i]` by `max(mpre[i..])`; the AP is the sum over the points where
/// recall changes of `(mrec[i+1] - mrec[i]) * mpre[i+1]`. `recall` must be non-decreasing
/// (as from [`precision_recall`]). An empty list gives 0.
///
/// # Panics
/// If `precision` and `recall` have different lengths.
pub fn ap_all(precision: &[f64], recall: &[f64]) -> f64 {
    assert_eq!(
        precision.len(),
        recall.len(),
        "precision and recall lengths differ"
    );
    let mrec: Vec<f64> = std::iter::once(0.0)
        .chain(recall.iter().copied())
        .chain([1.0])
        .collect();
    let mut mpre: Vec<f64> = std::iter::once(0.0)
        .chain(precision.iter().copied())
        .chain([0.0])
        .collect();
    for i in (0..mpre.len() - 1).rev() {
        mpre[i] = mpre[i].max(mpre[i + 1]);
    }
    (0..mrec.len() - 1)
        .filter(|&i| mrec[i + 1] != mrec[i])
        .map(|i| (mrec[i + 1] - mrec[i]) * mpre[i + 1])
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn both(tp: &[bool], n_gt: usize) -> (f64, f64) {
        let (p, r) = precision_recall(tp, n_gt);
        (ap_11pt(&p, &r), ap_all(&p, &r))
    }

    #[test]
    fn precision_recall_by_hand() {
        // Ranked TP, FP, TP with 2 GT: precision 1/1, 1/2, 2/3; recall 1/2, 1/2, 2/2.
        let (p, r) = precision_recall(&[true, false, true], 2);
        assert_eq!(p, vec![1.0, 0.5, 2.0 / 3.0]);
        assert_eq!(r, vec![0.5, 0.5, 1.0]);
    }

    #[test]
    fn all_true_positives_give_ap_one() {
        assert_eq!(both(&[true, true, true], 3), (1.0, 1.0));
    }

    #[test]
    fn no_detections_give_ap_zero() {
        assert_eq!(both(&[], 5), (0.0, 0.0));
    }

    #[test]
    fn eleven_point_and_all_point_differ_when_recall_stops_short() {
        // 4 GT, ranked TP, TP: precision 1, 1; recall 0.25, 0.5.
        // 11-point: t = 0, 0.1, ..., 0.5 (6 thresholds) reach precision 1, t = 0.6..1 reach
        //   nothing -> 6/11 = 0.5454...
        // all-point: mrec [0, .25, .5, 1], envelope mpre [1, 1, 1, 0]
        //   -> 0.25*1 + 0.25*1 + 0.5*0 = 0.5.
        let (ap11, ap_a) = both(&[true, true], 4);
        assert!((ap11 - 6.0 / 11.0).abs() < 1e-12, "{ap11}");
        assert!((ap_a - 0.5).abs() < 1e-12, "{ap_a}");
    }

    #[test]
    fn eleven_point_and_all_point_differ_with_a_false_positive_in_the_middle() {
        // 2 GT, ranked TP, FP, TP: precision 1, 1/2, 2/3; recall 1/2, 1/2, 1.
        // 11-point: t = 0..0.5 (6 thresholds): max precision over all points = 1;
        //   t = 0.6..1 (5 thresholds): only the last point (recall 1) -> 2/3.
        //   (6*1 + 5*2/3) / 11 = 28/33 = 0.8484...
        // all-point: mrec [0, .5, .5, 1, 1], mpre [0, 1, .5, 2/3, 0] -> envelope
        //   [1, 1, 2/3, 2/3, 0]; recall changes at 0->.5 (x mpre 1) and .5->1 (x 2/3):
        //   0.5*1 + 0.5*2/3 = 5/6 = 0.8333...
        let (ap11, ap_a) = both(&[true, false, true], 2);
        assert!((ap11 - 28.0 / 33.0).abs() < 1e-12, "{ap11}");
        assert!((ap_a - 5.0 / 6.0).abs() < 1e-12, "{ap_a}");
    }

    #[test]
    fn leading_false_positive_halves_ap() {
        // 1 GT, ranked FP, TP: precision 0, 1/2; recall 0, 1.
        // 11-point: every threshold is reached by the second point (precision 1/2) -> 0.5.
        // all-point: envelope 1/2 over recall 0..1 -> 0.5.
        assert_eq!(both(&[false, true], 1), (0.5, 0.5));
    }
}
