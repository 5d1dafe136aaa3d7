//! The JSON file format shared by ground truth and predictions, and its validation.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use garm_taxonomy::Taxonomy;
use serde::{Deserialize, Serialize};

use crate::EvalError;

/// A set of images with their garment and landmarks: a ground-truth file or a prediction
/// file, `{"images": [...]}`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSet {
    /// How the predictions were decoded (`garm predict --decode`, `garm export
    /// --decode`); absent in ground truth and in files of other tools.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decoding: Option<DecodingRecord>,
    /// The images, in file order (the order breaks ties between equal scores).
    pub images: Vec<ImageRecord>,
    /// The garment and landmark classes the names are from; absent: CTU's
    /// ([`EvalSet::taxonomy`]). A prediction file without one takes its ground truth's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub taxonomy: Option<Taxonomy>,
}

/// `{"mode": "per-class", "min_distance_px": 13.0}`: which decoded landmarks a
/// prediction file keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecodingRecord {
    /// `all` (every cell above the score threshold) or `per-class`.
    pub mode: String,
    /// Least distance between two points of one class, in the file's pixels (0: none).
    pub min_distance_px: f64,
}

/// One image: `{"id": ..., "width_px": 224, "height_px": 224, "garment": {...},
/// "landmarks": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageRecord {
    /// Image id, unique within the file (e.g. `cloA00023`).
    pub id: String,
    /// Width of the frame the coordinates are in, pixels; optional. When given (with
    /// `height_px`), every coordinate is checked against it and a prediction must be in
    /// the same frame as its ground truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width_px: Option<f64>,
    /// Height of that frame, pixels; optional, with `width_px`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_px: Option<f64>,
    /// The garment; required in ground truth, may be absent in predictions (counts as wrong).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub garment: Option<GarmentRecord>,
    /// The landmarks; may be omitted in the file when empty.
    #[serde(default)]
    pub landmarks: Vec<LandmarkRecord>,
}

/// A garment: `{"class": "pants", "box": [x1, y1, x2, y2], "score": 0.93}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GarmentRecord {
    /// Garment class name, of the set's taxonomy (CTU's: `garm_taxonomy::GARMENT_NAMES`).
    pub class: String,
    /// Box corners `[x1, y1, x2, y2]` in pixels, `x1 <= x2`, `y1 <= y2`.
    #[serde(rename = "box")]
    pub r#box: [f64; 4],
    /// Confidence; absent in ground truth, unused by the metrics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
}

/// A landmark point: `{"class": "crotch", "x": 101.5, "y": 88.0, "score": 0.81}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkRecord {
    /// Landmark class name, of the set's taxonomy (CTU's: `garm_taxonomy::LANDMARK_NAMES`).
    pub class: String,
    /// Horizontal position in pixels.
    pub x: f64,
    /// Vertical position in pixels.
    pub y: f64,
    /// Confidence; required in predictions (it ranks them), ignored in ground truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
}

/// The largest coordinate magnitude accepted from an image that does not give its frame,
/// pixels: ten times the side of a 100-megapixel photo.
pub const MAX_ABS_COORD_PX: f64 = 100_000.0;

impl ImageRecord {
    /// `(width_px, height_px)` when the image gives its frame.
    pub fn frame(&self) -> Option<(f64, f64)> {
        Some((self.width_px?, self.height_px?))
    }

    /// `Err` describes a frame that is implausible: one side only, not finite, not
    /// positive, over [`MAX_ABS_COORD_PX`].
    fn check_frame(&self) -> Result<(), String> {
        match (self.width_px, self.height_px) {
            (None, None) => Ok(()),
            (Some(w), Some(h)) => {
                let ok = |v: f64| v.is_finite() && v > 0.0 && v <= MAX_ABS_COORD_PX;
                if !ok(w) || !ok(h) {
                    return Err(format!(
                        "{w} x {h} px (each side must be in (0, {MAX_ABS_COORD_PX}])"
                    ));
                }
                Ok(())
            }
            (w, h) => Err(format!(
                "width_px {} and height_px {} (give both or neither)",
                w.map_or("absent".into(), |v| v.to_string()),
                h.map_or("absent".into(), |v| v.to_string())
            )),
        }
    }

    /// Every box corner and landmark within `range` (`[(min, max) of x, of y]`).
    fn check_coordinates(&self, range: [(f64, f64); 2], file: &str) -> Result<(), EvalError> {
        let values = self
            .garment
            .iter()
            .flat_map(|g| {
                (0..4).map(|k| (format!("garment box coordinate {k}"), g.r#box[k], k % 2))
            })
            .chain(self.landmarks.iter().enumerate().flat_map(|(i, lm)| {
                [("x", lm.x, 0), ("y", lm.y, 1)]
                    .map(|(n, v, axis)| (format!("landmark {i} ({}) {n}", lm.class), v, axis))
            }));
        for (what, value, axis) in values {
            let allowed = range[axis];
            if value < allowed.0 || value > allowed.1 {
                return Err(EvalError::Implausible {
                    what,
                    value,
                    allowed,
                    id: self.id.clone(),
                    file: file.to_string(),
                });
            }
        }
        Ok(())
    }
}

impl EvalSet {
    /// The classes the names are from: the file's `taxonomy`, or CTU's.
    pub fn taxonomy(&self) -> &Taxonomy {
        self.taxonomy.as_ref().unwrap_or(Taxonomy::ctu_ref())
    }

    /// Reads and [validates](Self::validate) a JSON file; errors name `path`.
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<EvalSet, EvalError> {
        let path = path.as_ref();
        let text = crate::read::read_bounded(path, crate::read::MAX_INPUT_BYTES)?;
        Self::from_json_str(&text, &path.display().to_string())
    }

    /// Parses and [validates](Self::validate) JSON text; errors name `file`.
    pub fn from_json_str(text: &str, file: &str) -> Result<EvalSet, EvalError> {
        let set: EvalSet = serde_json::from_str(text).map_err(|source| EvalError::Json {
            file: file.to_string(),
            source,
        })?;
        set.validate(file)?;
        Ok(set)
    }

    /// Checks what holds for both ground truth and predictions: a valid taxonomy where the
    /// file gives one, non-empty unique ids, class names of [`EvalSet::taxonomy`], finite
    /// coordinates and scores, `x1 <= x2` and `y1 <= y2`, scores in `[0, 1]`, and a
    /// plausible frame where one is given. `source` (a path or label) is named in the error.
    pub fn validate(&self, source: &str) -> Result<(), EvalError> {
        self.validate_in(self.taxonomy(), source)
    }

    /// [`validate`](Self::validate) with the class names checked against `taxonomy`.
    fn validate_in(&self, taxonomy: &Taxonomy, source: &str) -> Result<(), EvalError> {
        let file = || source.to_string();
        if let Some(own) = &self.taxonomy {
            own.check().map_err(|e| EvalError::BadTaxonomy {
                reason: e.to_string(),
                file: file(),
            })?;
        }
        let mut seen = HashSet::new();
        for (index, image) in self.images.iter().enumerate() {
            let id = || image.id.clone();
            if image.id.is_empty() {
                return Err(EvalError::EmptyId {
                    index,
                    file: file(),
                });
            }
            if !seen.insert(image.id.as_str()) {
                return Err(EvalError::DuplicateImage {
                    id: id(),
                    file: file(),
                });
            }
            let non_finite = |what: String| EvalError::NonFinite {
                what,
                id: id(),
                file: file(),
            };
            image.check_frame().map_err(|frame| EvalError::BadFrame {
                frame,
                id: id(),
                file: file(),
            })?;
            let implausible =
                |what: String, value: f64, allowed: (f64, f64)| EvalError::Implausible {
                    what,
                    value,
                    allowed,
                    id: id(),
                    file: file(),
                };
            let check_score = |what: &dyn Fn() -> String, score: Option<f64>| match score {
                Some(v) if !(0.0..=1.0).contains(&v) => Err(implausible(what(), v, (0.0, 1.0))),
                _ => Ok(()),
            };
            if let Some(garment) = &image.garment {
                if taxonomy.garment_id(&garment.class).is_none() {
                    return Err(EvalError::UnknownGarmentClass {
                        class: garment.class.clone(),
                        id: id(),
                        file: file(),
                    });
                }
                if garment.r#box.iter().any(|v| !v.is_finite()) {
                    return Err(non_finite("garment box".into()));
                }
                if garment.score.is_some_and(|s| !s.is_finite()) {
                    return Err(non_finite("garment score".into()));
                }
                let [x1, y1, x2, y2] = garment.r#box;
                if x2 < x1 || y2 < y1 {
                    return Err(EvalError::InvertedBox {
                        box_px: garment.r#box,
                        id: id(),
                        file: file(),
                    });
                }
                check_score(&|| "garment score".into(), garment.score)?;
            }
            for (i, lm) in image.landmarks.iter().enumerate() {
                if taxonomy.landmark_id(&lm.class).is_none() {
                    return Err(EvalError::UnknownLandmarkClass {
                        class: lm.class.clone(),
                        id: id(),
                        file: file(),
                    });
                }
                for (name, v) in [("x", Some(lm.x)), ("y", Some(lm.y)), ("score", lm.score)] {
                    if v.is_some_and(|v| !v.is_finite()) {
                        return Err(non_finite(format!("landmark {i} ({}) {name}", lm.class)));
                    }
                }
                check_score(&|| format!("landmark {i} ({}) score", lm.class), lm.score)?;
            }
        }
        Ok(())
    }

    /// Checks what ground truth needs beyond [`validate`](Self::validate): at least one
    /// image, a garment in every image, no landmark written twice (the same class at the
    /// same point, which would be counted twice), and every coordinate within the image's
    /// frame widened by one side on every side where the image gives its frame (a label a
    /// little outside is a garment over the border; one a whole frame away is in another
    /// frame), within [`MAX_ABS_COORD_PX`] where it does not. Predicted coordinates are
    /// only required to be finite: an untrained or diverging model's box may lie far
    /// outside, and it is what the model said (training validates its predictions with
    /// these checks every epoch).
    pub fn validate_ground_truth(&self, source: &str) -> Result<(), EvalError> {
        self.validate(source)?;
        if self.images.is_empty() {
            return Err(EvalError::EmptyGroundTruth {
                file: source.to_string(),
            });
        }
        for image in &self.images {
            let range = match image.frame() {
                Some((w, h)) => [(-w, 2.0 * w), (-h, 2.0 * h)],
                None => [(-MAX_ABS_COORD_PX, MAX_ABS_COORD_PX); 2],
            };
            image.check_coordinates(range, source)?;
            let mut seen = HashSet::new();
            for lm in &image.landmarks {
                if !seen.insert((lm.class.as_str(), lm.x.to_bits(), lm.y.to_bits())) {
                    return Err(EvalError::DuplicateLandmark {
                        class: lm.class.clone(),
                        x: lm.x,
                        y: lm.y,
                        id: image.id.clone(),
                        file: source.to_string(),
                    });
                }
            }
        }
        match self.images.iter().find(|im| im.garment.is_none()) {
            Some(im) => Err(EvalError::MissingGtGarment {
                id: im.id.clone(),
                file: source.to_string(),
            }),
            None => Ok(()),
        }
    }

    /// Checks what predictions need beyond [`validate`](Self::validate) against the ground
    /// truth `gt`: the same classes (a prediction file without a taxonomy takes the ground
    /// truth's), every image id exists in `gt`, every landmark has a score, and where both
    /// files give an image's frame, it is the same frame.
    pub fn validate_predictions(&self, gt: &EvalSet, source: &str) -> Result<(), EvalError> {
        if let Some(own) = &self.taxonomy
            && let Some(reason) = own.mismatch(gt.taxonomy())
        {
            return Err(EvalError::TaxonomyMismatch {
                reason,
                file: source.to_string(),
            });
        }
        self.validate_in(gt.taxonomy(), source)?;
        let gt_images = gt.by_id();
        for image in &self.images {
            let Some(truth) = gt_images.get(image.id.as_str()) else {
                return Err(EvalError::ImageNotInGt {
                    id: image.id.clone(),
                    file: source.to_string(),
                });
            };
            if let (Some(pred), Some(truth)) = (image.frame(), truth.frame())
                && pred != truth
            {
                return Err(EvalError::FrameMismatch {
                    prediction: pred,
                    ground_truth: truth,
                    id: image.id.clone(),
                    file: source.to_string(),
                });
            }
            if let Some((index, lm)) = image
                .landmarks
                .iter()
                .enumerate()
                .find(|(_, lm)| lm.score.is_none())
            {
                return Err(EvalError::MissingLandmarkScore {
                    index,
                    class: lm.class.clone(),
                    id: image.id.clone(),
                    file: source.to_string(),
                });
            }
        }
        Ok(())
    }

    /// The images indexed by id (ids are unique after validation).
    pub fn by_id(&self) -> HashMap<&str, &ImageRecord> {
        self.images.iter().map(|im| (im.id.as_str(), im)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = "/x/pred.json";

    fn err(text: &str) -> String {
        EvalSet::from_json_str(text, FILE).unwrap_err().to_string()
    }

    #[test]
    fn parses_the_documented_shape() {
        let set = EvalSet::from_json_str(
            r#"{"images":[{"id":"cloA00023",
                "garment":{"class":"pants","box":[1,2,30,40],"score":0.93},
                "landmarks":[{"class":"crotch","x":101.5,"y":88.0,"score":0.81}]},
               {"id":"b"}]}"#,
            FILE,
        )
        .unwrap();
        assert_eq!(set.images.len(), 2);
        let g = set.images[0].garment.as_ref().unwrap();
        assert_eq!(
            (g.class.as_str(), g.r#box, g.score),
            ("pants", [1.0, 2.0, 30.0, 40.0], Some(0.93))
        );
        assert_eq!(set.images[0].landmarks[0].x, 101.5);
        assert!(set.images[1].garment.is_none() && set.images[1].landmarks.is_empty());
    }

    #[test]
    fn serialises_without_absent_fields_and_reads_back() {
        let set = EvalSet {
            decoding: None,
            images: vec![ImageRecord {
                id: "a".into(),
                width_px: None,
                height_px: None,
                garment: Some(GarmentRecord {
                    class: "towel".into(),
                    r#box: [0.0, 0.0, 1.0, 1.0],
                    score: None,
                }),
                landmarks: vec![],
            }],
            taxonomy: None,
        };
        let text = serde_json::to_string(&set).unwrap();
        assert_eq!(
            text,
            r#"{"images":[{"id":"a","garment":{"class":"towel","box":[0.0,0.0,1.0,1.0]},"landmarks":[]}]}"#
        );
        assert_eq!(EvalSet::from_json_str(&text, FILE).unwrap(), set);
    }

    #[test]
    fn unknown_classes_name_class_image_and_file() {
        assert_eq!(
            err(r#"{"images":[{"id":"im7","garment":{"class":"sock","box":[0,0,1,1]}}]}"#),
            r#"unknown garment class "sock" in image "im7" in /x/pred.json"#
        );
        assert_eq!(
            err(r#"{"images":[{"id":"im8","landmarks":[{"class":"left-ear","x":1,"y":2}]}]}"#),
            r#"unknown landmark class "left-ear" in image "im8" in /x/pred.json"#
        );
    }

    #[test]
    fn duplicate_ids_are_rejected() {
        assert_eq!(
            err(r#"{"images":[{"id":"a"},{"id":"b"},{"id":"a"}]}"#),
            r#"duplicate image id "a" in /x/pred.json"#
        );
    }

    #[test]
    fn non_finite_and_inverted_values_are_rejected() {
        // JSON has no NaN literal, so build the set in code.
        let mut set = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","landmarks":[{"class":"crotch","x":1,"y":2,"score":0.5}]}]}"#,
            FILE,
        )
        .unwrap();
        set.images[0].landmarks[0].y = f64::NAN;
        assert_eq!(
            set.validate(FILE).unwrap_err().to_string(),
            r#"landmark 0 (crotch) y is not a finite number in image "a" in /x/pred.json"#
        );
        set.images[0].landmarks[0].y = 2.0;
        set.images[0].garment = Some(GarmentRecord {
            class: "polo".into(),
            r#box: [0.0, f64::INFINITY, 1.0, 1.0],
            score: None,
        });
        assert!(
            set.validate(FILE)
                .unwrap_err()
                .to_string()
                .starts_with("garment box is not a finite")
        );
        // A literal too large for f64 is a JSON error, not an infinity.
        assert!(
            err(r#"{"images":[{"id":"a","landmarks":[{"class":"crotch","x":1e999,"y":2}]}]}"#)
                .starts_with("malformed json in /x/pred.json")
        );
        assert!(
            err(r#"{"images":[{"id":"a","garment":{"class":"polo","box":[5,0,1,1]}}]}"#)
                .contains("x2 < x1")
        );
    }

    #[test]
    fn malformed_json_and_unknown_keys_name_the_file() {
        assert_eq!(
            err(r#"{"images":[{"id":"a",}]}"#),
            "malformed json in /x/pred.json"
        );
        assert_eq!(
            err(r#"{"images":[{"id":"a","scores":[]}]}"#),
            "malformed json in /x/pred.json"
        );
        let e = EvalSet::from_json_str(r#"{"images":[{"id":"a","scores":[]}]}"#, FILE).unwrap_err();
        let cause = std::error::Error::source(&e).unwrap().to_string();
        assert!(cause.contains("unknown field `scores`"), "{cause}");
    }

    #[test]
    fn ground_truth_needs_images_and_garments() {
        let empty = EvalSet::default();
        assert_eq!(
            empty
                .validate_ground_truth("gt.json")
                .unwrap_err()
                .to_string(),
            "the ground truth has no images in gt.json"
        );
        let no_garment = EvalSet::from_json_str(r#"{"images":[{"id":"a"}]}"#, "gt.json").unwrap();
        assert_eq!(
            no_garment
                .validate_ground_truth("gt.json")
                .unwrap_err()
                .to_string(),
            r#"ground-truth image "a" has no garment in gt.json"#
        );
    }

    #[test]
    fn predictions_must_refer_to_gt_images_and_carry_scores() {
        let gt = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","garment":{"class":"polo","box":[0,0,1,1]}}]}"#,
            "gt.json",
        )
        .unwrap();
        let stray = EvalSet::from_json_str(r#"{"images":[{"id":"zz"}]}"#, FILE).unwrap();
        assert_eq!(
            stray
                .validate_predictions(&gt, FILE)
                .unwrap_err()
                .to_string(),
            r#"prediction for image "zz" which is not in the ground truth in /x/pred.json"#
        );
        let unscored = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","landmarks":[{"class":"crotch","x":1,"y":2}]}]}"#,
            FILE,
        )
        .unwrap();
        assert_eq!(
            unscored
                .validate_predictions(&gt, FILE)
                .unwrap_err()
                .to_string(),
            r#"predicted landmark 0 (crotch) has no score in image "a" in /x/pred.json"#
        );
    }

    /// One 224 x 224 px ground-truth image `a` with a landmark at (`x`, 10).
    fn gt_at(x: f64) -> Result<(), String> {
        let text = format!(
            r#"{{"images":[{{"id":"a","width_px":224,"height_px":224,
                "garment":{{"class":"polo","box":[0,0,100,100]}},
                "landmarks":[{{"class":"crotch","x":{x},"y":10}}]}}]}}"#
        );
        let set = EvalSet::from_json_str(&text, "gt.json").map_err(|e| e.to_string())?;
        set.validate_ground_truth("gt.json")
            .map_err(|e| e.to_string())
    }

    #[test]
    fn ground_truth_lies_in_its_frame_widened_by_one_side() {
        // A 224-px frame accepts x in [-224, 2 * 224 = 448]: a label 10 px over the border
        // is a garment over it; 450 px is in another frame.
        assert_eq!(gt_at(-10.0), Ok(()));
        assert_eq!(gt_at(448.0), Ok(()));
        assert_eq!(
            gt_at(450.0).unwrap_err(),
            r#"landmark 0 (crotch) x is 450, outside the plausible range [-224, 448] in image "a" in gt.json"#
        );
        assert!(gt_at(-225.0).unwrap_err().contains("x is -225"));
    }

    #[test]
    fn frames_must_be_whole_and_plausible() {
        assert_eq!(
            err(r#"{"images":[{"id":"a","width_px":224}]}"#),
            r#"image frame width_px 224 and height_px absent (give both or neither) in image "a" in /x/pred.json"#
        );
        assert!(
            err(r#"{"images":[{"id":"a","width_px":0,"height_px":224}]}"#)
                .contains("image frame 0 x 224 px (each side must be in (0, 100000])")
        );
    }

    #[test]
    fn scores_are_probabilities_and_coordinates_are_bounded() {
        let scored = |score: f64| {
            format!(
                r#"{{"images":[{{"id":"a","landmarks":[{{"class":"crotch","x":1,"y":2,"score":{score}}}]}}]}}"#
            )
        };
        assert!(EvalSet::from_json_str(&scored(1.0), FILE).is_ok());
        assert_eq!(
            err(&scored(1.5)),
            r#"landmark 0 (crotch) score is 1.5, outside the plausible range [0, 1] in image "a" in /x/pred.json"#
        );
        assert!(err(&scored(-0.1)).contains("score is -0.1"));
        // A prediction far outside its frame is what an untrained model says: accepted.
        let far = |x: f64| {
            format!(
                r#"{{"images":[{{"id":"a","width_px":224,"height_px":224,
                "garment":{{"class":"polo","box":[0,0,{x},10],"score":0.5}}}}]}}"#
            )
        };
        assert!(EvalSet::from_json_str(&far(1e6), FILE).is_ok());
        // Ground truth without a frame is held to MAX_ABS_COORD_PX: a million pixels is no
        // image's coordinate.
        let gt = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","garment":{"class":"polo","box":[0,0,1000000,10]}}]}"#,
            "gt.json",
        )
        .unwrap();
        assert!(
            gt.validate_ground_truth("gt.json")
                .unwrap_err()
                .to_string()
                .contains("garment box coordinate 2 is 1000000")
        );
    }

    #[test]
    fn a_ground_truth_landmark_written_twice_is_refused() {
        let set = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","garment":{"class":"polo","box":[0,0,1,1]},
                "landmarks":[{"class":"crotch","x":1,"y":2},{"class":"crotch","x":1,"y":2}]}]}"#,
            "gt.json",
        )
        .unwrap();
        assert_eq!(
            set.validate_ground_truth("gt.json")
                .unwrap_err()
                .to_string(),
            r#"ground-truth landmark crotch at (1, 2) is written twice in image "a" in gt.json"#
        );
        // The same point of two classes (or the same class at two points) is fine.
        let set = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","garment":{"class":"polo","box":[0,0,1,1]},
                "landmarks":[{"class":"crotch","x":1,"y":2},{"class":"crotch","x":1,"y":3}]}]}"#,
            "gt.json",
        )
        .unwrap();
        assert!(set.validate_ground_truth("gt.json").is_ok());
    }

    #[test]
    fn predictions_in_another_frame_than_the_ground_truth_are_refused() {
        let gt = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","width_px":224,"height_px":224,
                "garment":{"class":"polo","box":[0,0,1,1]}}]}"#,
            "gt.json",
        )
        .unwrap();
        // Predictions of `garm predict` on the source photo are in its pixels, not in the
        // 224 frame of `garm export --gt`.
        let pred = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","width_px":1280,"height_px":1024}]}"#,
            FILE,
        )
        .unwrap();
        assert_eq!(
            pred.validate_predictions(&gt, FILE)
                .unwrap_err()
                .to_string(),
            r#"predictions are in a 1280 x 1024 px frame but the ground truth is in 224 x 224 px in image "a" in /x/pred.json"#
        );
        let same = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","width_px":224,"height_px":224}]}"#,
            FILE,
        )
        .unwrap();
        assert!(same.validate_predictions(&gt, FILE).is_ok());
    }

    /// Seeded truncations and byte flips of a valid prediction file: each one parses (a
    /// flip inside a number can still be valid) and then scores, or fails with an error
    /// naming the file, never a panic.
    #[test]
    fn damaged_files_give_clean_errors_never_panics() {
        use rand::{Rng, SeedableRng};
        let gt_text = r#"{"images":[{"id":"cloA00023",
            "garment":{"class":"pants","box":[1,2,30,40]},
            "landmarks":[{"class":"crotch","x":10.5,"y":8.0},{"class":"fold_1","x":3,"y":4}]},
           {"id":"cloA00024","garment":{"class":"towel","box":[0,0,9,9]}}]}"#;
        let gt = EvalSet::from_json_str(gt_text, "/x/gt.json").unwrap();
        gt.validate_ground_truth("/x/gt.json").unwrap();
        let valid = r#"{"images":[{"id":"cloA00023",
            "garment":{"class":"pants","box":[1,2,30,40],"score":0.93},
            "landmarks":[{"class":"crotch","x":101.5,"y":88.0,"score":0.81},
                         {"class":"fold_1","x":3.5,"y":4.0,"score":0.5}]},
           {"id":"cloA00024","garment":{"class":"towel","box":[0,0,9,9],"score":0.5}}]}"#
            .as_bytes();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xe7a1);
        let mut refused = 0;
        for case in 0..48 {
            let mut bytes = valid.to_vec();
            let what = if case % 2 == 0 {
                let cut = rng.random_range(0..bytes.len());
                bytes.truncate(cut);
                format!("cut at {cut}")
            } else {
                let at = rng.random_range(0..bytes.len());
                let mask = rng.random_range(1..=255u8);
                bytes[at] ^= mask;
                format!("byte {at} xor {mask:#04x}")
            };
            let outcome = std::panic::catch_unwind(|| {
                let text = String::from_utf8_lossy(&bytes);
                EvalSet::from_json_str(&text, FILE).and_then(|pred| {
                    pred.validate_predictions(&gt, FILE)?;
                    crate::evaluate(&gt, &pred, &crate::EvalConfig::paper())
                })
            });
            match outcome {
                Err(_) => panic!("case {case} ({what}): the eval reader panicked"),
                Ok(Ok(_)) => {}
                Ok(Err(e)) => {
                    refused += 1;
                    let msg = e.to_string();
                    assert!(
                        msg.contains(FILE),
                        "case {case} ({what}): {msg:?} names no file"
                    );
                }
            }
        }
        assert!(
            refused >= 24,
            "only {refused} of 48 damaged files were refused"
        );
    }
}
