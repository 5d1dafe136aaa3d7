//! Finding the run logs under the runs folder and boiling each one down to what the report
//! uses ([`RunSummary`]); every later stage works on these in-memory summaries only.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use garm_runlog::{ClassCounts, RunLog, TrainLoss, ValMetrics, ValSample};

use crate::ablation::Ablation;
use crate::augmentation::Augmentation;
use crate::error::ReportError;

/// The file name of a run log inside its run folder.
pub const RUN_LOG_FILE: &str = "run.mcap";

/// The `split` value (key of the `run` record's extra keys) of runs validated on garments
/// never seen in training: shown in their own section, never mixed into Table 1, the
/// appendix, the plots or the claims. Any other value (`random`, `stratified`) or none marks
/// an ordinary run.
pub const UNSEEN_SPLIT: &str = "unseen-garments";

/// The top-level key of a training config that lists how the run departs from the paper.
pub const DEPARTURES_KEY: &str = "departures_from_paper";

/// One validation sample of the last logged epoch: its ground truth and prediction, with the
/// PNG it refers to when the log has it.
#[derive(Debug, Clone, PartialEq)]
pub struct VisualSample {
    /// Ground truth and prediction, in pixels of the PNG.
    pub sample: ValSample,
    /// The `/val/image` PNG of the same epoch and id.
    pub png: Option<Vec<u8>>,
}

/// Everything the report takes from one run log.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// The run folder's name relative to the runs folder (e.g. `base-s1`); identifies the run
    /// in the report, which never prints absolute paths.
    pub name: String,
    /// The ablation of the `run` record.
    pub ablation: Ablation,
    /// The seed of the `run` record.
    pub seed: u64,
    /// The log was cut short (the run was killed); everything before the cut is used.
    pub truncated: bool,
    /// `/train/loss`, sorted by global step.
    pub train_loss: Vec<TrainLoss>,
    /// `/val/metrics`, one per epoch (the last message of an epoch wins), sorted by epoch.
    pub val_metrics: Vec<ValMetrics>,
    /// `/data/class_counts`, in log order.
    pub class_counts: Vec<ClassCounts>,
    /// The validation samples of the highest epoch that has any, sorted by sample id.
    pub samples: Vec<VisualSample>,
    /// The `split` key of the `run` record, if any ([`UNSEEN_SPLIT`] marks unseen garments).
    pub split: Option<String>,
    /// The config's `departures_from_paper` list (empty when the config has none).
    pub departures: Vec<String>,
    /// How the run's augmented data departs from the paper's
    /// ([`crate::augmentation::Augmentation::departures`] of its `augment.json`); empty for
    /// runs on plain data and for logs written before the attachment existed.
    pub augment_departures: Vec<String>,
}

impl RunSummary {
    /// A summary with no messages, for building test data by hand.
    pub fn empty(name: &str, ablation: Ablation, seed: u64) -> Self {
        Self {
            name: name.to_owned(),
            ablation,
            seed,
            truncated: false,
            train_loss: Vec::new(),
            val_metrics: Vec::new(),
            class_counts: Vec::new(),
            samples: Vec::new(),
            split: None,
            departures: Vec::new(),
            augment_departures: Vec::new(),
        }
    }

    /// Boils a run log down; `name` is the run's folder name, `path` the log (for errors).
    pub fn from_log(name: &str, path: &Path, log: &RunLog) -> Result<Self, ReportError> {
        let meta = log.run_meta().map_err(|source| ReportError::RunLog {
            path: path.to_path_buf(),
            source,
        })?;
        let ablation =
            Ablation::from_id(&meta.ablation).ok_or_else(|| ReportError::UnknownAblation {
                ablation: meta.ablation.clone(),
                path: path.to_path_buf(),
            })?;
        check_values(log, path)?;
        let mut train_loss = log.train_loss.clone();
        train_loss.sort_by_key(|l| l.step);
        let by_epoch: BTreeMap<u32, &ValMetrics> =
            log.val_metrics.iter().map(|m| (m.epoch, m)).collect();
        let samples = match log.val_samples.iter().map(|s| s.epoch).max() {
            None => Vec::new(),
            Some(epoch) => {
                let mut by_id: BTreeMap<&str, VisualSample> = BTreeMap::new();
                for s in log.val_samples.iter().filter(|s| s.epoch == epoch) {
                    let png = log
                        .val_images
                        .iter()
                        .rev()
                        .find(|i| i.epoch == epoch && i.id == s.id)
                        .map(|i| i.data.clone());
                    by_id.insert(
                        &s.id,
                        VisualSample {
                            sample: s.clone(),
                            png,
                        },
                    );
                }
                by_id.into_values().collect()
            }
        };
        Ok(Self {
            name: name.to_owned(),
            ablation,
            seed: meta.seed,
            truncated: log.truncated,
            train_loss,
            val_metrics: by_epoch.into_values().cloned().collect(),
            class_counts: log.class_counts.clone(),
            samples,
            split: meta.extra.get("split").cloned(),
            departures: departures(log, path)?,
            augment_departures: match log.augment_json() {
                None => Vec::new(),
                Some(text) => Augmentation::from_json(text)
                    .map_err(|reason| ReportError::Departures {
                        reason,
                        path: path.to_path_buf(),
                    })?
                    .departures(),
            },
        })
    }

    /// Whether the run was validated on garments never seen in training ([`UNSEEN_SPLIT`]).
    pub fn is_unseen(&self) -> bool {
        self.split.as_deref() == Some(UNSEEN_SPLIT)
    }

    /// The metrics of the last finished epoch.
    pub fn final_metrics(&self) -> Option<&ValMetrics> {
        self.val_metrics.last()
    }

    /// The last finished epoch (0 when none).
    pub fn epochs_done(&self) -> u32 {
        self.final_metrics().map_or(0, |m| m.epoch)
    }
}

/// The largest logged validation image side the report accepts, pixels.
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// Checks every value of `log` that the report uses against its documented range (see the
/// crate documentation); the error names `path`, the topic, the epoch and the field.
pub fn check_values(log: &RunLog, path: &Path) -> Result<(), ReportError> {
    let bad = |field: String, value: String, expected: &'static str| ReportError::OutOfRange {
        field,
        value,
        expected,
        path: path.to_path_buf(),
    };
    const FRACTION: &str = "a fraction in [0, 1]";
    const NON_NEGATIVE: &str = "a finite number >= 0";
    let fraction = |field: String, v: f64| {
        if v.is_finite() && (0.0..=1.0).contains(&v) {
            Ok(())
        } else {
            Err(bad(field, v.to_string(), FRACTION))
        }
    };
    let non_negative = |field: String, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(bad(field, v.to_string(), NON_NEGATIVE))
        }
    };
    let epoch_from_one = |field: String, epoch: u32| {
        if epoch >= 1 {
            Ok(())
        } else {
            Err(bad(field, epoch.to_string(), "an epoch numbered from 1"))
        }
    };
    for m in &log.val_metrics {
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
    }
    let mut by_step: Vec<&TrainLoss> = log.train_loss.iter().collect();
    by_step.sort_by_key(|l| l.step);
    for l in &by_step {
        let at = |f: &str| format!("/train/loss step {} {f}", l.step);
        epoch_from_one(at("epoch"), l.epoch)?;
        non_negative(at("total"), l.total)?;
        for (term, v) in &l.terms {
            non_negative(at(&format!("terms.{term}")), *v)?;
        }
        non_negative(at("learning_rate"), l.learning_rate)?;
        non_negative(at("images_per_sec"), l.images_per_sec)?;
    }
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
        log.val_metrics.iter().max_by_key(|m| m.epoch),
    ) && m.epoch > last_trained
    {
        return Err(bad(
            format!("/val/metrics epoch {} epoch", m.epoch),
            m.epoch.to_string(),
            "no validation epoch beyond the last trained epoch (/train/loss)",
        ));
    }
    for v in &log.val_samples {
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
        let boxes = [("gt.box_px", &v.gt.box_px), ("pred.box_px", &v.pred.box_px)];
        let mut coords: Vec<(String, f64)> = Vec::new();
        for (name, b) in boxes {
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
    }
    Ok(())
}

/// The config's [`DEPARTURES_KEY`] list: from the `config.json` attachment (the config file
/// as given) when the log has one, else from the `config` metadata record, where the
/// trainer's flattening stores an array as its JSON text. Absent: empty. Present but not an
/// array of strings, or an attachment that is not JSON: an error naming the log.
fn departures(log: &RunLog, path: &Path) -> Result<Vec<String>, ReportError> {
    let bad = |reason: String| ReportError::Departures {
        reason,
        path: path.to_path_buf(),
    };
    let value: Option<serde_json::Value> =
        match log.attachment(garm_runlog::schema::ATTACHMENT_CONFIG) {
            Some(attachment) => {
                let config: serde_json::Value = serde_json::from_slice(&attachment.data)
                    .map_err(|e| bad(format!("the config.json attachment is not json ({e})")))?;
                config.get(DEPARTURES_KEY).cloned()
            }
            None => match log.config().and_then(|c| c.get(DEPARTURES_KEY)) {
                Some(text) => Some(serde_json::from_str(text).map_err(|e| {
                    bad(format!(
                        "the config record's {DEPARTURES_KEY} is not a json array ({e})"
                    ))
                })?),
                None => None,
            },
        };
    match value {
        None | Some(serde_json::Value::Null) => Ok(Vec::new()),
        Some(v) => serde_json::from_value(v)
            .map_err(|e| bad(format!("{DEPARTURES_KEY} is not an array of strings ({e})"))),
    }
}

/// The run logs found under `runs_dir`: `runs_dir/NAME/run.mcap` for every sub-folder
/// `NAME`, sorted by name. Only one level is searched.
pub fn find_run_logs(runs_dir: &Path) -> Result<Vec<(String, PathBuf)>, ReportError> {
    let entries = std::fs::read_dir(runs_dir)
        .map_err(|e| ReportError::io("list run folders in", runs_dir, e))?;
    let mut found = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| ReportError::io("list run folders in", runs_dir, e))?;
        let log = entry.path().join(RUN_LOG_FILE);
        if log.is_file() {
            found.push((entry.file_name().to_string_lossy().into_owned(), log));
        }
    }
    found.sort();
    if found.is_empty() {
        return Err(ReportError::NoRuns {
            path: runs_dir.to_path_buf(),
        });
    }
    Ok(found)
}

/// Reads every run log under `runs_dir` ([`find_run_logs`]), sorted by ablation, seed and
/// name, and the warnings about them (truncated logs, reader warnings, runs without a
/// finished epoch), each naming the run.
pub fn load_runs(runs_dir: &Path) -> Result<(Vec<RunSummary>, Vec<String>), ReportError> {
    let mut runs = Vec::new();
    let mut warnings = Vec::new();
    for (name, path) in find_run_logs(runs_dir)? {
        let log = RunLog::read(&path).map_err(|source| ReportError::RunLog {
            path: path.clone(),
            source,
        })?;
        let run = RunSummary::from_log(&name, &path, &log)?;
        if log.truncated {
            warnings.push(format!(
                "run {name}: the log is cut short ({}); its complete part is used",
                log.stop_reason.as_deref().unwrap_or("no reason given")
            ));
        }
        for w in &log.warnings {
            warnings.push(format!("run {name}: {w}"));
        }
        if run.val_metrics.is_empty() {
            warnings.push(format!(
                "run {name}: no finished epoch (/val/metrics); left out of the tables"
            ));
        }
        runs.push(run);
    }
    sort_runs(&mut runs);
    Ok((runs, warnings))
}

/// The order every table and plot iterates runs in: ablation, then seed, then name.
pub fn sort_runs(runs: &mut [RunSummary]) {
    runs.sort_by(|a, b| (a.ablation, a.seed, &a.name).cmp(&(b.ablation, b.seed, &b.name)));
}

/// The runs of `ablation`, in the order of `runs`.
pub fn runs_of(runs: &[RunSummary], ablation: Ablation) -> impl Iterator<Item = &RunSummary> {
    runs.iter().filter(move |r| r.ablation == ablation)
}
