//! The GarmNet message types (`garm.*` schemas) and the run description stored as metadata.
//!
//! Every type here is a plain serde struct with public fields: the training loop builds them,
//! the writer serialises them as JSON, the reader gives them back.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Result, RunLogError};

/// `/train/loss` (`garm.TrainLoss`): the training loss of one optimisation step (or the mean
/// over a few steps, as the training loop chooses).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainLoss {
    /// Epoch the step belongs to (numbered from 1).
    pub epoch: u32,
    /// Global optimisation step, counted from 0 at the start of the run, never reset.
    pub step: u64,
    /// Total loss, the weighted sum of `terms` (dimensionless).
    pub total: f64,
    /// Every loss term by name, unweighted (e.g. `landmark_cls`, `landmark_offset`, `spatial`,
    /// `garment_cls`, `garment_box`).
    pub terms: BTreeMap<String, f64>,
    /// Learning rate used by the step.
    pub learning_rate: f64,
    /// Training throughput over the step, in images per second of wall-clock time.
    pub images_per_sec: f64,
}

/// `/val/metrics` (`garm.ValMetrics`): the validation metrics after one epoch.
///
/// Errors, AP and PCK are fractions in `[0, 1]`, not percentages. A `/val/metrics` message
/// marks its epoch as finished: the reader counts an epoch as done when it has one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValMetrics {
    /// Epoch just finished (numbered from 1).
    pub epoch: u32,
    /// Share of validation images whose garment class is wrong.
    pub classification_error: f64,
    /// Share of validation images whose class is wrong or whose box IoU is below 0.5.
    pub cls_loc_error: f64,
    /// Mean landmark AP, 11-point interpolation (VOC 2007).
    pub map_11pt: f64,
    /// Mean landmark AP, all-point interpolation.
    pub map_all: f64,
    /// AP per landmark name, 11-point interpolation.
    pub ap_11pt: BTreeMap<String, f64>,
    /// AP per landmark name, all-point interpolation.
    pub ap_all: BTreeMap<String, f64>,
    /// Percentage of correct keypoints by threshold, the key being the threshold as the eval
    /// crate writes it (e.g. `"0.1"`).
    pub pck: BTreeMap<String, f64>,
    /// Number of validation images evaluated.
    pub images: u32,
    /// Duplicate landmark predictions per validation image (`garm_eval::Metrics`'
    /// `duplicates_per_image`: per image and landmark class, the predictions beyond
    /// `max(1, ground-truth landmarks of the class)`, summed, divided by `images`). `None` in
    /// logs written before the field existed; left out of the JSON when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duplicates_per_image: Option<f64>,
    /// The same predictions scored as the GarmNet authors' code scored the paper's tables
    /// (`garm_eval::original`). `None` in logs written before the field existed; left out
    /// of the JSON when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub original: Option<OriginalMetrics>,
    /// The same predictions decoded one point per landmark class (`garm predict --decode
    /// per-class`), scored by Pascal VOC. `None` in logs written before the field existed;
    /// left out of the JSON when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub per_class: Option<PerClassMetrics>,
}

/// The `per_class` part of [`ValMetrics`]: the predictions decoded per landmark class (at
/// most as many points of a class as the predicted garment can have), scored by Pascal VOC
/// (fractions in `[0, 1]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerClassMetrics {
    /// Mean landmark AP, 11-point interpolation.
    pub map_11pt: f64,
    /// Mean landmark AP, all-point interpolation.
    pub map_all: f64,
    /// Duplicate landmark predictions per validation image, as for the field of the same
    /// name of [`ValMetrics`].
    pub duplicates_per_image: f64,
}

/// The `original` part of [`ValMetrics`]: the original code's protocol (fractions in
/// `[0, 1]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OriginalMetrics {
    /// Classification + localization error with the original's `[x, y, w, h]` boxes read
    /// as corners.
    pub cls_loc_error: f64,
    /// The original's anchor-ranked landmark mAP over all landmark classes.
    pub map: f64,
    /// Its AP per landmark name (every class, absent ones 0).
    pub ap: BTreeMap<String, f64>,
}

/// An axis-aligned box in pixels of the logged image (origin at the top-left corner of the
/// top-left pixel, `y` down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxPx {
    /// Left edge, pixels.
    pub x_min: f64,
    /// Top edge, pixels.
    pub y_min: f64,
    /// Right edge, pixels.
    pub x_max: f64,
    /// Bottom edge, pixels.
    pub y_max: f64,
}

/// A ground-truth landmark in pixels of the logged image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GtLandmark {
    /// Landmark name (`garm_taxonomy::LANDMARK_NAMES`).
    pub class: String,
    /// Horizontal coordinate, pixels.
    pub x_px: f64,
    /// Vertical coordinate, pixels.
    pub y_px: f64,
}

/// A predicted landmark in pixels of the logged image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredLandmark {
    /// Landmark name (`garm_taxonomy::LANDMARK_NAMES`).
    pub class: String,
    /// Horizontal coordinate, pixels.
    pub x_px: f64,
    /// Vertical coordinate, pixels.
    pub y_px: f64,
    /// Class confidence in `[0, 1]`.
    pub score: f64,
}

/// The ground truth of one validation image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Garment class name (`garm_taxonomy::GARMENT_NAMES`).
    pub class: String,
    /// Garment box, pixels.
    pub box_px: BoxPx,
    /// Every annotated landmark.
    pub landmarks: Vec<GtLandmark>,
}

/// The model's prediction for one validation image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Predicted garment class name.
    pub class: String,
    /// Softmax probability of the predicted class, `[0, 1]`.
    pub score: f64,
    /// Predicted garment box, pixels.
    pub box_px: BoxPx,
    /// Decoded landmarks (after the confidence threshold).
    pub landmarks: Vec<PredLandmark>,
}

/// `/val/sample` (`garm.ValSample`): ground truth and prediction for one of the fixed
/// validation images logged every epoch, in pixels of the PNG logged on `/val/image`.
///
/// The report redraws overlays from this message without parsing Foxglove annotations. Its
/// log time is the `timestamp` of the matching `/val/image` and `/val/annotations` messages,
/// whose `frame_id` is `id`: that is how the reader gives images and annotations an epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValSample {
    /// Epoch after which the prediction was made (numbered from 1).
    pub epoch: u32,
    /// Sample id, e.g. `cloA00023`.
    pub id: String,
    /// Width of the logged image, pixels.
    pub width_px: u32,
    /// Height of the logged image, pixels.
    pub height_px: u32,
    /// Ground truth.
    pub gt: GroundTruth,
    /// Prediction.
    pub pred: Prediction,
}

/// Which stage of the data pipeline a [`ClassCounts`] message counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CountStage {
    /// The training split before class balancing.
    BeforeBalance,
    /// The training split after class balancing (repetition).
    AfterBalance,
    /// The training set actually used.
    Train,
    /// The validation split.
    Val,
}

impl CountStage {
    /// The JSON spelling of the stage.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::BeforeBalance => "before_balance",
            Self::AfterBalance => "after_balance",
            Self::Train => "train",
            Self::Val => "val",
        }
    }
}

/// `/data/class_counts` (`garm.ClassCounts`): images per garment class at one stage of the
/// data pipeline, logged once at the start of a run (a resumed run does not log them again).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassCounts {
    /// The stage counted.
    pub stage: CountStage,
    /// Number of images per garment class name.
    pub counts: BTreeMap<String, u32>,
}

/// The description of a run, stored as the MCAP metadata record `run` (every value a string).
///
/// A resumed run adds a `resume` record with the same keys describing the resuming process,
/// plus `keep_through_epoch`, `kept_messages` and `dropped_messages` in `extra`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunMeta {
    /// Ablation id: `base`, `sc`, `bridge` or `ad`.
    pub ablation: String,
    /// Seed of every random choice of the run.
    pub seed: u64,
    /// Git commit of the code, if known.
    pub git_commit: Option<String>,
    /// Wall-clock start time, nanoseconds since the Unix epoch.
    pub start_time_unix_ns: u64,
    /// burn backend name, e.g. `flex`.
    pub backend: String,
    /// Number of worker threads.
    pub threads: u32,
    /// Any further facts, e.g. the bundle path; keys must not collide with the fields above.
    pub extra: BTreeMap<String, String>,
}

/// The keys [`RunMeta`] reserves in the `run` record.
pub const RUN_META_KEYS: [&str; 6] = [
    "ablation",
    "seed",
    "git_commit",
    "start_time_unix_ns",
    "backend",
    "threads",
];

impl RunMeta {
    /// The record as MCAP metadata: every field a string, `git_commit` left out when `None`.
    ///
    /// Fails with [`RunLogError::ReservedMetadataKey`] when `extra` uses a reserved key.
    pub fn to_metadata(&self) -> Result<BTreeMap<String, String>> {
        if let Some(key) = self
            .extra
            .keys()
            .find(|k| RUN_META_KEYS.contains(&k.as_str()))
        {
            return Err(RunLogError::ReservedMetadataKey { key: key.clone() });
        }
        let mut map = self.extra.clone();
        map.insert("ablation".into(), self.ablation.clone());
        map.insert("seed".into(), self.seed.to_string());
        if let Some(commit) = &self.git_commit {
            map.insert("git_commit".into(), commit.clone());
        }
        map.insert(
            "start_time_unix_ns".into(),
            self.start_time_unix_ns.to_string(),
        );
        map.insert("backend".into(), self.backend.clone());
        map.insert("threads".into(), self.threads.to_string());
        Ok(map)
    }

    /// Parses a metadata record written by [`Self::to_metadata`]; `record` names it in errors.
    /// Keys that are not fields go to `extra`.
    pub fn from_metadata(record: &str, map: &BTreeMap<String, String>) -> Result<Self> {
        let get = |key: &'static str| {
            map.get(key).ok_or_else(|| RunLogError::MissingMetadataKey {
                record: record.to_owned(),
                key,
            })
        };
        let parse_u64 = |key: &'static str| -> Result<u64> {
            let value = get(key)?;
            value.parse().map_err(|_| RunLogError::BadMetadataValue {
                record: record.to_owned(),
                key,
                value: value.clone(),
                expected: "an unsigned integer",
            })
        };
        let threads = parse_u64("threads")?;
        let threads = u32::try_from(threads).map_err(|_| RunLogError::BadMetadataValue {
            record: record.to_owned(),
            key: "threads",
            value: threads.to_string(),
            expected: "an unsigned 32-bit integer",
        })?;
        Ok(Self {
            ablation: get("ablation")?.clone(),
            seed: parse_u64("seed")?,
            git_commit: map.get("git_commit").cloned(),
            start_time_unix_ns: parse_u64("start_time_unix_ns")?,
            backend: get("backend")?.clone(),
            threads,
            extra: map
                .iter()
                .filter(|(k, _)| !RUN_META_KEYS.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> RunMeta {
        RunMeta {
            ablation: "bridge".into(),
            seed: 7,
            git_commit: None,
            start_time_unix_ns: 1_700_000_000_000_000_000,
            backend: "flex".into(),
            threads: 2,
            extra: BTreeMap::from([("bundle".into(), "data/synth".into())]),
        }
    }

    #[test]
    fn run_meta_round_trips_through_strings() {
        let map = meta().to_metadata().unwrap();
        assert_eq!(map["seed"], "7");
        assert_eq!(map["start_time_unix_ns"], "1700000000000000000");
        assert!(!map.contains_key("git_commit"));
        assert_eq!(RunMeta::from_metadata("run", &map).unwrap(), meta());
    }

    #[test]
    fn reserved_extra_key_is_refused() {
        let mut m = meta();
        m.extra.insert("seed".into(), "3".into());
        let err = m.to_metadata().unwrap_err();
        assert!(matches!(err, RunLogError::ReservedMetadataKey { key } if key == "seed"));
    }

    #[test]
    fn bad_seed_is_reported_with_its_key() {
        let mut map = meta().to_metadata().unwrap();
        map.insert("seed".into(), "-1".into());
        let err = RunMeta::from_metadata("run", &map).unwrap_err();
        assert_eq!(
            err.to_string(),
            r#"metadata record "run" key "seed" has an invalid value "-1": expected an unsigned integer"#
        );
    }

    #[test]
    fn count_stage_serialises_in_snake_case() {
        let json = serde_json::to_string(&CountStage::BeforeBalance).unwrap();
        assert_eq!(json, r#""before_balance""#);
        assert_eq!(CountStage::AfterBalance.as_str(), "after_balance");
    }
}
