//! Percentage of correct keypoints (PCK) relative to the ground-truth garment box size.
//!
//! [`pck`] is the measure the training loop logs: for each ground-truth landmark, the
//! highest-scoring prediction of its class is tried. [`pck_with`] and [`pck_count`] take a
//! [`PckRule`]: which prediction is tried ([`PckMatch`]: the best one, or any of the
//! class) and which landmark classes are left out of the count (issue 39's PCK on real
//! photos leaves out the fold points, `fold_1` and `fold_2`, and counts a landmark when any
//! predicted point of its class is close enough).

use serde::{Deserialize, Serialize};

use crate::EvalSet;

/// Which predicted points of a ground-truth landmark's class PCK tries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PckMatch {
    /// The highest-scoring prediction of the class in the image (the first in file order
    /// on equal scores): a landmark counts when that one is within the radius ([`pck`]).
    #[default]
    Best,
    /// Every prediction of the class in the image: a landmark counts when any of them is
    /// within the radius. With one point per landmark class (`garm predict --decode
    /// per-class` keeps one for every class but the fold lines) it equals [`Self::Best`];
    /// with every cell decoded it rewards a model for points it would not have ranked first.
    Any,
}

/// Which landmarks PCK counts and which predictions it tries for each.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PckRule {
    /// Which predictions of the class are tried.
    #[serde(default)]
    pub matching: PckMatch,
    /// Landmark class names (of the ground truth's taxonomy) whose ground-truth landmarks
    /// are not counted at all, e.g. [`FOLD_LANDMARKS`].
    #[serde(default)]
    pub exclude: Vec<String>,
}

/// CTU's fold points: each fold line's two ends (`garm_taxonomy::LANDMARK_NAMES`).
pub const FOLD_LANDMARKS: [&str; 2] = ["fold_1", "fold_2"];

impl PckRule {
    /// Issue 39's PCK on real photos: a landmark other than a fold point counts when a
    /// predicted point of its class is within the radius.
    pub fn any_but_folds() -> PckRule {
        PckRule {
            matching: PckMatch::Any,
            exclude: FOLD_LANDMARKS.map(String::from).to_vec(),
        }
    }
}

/// Landmarks found and landmarks counted by PCK.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PckCount {
    /// Ground-truth landmarks with a prediction close enough.
    pub hits: usize,
    /// Ground-truth landmarks counted (in images with a garment, classes not left out).
    pub landmarks: usize,
}

impl PckCount {
    /// `hits / landmarks`; `None` when no landmark was counted.
    pub fn share(&self) -> Option<f64> {
        (self.landmarks > 0).then(|| self.hits as f64 / self.landmarks as f64)
    }
}

/// PCK at `threshold`: the share of ground-truth landmarks for which the highest-scoring
/// predicted landmark of the same class in the same image (the first in file order on
/// equal scores) lies within Euclidean distance `threshold * max(w, h)`, inclusive, where
/// `w` and `h` are the width and height of that image's ground-truth garment box. A
/// landmark with no prediction of its class counts as missed. `None` when the ground
/// truth has no landmarks (in images with a garment; others are skipped).
pub fn pck(gt: &EvalSet, pred: &EvalSet, threshold: f64) -> Option<f64> {
    pck_with(gt, pred, threshold, &PckRule::default())
}

/// PCK at `threshold` under `rule`: as [`pck`], over the ground-truth landmarks whose class
/// `rule` does not leave out, trying the predictions `rule.matching` names. `None` when no
/// landmark is counted.
pub fn pck_with(gt: &EvalSet, pred: &EvalSet, threshold: f64, rule: &PckRule) -> Option<f64> {
    pck_count(gt, pred, threshold, rule).share()
}

/// The counts behind [`pck_with`], e.g. to pool several sets or print `3 of 5`.
pub fn pck_count(gt: &EvalSet, pred: &EvalSet, threshold: f64, rule: &PckRule) -> PckCount {
    let pred_by_id = pred.by_id();
    let mut count = PckCount::default();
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
            if rule.exclude.contains(&truth.class) {
                continue;
            }
            count.landmarks += 1;
            let near =
                |p: &crate::LandmarkRecord| (p.x - truth.x).hypot(p.y - truth.y) <= radius_px;
            let mut of_class = predicted.iter().filter(|p| p.class == truth.class);
            let hit = match rule.matching {
                PckMatch::Any => of_class.any(near),
                PckMatch::Best => {
                    let mut best: Option<&crate::LandmarkRecord> = None;
                    for p in of_class {
                        let score = p.score.unwrap_or(0.0);
                        if best.is_none_or(|b| score > b.score.unwrap_or(0.0)) {
                            best = Some(p);
                        }
                    }
                    best.is_some_and(near)
                }
            };
            if hit {
                count.hits += 1;
            }
        }
    }
    count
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

    /// A pants photo with a box 300 wide and 120 high: radius 0.1 x 300 = 30 px.
    const PANTS: &str = r#"{"images":[{"id":"p","garment":{"class":"pants","box":[10,20,310,140]},
        "landmarks":[{"class":"crotch","x":160,"y":40},{"class":"top-left","x":10,"y":20},
                     {"class":"fold_1","x":100,"y":140},{"class":"fold_1","x":200,"y":140},
                     {"class":"fold_2","x":300,"y":100}]}]}"#;

    #[test]
    fn any_tries_every_point_of_the_class_best_only_the_top_scored() {
        let gt = set(PANTS);
        // crotch (160,40): the top-scored crotch (160,100), score .9, is 60 px away (miss);
        //   a second crotch (170,40), score .2, is 10 px away (within 30).
        // top-left (10,20): (40,60), score .8, is sqrt(30^2 + 40^2) = 50 px away: miss
        //   under both rules.
        // fold_1 (100,140) and (200,140): one prediction (100,150), 10 px from the first,
        //   sqrt(100^2 + 10^2) = 100.5 from the second: the first is a hit under both rules; the second a miss
        //   (under Best the same single point is tried, under Any no point is near).
        // fold_2 (300,100): no prediction -> miss.
        // Best: 1 hit (fold_1 a) of 5; Any: 2 hits (crotch, fold_1 a) of 5.
        let pred = set(r#"{"images":[{"id":"p","landmarks":[
            {"class":"crotch","x":160,"y":100,"score":0.9},{"class":"crotch","x":170,"y":40,"score":0.2},
            {"class":"top-left","x":40,"y":60,"score":0.8},{"class":"fold_1","x":100,"y":150,"score":0.7}]}]}"#);
        let best = PckRule::default();
        let any = PckRule {
            matching: PckMatch::Any,
            ..PckRule::default()
        };
        assert_eq!(
            pck_count(&gt, &pred, 0.1, &best),
            PckCount {
                hits: 1,
                landmarks: 5
            }
        );
        assert_eq!(pck_with(&gt, &pred, 0.1, &best), pck(&gt, &pred, 0.1));
        assert_eq!(pck_with(&gt, &pred, 0.1, &any), Some(2.0 / 5.0));
        // Leaving out the folds, Any: crotch hit, top-left miss -> 1 of 2.
        let issue = PckRule::any_but_folds();
        assert_eq!(
            pck_count(&gt, &pred, 0.1, &issue),
            PckCount {
                hits: 1,
                landmarks: 2
            }
        );
        assert_eq!(pck_with(&gt, &pred, 0.1, &issue), Some(0.5));
        // At 0.2 the radius is 60 px: the top-scored crotch (60 px, inclusive) and the
        // top-left guess (50 px) are hits too -> 2 of 2 under either matching.
        assert_eq!(pck_with(&gt, &pred, 0.2, &issue), Some(1.0));
        let best_but_folds = PckRule {
            matching: PckMatch::Best,
            ..PckRule::any_but_folds()
        };
        assert_eq!(pck_with(&gt, &pred, 0.2, &best_but_folds), Some(1.0));
    }

    #[test]
    fn with_one_point_per_class_any_equals_best() {
        // One prediction per class (what per-class decoding keeps for every class but the
        // fold lines): crotch (180,40) is 20 px away (hit), top-left (10,60) 40 px (miss).
        // Both rules: 1 of 2 with the folds left out.
        let gt = set(PANTS);
        let pred = set(r#"{"images":[{"id":"p","landmarks":[
            {"class":"crotch","x":180,"y":40,"score":0.4},{"class":"top-left","x":10,"y":60,"score":0.9}]}]}"#);
        let any = PckRule::any_but_folds();
        let best = PckRule {
            matching: PckMatch::Best,
            ..any.clone()
        };
        assert_eq!(pck_with(&gt, &pred, 0.1, &any), Some(0.5));
        assert_eq!(pck_with(&gt, &pred, 0.1, &best), Some(0.5));
    }

    #[test]
    fn only_excluded_landmarks_count_nothing() {
        let gt = set(
            r#"{"images":[{"id":"f","garment":{"class":"towel","box":[0,0,10,10]},
            "landmarks":[{"class":"fold_1","x":0,"y":0},{"class":"fold_1","x":10,"y":10}]}]}"#,
        );
        let count = pck_count(&gt, &gt, 0.1, &PckRule::any_but_folds());
        assert_eq!(count, PckCount::default());
        assert_eq!(count.share(), None);
        // Without the exclusion, the set scored against itself (radius 0.1 x 10 = 1 px):
        // Any finds each fold end at its own point, 2 of 2; Best tries the first of the two
        // (equal scores) for both, (0,0), which is sqrt(200) = 14.1 px from (10,10): 1 of 2.
        let any = PckRule {
            matching: PckMatch::Any,
            exclude: Vec::new(),
        };
        assert_eq!(pck_with(&gt, &gt, 0.1, &any), Some(1.0));
        assert_eq!(pck(&gt, &gt, 0.1), Some(0.5));
    }

    #[test]
    fn the_rule_reads_and_writes_as_json() {
        let rule = PckRule::any_but_folds();
        let text = serde_json::to_string(&rule).unwrap();
        assert_eq!(text, r#"{"matching":"any","exclude":["fold_1","fold_2"]}"#);
        assert_eq!(serde_json::from_str::<PckRule>(&text).unwrap(), rule);
        assert_eq!(
            serde_json::from_str::<PckRule>("{}").unwrap(),
            PckRule::default()
        );
    }
}
