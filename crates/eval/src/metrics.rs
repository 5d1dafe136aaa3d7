//! [`evaluate`]: all metrics of one prediction set against its ground truth, as the
//! [`Metrics`] record that `garm-eval --json` prints.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::classification::garment_errors;
use crate::duplicates::duplicates;
use crate::matching::landmark_ap;
use crate::pck::{PckRule, pck_with};
use crate::{EvalError, EvalSet};

/// The evaluation's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalConfig {
    /// Side in pixels of the square that stands for a landmark in AP matching.
    pub landmark_box: f64,
    /// PCK thresholds, as fractions of the ground-truth garment box's longer side.
    pub pck_thresholds: Vec<f64>,
    /// Which landmarks PCK counts and which predictions it tries; the default (every
    /// landmark, the best-scored prediction of its class) is [`crate::pck::pck`]'s.
    #[serde(default)]
    pub pck_rule: PckRule,
}

/// The largest landmark box side accepted, pixels (squares larger than any image).
pub const MAX_LANDMARK_BOX: f64 = 1e6;

impl EvalConfig {
    /// The paper's setting: 26-px landmark squares (the anchor size), PCK at 0.05 and 0.1.
    pub fn paper() -> EvalConfig {
        EvalConfig {
            landmark_box: 26.0,
            pck_thresholds: vec![0.05, 0.1],
            pck_rule: PckRule::default(),
        }
    }

    fn check(&self) -> Result<(), EvalError> {
        if !(self.landmark_box.is_finite()
            && self.landmark_box > 0.0
            && self.landmark_box <= MAX_LANDMARK_BOX)
        {
            return Err(EvalError::InvalidConfig {
                reason: format!(
                    "landmark box side must be a positive number up to 1e6 px, got {}",
                    self.landmark_box
                ),
            });
        }
        if let Some(t) = self
            .pck_thresholds
            .iter()
            .find(|t| !(t.is_finite() && **t >= 0.0))
        {
            return Err(EvalError::InvalidConfig {
                reason: format!("pck threshold must be a non-negative number, got {t}"),
            });
        }
        Ok(())
    }
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self::paper()
    }
}

/// All metrics of a prediction set; serialises to
/// `{"images", "classification_error", "cls_loc_error", "map_11pt", "map_all", "ap_11pt",
/// "ap_all", "pck", "duplicates", "duplicates_per_image"}` in that order, maps sorted by key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Number of ground-truth images.
    pub images: usize,
    /// Share of images with a wrong or missing predicted garment class.
    pub classification_error: f64,
    /// Share of images with a wrong class or a garment box IoU below 0.5.
    pub cls_loc_error: f64,
    /// Mean of `ap_11pt` over the landmark classes present in the ground truth; `None`
    /// (JSON `null`) when the ground truth has no landmarks.
    pub map_11pt: Option<f64>,
    /// Mean of `ap_all`, as `map_11pt`.
    pub map_all: Option<f64>,
    /// VOC2007 11-point AP per landmark class present in the ground truth.
    pub ap_11pt: BTreeMap<String, f64>,
    /// VOC2010 all-point AP per landmark class present in the ground truth.
    pub ap_all: BTreeMap<String, f64>,
    /// PCK per threshold, keyed by [`pck_key`] (`"0.05"`, `"0.1"`); `None` when the ground
    /// truth has no landmarks.
    pub pck: BTreeMap<String, Option<f64>>,
    /// Duplicate landmark predictions summed over images and classes
    /// ([`crate::duplicates::duplicates`]): per image and class, the predictions beyond
    /// `max(1, ground-truth landmarks of the class in the image)`.
    pub duplicates: usize,
    /// `duplicates / images`.
    pub duplicates_per_image: f64,
}

impl Metrics {
    /// PCK at `threshold`, if it was computed and defined.
    pub fn pck_at(&self, threshold: f64) -> Option<f64> {
        self.pck.get(&pck_key(threshold)).copied().flatten()
    }
}

/// The key of a PCK threshold in [`Metrics::pck`]: its shortest decimal form (`0.05`, `0.1`).
pub fn pck_key(threshold: f64) -> String {
    format!("{threshold}")
}

/// Scores `pred` against `gt`. Checks `gt` with [`EvalSet::validate_ground_truth`] and `pred`
/// with [`EvalSet::validate_predictions`] (errors name `<ground truth>` / `<predictions>`;
/// callers that read files should run those checks with the paths first) and `config`.
pub fn evaluate(gt: &EvalSet, pred: &EvalSet, config: &EvalConfig) -> Result<Metrics, EvalError> {
    config.check()?;
    gt.validate_ground_truth("<ground truth>")?;
    pred.validate_predictions(gt, "<predictions>")?;
    let taxonomy = gt.taxonomy();
    if let Some(name) = config
        .pck_rule
        .exclude
        .iter()
        .find(|n| taxonomy.landmark_id(n).is_none())
    {
        return Err(EvalError::UnknownPckClass {
            name: name.clone(),
            taxonomy: taxonomy.name.clone(),
        });
    }
    let garment = garment_errors(gt, pred);
    let n_duplicates = duplicates(gt, pred);
    let per_class = landmark_ap(gt, pred, config.landmark_box);
    let mean = |f: fn(&crate::ClassAp) -> f64| {
        (!per_class.is_empty())
            .then(|| per_class.values().map(f).sum::<f64>() / per_class.len() as f64)
    };
    Ok(Metrics {
        images: garment.images,
        classification_error: garment.classification_error,
        cls_loc_error: garment.cls_loc_error,
        map_11pt: mean(|c| c.ap_11pt),
        map_all: mean(|c| c.ap_all),
        ap_11pt: per_class
            .iter()
            .map(|(k, c)| (k.to_string(), c.ap_11pt))
            .collect(),
        ap_all: per_class
            .iter()
            .map(|(k, c)| (k.to_string(), c.ap_all))
            .collect(),
        pck: config
            .pck_thresholds
            .iter()
            .map(|&t| (pck_key(t), pck_with(gt, pred, t, &config.pck_rule)))
            .collect(),
        duplicates: n_duplicates,
        duplicates_per_image: n_duplicates as f64 / garment.images as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> EvalSet {
        EvalSet::from_json_str(text, "test").unwrap()
    }

    const GT: &str = r#"{"images":[
        {"id":"a","garment":{"class":"pants","box":[0,0,200,100]},
         "landmarks":[{"class":"crotch","x":100,"y":50},{"class":"top-left","x":0,"y":0}]},
        {"id":"b","garment":{"class":"towel","box":[0,0,100,100]},
         "landmarks":[{"class":"top-left","x":10,"y":10}]}]}"#;

    fn scored(gt: &EvalSet) -> EvalSet {
        let mut pred = gt.clone();
        for im in &mut pred.images {
            im.garment.as_mut().unwrap().score = Some(0.9);
            for lm in &mut im.landmarks {
                lm.score = Some(0.8);
            }
        }
        pred
    }

    #[test]
    fn perfect_prediction_scores_zero_errors_and_ap_one() {
        let gt = set(GT);
        let m = evaluate(&gt, &scored(&gt), &EvalConfig::paper()).unwrap();
        assert_eq!(m.images, 2);
        assert_eq!((m.classification_error, m.cls_loc_error), (0.0, 0.0));
        assert_eq!((m.map_11pt, m.map_all), (Some(1.0), Some(1.0)));
        assert_eq!(
            m.ap_all.keys().map(String::as_str).collect::<Vec<_>>(),
            vec!["crotch", "top-left"]
        );
        assert_eq!((m.pck_at(0.05), m.pck_at(0.1)), (Some(1.0), Some(1.0)));
    }

    #[test]
    fn map_averages_present_classes_including_zero_ones() {
        // Predict only crotch (perfectly): crotch AP 1, top-left has GT but no predictions,
        // AP 0; hood-top is predicted but has no GT, so it is left out.
        // map = (1 + 0) / 2 = 0.5 for both interpolations.
        let gt = set(GT);
        let pred = set(
            r#"{"images":[{"id":"a","garment":{"class":"pants","box":[0,0,200,100]},
            "landmarks":[{"class":"crotch","x":100,"y":50,"score":0.9},
                         {"class":"hood-top","x":5,"y":5,"score":0.9}]}]}"#,
        );
        let m = evaluate(&gt, &pred, &EvalConfig::paper()).unwrap();
        assert_eq!(m.ap_11pt.get("top-left"), Some(&0.0));
        assert!(!m.ap_11pt.contains_key("hood-top"));
        assert_eq!((m.map_11pt, m.map_all), (Some(0.5), Some(0.5)));
        // Image b has no prediction: wrong class -> 1/2 for both garment errors.
        assert_eq!((m.classification_error, m.cls_loc_error), (0.5, 0.5));
        // 1 of 3 GT landmarks found.
        assert_eq!(m.pck_at(0.1), Some(1.0 / 3.0));
    }

    #[test]
    fn json_keys_and_order_match_the_issue() {
        let gt = set(GT);
        let m = evaluate(&gt, &scored(&gt), &EvalConfig::paper()).unwrap();
        let text = serde_json::to_string(&m).unwrap();
        assert_eq!(
            text,
            r#"{"images":2,"classification_error":0.0,"cls_loc_error":0.0,"map_11pt":1.0,"map_all":1.0,"ap_11pt":{"crotch":1.0,"top-left":1.0},"ap_all":{"crotch":1.0,"top-left":1.0},"pck":{"0.05":1.0,"0.1":1.0},"duplicates":0,"duplicates_per_image":0.0}"#
        );
        let back: Metrics = serde_json::from_str(&text).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn duplicates_are_counted_and_divided_by_the_images() {
        // GT a: crotch, top-left; GT b: top-left (2 images).
        // Pred a: crotch x3 -> 3 - max(1, 1) = 2 duplicates, top-left once -> 0;
        // pred b: none. duplicates = 2, per image 2 / 2 = 1.0.
        let gt = set(GT);
        let pred = set(
            r#"{"images":[{"id":"a","garment":{"class":"pants","box":[0,0,200,100]},
            "landmarks":[{"class":"crotch","x":100,"y":50,"score":0.9},
                         {"class":"crotch","x":140,"y":50,"score":0.8},
                         {"class":"crotch","x":180,"y":50,"score":0.7},
                         {"class":"top-left","x":0,"y":0,"score":0.9}]}]}"#,
        );
        let m = evaluate(&gt, &pred, &EvalConfig::paper()).unwrap();
        assert_eq!(m.duplicates, 2);
        assert_eq!(m.duplicates_per_image, 1.0);
    }

    #[test]
    fn no_landmarks_in_gt_gives_null_map_and_pck() {
        let gt = set(r#"{"images":[{"id":"a","garment":{"class":"polo","box":[0,0,10,10]}}]}"#);
        let m = evaluate(&gt, &gt, &EvalConfig::paper()).unwrap();
        assert_eq!((m.map_11pt, m.map_all, m.pck_at(0.05)), (None, None, None));
        assert!(m.ap_all.is_empty());
        assert!(
            serde_json::to_string(&m)
                .unwrap()
                .contains(r#""map_11pt":null"#)
        );
    }

    #[test]
    fn the_pck_rule_reaches_the_metrics_and_unknown_classes_are_refused() {
        // GT a: crotch (100,50), top-left (0,0), box 200 x 100 (radius 20 at 0.1); b:
        // top-left (10,10), box 100 x 100 (radius 10). Predicted: crotch at (100,50) and
        // top-left of a at (0,0) only. Every landmark: 2 of 3; top-left left out: 1 of 1.
        let gt = set(GT);
        let pred = set(
            r#"{"images":[{"id":"a","landmarks":[{"class":"crotch","x":100,"y":50,"score":0.9},
            {"class":"top-left","x":0,"y":0,"score":0.9}]}]}"#,
        );
        let m = evaluate(&gt, &pred, &EvalConfig::paper()).unwrap();
        assert_eq!(m.pck_at(0.1), Some(2.0 / 3.0));
        let config = EvalConfig {
            pck_rule: PckRule {
                exclude: vec!["top-left".into()],
                ..PckRule::default()
            },
            ..EvalConfig::paper()
        };
        let m = evaluate(&gt, &pred, &config).unwrap();
        assert_eq!(m.pck_at(0.1), Some(1.0));
        let typo = EvalConfig {
            pck_rule: PckRule {
                exclude: vec!["fold-1".into()],
                ..PckRule::default()
            },
            ..EvalConfig::paper()
        };
        let e = evaluate(&gt, &pred, &typo).unwrap_err();
        assert_eq!(
            e.to_string(),
            r#"pck cannot leave out "fold-1": no landmark class of taxonomy "ctu" has that name"#
        );
    }

    #[test]
    fn invalid_inputs_are_errors() {
        let gt = set(GT);
        let stray = set(r#"{"images":[{"id":"zz"}]}"#);
        let e = evaluate(&gt, &stray, &EvalConfig::paper()).unwrap_err();
        assert_eq!(
            e.to_string(),
            r#"prediction for image "zz" which is not in the ground truth in <predictions>"#
        );
        let bad = EvalConfig {
            landmark_box: 0.0,
            ..EvalConfig::paper()
        };
        assert!(matches!(
            evaluate(&gt, &gt, &bad),
            Err(EvalError::InvalidConfig { .. })
        ));
        let bad = EvalConfig {
            pck_thresholds: vec![f64::NAN],
            ..EvalConfig::paper()
        };
        assert!(matches!(
            evaluate(&gt, &gt, &bad),
            Err(EvalError::InvalidConfig { .. })
        ));
    }
}
