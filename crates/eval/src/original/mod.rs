//! The paper's numbers as the original code computed them: the second evaluation
//! protocol, beside the Pascal VOC one of the rest of this crate.
//!
//! The GarmNet paper's tables come from its authors' evaluation (`garmnet/test.py` ->
//! `lib/util/display.py` -> `lib/util/metrics.py`, `lib/util/math.py`), which differs
//! from Pascal VOC in ways that move the figures by tens of points. This module
//! reproduces it, defects included, so that our models can be scored like for like
//! with the paper. Every choice and the function it comes from is listed in the crate
//! README ("The original protocol").
//!
//! * [`garment::cls_loc_error`]: classification + localization error with the
//!   original's box handling: `[x, y, w, h]` boxes read as corners by the IoU.
//! * [`map::original_map`]: the landmark mAP over anchors ranked by confidence, with
//!   offsets compared instead of points and precision and recall swapped in the
//!   interpolation, over all landmark classes.
//! * [`anchors::AnchorSet`]: the per-anchor prediction file that mAP needs (what
//!   `garm export --anchors` writes), and [`targets::encode`] the original's encoding
//!   of the ground truth onto the anchors.
//!
//! Coordinates are in the paper frame: the input image scaled to 224 x 224 pixels,
//! where the original truncates the ground truth to whole pixels.

pub mod anchors;
pub mod garment;
pub mod map;
pub mod targets;

use serde::{Deserialize, Serialize};

pub use anchors::{AnchorGridSpec, AnchorImage, AnchorPrediction, AnchorSet};
pub use garment::cls_loc_error;
pub use map::{OriginalMap, original_map};

/// The original protocol's figures, as `garm-eval --protocol original --json` prints
/// them: `{"protocol": "original", "images", "classification_error", "cls_loc_error",
/// "map", "ap"}` (fractions in [0, 1]; `map` and `ap` only with an anchor file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OriginalMetrics {
    /// Always `"original"`.
    pub protocol: String,
    /// Number of ground-truth images.
    pub images: usize,
    /// Share of images with a wrong or missing garment class (the same as VOC's).
    pub classification_error: f64,
    /// [`garment::cls_loc_error`].
    pub cls_loc_error: f64,
    /// [`map::original_map`]'s mean over all landmark classes; `None` without anchors.
    pub map: Option<f64>,
    /// Its AP per landmark class (all classes, absent ones 0), sorted by name.
    #[serde(default)]
    pub ap: std::collections::BTreeMap<String, f64>,
}
