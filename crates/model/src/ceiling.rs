//! The detector's ceiling: the training targets decoded as if they were predictions.
//!
//! Every anchor that [`crate::targets::assign`] makes positive becomes a predicted landmark
//! of its target class at score 1, placed by its exact target offset; the garment is the
//! ground-truth class and box. Scored with `garm-eval` like a real model, this is the best
//! any model can reach with that anchor grid and landmark box: what is lost is lost to the
//! grid itself (a landmark whose anchors all went to closer landmarks is missed; a landmark
//! with a second anchor above the positive IoU gets a duplicate, a false positive).
//!
//! Only landmark positions are needed, so the images are never decoded.

use garm_data::bundle::Bundle;
use garm_data::sample::Split;
use garm_eval::Metrics;
use image::RgbImage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::anchors::AnchorGrid;
use crate::batch::InputSample;
use crate::config::GarmNetConfig;
use crate::decode::{LandmarkPrediction, Prediction};
use crate::targets::{AnchorLabel, assign};
use crate::train::data::with_image;
use crate::train::validate::score;

/// The ceiling of one configuration on one split, as `ceiling.json` stores it (the report
/// reads this format; see `crates/report/README.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ceiling {
    /// Profile name (the config file's stem, e.g. `quick`).
    pub profile: String,
    /// Network input side in pixels.
    pub image_size_px: usize,
    /// Anchor grid cells per side.
    pub grid: usize,
    /// Distance between anchors, input pixels.
    pub stride_px: f32,
    /// Landmark (and anchor) box side, input pixels.
    pub box_px: f32,
    /// The trunk map the detector reads (`conv3_x` or `conv4_x`).
    pub detector_map: String,
    /// Images scored.
    pub images: usize,
    /// Mean landmark AP, 11-point, a fraction.
    pub map_11pt: f64,
    /// Mean landmark AP, all-point, a fraction.
    pub map_all: f64,
    /// Classification error, a fraction (0 by construction).
    pub classification_error: f64,
    /// Classification + localization error, a fraction (0 by construction).
    pub cls_loc_error: f64,
    /// Duplicate landmarks per image (`garm-eval`'s measure): targets give some when two
    /// anchors are positive for one landmark.
    pub duplicates_per_image: f64,
}

/// The targets of every sample as predictions (module docs), in sample order.
pub fn target_predictions(grid: &AnchorGrid, samples: &[InputSample]) -> Vec<Prediction> {
    samples
        .iter()
        .map(|s| {
            // No background anchors are drawn, so the generator is never used.
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let t = assign(grid, &s.landmarks, 0, &mut rng);
            let landmarks = t
                .labels
                .iter()
                .enumerate()
                .filter_map(|(cell, label)| match label {
                    AnchorLabel::Positive(k) => {
                        let (x_px, y_px) =
                            grid.decode(cell / grid.grid, cell % grid.grid, t.offsets[cell]);
                        Some(LandmarkPrediction {
                            class_id: s.landmarks[*k].class_id,
                            x_px,
                            y_px,
                            score: 1.0,
                        })
                    }
                    _ => None,
                })
                .collect();
            Prediction {
                garment_id: s.garment_id,
                garment_score: 1.0,
                box_px: s.box_px,
                landmarks,
                anchors: Vec::new(),
            }
        })
        .collect()
}

/// Scores [`target_predictions`] with the paper's settings, classes named by `taxonomy`.
pub fn ceiling_metrics(
    grid: &AnchorGrid,
    samples: &[InputSample],
    taxonomy: &garm_taxonomy::Taxonomy,
) -> Result<Metrics, garm_eval::EvalError> {
    score(
        samples,
        &target_predictions(grid, samples),
        grid.image_size_px,
        taxonomy,
    )
}

/// The samples of `split` with their landmarks in the `size x size` input frame and no
/// pixels (an empty image): all the ceiling needs.
pub fn landmark_samples(
    bundle: &Bundle,
    split: Split,
    size: u32,
) -> Result<Vec<InputSample>, garm_data::DataError> {
    Ok(bundle
        .samples_in(split)?
        .into_iter()
        .map(|r| with_image(r, size, RgbImage::new(0, 0)))
        .collect())
}

/// The ceiling of `model` on `samples` (already in that model's input frame), whose
/// classes are `taxonomy`'s.
pub fn ceiling(
    profile: &str,
    model: &GarmNetConfig,
    samples: &[InputSample],
    taxonomy: &garm_taxonomy::Taxonomy,
) -> Result<Option<Ceiling>, garm_eval::EvalError> {
    let Some(grid) = model.anchor_grid() else {
        return Ok(None);
    };
    let m = ceiling_metrics(&grid, samples, taxonomy)?;
    Ok(Some(Ceiling {
        profile: profile.to_string(),
        image_size_px: model.image_size,
        grid: grid.grid,
        stride_px: grid.stride_px,
        box_px: grid.box_px,
        detector_map: model.detector_map().to_string(),
        images: m.images,
        map_11pt: m.map_11pt.unwrap_or(0.0),
        map_all: m.map_all.unwrap_or(0.0),
        classification_error: m.classification_error,
        cls_loc_error: m.cls_loc_error,
        duplicates_per_image: m.duplicates_per_image,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::targets::InputLandmark;

    fn sample(landmarks: &[(usize, f32, f32)]) -> InputSample {
        InputSample {
            id: "a".into(),
            image: RgbImage::new(0, 0),
            landmarks: landmarks
                .iter()
                .map(|&(class_id, x_px, y_px)| InputLandmark {
                    class_id,
                    x_px,
                    y_px,
                })
                .collect(),
            garment_id: 0,
            // Inside the smallest grid's 64-px frame, as a real garment box is.
            box_px: [10.0, 10.0, 60.0, 60.0],
        }
    }

    #[test]
    fn well_separated_landmarks_reach_a_perfect_score() {
        // The paper's grid (224, stride 18, box 26). Landmarks at anchor centres of cells
        // (2, 3) -> (67, 49) and (8, 8) -> (157, 157): each gets exactly its own anchor
        // (IoU 1; neighbours at 18 px have IoU 0.18, background), decoded exactly, so
        // AP = 1 for both classes and nothing is duplicated.
        let grid = AnchorGrid::new(224, 16, 26.0).unwrap();
        let s = [sample(&[(1, 67.0, 49.0), (2, 157.0, 157.0)])];
        let m = ceiling_metrics(&grid, &s, garm_taxonomy::Taxonomy::ctu_ref()).unwrap();
        assert_eq!(m.map_11pt, Some(1.0));
        assert_eq!(m.classification_error, 0.0);
        assert_eq!(m.cls_loc_error, 0.0);
        assert_eq!(m.duplicates, 0);
    }

    #[test]
    fn a_fine_grid_with_a_large_box_duplicates_a_landmark() {
        // 128 px on the stride-8 map with a 26-px box: G = 14, stride (128 - 26) / 13 =
        // 7.846, anchor centres 13 + 7.846 j. A landmark half-way between cells (0, 0) and
        // (0, 1), at x = 13 + 3.923: both anchors overlap its box by 22.08 x 26 = 574,
        // union 1352 - 574 = 778, IoU 0.738 >= 0.7, so both are positive and decode to the
        // same exact point: one true positive (AP 1) and one duplicate.
        let grid = AnchorGrid::new(128, 8, 26.0).unwrap();
        let x = 13.0 + grid.stride_px / 2.0;
        let s = [sample(&[(3, x, 13.0)])];
        assert_eq!(target_predictions(&grid, &s)[0].landmarks.len(), 2);
        let m = ceiling_metrics(&grid, &s, garm_taxonomy::Taxonomy::ctu_ref()).unwrap();
        assert_eq!(m.map_11pt, Some(1.0));
        assert_eq!(m.duplicates, 1);
        assert_eq!(m.duplicates_per_image, 1.0);
    }

    #[test]
    fn a_landmark_between_two_anchors_of_equal_overlap_yields_one_prediction() {
        // (76, 49) is 9 px from the centres of cells (2, 3) and (2, 4): IoU 0.486 with both
        // (ignored band), so only the forced anchor is positive: one exact prediction.
        let grid = AnchorGrid::new(224, 16, 26.0).unwrap();
        let s = [sample(&[(4, 76.0, 49.0)])];
        let p = target_predictions(&grid, &s);
        assert_eq!(p[0].landmarks.len(), 1);
        let l = p[0].landmarks[0];
        assert_eq!((l.class_id, l.score), (4, 1.0));
        assert!(
            (l.x_px - 76.0).abs() < 1e-4 && (l.y_px - 49.0).abs() < 1e-4,
            "{l:?}"
        );
    }

    #[test]
    fn two_landmarks_on_one_anchor_cost_ap_on_a_coarse_grid() {
        // Grid 64 px, stride 16: G = 2, stride (64 - 26) / 1 = 38, anchor centres at 13 and
        // 51. Landmarks of classes 1 and 2 at (13, 13) and (15, 13) both want cell (0, 0)
        // (IoU 1 and (24*26)/(1352-624) = 0.857). Class 1 claims it (higher IoU); class 2
        // falls back to its next anchor with IoU > 0: cell (0, 1) at x 38..64 overlaps
        // [2, 28] by nothing, cells (1, *) neither, so class 2 keeps no anchor; but (0, 0)
        // has IoU >= 0.7 with both, and rule 2 gives it to the best (class 1). Class 2 is
        // therefore never predicted: AP(1) = 1, AP(2) = 0, mAP = 0.5.
        let grid = AnchorGrid::new(64, 16, 26.0).unwrap();
        let s = [sample(&[(1, 13.0, 13.0), (2, 15.0, 13.0)])];
        let m = ceiling_metrics(&grid, &s, garm_taxonomy::Taxonomy::ctu_ref()).unwrap();
        assert_eq!(m.ap_11pt["left-leg-outer"], 1.0);
        assert_eq!(m.ap_11pt["left-leg-inner"], 0.0);
        assert_eq!(m.map_11pt, Some(0.5));
    }
}
