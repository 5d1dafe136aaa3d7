//! Anchor geometry of the landmark detector: one square anchor per grid cell.
//!
//! For an input of side `S` pixels and a landmark box of side `b`, the detector's map
//! (stride `r`: 16 for `conv4_x` as in the paper, 8 for `conv3_x`) is `S/r` wide and the
//! valid 3x3 convolution leaves a grid of `G = S/r - 2` cells. Anchors are spread evenly so that the first touches the top-left
//! corner and the last the bottom-right: stride `(S - b) / (G - 1)`. For `S = 224`,
//! `b = 26`: `G = 12`, stride 18 (the paper's values).
//!
//! Cell `(row i, col j)` has its anchor's top-left corner at `(stride*j, stride*i)` and
//! its centre at `(stride*j + b/2, stride*i + b/2)`. The detector regresses the offset of
//! the landmark from that centre **in units of `b`**; decoding gives
//! `point = anchor top-left + b/2 + b * offset`, which is the paper's
//! `anchor top-left + offset + 13` with the offset in pixels.

use serde::{Deserialize, Serialize};

/// The anchor grid of one input size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnchorGrid {
    /// Input side in pixels.
    pub image_size_px: f32,
    /// Anchor (and landmark box) side in pixels.
    pub box_px: f32,
    /// Cells per side.
    pub grid: usize,
    /// Distance between neighbouring anchors in pixels.
    pub stride_px: f32,
}

impl AnchorGrid {
    /// The grid for an input of `image_size` pixels, a detector map of stride
    /// `feature_stride` input pixels and a landmark box of `box_px`.
    ///
    /// Returns `None` when the grid would have fewer than two cells per side.
    pub fn new(image_size: usize, feature_stride: usize, box_px: f32) -> Option<Self> {
        if feature_stride == 0 {
            return None;
        }
        let grid = (image_size / feature_stride).checked_sub(2)?;
        if grid < 2 || box_px <= 0.0 || box_px >= image_size as f32 {
            return None;
        }
        let stride_px = (image_size as f32 - box_px) / (grid - 1) as f32;
        Some(Self {
            image_size_px: image_size as f32,
            box_px,
            grid,
            stride_px,
        })
    }

    /// Number of anchors, `G * G`.
    pub fn len(&self) -> usize {
        self.grid * self.grid
    }

    /// Always false: a grid has at least four cells.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Centre of the anchor of cell `(row, col)` in input pixels, `(x, y)`.
    pub fn centre_px(&self, row: usize, col: usize) -> (f32, f32) {
        let half = self.box_px / 2.0;
        (
            self.stride_px * col as f32 + half,
            self.stride_px * row as f32 + half,
        )
    }

    /// Anchor box of cell `(row, col)` as `[x1, y1, x2, y2]` in input pixels.
    pub fn anchor_box_px(&self, row: usize, col: usize) -> [f32; 4] {
        let x1 = self.stride_px * col as f32;
        let y1 = self.stride_px * row as f32;
        [x1, y1, x1 + self.box_px, y1 + self.box_px]
    }

    /// The image point of cell `(row, col)` shifted by `offset_box` (in units of the box side).
    pub fn decode(&self, row: usize, col: usize, offset_box: [f32; 2]) -> (f32, f32) {
        let (cx, cy) = self.centre_px(row, col);
        (
            cx + offset_box[0] * self.box_px,
            cy + offset_box[1] * self.box_px,
        )
    }

    /// The offset (in units of the box side) that [`decode`](Self::decode) maps back onto
    /// `(x_px, y_px)` from cell `(row, col)`.
    pub fn encode(&self, row: usize, col: usize, x_px: f32, y_px: f32) -> [f32; 2] {
        let (cx, cy) = self.centre_px(row, col);
        [(x_px - cx) / self.box_px, (y_px - cy) / self.box_px]
    }

    /// The box of side `box_px` centred on a landmark point.
    pub fn landmark_box_px(&self, x_px: f32, y_px: f32) -> [f32; 4] {
        let half = self.box_px / 2.0;
        [x_px - half, y_px - half, x_px + half, y_px + half]
    }
}

/// Intersection over union of two `[x1, y1, x2, y2]` boxes (continuous, no +1): the
/// metric crate's definition, so that targets and evaluation agree on what overlap means.
pub fn iou(a: [f32; 4], b: [f32; 4]) -> f32 {
    garm_eval::iou(a.map(f64::from), b.map(f64::from)) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_geometry_at_224() {
        // G = 224/16 - 2 = 12; stride = (224 - 26) / 11 = 18.
        let g = AnchorGrid::new(224, 16, 26.0).unwrap();
        assert_eq!(g.grid, 12);
        assert_eq!(g.stride_px, 18.0);
        assert_eq!(g.anchor_box_px(0, 0), [0.0, 0.0, 26.0, 26.0]);
        // The last anchor ends exactly at the image border: 18*11 + 26 = 224.
        assert_eq!(g.anchor_box_px(11, 11), [198.0, 198.0, 224.0, 224.0]);
        // Cell (row 2, col 3): top-left (54, 36), centre (67, 49).
        assert_eq!(g.centre_px(2, 3), (67.0, 49.0));
    }

    #[test]
    fn geometry_at_128() {
        // G = 128/16 - 2 = 6; stride = (128 - 26) / 5 = 20.4.
        let g = AnchorGrid::new(128, 16, 26.0).unwrap();
        assert_eq!(g.grid, 6);
        assert!((g.stride_px - 20.4).abs() < 1e-6);
        let last = g.anchor_box_px(5, 5);
        assert!((last[2] - 128.0).abs() < 1e-4);
    }

    #[test]
    fn geometry_at_128_on_the_stride_8_map() {
        // G = 128/8 - 2 = 14; with the paper's box in this frame, b = 26 * 128/224 = 14.857,
        // stride = (128 - 14.857) / 13 = 8.703 (15.23 px in the 224 frame, the paper: 18).
        let b = 26.0 * 128.0 / 224.0;
        let g = AnchorGrid::new(128, 8, b).unwrap();
        assert_eq!(g.grid, 14);
        assert!((g.stride_px - (128.0 - b) / 13.0).abs() < 1e-5);
        assert!((g.stride_px - 8.7033).abs() < 1e-3);
        assert!((g.anchor_box_px(13, 13)[2] - 128.0).abs() < 1e-4);
        assert!(AnchorGrid::new(128, 0, b).is_none());
    }

    #[test]
    fn too_small_inputs_have_no_grid() {
        assert!(AnchorGrid::new(32, 16, 26.0).is_none()); // 32/16 - 2 = 0
        assert!(AnchorGrid::new(48, 16, 26.0).is_none()); // 1 cell
    }

    #[test]
    fn decode_inverts_encode() {
        let g = AnchorGrid::new(224, 16, 26.0).unwrap();
        // Offset (0.5, -0.25) box units from centre (67, 49): (67 + 13, 49 - 6.5).
        assert_eq!(g.decode(2, 3, [0.5, -0.25]), (80.0, 42.5));
        assert_eq!(g.encode(2, 3, 80.0, 42.5), [0.5, -0.25]);
    }

    #[test]
    fn iou_of_shifted_squares() {
        // Two 26x26 squares shifted by 13 in x: inter 13*26 = 338, union 2*676 - 338 = 1014.
        let v = iou([0.0, 0.0, 26.0, 26.0], [13.0, 0.0, 39.0, 26.0]);
        assert!((v - 338.0 / 1014.0).abs() < 1e-6);
        assert_eq!(iou([0.0, 0.0, 1.0, 1.0], [1.0, 0.0, 2.0, 1.0]), 0.0);
    }
}
