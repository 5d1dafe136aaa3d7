//! Decoding network outputs into garment and landmark predictions.
//!
//! Per grid cell: the landmark class probabilities are the channel softmax, or with the
//! spatial constraint the average of the channel softmax and the spatial softmax (over
//! the `G*G` positions of each landmark channel; the background channel keeps its channel
//! probability). The cell's prediction is its argmax class; background and probabilities
//! below `score_threshold` (the paper: 0.5) are dropped. The point is the anchor decoded
//! with the cell's offset. The garment is the argmax of the class softmax with its
//! probability as score and the box `[x1, y1, w, h] * S` turned into corners (negative
//! widths and heights clamped to zero).
//!
//! All coordinates of a [`Prediction`] are in input pixels (`0..S`); callers scale them to
//! the source image.

use burn::prelude::*;
use burn::tensor::activation::softmax;

pub use garm_eval::original::AnchorPrediction;

use crate::anchors::AnchorGrid;
use crate::model::GarmNetOutput;

/// One detected landmark.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkPrediction {
    /// Landmark class id, 1..=L.
    pub class_id: usize,
    /// Point in input pixels.
    pub x_px: f32,
    /// Point in input pixels.
    pub y_px: f32,
    /// Probability of the class at its cell.
    pub score: f32,
}

/// Everything the network says about one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Garment class id, 0..K.
    pub garment_id: usize,
    /// Softmax probability of that class.
    pub garment_score: f32,
    /// Garment box `[x1, y1, x2, y2]` in input pixels.
    pub box_px: [f32; 4],
    /// Detected landmarks, in cell order.
    pub landmarks: Vec<LandmarkPrediction>,
    /// Every cell's argmax class (0 = background), its probability and its offset in
    /// input pixels (decoded point minus the anchor's centre), row-major, whatever the
    /// threshold: what the original code's mAP ranks (`garm_eval::original`). Empty for
    /// predictions that were not decoded from a network output.
    pub anchors: Vec<AnchorPrediction>,
}

/// How to turn probabilities into detections.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodeOptions {
    /// Average the channel and the spatial softmax (GarmNet S.C.).
    pub spatial_constraint: bool,
    /// Minimum class probability of a kept landmark (the paper: 0.5).
    pub score_threshold: f32,
}

/// Which of the decoded landmarks a prediction keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DecodeMode {
    /// Every cell above the threshold (the paper's decoding; what evaluation uses).
    #[default]
    All,
    /// Per landmark class at most as many points as the predicted garment can have of it
    /// (`Taxonomy::max_landmark_instances`: one for most, two for each of CTU's fold
    /// lines, none for a landmark the garment does not have), the best-scoring ones.
    PerClass,
}

impl DecodeMode {
    /// The name used on the command line and in prediction files.
    pub fn as_str(self) -> &'static str {
        match self {
            DecodeMode::All => "all",
            DecodeMode::PerClass => "per-class",
        }
    }
}

/// What a prediction keeps of its decoded landmarks: [`DecodeMode`], and a least
/// distance between two kept points of one class (0: none), in the prediction's pixels.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Selection {
    /// All cells, or per class.
    pub mode: DecodeMode,
    /// Two points of one class closer than this are one: the better-scoring is kept.
    pub min_distance_px: f32,
}

impl Selection {
    /// Keeps what `self` keeps of `p.landmarks`, in their cell order: per class, the
    /// points by descending score (ties: cell order), each kept unless it lies within
    /// `min_distance_px` of a kept point of its class or, with [`DecodeMode::PerClass`],
    /// its class has as many points as the garment can have in `taxonomy` (the run's).
    pub fn apply(&self, p: &mut Prediction, taxonomy: &garm_taxonomy::Taxonomy) {
        if self.mode == DecodeMode::All && self.min_distance_px <= 0.0 {
            return;
        }
        let mut order: Vec<usize> = (0..p.landmarks.len()).collect();
        order.sort_by(|&a, &b| {
            let (la, lb) = (&p.landmarks[a], &p.landmarks[b]);
            la.class_id
                .cmp(&lb.class_id)
                .then(lb.score.total_cmp(&la.score))
                .then(a.cmp(&b))
        });
        let mut kept = vec![false; p.landmarks.len()];
        let mut class_points: Vec<usize> = Vec::new();
        for (k, &i) in order.iter().enumerate() {
            let l = p.landmarks[i];
            if k == 0 || p.landmarks[order[k - 1]].class_id != l.class_id {
                class_points.clear();
            }
            if self.mode == DecodeMode::PerClass
                && class_points.len() >= taxonomy.max_landmark_instances(p.garment_id, l.class_id)
            {
                continue;
            }
            let near = class_points.iter().any(|&j| {
                let o = p.landmarks[j];
                (o.x_px - l.x_px).hypot(o.y_px - l.y_px) < self.min_distance_px
            });
            if !near {
                kept[i] = true;
                class_points.push(i);
            }
        }
        let mut i = 0;
        p.landmarks.retain(|_| {
            i += 1;
            kept[i - 1]
        });
    }
}

/// Landmark class probabilities `[batch, L + 1, G, G]` as the decoder uses them.
pub fn landmark_probabilities(logits: Tensor<4>, spatial_constraint: bool) -> Tensor<4> {
    let channel = softmax(logits.clone(), 1);
    if !spatial_constraint {
        return channel;
    }
    let [b, c, g, _] = logits.dims();
    let spatial = softmax(logits.reshape([b, c, g * g]), 2).reshape([b, c, g, g]);
    // Background (channel 0) keeps its channel probability.
    let background = channel.clone().narrow(1, 0, 1);
    let averaged = (channel.narrow(1, 1, c - 1) + spatial.narrow(1, 1, c - 1)).mul_scalar(0.5);
    Tensor::cat(vec![background, averaged], 1)
}

/// Decodes a batch. Reads the outputs back to the host once.
pub fn decode(
    output: &GarmNetOutput,
    grid: &AnchorGrid,
    options: DecodeOptions,
) -> Vec<Prediction> {
    let probs = landmark_probabilities(output.landmark_logits.clone(), options.spatial_constraint);
    let [b, c, g, _] = probs.dims();
    let probs: Vec<f32> = probs
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32 landmark probabilities");
    let offsets: Vec<f32> = output
        .landmark_offsets
        .clone()
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32 offsets");
    let garment = softmax(output.garment_logits.clone(), 1);
    let k = garment.dims()[1];
    let garment: Vec<f32> = garment
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32 garment probabilities");
    let boxes: Vec<f32> = output
        .garment_box
        .clone()
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32 boxes");
    let cells = g * g;
    (0..b)
        .map(|i| {
            let mut landmarks = Vec::new();
            let mut anchors = Vec::with_capacity(cells);
            for cell in 0..cells {
                let (mut best, mut best_p) = (0usize, f32::NEG_INFINITY);
                for ch in 0..c {
                    let p = probs[(i * c + ch) * cells + cell];
                    if p > best_p {
                        best = ch;
                        best_p = p;
                    }
                }
                let off = [
                    offsets[(i * 2) * cells + cell],
                    offsets[(i * 2 + 1) * cells + cell],
                ];
                anchors.push(AnchorPrediction {
                    class: best,
                    score: best_p as f64,
                    offset_px: off.map(|o| (o * grid.box_px) as f64),
                });
                if best == 0 || best_p < options.score_threshold {
                    continue;
                }
                let (x_px, y_px) = grid.decode(cell / g, cell % g, off);
                landmarks.push(LandmarkPrediction {
                    class_id: best,
                    x_px,
                    y_px,
                    score: best_p,
                });
            }
            let row = &garment[i * k..(i + 1) * k];
            let (garment_id, garment_score) =
                row.iter()
                    .copied()
                    .enumerate()
                    .fold(
                        (0, f32::NEG_INFINITY),
                        |acc, (j, p)| if p > acc.1 { (j, p) } else { acc },
                    );
            let s = grid.image_size_px;
            let bx = &boxes[i * 4..i * 4 + 4];
            // A negative width or height (possible early in training) becomes an empty box.
            let box_px = [
                bx[0] * s,
                bx[1] * s,
                (bx[0] + bx[2].max(0.0)) * s,
                (bx[1] + bx[3].max(0.0)) * s,
            ];
            Prediction {
                garment_id,
                garment_score,
                box_px,
                landmarks,
                anchors,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use garm_taxonomy::Taxonomy;

    fn point(name: &str, x_px: f32, score: f32) -> LandmarkPrediction {
        LandmarkPrediction {
            class_id: garm_taxonomy::landmark_id(name).unwrap(),
            x_px,
            y_px: 0.0,
            score,
        }
    }

    fn pants_with(landmarks: Vec<LandmarkPrediction>) -> Prediction {
        Prediction {
            garment_id: garm_taxonomy::garment_id("pants").unwrap(),
            garment_score: 0.9,
            box_px: [0.0; 4],
            landmarks,
            anchors: Vec::new(),
        }
    }

    /// Pants have one crotch, no hood, and two ends of each fold line: per class, the
    /// best crotch (0.9), no hood-top, the two best fold_1 ends (0.8, 0.6); cell order is
    /// kept. All mode with a 10-px least distance keeps every class but drops the crotch
    /// 4 px from a better one (0.5 at x 24 near 0.9 at x 20).
    #[test]
    fn per_class_keeps_what_the_garment_can_have_and_min_distance_merges_neighbours() {
        let points = vec![
            point("crotch", 20.0, 0.9),
            point("fold_1", 0.0, 0.3),
            point("hood-top", 50.0, 0.95),
            point("crotch", 24.0, 0.5),
            point("fold_1", 40.0, 0.8),
            point("crotch", 60.0, 0.7),
            point("fold_1", 80.0, 0.6),
        ];
        let mut per_class = pants_with(points.clone());
        Selection {
            mode: DecodeMode::PerClass,
            min_distance_px: 0.0,
        }
        .apply(&mut per_class, Taxonomy::ctu_ref());
        let kept: Vec<(usize, f32)> = per_class
            .landmarks
            .iter()
            .map(|l| (l.class_id, l.score))
            .collect();
        let (crotch, fold) = (points[0].class_id, points[1].class_id);
        assert_eq!(kept, vec![(crotch, 0.9), (fold, 0.8), (fold, 0.6)]);

        let mut spaced = pants_with(points.clone());
        Selection {
            mode: DecodeMode::All,
            min_distance_px: 10.0,
        }
        .apply(&mut spaced, Taxonomy::ctu_ref());
        let scores: Vec<f32> = spaced.landmarks.iter().map(|l| l.score).collect();
        assert_eq!(scores, vec![0.9, 0.3, 0.95, 0.8, 0.7, 0.6]);

        let mut all = pants_with(points.clone());
        Selection::default().apply(&mut all, Taxonomy::ctu_ref());
        assert_eq!(all.landmarks, points, "the default keeps everything");
    }

    fn output(landmark_logits: Tensor<4>, offsets: Tensor<4>, device: &Device) -> GarmNetOutput {
        GarmNetOutput {
            landmark_logits,
            landmark_offsets: offsets,
            garment_logits: Tensor::from_floats([[0.0, 2f32.ln(), 0.0]], device),
            garment_box: Tensor::from_floats([[0.25, 0.5, 0.5, 0.25]], device),
        }
    }

    #[test]
    fn decodes_hand_made_logits() {
        let device = Device::default();
        // 64 px input: G = 2, box 26, stride 38. Three channels (background + 2 classes).
        let grid = AnchorGrid::new(64, 16, 26.0).unwrap();
        // Cell 0: class 2 with logit ln 8 vs 0, 0 -> p = 8/10 = 0.8: kept.
        // Cell 1: class 1 with ln 1.5 -> p = 1.5/3.5 = 0.43 < 0.5: dropped.
        // Cell 2: background wins. Cell 3: class 1 with ln 6 -> 6/8 = 0.75: kept.
        let logits = Tensor::<4>::from_floats(
            [[
                [[0.0, 0.0], [5.0, 0.0]],
                [[0.0, 1.5f32.ln()], [0.0, 6f32.ln()]],
                [[8f32.ln(), 0.0], [0.0, 0.0]],
            ]],
            &device,
        );
        // Offsets: cell 0 (0.5, 0), cell 3 (0, -0.5) box units.
        let offsets = Tensor::<4>::from_floats(
            [[[[0.5, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, -0.5]]]],
            &device,
        );
        let out = output(logits, offsets, &device);
        let preds = decode(
            &out,
            &grid,
            DecodeOptions {
                spatial_constraint: false,
                score_threshold: 0.5,
            },
        );
        let p = &preds[0];
        assert_eq!(p.landmarks.len(), 2);
        // Cell 0 centre (13, 13) + (0.5 * 26, 0) = (26, 13).
        assert_eq!(p.landmarks[0].class_id, 2);
        assert_eq!((p.landmarks[0].x_px, p.landmarks[0].y_px), (26.0, 13.0));
        assert!((p.landmarks[0].score - 0.8).abs() < 1e-6);
        // Cell 3 centre (51, 51) + (0, -13) = (51, 38).
        assert_eq!(p.landmarks[1].class_id, 1);
        assert_eq!((p.landmarks[1].x_px, p.landmarks[1].y_px), (51.0, 38.0));
        // Garment: logits (0, ln 2, 0) -> class 1 with p 2/4.
        assert_eq!(p.garment_id, 1);
        assert!((p.garment_score - 0.5).abs() < 1e-6);
        // Box [0.25, 0.5, 0.5, 0.25] * 64 = x1 16, y1 32, x2 48, y2 48.
        assert_eq!(p.box_px, [16.0, 32.0, 48.0, 48.0]);
        // Every cell is an anchor, kept or not: cell 1's class 1 at 0.43 and cell 2's
        // background (logit 5 against 0, 0: p = e^5 / (e^5 + 2)) too; offsets in px
        // (box 26): cell 0 (0.5, 0) -> (13, 0), cell 3 (0, -0.5) -> (0, -13).
        let classes: Vec<usize> = p.anchors.iter().map(|a| a.class).collect();
        assert_eq!(classes, vec![2, 1, 0, 1]);
        assert!((p.anchors[1].score - 1.5 / 3.5).abs() < 1e-6);
        let e5 = 5f64.exp();
        assert!((p.anchors[2].score - e5 / (e5 + 2.0)).abs() < 1e-6);
        assert_eq!(p.anchors[0].offset_px, [13.0, 0.0]);
        assert_eq!(p.anchors[3].offset_px, [0.0, -13.0]);
    }

    #[test]
    fn spatial_constraint_averages_the_two_softmaxes() {
        let device = Device::default();
        // One class channel over 4 positions with equal channel logits everywhere except
        // cell 0. Channel softmax at cell 0: class logit ln 3 vs background 0 -> 0.75;
        // spatial softmax of the class channel: (3, 1, 1, 1)/6 -> 0.5 at cell 0.
        // Averaged: 0.625. Other cells: channel 0.5, spatial 1/6: 0.333.
        let logits = Tensor::<4>::from_floats(
            [[[[0.0, 0.0], [0.0, 0.0]], [[3f32.ln(), 0.0], [0.0, 0.0]]]],
            &device,
        );
        let probs = landmark_probabilities(logits, true);
        let v: Vec<f32> = probs.into_data().try_to_vec::<f32>().unwrap();
        assert!((v[4] - 0.625).abs() < 1e-6, "{v:?}");
        assert!((v[5] - (0.5 + 1.0 / 6.0) / 2.0).abs() < 1e-6);
        // Background keeps its channel probability 0.25 at cell 0.
        assert!((v[0] - 0.25).abs() < 1e-6);
    }
}
