//! The run-log messages of training: metrics, logged validation samples, predictions and
//! class counts converted from the model's and `garm-eval`'s types (no I/O here).

use std::collections::BTreeMap;

use garm_runlog::{
    BoxPx, ClassCounts, CountStage, GroundTruth, GtLandmark, PredLandmark, ValMetrics, ValSample,
};
use garm_taxonomy::Taxonomy;

use crate::batch::InputSample;
use crate::decode::Prediction;

/// The garment classes of `samples` (every class of `taxonomy`, 0 included), counted
/// for the run log's `stage`.
pub fn class_counts(
    samples: &[InputSample],
    stage: CountStage,
    taxonomy: &Taxonomy,
) -> ClassCounts {
    let mut counts: BTreeMap<String, u32> = taxonomy
        .garment_names()
        .iter()
        .map(|n| (n.to_string(), 0))
        .collect();
    for s in samples {
        let name = taxonomy
            .garment_name(s.garment_id)
            .expect("a bundle's ids are its classes");
        *counts.get_mut(name).expect("known class") += 1;
    }
    ClassCounts { stage, counts }
}

/// Converts eval metrics (VOC and, where computed, the original protocol's) into the
/// run-log message of an epoch.
pub fn val_metrics_message(
    epoch: u32,
    m: &garm_eval::Metrics,
    original: Option<&garm_eval::original::OriginalMetrics>,
    per_class: Option<&garm_eval::Metrics>,
) -> ValMetrics {
    ValMetrics {
        epoch,
        classification_error: m.classification_error,
        cls_loc_error: m.cls_loc_error,
        map_11pt: m.map_11pt.unwrap_or(0.0),
        map_all: m.map_all.unwrap_or(0.0),
        ap_11pt: m.ap_11pt.clone(),
        ap_all: m.ap_all.clone(),
        pck: m
            .pck
            .iter()
            .map(|(k, v)| (k.clone(), v.unwrap_or(0.0)))
            .collect(),
        images: m.images as u32,
        duplicates_per_image: Some(m.duplicates_per_image),
        original: original.map(|o| garm_runlog::OriginalMetrics {
            cls_loc_error: o.cls_loc_error,
            map: o.map.unwrap_or(0.0),
            ap: o.ap.clone(),
        }),
        per_class: per_class.map(|p| garm_runlog::PerClassMetrics {
            map_11pt: p.map_11pt.unwrap_or(0.0),
            map_all: p.map_all.unwrap_or(0.0),
            duplicates_per_image: p.duplicates_per_image,
        }),
    }
}

fn box_px(b: [f32; 4]) -> BoxPx {
    BoxPx {
        x_min: b[0] as f64,
        y_min: b[1] as f64,
        x_max: b[2] as f64,
        y_max: b[3] as f64,
    }
}

/// The logged view of one validation sample (input-frame pixels), classes named by
/// `taxonomy`.
pub fn val_sample_message(
    epoch: u32,
    s: &InputSample,
    p: &Prediction,
    taxonomy: &Taxonomy,
) -> ValSample {
    let name = |id: usize| taxonomy.landmark_name(id).unwrap_or("?").to_string();
    ValSample {
        epoch,
        id: s.id.clone(),
        width_px: s.image.width(),
        height_px: s.image.height(),
        gt: GroundTruth {
            class: taxonomy
                .garment_name(s.garment_id)
                .unwrap_or("?")
                .to_string(),
            box_px: box_px(s.box_px),
            landmarks: s
                .landmarks
                .iter()
                .map(|l| GtLandmark {
                    class: name(l.class_id),
                    x_px: l.x_px as f64,
                    y_px: l.y_px as f64,
                })
                .collect(),
        },
        pred: runlog_prediction(p, taxonomy),
    }
}

/// A decoded prediction as the run-log message type (the same pixels), classes named by
/// `taxonomy`.
pub fn runlog_prediction(p: &Prediction, taxonomy: &Taxonomy) -> garm_runlog::Prediction {
    garm_runlog::Prediction {
        class: taxonomy
            .garment_name(p.garment_id)
            .unwrap_or("?")
            .to_string(),
        score: p.garment_score as f64,
        box_px: box_px(p.box_px),
        landmarks: p
            .landmarks
            .iter()
            .map(|l| PredLandmark {
                class: taxonomy
                    .landmark_name(l.class_id)
                    .unwrap_or("?")
                    .to_string(),
                x_px: l.x_px as f64,
                y_px: l.y_px as f64,
                score: l.score as f64,
            })
            .collect(),
    }
}

/// `image` as PNG bytes (for the run log's validation images).
pub fn encode_png(image: &image::RgbImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .expect("png encoding to memory cannot fail");
    bytes
}
