//! "On real photos": how each run did on the real photos it predicted after training.
//!
//! `cargo xtask reproduce` has every trained run predict a CTU tree of real photos (by
//! default the three real CTU photos of the repository) with `garm predict --ctu DIR
//! --decode per-class`, and keeps what it wrote in the run folder ([`RealPhotos::load`]):
//!
//! ```text
//! RUN/real/predictions.json    garm-eval's prediction file, in each photo's pixels
//! RUN/real/ground_truth.json   the photos' ground truth, same format and frame
//! RUN/real/overlays/ID.png     the prediction drawn on photo ID
//! RUN/real/overlays/ID.gt.png  its ground truth drawn on it
//! ```
//!
//! For each run and photo the section gives the predicted garment class, its confidence
//! and whether it is right, and PCK@0.1 as issue 39 defines it ([`REAL_PCK_RULE`]): a
//! ground-truth landmark other than a fold point counts when a predicted point of its class
//! lies within 0.1 x the longer side of the ground-truth garment box, in the photo's
//! pixels. Both are computed by `garm-eval` (`classification::garment_errors`,
//! `pck::pck_count`) from the two files; the report computes no metric itself. A run's
//! PCK pools its photos' landmarks; the summary averages the runs' PCK per ablation and
//! overall.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use garm_eval::classification::garment_errors;
use garm_eval::pck::{PckCount, PckRule, pck_count};
use garm_eval::{EvalSet, ImageRecord};
use polars::prelude::Column;

use crate::ablation::Ablation;
use crate::document::Block;
use crate::error::ReportError;
use crate::runs::{RunSummary, runs_of};
use crate::stats::{Spread, pct1, round_to, spread_cell};
use crate::table::{Align, TextTable, csv_bytes, frame};

/// The folder of a run's real-photo predictions.
pub const REAL_DIR: &str = "real";
/// The predictions in it.
pub const PREDICTIONS_FILE: &str = "predictions.json";
/// The ground truth in it.
pub const GROUND_TRUTH_FILE: &str = "ground_truth.json";
/// The overlays' folder in it: `ID.png` (prediction), `ID.gt.png` (ground truth).
pub const OVERLAY_DIR: &str = "overlays";
/// The PCK threshold, a fraction of the ground-truth box's longer side.
pub const REAL_PCK_THRESHOLD: f64 = 0.1;

/// Issue 39's PCK: any predicted point of the landmark's class, fold points left out.
pub fn real_pck_rule() -> PckRule {
    PckRule::any_but_folds()
}

/// The rule in words, for the report.
pub const REAL_PCK_RULE: &str = "PCK@0.1 as issue 39 defines it: a ground-truth landmark \
other than a fold point (`fold_1`, `fold_2`) counts when a predicted point of its class lies \
within 0.1 x the longer side of the ground-truth garment box, in the photo's pixels \
(`garm-eval --pck-match any --pck-exclude fold_1,fold_2`); with one point per landmark class \
this is the same as trying the best-scored point. A run's PCK pools the landmarks of its \
photos.";

/// The two overlays of one photo, as the run wrote them (PNG bytes); `None` when missing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overlays {
    /// `overlays/ID.png`, the prediction.
    pub prediction: Option<Vec<u8>>,
    /// `overlays/ID.gt.png`, the ground truth.
    pub ground_truth: Option<Vec<u8>>,
}

/// What one run wrote into `RUN/real/`.
#[derive(Debug, Clone, PartialEq)]
pub struct RealPhotos {
    /// `ground_truth.json`.
    pub ground_truth: EvalSet,
    /// `predictions.json`.
    pub predictions: EvalSet,
    /// The overlays of each ground-truth photo, by id.
    pub overlays: BTreeMap<String, Overlays>,
}

impl RealPhotos {
    /// Reads `run_dir/real/`: `None` when the folder does not exist (the run predicted no
    /// photos). Both files must be garm-eval files, the ground truth valid as such and the
    /// predictions valid against it (the same frame); otherwise an error naming the file.
    /// Overlays are optional (missing ones are drawn grey).
    pub fn load(run_dir: &Path) -> Result<Option<RealPhotos>, ReportError> {
        let dir = run_dir.join(REAL_DIR);
        if !dir.is_dir() {
            return Ok(None);
        }
        let read = |name: &str| -> Result<(EvalSet, PathBuf), ReportError> {
            let path = dir.join(name);
            match EvalSet::from_json_file(&path) {
                Ok(set) => Ok((set, path)),
                Err(source) => Err(ReportError::RealPhotos { path, source }),
            }
        };
        let (ground_truth, gt_path) = read(GROUND_TRUTH_FILE)?;
        ground_truth
            .validate_ground_truth(&gt_path.display().to_string())
            .map_err(|source| ReportError::RealPhotos {
                path: gt_path.clone(),
                source,
            })?;
        let (predictions, pred_path) = read(PREDICTIONS_FILE)?;
        predictions
            .validate_predictions(&ground_truth, &pred_path.display().to_string())
            .map_err(|source| ReportError::RealPhotos {
                path: pred_path.clone(),
                source,
            })?;
        let mut overlays = BTreeMap::new();
        for image in &ground_truth.images {
            // An id is a file name here only when it is one plain name (no `..`, no `/`).
            let plain = matches!(
                Path::new(&image.id).components().collect::<Vec<_>>()[..],
                [std::path::Component::Normal(_)]
            );
            let png = |suffix: &str| -> Result<Option<Vec<u8>>, ReportError> {
                if !plain {
                    return Ok(None);
                }
                let path = dir.join(OVERLAY_DIR).join(format!("{}{suffix}", image.id));
                match std::fs::read(&path) {
                    Ok(bytes) => Ok(Some(bytes)),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                    Err(e) => Err(ReportError::io("read", path, e)),
                }
            };
            overlays.insert(
                image.id.clone(),
                Overlays {
                    prediction: png(".png")?,
                    ground_truth: png(".gt.png")?,
                },
            );
        }
        Ok(Some(RealPhotos {
            ground_truth,
            predictions,
            overlays,
        }))
    }
}

/// One photo as one run predicted it.
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoResult {
    /// The photo's id (`cloA00023`).
    pub id: String,
    /// Its garment class.
    pub true_class: String,
    /// The predicted class and its confidence; `None` without a predicted garment.
    pub predicted: Option<(String, Option<f64>)>,
    /// Whether the predicted class is the true one (`garm-eval`'s classification error of
    /// the photo is 0).
    pub class_right: bool,
    /// Its landmarks found under [`real_pck_rule`] at [`REAL_PCK_THRESHOLD`].
    pub pck: PckCount,
}

/// The one-image set of `image`, in the taxonomy of `of`.
fn single(of: &EvalSet, image: Option<&ImageRecord>) -> EvalSet {
    EvalSet {
        decoding: None,
        images: image.into_iter().cloned().collect(),
        taxonomy: of.taxonomy.clone(),
    }
}

/// Every ground-truth photo of `real`, scored, in file order.
pub fn photo_results(real: &RealPhotos) -> Vec<PhotoResult> {
    let predicted = real.predictions.by_id();
    let rule = real_pck_rule();
    real.ground_truth
        .images
        .iter()
        .map(|truth| {
            let guess = predicted.get(truth.id.as_str()).copied();
            let gt = single(&real.ground_truth, Some(truth));
            let pred = single(&real.predictions, guess);
            PhotoResult {
                id: truth.id.clone(),
                true_class: truth
                    .garment
                    .as_ref()
                    .map_or_else(String::new, |g| g.class.clone()),
                predicted: guess
                    .and_then(|p| p.garment.as_ref())
                    .map(|g| (g.class.clone(), g.score)),
                class_right: garment_errors(&gt, &pred).classification_error == 0.0,
                pck: pck_count(&gt, &pred, REAL_PCK_THRESHOLD, &rule),
            }
        })
        .collect()
}

/// One run's results on its photos: `None` for a run without `real/`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResults<'a> {
    /// The run.
    pub run: &'a RunSummary,
    /// Its photos, scored.
    pub photos: Option<Vec<PhotoResult>>,
}

impl RunResults<'_> {
    /// Photos whose class the run named right, and photos.
    pub fn classes_right(&self) -> Option<(usize, usize)> {
        let photos = self.photos.as_ref()?;
        Some((
            photos.iter().filter(|p| p.class_right).count(),
            photos.len(),
        ))
    }

    /// The run's landmarks found and counted, pooled over its photos.
    pub fn pck(&self) -> Option<PckCount> {
        let photos = self.photos.as_ref()?;
        Some(PckCount {
            hits: photos.iter().map(|p| p.pck.hits).sum(),
            landmarks: photos.iter().map(|p| p.pck.landmarks).sum(),
        })
    }
}

/// The section's numbers for `runs` (in report order).
#[derive(Debug, Clone, PartialEq)]
pub struct RealSection<'a> {
    /// Every run, predicted or not.
    pub runs: Vec<RunResults<'a>>,
    /// Every photo id any run predicted, sorted, with its true class (the first run's).
    pub photos: BTreeMap<String, String>,
}

/// The section of `runs`.
pub fn real_section(runs: &[RunSummary]) -> RealSection<'_> {
    let runs: Vec<RunResults<'_>> = runs
        .iter()
        .map(|run| RunResults {
            run,
            photos: run.real.as_ref().map(photo_results),
        })
        .collect();
    let mut photos = BTreeMap::new();
    for r in &runs {
        for p in r.photos.iter().flatten() {
            photos
                .entry(p.id.clone())
                .or_insert_with(|| p.true_class.clone());
        }
    }
    RealSection { runs, photos }
}

/// `3 of 5`.
fn of(hits: usize, n: usize) -> String {
    format!("{hits} of {n}")
}

/// `57.1 (8 of 14)`; `-` when nothing was counted.
fn pck_cell(count: PckCount) -> String {
    match count.share() {
        Some(share) => format!("{} ({})", pct1(share), of(count.hits, count.landmarks)),
        None => "-".to_owned(),
    }
}

impl RealSection<'_> {
    /// Whether some run predicted the photos.
    pub fn any_predicted(&self) -> bool {
        self.runs.iter().any(|r| r.photos.is_some())
    }

    /// One row per run: each photo's predicted class, confidence, right or wrong and its
    /// landmarks found, then the run's classes right and PCK.
    pub fn runs_table(&self) -> TextTable {
        let mut header = vec!["run".to_owned(), "model".to_owned(), "seed".to_owned()];
        header.extend(
            self.photos
                .iter()
                .map(|(id, class)| format!("`{id}` ({class})")),
        );
        header.extend(["classes right".to_owned(), "PCK@0.1 (%)".to_owned()]);
        let mut align = vec![Align::Left, Align::Left, Align::Right];
        align.extend(self.photos.iter().map(|_| Align::Left));
        align.extend([Align::Right, Align::Right]);
        let rows = self
            .runs
            .iter()
            .map(|r| {
                let mut row = vec![
                    format!("`{}`", r.run.name),
                    r.run.ablation.paper_name().to_owned(),
                    r.run.seed.to_string(),
                ];
                for id in self.photos.keys() {
                    let found = r.photos.as_ref().map(|ps| ps.iter().find(|p| &p.id == id));
                    row.push(match found {
                        None => "not predicted".to_owned(),
                        Some(None) => "not in its photos".to_owned(),
                        Some(Some(p)) => photo_cell(p),
                    });
                }
                row.push(r.classes_right().map_or("-".to_owned(), |(k, n)| of(k, n)));
                row.push(r.pck().map_or("-".to_owned(), pck_cell));
                row
            })
            .collect();
        TextTable {
            header,
            align,
            rows,
        }
    }

    /// One row per ablation with predictions, then all of them: runs, classes right over
    /// runs x photos, mean ± sd of the runs' PCK.
    pub fn summary_table(&self) -> TextTable {
        let mut rows = Vec::new();
        for a in Ablation::ALL {
            let of_a: Vec<&RunResults<'_>> = self
                .runs
                .iter()
                .filter(|r| r.run.ablation == a && r.photos.is_some())
                .collect();
            if !of_a.is_empty() {
                rows.push(summary_row(a.paper_name(), &of_a));
            }
        }
        let all: Vec<&RunResults<'_>> = self.runs.iter().filter(|r| r.photos.is_some()).collect();
        rows.push(summary_row("all", &all));
        TextTable {
            header: [
                "model",
                "runs",
                "classes right (runs x photos)",
                "PCK@0.1 (%), mean over runs",
            ]
            .map(String::from)
            .to_vec(),
            align: vec![Align::Left, Align::Right, Align::Right, Align::Right],
            rows,
        }
    }

    /// The summary line: classes right over every prediction, mean PCK per ablation and
    /// overall.
    pub fn summary_line(&self) -> String {
        let predicted: Vec<&RunResults<'_>> =
            self.runs.iter().filter(|r| r.photos.is_some()).collect();
        let (right, total) = classes_right(&predicted);
        let mut means: Vec<String> = Ablation::ALL
            .into_iter()
            .filter_map(|a| {
                let of_a: Vec<&RunResults<'_>> = predicted
                    .iter()
                    .copied()
                    .filter(|r| r.run.ablation == a)
                    .collect();
                mean_pck(&of_a).map(|m| format!("{} {} %", a.paper_name(), pct1(m.mean)))
            })
            .collect();
        match mean_pck(&predicted) {
            Some(m) => means.push(format!(
                "overall {} % ({} run{})",
                pct1(m.mean),
                m.n,
                if m.n == 1 { "" } else { "s" }
            )),
            None => means.push("overall - (no landmark counted)".to_owned()),
        }
        format!(
            "Summary: {} of {} predictions (runs x photos) name the garment class right; mean \
             PCK@0.1 over the runs: {}.",
            right,
            total,
            means.join(", ")
        )
    }

    /// `real_photos.csv`: one row per predicted run and photo.
    pub fn csv(&self) -> Result<Vec<u8>, ReportError> {
        const NAME: &str = "real_photos.csv";
        let rows: Vec<(&RunResults<'_>, &PhotoResult)> = self
            .runs
            .iter()
            .flat_map(|r| r.photos.iter().flatten().map(move |p| (r, p)))
            .collect();
        let strs = |f: &dyn Fn(&RunResults<'_>, &PhotoResult) -> Option<String>| {
            rows.iter().map(|(r, p)| f(r, p)).collect::<Vec<_>>()
        };
        let df = frame(
            vec![
                Column::new("run".into(), strs(&|r, _| Some(r.run.name.clone()))),
                Column::new(
                    "ablation".into(),
                    strs(&|r, _| Some(r.run.ablation.id().to_owned())),
                ),
                Column::new(
                    "seed".into(),
                    rows.iter().map(|(r, _)| r.run.seed).collect::<Vec<_>>(),
                ),
                Column::new("photo".into(), strs(&|_, p| Some(p.id.clone()))),
                Column::new(
                    "true_class".into(),
                    strs(&|_, p| Some(p.true_class.clone())),
                ),
                Column::new(
                    "predicted_class".into(),
                    strs(&|_, p| p.predicted.as_ref().map(|(c, _)| c.clone())),
                ),
                Column::new(
                    "score".into(),
                    rows.iter()
                        .map(|(_, p)| {
                            p.predicted
                                .as_ref()
                                .and_then(|(_, s)| *s)
                                .map(|s| round_to(s, 3))
                        })
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "class_right".into(),
                    rows.iter().map(|(_, p)| p.class_right).collect::<Vec<_>>(),
                ),
                Column::new(
                    "pck_hits".into(),
                    rows.iter()
                        .map(|(_, p)| p.pck.hits as u64)
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "pck_landmarks".into(),
                    rows.iter()
                        .map(|(_, p)| p.pck.landmarks as u64)
                        .collect::<Vec<_>>(),
                ),
                Column::new(
                    "pck_pct".into(),
                    rows.iter()
                        .map(|(_, p)| p.pck.share().map(|s| round_to(100.0 * s, 3)))
                        .collect::<Vec<_>>(),
                ),
            ],
            NAME,
        )?;
        csv_bytes(df, NAME)
    }

    /// The index's blocks; `figure` is the composed overlays' block.
    pub fn blocks(&self, figure: Block) -> Vec<Block> {
        use Block::*;
        let mut blocks = vec![Heading(2, "On real photos".to_owned())];
        if !self.any_predicted() {
            let names: Vec<String> = self
                .runs
                .iter()
                .map(|r| format!("`{}`", r.run.name))
                .collect();
            blocks.push(Para(format!(
                "No run has real-photo predictions (`RUN/{REAL_DIR}/`, which `cargo xtask \
                 reproduce` writes for every run it trained, with its weights `model.bpk`): \
                 not predicted: {}.",
                if names.is_empty() {
                    "no runs".to_owned()
                } else {
                    names.join(", ")
                }
            )));
            return blocks;
        }
        blocks.extend([
            Para(format!(
                "The real photos each run predicted after training (`garm predict --ctu \
                 --decode per-class`, in the run's `{REAL_DIR}/` folder), scored against \
                 their annotations. Each photo's cell: the predicted garment class, its \
                 confidence, right or wrong, and its landmarks found of those counted. \
                 {REAL_PCK_RULE}"
            )),
            Table(self.runs_table()),
            Table(self.summary_table()),
            Para(self.summary_line()),
            figure,
        ]);
        blocks
    }
}

/// `pants 0.93, right; 4 of 5`.
fn photo_cell(p: &PhotoResult) -> String {
    let class = match &p.predicted {
        Some((class, Some(score))) => format!("{class} {score:.2}"),
        Some((class, None)) => class.clone(),
        None => "no garment".to_owned(),
    };
    let verdict = if p.class_right { "right" } else { "wrong" };
    let landmarks = if p.pck.landmarks == 0 {
        "no landmark counted".to_owned()
    } else {
        of(p.pck.hits, p.pck.landmarks)
    };
    format!("{class}, {verdict}; {landmarks}")
}

fn classes_right(runs: &[&RunResults<'_>]) -> (usize, usize) {
    runs.iter()
        .filter_map(|r| r.classes_right())
        .fold((0, 0), |(k, n), (a, b)| (k + a, n + b))
}

/// Mean and spread of the runs' PCK (runs with landmarks counted).
fn mean_pck(runs: &[&RunResults<'_>]) -> Option<Spread> {
    let values: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.pck().and_then(|c| c.share()))
        .collect();
    Spread::of(&values)
}

fn summary_row(name: &str, runs: &[&RunResults<'_>]) -> Vec<String> {
    let (right, total) = classes_right(runs);
    vec![
        name.to_owned(),
        runs.len().to_string(),
        of(right, total),
        spread_cell(mean_pck(runs)),
    ]
}

/// The runs of `ablation` with predictions, in report order (lowest seed first).
pub fn predicted_runs(
    runs: &[RunSummary],
    ablation: Ablation,
) -> impl Iterator<Item = &RunSummary> {
    runs_of(runs, ablation).filter(|r| r.real.is_some())
}
