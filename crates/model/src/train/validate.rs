//! Validation: the model on every validation sample, decoded, scored with `garm-eval`.
//!
//! Ground truth and predictions are compared in the **paper frame**: the network input
//! scaled to 224 x 224 pixels, where the paper's 26 x 26 landmark box applies whatever
//! input size the model uses. `garm export` writes the same two sets to JSON.

use burn::prelude::*;
use garm_eval::original::{
    AnchorGridSpec, AnchorImage, AnchorPrediction, AnchorSet, OriginalMetrics,
};
use garm_eval::{EvalConfig, EvalSet, GarmentRecord, ImageRecord, LandmarkRecord, Metrics};
use garm_taxonomy::Taxonomy;

use garm_runlog::{RunLogWriter, ValMetrics};

use super::messages::{encode_png, val_metrics_message, val_sample_message};
use super::trainer::TrainError;
use crate::anchors::AnchorGrid;
use crate::batch::InputSample;
use crate::decode::{DecodeMode, DecodeOptions, Prediction, Selection, decode};
use crate::input::images_to_tensor;
use crate::model::GarmNet;

/// Side of the frame in which metrics are computed.
pub const PAPER_FRAME_PX: f32 = 224.0;

/// Runs the model (in inference mode) on `samples` in batches of `batch_size`.
pub fn predict_samples(
    model: &GarmNet,
    samples: &[InputSample],
    grid: &AnchorGrid,
    options: DecodeOptions,
    batch_size: usize,
    device: &Device,
) -> Vec<Prediction> {
    let size = grid.image_size_px as u32;
    samples
        .chunks(batch_size.max(1))
        .flat_map(|chunk| {
            let images: Vec<_> = chunk.iter().map(|s| &s.image).collect();
            let output = model.forward(images_to_tensor(&images, size, device));
            decode(&output, grid, options)
        })
        .collect()
}

fn to_paper_frame(v: f32, size_px: f32) -> f64 {
    (v * PAPER_FRAME_PX / size_px) as f64
}

/// The taxonomy an eval set records: `None` for CTU's (the files stay as they were
/// before sets carried one), else a copy.
pub fn recorded_taxonomy(taxonomy: &Taxonomy) -> Option<Taxonomy> {
    (!taxonomy.is_ctu()).then(|| taxonomy.clone())
}

/// The ground truth of `samples` in the paper frame, named as `taxonomy` names the ids.
pub fn ground_truth_set(samples: &[InputSample], size_px: f32, taxonomy: &Taxonomy) -> EvalSet {
    EvalSet {
        decoding: None,
        taxonomy: recorded_taxonomy(taxonomy),
        images: samples
            .iter()
            .map(|s| ImageRecord {
                id: s.id.clone(),
                width_px: Some(PAPER_FRAME_PX as f64),
                height_px: Some(PAPER_FRAME_PX as f64),
                garment: Some(GarmentRecord {
                    class: taxonomy
                        .garment_name(s.garment_id)
                        .unwrap_or("?")
                        .to_string(),
                    r#box: s.box_px.map(|v| to_paper_frame(v, size_px)),
                    score: None,
                }),
                landmarks: s
                    .landmarks
                    .iter()
                    .map(|l| LandmarkRecord {
                        class: taxonomy
                            .landmark_name(l.class_id)
                            .unwrap_or("?")
                            .to_string(),
                        x: to_paper_frame(l.x_px, size_px),
                        y: to_paper_frame(l.y_px, size_px),
                        score: None,
                    })
                    .collect(),
            })
            .collect(),
    }
}

/// Predictions as an eval set in the paper frame (ids from `samples`), named as
/// `taxonomy` names the ids.
pub fn prediction_set(
    samples: &[InputSample],
    predictions: &[Prediction],
    size_px: f32,
    taxonomy: &Taxonomy,
) -> EvalSet {
    EvalSet {
        decoding: None,
        taxonomy: recorded_taxonomy(taxonomy),
        images: samples
            .iter()
            .zip(predictions)
            .map(|(s, p)| {
                let frame = (PAPER_FRAME_PX as f64, PAPER_FRAME_PX as f64);
                prediction_record(&s.id, p, PAPER_FRAME_PX / size_px, frame, taxonomy)
            })
            .collect(),
    }
}

/// One prediction as an eval record, coordinates multiplied by `scale`, in the frame
/// `frame_px` (`(width, height)`, pixels) that scaling puts them in, classes named by
/// `taxonomy`.
pub fn prediction_record(
    id: &str,
    p: &Prediction,
    scale: f32,
    frame_px: (f64, f64),
    taxonomy: &Taxonomy,
) -> ImageRecord {
    let s = |v: f32| (v * scale) as f64;
    ImageRecord {
        id: id.to_string(),
        width_px: Some(frame_px.0),
        height_px: Some(frame_px.1),
        garment: Some(GarmentRecord {
            class: taxonomy
                .garment_name(p.garment_id)
                .unwrap_or("?")
                .to_string(),
            r#box: p.box_px.map(s),
            score: Some(p.garment_score as f64),
        }),
        landmarks: p
            .landmarks
            .iter()
            .map(|l| LandmarkRecord {
                class: taxonomy
                    .landmark_name(l.class_id)
                    .unwrap_or("?")
                    .to_string(),
                x: s(l.x_px),
                y: s(l.y_px),
                score: Some(l.score as f64),
            })
            .collect(),
    }
}

/// The per-anchor predictions of `samples` in the paper frame, for the original
/// protocol's mAP (`garm_eval::original::AnchorSet`; what `garm export --anchors` writes).
/// Offsets and the grid scale by `224 / S`.
pub fn anchor_set(
    samples: &[InputSample],
    predictions: &[Prediction],
    grid: &AnchorGrid,
) -> AnchorSet {
    let scale = (PAPER_FRAME_PX / grid.image_size_px) as f64;
    AnchorSet {
        grid: AnchorGridSpec {
            cells: grid.grid,
            stride_px: grid.stride_px as f64 * scale,
            box_px: grid.box_px as f64 * scale,
        },
        images: samples
            .iter()
            .zip(predictions)
            .map(|(s, p)| AnchorImage {
                id: s.id.clone(),
                anchors: p
                    .anchors
                    .iter()
                    .map(|a| AnchorPrediction {
                        offset_px: a.offset_px.map(|v| v * scale),
                        ..*a
                    })
                    .collect(),
            })
            .collect(),
    }
}

/// Scores predictions as the original code scored the paper's tables
/// (`garm_eval::original`): classification+localization with its box handling and, from
/// the predictions' anchors, its landmark mAP.
pub fn score_original(
    samples: &[InputSample],
    predictions: &[Prediction],
    grid: &AnchorGrid,
    voc: &Metrics,
    taxonomy: &Taxonomy,
) -> Result<OriginalMetrics, garm_eval::EvalError> {
    let gt = ground_truth_set(samples, grid.image_size_px, taxonomy);
    let pred = prediction_set(samples, predictions, grid.image_size_px, taxonomy);
    let anchors = anchor_set(samples, predictions, grid);
    let map = garm_eval::original::original_map(&gt, &anchors, "<validation anchors>")?;
    Ok(OriginalMetrics {
        protocol: "original".into(),
        images: voc.images,
        classification_error: voc.classification_error,
        cls_loc_error: garm_eval::original::cls_loc_error(&gt, &pred),
        map: Some(map.map),
        ap: map.ap_by_name(taxonomy),
    })
}

/// Scores predictions against the ground truth with the paper's settings.
pub fn score(
    samples: &[InputSample],
    predictions: &[Prediction],
    size_px: f32,
    taxonomy: &Taxonomy,
) -> Result<Metrics, garm_eval::EvalError> {
    let gt = ground_truth_set(samples, size_px, taxonomy);
    let pred = prediction_set(samples, predictions, size_px, taxonomy);
    garm_eval::evaluate(&gt, &pred, &EvalConfig::paper())
}

/// Scores `predictions` by VOC as `--decode per-class` would keep them: per image and
/// landmark class at most as many points as the predicted garment can have.
pub fn score_per_class(
    samples: &[InputSample],
    predictions: &[Prediction],
    size_px: f32,
    taxonomy: &Taxonomy,
) -> Result<Metrics, garm_eval::EvalError> {
    let selection = Selection {
        mode: DecodeMode::PerClass,
        min_distance_px: 0.0,
    };
    let kept: Vec<Prediction> = predictions
        .iter()
        .map(|p| {
            let mut p = p.clone();
            selection.apply(&mut p, taxonomy);
            p
        })
        .collect();
    score(samples, &kept, size_px, taxonomy)
}

/// What the validation of an epoch needs besides the model and the samples.
#[derive(Debug, Clone, Copy)]
pub struct ValidationPlan<'a> {
    /// The anchor grid the model predicts on.
    pub grid: &'a AnchorGrid,
    /// How predictions are decoded (threshold, spatial constraint).
    pub decode: DecodeOptions,
    /// Images per forward pass.
    pub batch_size: usize,
    /// The first this many samples are logged with their picture every epoch.
    pub logged_images: usize,
    /// The (non-autodiff) device.
    pub device: &'a Device,
    /// The classes, for the names of the scored sets and the logged samples.
    pub taxonomy: &'a Taxonomy,
}

/// Validation after epoch `epoch` (numbered from 1): every sample predicted and scored
/// under both protocols (Pascal VOC and the original code's), and by VOC once more decoded
/// one point per landmark class (`DecodeMode::PerClass`), the metrics and the first
/// `plan.logged_images` samples with their pictures written to `writer`. Returns the
/// logged metrics.
pub fn validate_epoch(
    model: &GarmNet,
    samples: &[InputSample],
    plan: &ValidationPlan,
    epoch: u32,
    writer: &mut RunLogWriter,
) -> Result<ValMetrics, TrainError> {
    let predictions = predict_samples(
        model,
        samples,
        plan.grid,
        plan.decode,
        plan.batch_size,
        plan.device,
    );
    let size_px = plan.grid.image_size_px;
    let metrics = score(samples, &predictions, size_px, plan.taxonomy)?;
    let original = score_original(samples, &predictions, plan.grid, &metrics, plan.taxonomy)?;
    let per_class = score_per_class(samples, &predictions, size_px, plan.taxonomy)?;
    let message = val_metrics_message(epoch, &metrics, Some(&original), Some(&per_class));
    writer.log_val_metrics(&message)?;
    for (s, p) in samples.iter().zip(&predictions).take(plan.logged_images) {
        writer.log_val_image(
            &val_sample_message(epoch, s, p, plan.taxonomy),
            &encode_png(&s.image),
        )?;
    }
    Ok(message)
}
