//! Metrics of the GarmNet paper, computed from plain JSON files so that predictions of any
//! model can be scored: garment classification error, classification + localization error,
//! landmark average precision (per class and mean, 11-point and all-point), PCK and the
//! number of duplicate landmarks.
//!
//! This crate does not link burn. The training loop and the report call these functions;
//! nothing else in the workspace computes a metric.
//!
//! # Input
//!
//! Ground truth and predictions have the same shape ([`EvalSet`]), with coordinates in
//! pixels of one common frame:
//!
//! ```json
//! {"images": [
//!   {"id": "cloA00023",
//!    "garment": {"class": "pants", "box": [x1, y1, x2, y2], "score": 0.93},
//!    "landmarks": [{"class": "crotch", "x": 101.5, "y": 88.0, "score": 0.81}]}
//! ]}
//! ```
//!
//! * Class names are canonical (`garm_taxonomy::GARMENT_NAMES`, `LANDMARK_NAMES`); unknown
//!   keys, unknown classes, non-finite numbers, `x2 < x1` or `y2 < y1`, empty or duplicate
//!   image ids are errors naming the file and the image ([`EvalSet::validate`]).
//! * Ground truth: at least one image, each with a garment; scores are ignored
//!   ([`EvalSet::validate_ground_truth`]).
//! * Predictions: every image id must be in the ground truth; every landmark needs a
//!   score; the garment may be absent (it then counts as wrong) and its score is unused;
//!   a ground-truth image with no prediction entry counts as having no prediction
//!   ([`EvalSet::validate_predictions`]).
//!
//! # Definitions
//!
//! * **Boxes** are continuous `[x1, y1, x2, y2]` with area `(x2 - x1) * (y2 - y1)`, no
//!   "+1 pixel" convention; **IoU** is `|A ∩ B| / (|A| + |B| - |A ∩ B|)`, 0 for touching or
//!   disjoint boxes ([`iou::iou`]).
//! * **Classification error**: share of ground-truth images whose predicted garment class
//!   differs from the ground truth; a missing prediction counts as wrong.
//! * **Classification + localization error** (`cls_loc_error`): share of ground-truth
//!   images with the wrong class or a predicted box with IoU `< 0.5` against the
//!   ground-truth box ([`classification::garment_errors`]).
//! * **Landmark AP** per landmark class ([`matching::landmark_ap`]): every landmark, ground
//!   truth or predicted, is the `landmark_box` x `landmark_box` square centred on its point
//!   (26 px by default, the anchor size). All predictions of the class over all images are
//!   sorted by descending score (stable: equal scores keep the order of the prediction
//!   file, image by image, landmark by landmark). For each in turn take the ground-truth
//!   landmark of that class in the same image with the highest IoU, matched or not (the
//!   Pascal VOC devkit rule): if that IoU is `>= 0.5` and that landmark is not yet
//!   matched, the prediction is a true positive and the landmark becomes matched;
//!   otherwise it is a false positive, so a duplicate is a false positive
//!   ([`matching::voc_match`]). After the k-th prediction, precision = TP / k and
//!   recall = TP / (ground-truth landmarks of the class) ([`ap::precision_recall`]).
//!   * `ap_11pt` (VOC2007): the mean over the 11 recall thresholds t = 0, 0.1, ..., 1 of
//!     the maximum precision among points with recall `>= t`, 0 where there is none
//!     ([`ap::ap_11pt`]).
//!   * `ap_all` (VOC2010): the area under the monotone precision envelope: with sentinel
//!     points (recall 0, precision 0) in front and (recall 1, precision 0) at the end,
//!     each precision is replaced by the maximum precision at that or any later point, and
//!     the AP is the sum of (recall step) x (envelope precision after the step)
//!     ([`ap::ap_all`]).
//!   * A class with ground truth and no predictions has AP 0. A class with no ground truth
//!     in the set is left out of the `ap_*` maps and of the means.
//! * **mAP** (`map_11pt`, `map_all`): the mean of the per-class AP over the classes with
//!   ground truth; `null` when the ground truth has no landmarks.
//! * **PCK** at each threshold (0.05 and 0.1 by default, [`pck::pck`]): share of
//!   ground-truth landmarks for which the highest-scoring predicted landmark of the same
//!   class in the same image (the first in file order on ties) lies within Euclidean
//!   distance `threshold * max(w, h)` (inclusive), `w` and `h` being the width and height of
//!   that image's ground-truth garment box; no prediction of the class counts as a miss;
//!   `null` when the ground truth has no landmarks.
//! * **Duplicates** (`duplicates`, [`duplicates::duplicates`]): for each ground-truth image
//!   and landmark class, the predicted landmarks of that class in excess of
//!   `max(1, ground-truth landmarks of that class in that image)`, summed over images and
//!   classes (the allowance is the ground-truth count because `fold_1` and `fold_2`
//!   legitimately appear twice); `duplicates_per_image` is that sum divided by the number of
//!   ground-truth images. Every predicted landmark counts whatever its score: predictions
//!   are expected to be what the model kept after its own score threshold (the training
//!   loop passes the landmarks decoded above `score_threshold`).
//!
//! # Output
//!
//! [`evaluate`] returns [`Metrics`], which serialises (and `garm-eval --json` prints) as
//!
//! ```json
//! {"images": 300, "classification_error": 0.0, "cls_loc_error": 0.178,
//!  "map_11pt": 0.361, "map_all": 0.372,
//!  "ap_11pt": {"crotch": 0.343, "...": 0.0}, "ap_all": {"crotch": 0.351, "...": 0.0},
//!  "pck": {"0.05": 0.61, "0.1": 0.83}, "duplicates": 12, "duplicates_per_image": 0.04}
//! ```
//!
//! with the maps sorted by key; [`table::render`] prints the same as tables, the landmark
//! rows in the order of the paper's appendix.
//!
//! # The original protocol
//!
//! [`original`] scores the same predictions as the GarmNet authors' code did, defects
//! included (boxes as `[x, y, w, h]` read as corners; an mAP over anchors ranked by
//! confidence that compares offsets and swaps precision and recall), so that our figures
//! can be put beside the paper's like for like. Its mAP needs the per-anchor predictions
//! ([`original::AnchorSet`]); `garm-eval --protocol original` prints
//! [`original::OriginalMetrics`].

#![deny(missing_docs)]

pub mod ap;
pub mod classification;
pub mod duplicates;
mod error;
mod format;
pub mod iou;
pub mod matching;
mod metrics;
pub mod original;
pub mod pck;
pub mod read;
pub mod table;

pub use error::EvalError;
pub use format::{DecodingRecord, EvalSet, GarmentRecord, ImageRecord, LandmarkRecord};
pub use iou::iou;
pub use matching::ClassAp;
pub use metrics::{EvalConfig, Metrics, evaluate, pck_key};
