//! The documented ranges of a run log's values (rates and AP in [0, 1], losses and speeds
//! finite and >= 0, epochs from 1 and in order, finite pixel coordinates), checked on what
//! was read so that a damaged or hand-edited log is refused by the field that is wrong.

use crate::messages::{TrainLoss, ValMetrics, ValSample};
use crate::reader::RunLog;

/// The largest logged validation image side accepted, pixels.
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// A logged value outside its documented range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutOfRange {
    /// Where the value is, e.g. `/val/metrics epoch 3 map_11pt`.
    pub field: String,
    /// The value found.
    pub value: String,
    /// The documented range, e.g. `a fraction in [0, 1]`.
    pub expected: &'static str,
}

type Checked = Result<(), OutOfRange>;

impl RunLog {
    /// Checks every value against its documented range; the first value outside it is the
    /// error, named by topic, epoch (or step) and field.
    pub fn check_ranges(&self) -> Checked {
        for m in &self.val_metrics {
            check_metrics(m)?;
        }
        let mut by_step: Vec<&TrainLoss> = self.train_loss.iter().collect();
        by_step.sort_by_key(|l| l.step);
        for l in &by_step {
            check_loss(l)?;
        }
        check_epoch_order(&by_step, &self.val_metrics)?;
        for v in &self.val_samples {
            check_sample(v)?;
        }
        Ok(())
    }
}

fn bad(field: String, value: String, expected: &'static str) -> OutOfRange {
    OutOfRange {
        field,
        value,
        expected,
    }
}

fn fraction(field: String, v: f64) -> Checked {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(bad(field, v.to_string(), "a fraction in [0, 1]"))
    }
}

fn non_negative(field: String, v: f64) -> Checked {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(field, v.to_string(), "a finite number >= 0"))
    }
}

fn epoch_from_one(field: String, epoch: u32) -> Checked {
    if epoch >= 1 {
        Ok(())
    } else {
        Err(bad(field, epoch.to_string(), "an epoch numbered from 1"))
    }
}

/// `/val/metrics`: rates, AP and PCK fractions, at least one image.
fn check_metrics(m: &ValMetrics) -> Checked {
    let at = |f: &str| format!("/val/metrics epoch {} {f}", m.epoch);
    epoch_from_one(at("epoch"), m.epoch)?;
    fraction(at("classification_error"), m.classification_error)?;
    fraction(at("cls_loc_error"), m.cls_loc_error)?;
    fraction(at("map_11pt"), m.map_11pt)?;
    fraction(at("map_all"), m.map_all)?;
    for (map, values) in [
        ("ap_11pt", &m.ap_11pt),
        ("ap_all", &m.ap_all),
        ("pck", &m.pck),
    ] {
        for (key, v) in values {
            fraction(at(&format!("{map}.{key}")), *v)?;
        }
    }
    if m.images == 0 {
        return Err(bad(at("images"), "0".into(), "at least 1 validation image"));
    }
    if let Some(d) = m.duplicates_per_image {
        non_negative(at("duplicates_per_image"), d)?;
    }
    if let Some(o) = &m.original {
        fraction(at("original.cls_loc_error"), o.cls_loc_error)?;
        fraction(at("original.map"), o.map)?;
        for (key, v) in &o.ap {
            fraction(at(&format!("original.ap.{key}")), *v)?;
        }
    }
    Ok(())
}

/// `/train/loss`: losses, learning rate and speed finite and >= 0.
fn check_loss(l: &TrainLoss) -> Checked {
    let at = |f: &str| format!("/train/loss step {} {f}", l.step);
    epoch_from_one(at("epoch"), l.epoch)?;
    non_negative(at("total"), l.total)?;
    for (term, v) in &l.terms {
        non_negative(at(&format!("terms.{term}")), *v)?;
    }
    non_negative(at("learning_rate"), l.learning_rate)?;
    non_negative(at("images_per_sec"), l.images_per_sec)
}

/// Training epochs never decrease with the step, and no validation epoch lies beyond the
/// last trained one.
fn check_epoch_order(by_step: &[&TrainLoss], metrics: &[ValMetrics]) -> Checked {
    for w in by_step.windows(2) {
        if w[1].epoch < w[0].epoch {
            return Err(bad(
                format!("/train/loss step {} epoch", w[1].step),
                w[1].epoch.to_string(),
                "epochs that do not decrease as the step grows (the step before is in a later epoch)",
            ));
        }
    }
    if let (Some(last_trained), Some(m)) = (
        by_step.last().map(|l| l.epoch),
        metrics.iter().max_by_key(|m| m.epoch),
    ) && m.epoch > last_trained
    {
        return Err(bad(
            format!("/val/metrics epoch {} epoch", m.epoch),
            m.epoch.to_string(),
            "no validation epoch beyond the last trained epoch (/train/loss)",
        ));
    }
    Ok(())
}

/// `/val/sample`: image sides, scores and finite coordinates.
fn check_sample(v: &ValSample) -> Checked {
    let at = |f: &str| format!("/val/sample epoch {} id {} {f}", v.epoch, v.id);
    epoch_from_one(at("epoch"), v.epoch)?;
    for (f, side) in [("width_px", v.width_px), ("height_px", v.height_px)] {
        if !(1..=MAX_IMAGE_SIDE_PX).contains(&side) {
            return Err(bad(
                at(f),
                side.to_string(),
                "an image side in 1..=16384 px",
            ));
        }
    }
    fraction(at("pred.score"), v.pred.score)?;
    let mut coords: Vec<(String, f64)> = Vec::new();
    for (name, b) in [("gt.box_px", &v.gt.box_px), ("pred.box_px", &v.pred.box_px)] {
        for (c, x) in [
            ("x_min", b.x_min),
            ("y_min", b.y_min),
            ("x_max", b.x_max),
            ("y_max", b.y_max),
        ] {
            coords.push((format!("{name}.{c}"), x));
        }
    }
    for (i, p) in v.gt.landmarks.iter().enumerate() {
        coords.push((format!("gt.landmarks[{i}].x_px"), p.x_px));
        coords.push((format!("gt.landmarks[{i}].y_px"), p.y_px));
    }
    for (i, p) in v.pred.landmarks.iter().enumerate() {
        coords.push((format!("pred.landmarks[{i}].x_px"), p.x_px));
        coords.push((format!("pred.landmarks[{i}].y_px"), p.y_px));
        fraction(at(&format!("pred.landmarks[{i}].score")), p.score)?;
    }
    for (f, x) in coords {
        if !x.is_finite() {
            return Err(bad(at(&f), x.to_string(), "a finite pixel coordinate"));
        }
    }
    Ok(())
}
