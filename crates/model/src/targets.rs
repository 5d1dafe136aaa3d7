//! Training targets of the landmark detector: which anchor is positive for which
//! landmark class, which is background, which is ignored, and the loss mask.
//!
//! Rules (DESIGN.md section 3, with the tie-breaks this crate chose):
//!
//! 1. Every landmark becomes a `b x b` box centred on its point.
//! 2. For each anchor, its best landmark is the one with the highest IoU (ties: the
//!    landmark that comes first in the sample's polygon order). IoU >= 0.7: the anchor
//!    is positive for that landmark's class. IoU < 0.3: background. Otherwise: ignored.
//! 3. Every landmark's best anchor (highest IoU; ties: lowest cell index, row-major) is
//!    made positive for it even when the IoU is below 0.7. When two landmarks want the same
//!    anchor, the landmark with the higher IoU with that anchor wins (ties: first in
//!    polygon order); the loser falls back to its next best anchor that is not already
//!    forced, so that every landmark keeps one positive anchor when the grid allows.
//!    Forced positives override rule 2.
//! 4. The mask keeps every positive anchor plus `n_background` background anchors drawn
//!    without replacement from a generator the caller seeds (deterministic per sample).
//! 5. Offsets are regressed only on positive anchors (background offsets have no target).

use rand::Rng;
use rand::seq::index::sample;

use crate::anchors::{AnchorGrid, iou};

/// IoU at or above which an anchor is positive.
pub const POSITIVE_IOU: f32 = 0.7;
/// IoU below which an anchor is background.
pub const BACKGROUND_IOU: f32 = 0.3;

/// One landmark in the network input frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLandmark {
    /// Landmark class id, 1..=n_landmarks.
    pub class_id: usize,
    /// Point in input pixels.
    pub x_px: f32,
    /// Point in input pixels.
    pub y_px: f32,
}

/// Per-anchor assignment state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnchorLabel {
    /// Background (class 0).
    Background,
    /// Neither positive nor background: left out of every loss.
    Ignored,
    /// Positive for the landmark at this index of the input slice.
    Positive(usize),
}

/// Targets of one image, flattened row-major over the `G x G` cells.
#[derive(Debug, Clone, PartialEq)]
pub struct AnchorTargets {
    /// Label of each cell.
    pub labels: Vec<AnchorLabel>,
    /// Class id per cell (0 for background and ignored cells).
    pub class_ids: Vec<i64>,
    /// 1 where the classification loss looks at the cell (positives + sampled background).
    pub cls_mask: Vec<f32>,
    /// Offset target per cell in box units, `[dx, dy]` (0 where not positive).
    pub offsets: Vec<[f32; 2]>,
    /// 1 on positive cells: where the offset loss looks.
    pub offset_mask: Vec<f32>,
}

/// Assigns anchors to landmarks for one image and samples the background part of the mask.
pub fn assign(
    grid: &AnchorGrid,
    landmarks: &[InputLandmark],
    n_background: usize,
    rng: &mut impl Rng,
) -> AnchorTargets {
    let n = grid.len();
    let g = grid.grid;
    let boxes: Vec<[f32; 4]> = landmarks
        .iter()
        .map(|l| grid.landmark_box_px(l.x_px, l.y_px))
        .collect();
    // ious[cell][landmark]
    let ious: Vec<Vec<f32>> = (0..n)
        .map(|cell| {
            let a = grid.anchor_box_px(cell / g, cell % g);
            boxes.iter().map(|b| iou(a, *b)).collect()
        })
        .collect();

    // Rule 2: thresholds on each anchor's best landmark.
    let mut labels: Vec<AnchorLabel> = ious
        .iter()
        .map(|row| {
            let best =
                row.iter()
                    .enumerate()
                    .fold(None::<(usize, f32)>, |acc, (k, &v)| match acc {
                        Some((_, bv)) if bv >= v => acc,
                        _ => Some((k, v)),
                    });
            match best {
                Some((k, v)) if v >= POSITIVE_IOU => AnchorLabel::Positive(k),
                Some((_, v)) if v >= BACKGROUND_IOU => AnchorLabel::Ignored,
                _ => AnchorLabel::Background,
            }
        })
        .collect();

    // Rule 3: forced best anchors. Landmarks claim anchors in order of decreasing IoU
    // (stable: polygon order, then cell order), each landmark at most once.
    let mut claims: Vec<(usize, usize, f32)> = Vec::new(); // (landmark, cell, iou)
    for (cell, row) in ious.iter().enumerate() {
        for (k, &v) in row.iter().enumerate() {
            if v > 0.0 {
                claims.push((k, cell, v));
            }
        }
    }
    claims.sort_by(|a, b| b.2.total_cmp(&a.2).then(a.0.cmp(&b.0)).then(a.1.cmp(&b.1)));
    let mut forced_cell = vec![false; n];
    let mut landmark_done = vec![false; landmarks.len()];
    for (k, cell, _) in claims {
        if landmark_done[k] || forced_cell[cell] {
            continue;
        }
        landmark_done[k] = true;
        forced_cell[cell] = true;
        labels[cell] = AnchorLabel::Positive(k);
    }

    let mut class_ids = vec![0i64; n];
    let mut cls_mask = vec![0f32; n];
    let mut offsets = vec![[0f32; 2]; n];
    let mut offset_mask = vec![0f32; n];
    let mut background = Vec::new();
    for (cell, label) in labels.iter().enumerate() {
        match *label {
            AnchorLabel::Positive(k) => {
                let l = landmarks[k];
                class_ids[cell] = l.class_id as i64;
                cls_mask[cell] = 1.0;
                offsets[cell] = grid.encode(cell / g, cell % g, l.x_px, l.y_px);
                offset_mask[cell] = 1.0;
            }
            AnchorLabel::Background => background.push(cell),
            AnchorLabel::Ignored => {}
        }
    }
    // Rule 4: background sample.
    let take = n_background.min(background.len());
    for i in sample(rng, background.len(), take) {
        cls_mask[background[i]] = 1.0;
    }
    AnchorTargets {
        labels,
        class_ids,
        cls_mask,
        offsets,
        offset_mask,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn grid() -> AnchorGrid {
        AnchorGrid::new(224, 16, 26.0).unwrap()
    }

    #[test]
    fn landmark_on_an_anchor_centre_is_positive_and_neighbours_background() {
        // Landmark at the centre of cell (2, 3): (67, 49). Its box equals the anchor: IoU 1.
        // The neighbouring anchor (2, 4) is shifted by 18 px: inter 8*26 = 208,
        // union 1352 - 208 = 1144, IoU 0.18 < 0.3 -> background.
        let lm = [InputLandmark {
            class_id: 5,
            x_px: 67.0,
            y_px: 49.0,
        }];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let t = assign(&grid(), &lm, 10, &mut rng);
        let cell = 2 * 12 + 3;
        assert_eq!(t.labels[cell], AnchorLabel::Positive(0));
        assert_eq!(t.class_ids[cell], 5);
        assert_eq!(t.offsets[cell], [0.0, 0.0]);
        assert_eq!(t.labels[cell + 1], AnchorLabel::Background);
        // 1 positive + 10 background in the mask, 143 background cells to draw from.
        assert_eq!(t.cls_mask.iter().sum::<f32>(), 11.0);
        assert_eq!(t.offset_mask.iter().sum::<f32>(), 1.0);
    }

    #[test]
    fn forced_positive_below_threshold_and_ignored_band() {
        // Landmark at (76, 49): 9 px right of the centre of cell (2, 3) and 9 px left of
        // cell (2, 4)'s centre (85, 49). Both anchors: inter 17*26 = 442,
        // union 1352 - 442 = 910, IoU 0.486: in the ignored band [0.3, 0.7).
        // The tie goes to the lower cell index, (2, 3), forced positive.
        let lm = [InputLandmark {
            class_id: 3,
            x_px: 76.0,
            y_px: 49.0,
        }];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let t = assign(&grid(), &lm, 0, &mut rng);
        let c = 2 * 12 + 3;
        assert_eq!(t.labels[c], AnchorLabel::Positive(0));
        assert_eq!(t.labels[c + 1], AnchorLabel::Ignored);
        // Offset (76 - 67) / 26 in box units.
        assert!((t.offsets[c][0] - 9.0 / 26.0).abs() < 1e-6);
        assert_eq!(t.cls_mask[c + 1], 0.0);
        assert_eq!(t.cls_mask.iter().sum::<f32>(), 1.0); // no background requested
    }

    #[test]
    fn two_landmarks_on_one_anchor_keep_one_positive_each() {
        // Both near the centre of cell (5, 5) = (103, 103); the first is 2 px off
        // (IoU (24*26)/(1352-624) = 0.857), the second exactly on it (IoU 1): the second
        // wins the cell, the first falls back to its next best anchor.
        let lm = [
            InputLandmark {
                class_id: 1,
                x_px: 105.0,
                y_px: 103.0,
            },
            InputLandmark {
                class_id: 2,
                x_px: 103.0,
                y_px: 103.0,
            },
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let t = assign(&grid(), &lm, 0, &mut rng);
        let c = 5 * 12 + 5;
        assert_eq!(t.labels[c], AnchorLabel::Positive(1));
        // Next best for landmark 0 is cell (5, 6), centre 121: 16 px away, IoU 10*26/(1352-260) = 0.238.
        assert_eq!(t.labels[c + 1], AnchorLabel::Positive(0));
        assert_eq!(t.class_ids[c + 1], 1);
    }

    #[test]
    fn background_sample_is_seeded() {
        let lm = [InputLandmark {
            class_id: 1,
            x_px: 50.0,
            y_px: 50.0,
        }];
        let a = assign(&grid(), &lm, 10, &mut ChaCha8Rng::seed_from_u64(7));
        let b = assign(&grid(), &lm, 10, &mut ChaCha8Rng::seed_from_u64(7));
        let c = assign(&grid(), &lm, 10, &mut ChaCha8Rng::seed_from_u64(8));
        assert_eq!(a.cls_mask, b.cls_mask);
        assert_ne!(a.cls_mask, c.cls_mask);
    }
}
