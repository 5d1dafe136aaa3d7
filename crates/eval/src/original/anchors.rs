//! The per-anchor prediction file the original mAP needs (`garm export --anchors`).
//!
//! ```json
//! {"grid": {"cells": 12, "stride_px": 18.0, "box_px": 26.0},
//!  "images": [{"id": "cloA00023", "anchors": [[0, 0.97, -3.5, 1.25], ...]}]}
//! ```
//!
//! * `grid`: the anchor grid in the 224 frame: `cells` per side, the distance
//!   `stride_px` between neighbouring anchors, the anchor (and landmark box) side
//!   `box_px`. Cell `(row i, col j)` has its anchor's top-left corner at
//!   `(stride_px * j, stride_px * i)`.
//! * `anchors`: `cells * cells` entries in row-major cell order, each
//!   `[class, score, dx, dy]`: the argmax class of the cell's probabilities (0 is
//!   background, `1..=27` the landmark ids of `garm_taxonomy`), that largest
//!   probability (background included), and the predicted landmark box's offset in
//!   pixels: the top-left of the box minus the anchor's top-left, which is the decoded
//!   point minus the anchor's centre (the original's `landmarks_reg`).
//!
//! Every ground-truth image needs exactly one entry; classes, scores and offsets are
//! checked ([`AnchorSet::validate`]).

use std::collections::HashSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{EvalError, EvalSet};

/// The anchor grid in the 224 frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnchorGridSpec {
    /// Cells per side.
    pub cells: usize,
    /// Distance between neighbouring anchors, pixels.
    pub stride_px: f64,
    /// Side of an anchor and of a landmark's box, pixels (26 in the paper).
    pub box_px: f64,
}

/// The largest grid accepted (cells per side): far above any GarmNet grid (12-28).
pub const MAX_CELLS: usize = 256;

impl AnchorGridSpec {
    /// Top-left corner `(x, y)` of the anchor of cell `(row, col)`, pixels.
    pub fn top_left_px(&self, row: usize, col: usize) -> (f64, f64) {
        (self.stride_px * col as f64, self.stride_px * row as f64)
    }

    /// Number of anchors, `cells * cells`.
    pub fn len(&self) -> usize {
        self.cells * self.cells
    }

    /// Whether the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.cells == 0
    }
}

/// One anchor's prediction, `[class, score, dx, dy]` in the file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "AnchorTuple", into = "AnchorTuple")]
pub struct AnchorPrediction {
    /// Argmax class, 0 = background.
    pub class: usize,
    /// Its probability, the anchor's rank key.
    pub score: f64,
    /// Offset `(dx, dy)` of the predicted landmark box's top-left from the anchor's, px.
    pub offset_px: [f64; 2],
}

type AnchorTuple = (usize, f64, f64, f64);

impl From<AnchorTuple> for AnchorPrediction {
    fn from((class, score, dx, dy): AnchorTuple) -> Self {
        AnchorPrediction {
            class,
            score,
            offset_px: [dx, dy],
        }
    }
}

impl From<AnchorPrediction> for AnchorTuple {
    fn from(a: AnchorPrediction) -> Self {
        (a.class, a.score, a.offset_px[0], a.offset_px[1])
    }
}

/// One image's anchors, row-major.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnchorImage {
    /// Image id, as in the ground truth.
    pub id: String,
    /// `cells * cells` predictions in row-major cell order.
    pub anchors: Vec<AnchorPrediction>,
}

/// A per-anchor prediction file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnchorSet {
    /// The grid, 224 frame.
    pub grid: AnchorGridSpec,
    /// The images.
    pub images: Vec<AnchorImage>,
}

impl AnchorSet {
    /// Reads a JSON file and checks its shape ([`validate`](Self::validate) without a
    /// ground truth); errors name `path`.
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<AnchorSet, EvalError> {
        let path = path.as_ref();
        let text = crate::read::read_bounded(path, crate::read::MAX_INPUT_BYTES)?;
        let file = path.display().to_string();
        let set: AnchorSet = serde_json::from_str(&text).map_err(|source| EvalError::Json {
            file: file.clone(),
            source,
        })?;
        set.validate(None, &file)?;
        Ok(set)
    }

    /// Checks the grid (1..=[`MAX_CELLS`] cells, positive finite stride and box), every
    /// image (`cells * cells` anchors, class within `0..=n` for the `n` landmark classes of
    /// the ground truth's taxonomy, or of [`garm_taxonomy::MAX_CLASSES`], score in [0, 1],
    /// finite offsets, unique non-empty ids) and, with a ground truth, that the ids are
    /// exactly its images. `file` is named in the error.
    pub fn validate(&self, gt: Option<&EvalSet>, file: &str) -> Result<(), EvalError> {
        let bad = |id: &str, reason: String| EvalError::BadAnchors {
            id: id.to_string(),
            reason,
            file: file.to_string(),
        };
        let g = &self.grid;
        let positive = |v: f64| v.is_finite() && v > 0.0 && v <= crate::metrics::MAX_LANDMARK_BOX;
        if !(1..=MAX_CELLS).contains(&g.cells) || !positive(g.stride_px) || !positive(g.box_px) {
            return Err(bad(
                "",
                format!(
                    "the grid needs 1..={MAX_CELLS} cells and a positive finite stride and box, got {g:?}"
                ),
            ));
        }
        let n_landmarks = gt.map_or(garm_taxonomy::MAX_CLASSES, |g| g.taxonomy().n_landmarks());
        let mut seen = HashSet::new();
        for image in &self.images {
            if image.id.is_empty() || !seen.insert(image.id.as_str()) {
                return Err(bad(&image.id, "empty or repeated image id".into()));
            }
            if image.anchors.len() != g.len() {
                return Err(bad(
                    &image.id,
                    format!(
                        "{} anchors, the {} x {} grid has {}",
                        image.anchors.len(),
                        g.cells,
                        g.cells,
                        g.len()
                    ),
                ));
            }
            for (cell, a) in image.anchors.iter().enumerate() {
                if a.class > n_landmarks
                    || !(a.score.is_finite() && (0.0..=1.0).contains(&a.score))
                    || a.offset_px.iter().any(|v| !v.is_finite())
                {
                    return Err(bad(
                        &image.id,
                        format!(
                            "anchor {cell} is [{}, {}, {}, {}]: the class must be 0..={}, the score in [0, 1], the offsets finite",
                            a.class, a.score, a.offset_px[0], a.offset_px[1], n_landmarks
                        ),
                    ));
                }
            }
        }
        if let Some(gt) = gt {
            let gt_ids: HashSet<&str> = gt.images.iter().map(|im| im.id.as_str()).collect();
            if let Some(extra) = self
                .images
                .iter()
                .find(|im| !gt_ids.contains(im.id.as_str()))
            {
                return Err(bad(
                    &extra.id,
                    "the image is not in the ground truth".into(),
                ));
            }
            if let Some(missing) = gt.images.iter().find(|im| !seen.contains(im.id.as_str())) {
                return Err(bad(
                    &missing.id,
                    "the ground-truth image has no anchors (the original mAP ranks every image's anchors)".into(),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_shape_and_round_trips() {
        let text = r#"{"grid":{"cells":1,"stride_px":18.0,"box_px":26.0},
            "images":[{"id":"a","anchors":[[3,0.5,-2.0,1.5]]}]}"#;
        let set: AnchorSet = serde_json::from_str(text).unwrap();
        set.validate(None, "f").unwrap();
        assert_eq!(
            set.images[0].anchors[0],
            AnchorPrediction {
                class: 3,
                score: 0.5,
                offset_px: [-2.0, 1.5]
            }
        );
        let back: AnchorSet = serde_json::from_str(&serde_json::to_string(&set).unwrap()).unwrap();
        assert_eq!(back, set);
        assert_eq!(set.grid.top_left_px(2, 3), (54.0, 36.0));
    }

    #[test]
    fn bad_files_are_errors_naming_file_and_image() {
        let check = |text: &str| {
            let set: AnchorSet = serde_json::from_str(text).unwrap();
            set.validate(None, "/x/a.json").unwrap_err().to_string()
        };
        let e = check(
            r#"{"grid":{"cells":2,"stride_px":18,"box_px":26},"images":[{"id":"a","anchors":[[0,0.5,0,0]]}]}"#,
        );
        assert!(
            e.contains("1 anchors, the 2 x 2 grid has 4")
                && e.contains("\"a\"")
                && e.contains("/x/a.json"),
            "{e}"
        );
        // Without a ground truth the bound is the most classes a taxonomy may have (1000);
        // with one, its taxonomy's count (CTU's 27, below).
        let e = check(
            r#"{"grid":{"cells":1,"stride_px":18,"box_px":26},"images":[{"id":"a","anchors":[[1001,0.5,0,0]]}]}"#,
        );
        assert!(
            e.contains("anchor 0 is [1001") && e.contains("0..=1000"),
            "{e}"
        );
        let e = check(
            r#"{"grid":{"cells":1,"stride_px":18,"box_px":26},"images":[{"id":"a","anchors":[[1,1.5,0,0]]}]}"#,
        );
        assert!(e.contains("score in [0, 1]"), "{e}");
        let e = check(r#"{"grid":{"cells":0,"stride_px":18,"box_px":26},"images":[]}"#);
        assert!(e.contains("the grid needs"), "{e}");
        let e = check(
            r#"{"grid":{"cells":1,"stride_px":18,"box_px":26},"images":[{"id":"a","anchors":[[1,0.5,0,0]]},{"id":"a","anchors":[[1,0.5,0,0]]}]}"#,
        );
        assert!(e.contains("repeated"), "{e}");
        let gt = EvalSet::from_json_str(
            r#"{"images":[{"id":"a","garment":{"class":"pants","box":[0,0,1,1]}},{"id":"b","garment":{"class":"pants","box":[0,0,1,1]}}]}"#,
            "gt",
        )
        .unwrap();
        let set: AnchorSet = serde_json::from_str(
            r#"{"grid":{"cells":1,"stride_px":18,"box_px":26},"images":[{"id":"a","anchors":[[1,0.5,0,0]]}]}"#,
        )
        .unwrap();
        let e = set.validate(Some(&gt), "f").unwrap_err().to_string();
        assert!(e.contains("\"b\"") && e.contains("has no anchors"), "{e}");
        let ctu_28: AnchorSet = serde_json::from_str(
            r#"{"grid":{"cells":1,"stride_px":18,"box_px":26},"images":[{"id":"a","anchors":[[28,0.5,0,0]]}]}"#,
        )
        .unwrap();
        let e = ctu_28.validate(Some(&gt), "f").unwrap_err().to_string();
        assert!(e.contains("anchor 0 is [28") && e.contains("0..=27"), "{e}");
    }
}
