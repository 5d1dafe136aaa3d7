//! Finding the run logs under the runs folder and boiling each one down to what the report
//! uses ([`RunSummary`]); every later stage works on these in-memory summaries only.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use garm_runlog::{ClassCounts, RunLog, TrainLoss, ValMetrics, ValSample};
use garm_taxonomy::Taxonomy;

use crate::ablation::Ablation;
use crate::augmentation::Augmentation;
use crate::error::ReportError;
use crate::real::RealPhotos;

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
    /// The classes the run trained on (the log's `taxonomy.json`; CTU's for older logs).
    pub taxonomy: Taxonomy,
    /// What the run wrote into `RUN/real/` ([`crate::real::RealPhotos::load`]): its
    /// predictions of the real photos; `None` when it predicted none.
    pub real: Option<RealPhotos>,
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
            taxonomy: Taxonomy::ctu(),
            real: None,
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
            taxonomy: log.taxonomy().map_err(|reason| ReportError::Taxonomy {
                reason,
                path: path.to_path_buf(),
            })?,
            real: None,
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

/// Checks every value of `log` that the report uses against its documented range
/// ([`RunLog::check_ranges`]); the error names `path`, the topic, the epoch and the field.
pub fn check_values(log: &RunLog, path: &Path) -> Result<(), ReportError> {
    log.check_ranges().map_err(|e| ReportError::OutOfRange {
        field: e.field,
        value: e.value,
        expected: e.expected,
        path: path.to_path_buf(),
    })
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
        let mut run = RunSummary::from_log(&name, &path, &log)?;
        if let Some(folder) = path.parent() {
            run.real = RealPhotos::load(folder)?;
        }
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

/// The classes every one of `runs` trained on: CTU's for no runs; runs of different
/// classes are an error naming the first run and the one that differs.
pub fn common_taxonomy(runs: &[RunSummary]) -> Result<Taxonomy, ReportError> {
    let Some(first) = runs.first() else {
        return Ok(Taxonomy::ctu());
    };
    for other in &runs[1..] {
        if let Some(reason) = first.taxonomy.mismatch(&other.taxonomy) {
            return Err(ReportError::MixedTaxonomies {
                first: first.name.clone(),
                other: other.name.clone(),
                reason,
            });
        }
    }
    Ok(first.taxonomy.clone())
}

/// The order every table and plot iterates runs in: ablation, then seed, then name.
pub fn sort_runs(runs: &mut [RunSummary]) {
    runs.sort_by(|a, b| (a.ablation, a.seed, &a.name).cmp(&(b.ablation, b.seed, &b.name)));
}

/// The runs of `ablation`, in the order of `runs`.
pub fn runs_of(runs: &[RunSummary], ablation: Ablation) -> impl Iterator<Item = &RunSummary> {
    runs.iter().filter(move |r| r.ablation == ablation)
}
