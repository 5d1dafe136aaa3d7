//! The original code's encoding of the ground truth onto the anchors
//! (`ground_truth_io.LossLoader.as_input`), as its mAP reads it.
//!
//! For every anchor, row-major:
//!
//! 1. its *nearest* landmark is the first, in the image's landmark order, with the
//!    largest IoU between the anchor and the landmark's box (`sorted(..., reverse=True)`
//!    is stable); landmark points are truncated to whole pixels first (the importer's
//!    `int(x / RS_FY)`), and a landmark's box is the `box_px` square centred on it;
//! 2. the anchor is positive for that landmark's class when the IoU is `>= 0.7`,
//!    background when it is `< 0.3`, neutral in between;
//! 3. its offset is that landmark box's top-left minus the anchor's top-left, pixels;
//! 4. for every landmark that is some anchor's nearest, the first anchor with the
//!    largest such IoU (strict `>` update) also gets the landmark's class when that IoU
//!    is below 0.7.
//!
//! The mAP then reads each anchor's class as the argmax of its one-hot row
//! (`np.argmax`, first maximum): a neutral anchor (all zeros) is background, and a
//! best anchor of step 4 that was already background (IoU `< 0.3`, so both the
//! background and the class entry are 1) stays background. Only a best anchor with IoU
//! in `[0.3, 0.7)` gains the class. With the paper's geometry (26-px boxes, stride 18)
//! a landmark between four anchors has IoU 0.27 with each, so some landmarks have no
//! anchor of their class at all.

use crate::original::anchors::AnchorGridSpec;
use crate::original::garment::corner_iou;

/// IoU from which an anchor is positive (`high_t`).
pub const POSITIVE_IOU: f64 = 0.7;
/// IoU below which an anchor is background (`low_t`).
pub const BACKGROUND_IOU: f64 = 0.3;

/// One anchor's encoded ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnchorTarget {
    /// Class as the mAP reads it (argmax of the row), 0 = background.
    pub class: usize,
    /// Offset of the nearest landmark's box top-left from the anchor's, pixels.
    pub offset_px: [f64; 2],
}

/// A ground-truth landmark: class id (1..) and point in the 224 frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtLandmark {
    /// Landmark class id, 1-based.
    pub class: usize,
    /// Horizontal position, pixels.
    pub x_px: f64,
    /// Vertical position, pixels.
    pub y_px: f64,
}

/// Encodes one image's landmarks (in their file order) onto the grid; see the module
/// documentation. Without landmarks every anchor is background with offset 0 (the
/// original would fail on such an image).
pub fn encode(landmarks: &[GtLandmark], grid: &AnchorGridSpec) -> Vec<AnchorTarget> {
    let d = grid.box_px;
    let points: Vec<(usize, f64, f64)> = landmarks
        .iter()
        .map(|l| (l.class, l.x_px.trunc(), l.y_px.trunc()))
        .collect();
    let boxes: Vec<[f64; 4]> = points
        .iter()
        .map(|&(_, x, y)| [x - d / 2.0, y - d / 2.0, x - d / 2.0 + d, y - d / 2.0 + d])
        .collect();
    let mut targets = Vec::with_capacity(grid.len());
    // Per landmark: (largest IoU with an anchor it is nearest to, that anchor, raw class).
    let mut best: Vec<Option<(f64, usize)>> = vec![None; points.len()];
    // Per anchor: the one-hot row's background and class entries, and the class.
    let mut rows: Vec<(bool, bool, usize)> = Vec::with_capacity(grid.len());
    for row in 0..grid.cells {
        for col in 0..grid.cells {
            let (ax, ay) = grid.top_left_px(row, col);
            let anchor = [ax, ay, ax + d, ay + d];
            if points.is_empty() {
                rows.push((true, false, 0));
                targets.push(AnchorTarget {
                    class: 0,
                    offset_px: [0.0, 0.0],
                });
                continue;
            }
            let (mut k, mut k_iou) = (0usize, f64::NEG_INFINITY);
            for (i, b) in boxes.iter().enumerate() {
                let v = corner_iou(*b, anchor);
                if v > k_iou {
                    (k, k_iou) = (i, v);
                }
            }
            let class = points[k].0;
            let (background, positive) = if k_iou >= POSITIVE_IOU {
                (false, true)
            } else if k_iou < BACKGROUND_IOU {
                (true, false)
            } else {
                (false, false)
            };
            let cell = targets.len();
            if best[k].is_none_or(|(v, _)| k_iou > v) {
                best[k] = Some((k_iou, cell));
            }
            rows.push((background, positive, class));
            targets.push(AnchorTarget {
                class: 0,
                offset_px: [boxes[k][0] - ax, boxes[k][1] - ay],
            });
        }
    }
    for (v, cell) in best.into_iter().flatten() {
        if v < POSITIVE_IOU {
            rows[cell].1 = true;
        }
    }
    for (t, (background, positive, class)) in targets.iter_mut().zip(rows) {
        // np.argmax of the row: background (index 0) wins a tie with the class entry.
        t.class = if positive && !background { class } else { 0 };
    }
    targets
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: AnchorGridSpec = AnchorGridSpec {
        cells: 12,
        stride_px: 18.0,
        box_px: 26.0,
    };

    fn lm(class: usize, x: f64, y: f64) -> GtLandmark {
        GtLandmark {
            class,
            x_px: x,
            y_px: y,
        }
    }

    #[test]
    fn a_landmark_on_an_anchor_centre_makes_it_positive() {
        // Anchor (row 2, col 3): top-left (54, 36), centre (67, 49). A landmark at
        // (67.9, 49.4) truncates to (67, 49): its box is the anchor, IoU 1 -> class 5,
        // offset (54 - 54, 36 - 36) = (0, 0). The neighbour (row 2, col 4) at x 72:
        // overlap (72..80) x (36..62) = 8 * 26 = 208, union 1352 - 208 = 1144,
        // IoU 0.18 < 0.3: background, offset (54 - 72, 0) = (-18, 0).
        let t = encode(&[lm(5, 67.9, 49.4)], &PAPER);
        assert_eq!(t.len(), 144);
        assert_eq!(
            t[2 * 12 + 3],
            AnchorTarget {
                class: 5,
                offset_px: [0.0, 0.0]
            }
        );
        assert_eq!(
            t[2 * 12 + 4],
            AnchorTarget {
                class: 0,
                offset_px: [-18.0, 0.0]
            }
        );
        assert_eq!(t.iter().filter(|a| a.class == 5).count(), 1);
    }

    #[test]
    fn a_landmark_between_four_anchors_has_no_anchor_of_its_class() {
        // Landmark (76, 58): 9 px from the centres (67, 49), (85, 49), (67, 67),
        // (85, 67) in both directions. IoU with each: (26 - 9)^2 = 289 over
        // 2 * 676 - 289 = 1063, 0.272 < 0.3: background. The best anchor (the first of
        // the four, row 2 col 3) gets the class entry too, but the row's argmax is
        // background, so the mAP sees no anchor of class 7 at all.
        let t = encode(&[lm(7, 76.0, 58.0)], &PAPER);
        assert!(t.iter().all(|a| a.class == 0));
        // Its offset still points at the landmark box: (76 - 13 - 54, 58 - 13 - 36).
        assert_eq!(t[2 * 12 + 3].offset_px, [9.0, 9.0]);
    }

    #[test]
    fn the_best_neutral_anchor_gains_the_class() {
        // Landmark (72, 49): 5 px right of centre (67, 49) and 13 left of (85, 49).
        // IoU with (row 2, col 3): 21 * 26 = 546 / (1352 - 546) = 0.677: neutral, the
        // best for this landmark, so it gets class 2. (row 2, col 4): 13 * 26 = 338 /
        // 1014 = 0.333: neutral and not the best: background as the mAP reads it.
        let t = encode(&[lm(2, 72.0, 49.0)], &PAPER);
        assert_eq!(t[2 * 12 + 3].class, 2);
        assert_eq!(t[2 * 12 + 4].class, 0);
        assert_eq!(t.iter().filter(|a| a.class == 2).count(), 1);
    }

    #[test]
    fn ties_go_to_the_first_landmark_and_the_first_anchor() {
        // Two landmarks at the same point (a fold's two ends drawn together): the
        // anchor takes the first one's class, 25.
        let t = encode(&[lm(25, 67.0, 49.0), lm(26, 67.0, 49.0)], &PAPER);
        assert_eq!(t[2 * 12 + 3].class, 25);
        assert!(t.iter().all(|a| a.class != 26));
    }
}
