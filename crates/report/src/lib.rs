//! The GarmNet report: regenerates the paper's Table 1, its appendix table of per-landmark AP
//! and the plots of the four ablations from the MCAP run logs, with the paper's numbers beside
//! ours. It reads only the run logs (through `garm-runlog`); it links neither burn nor the
//! model crate, and recomputes no metric.
//!
//! # Input
//!
//! A runs folder whose sub-folders each hold one `run.mcap` ([`runs::find_run_logs`]; one
//! level deep, sorted by name). The `run` metadata record gives each run's ablation (`base`,
//! `sc`, `bridge`, `ad`) and seed; several seeds per ablation are averaged. Truncated logs are
//! used up to their cut and reported as warnings. Runs whose `run` record has `split` =
//! `unseen-garments` ([`runs::UNSEEN_SPLIT`]) are kept out of every paper comparison and
//! shown in their own section ([`unseen`]); a config's `departures_from_paper` list is
//! printed ([`departures`]), as is how a run's augmented data departs from the paper's
//! ([`augmentation`], from the `augment.json` attached to its log); `RUNS/ceiling.json`, if present, adds the detector ceiling
//! table to the appendix ([`ceiling`]). A run folder's `real/`, if present, holds the run's
//! predictions of real photos, read for the section "On real photos" ([`real`]).
//!
//! # Output
//!
//! [`generate`] writes [`REPORT_FILES`] into the output folder:
//!
//! | file | content |
//! |---|---|
//! | `claims.md`, `claims.csv` | the paper's claims (a)–(d) judged on our runs ([`claims()`]): the paper's numbers, ours as mean ± sd over seeds, a verdict by the rule of [`claims::CLAIMS_RULE`] under each scoring (Pascal VOC, and as the original code where the scoring matters), and which part of each gap to the paper the scoring explains ([`claims::ProtocolGap`]) |
//! | `table1.md`, `table1.csv` | Table 1 ([`table1()`]): classification error and classif.+local. error of the last finished epoch, ours (mean ± sample std over seeds, `runs` = n; the latter also scored as the original code) and the paper's; rows GarmNet, GarmNet (S.C.) (not in the paper's table: paper cells empty), GarmNet-B, GarmNet-B (A.D.) |
//! | `appendix.md`, `appendix.csv`, `appendix_all_point.csv` | the appendix table ([`appendix()`]): mean AP then the 27 landmarks in `garm_taxonomy::PAPER_LANDMARK_ROWS` order, four ablations, ours (the 11-point table also scored as the original code) and the paper's; `.md` holds both interpolations and the decoding table ([`decoding::decoding_table`]: mAP and duplicates per image with every cell decoded and one point per landmark class) |
//! | `loss.png/svg` | training loss (total) per global step, one line per run |
//! | `val_map.png/svg`, `val_clsloc.png/svg` | validation mAP (11-point) and classif.+local. error per epoch (Pascal VOC), paper values dashed |
//! | `val_map_original.png/svg`, `val_clsloc_original.png/svg` | the same scored as the original code (`ValMetrics::original`), for the runs that log it |
//! | `table1.png/svg` | Table 1 as grouped bars, ours (Pascal VOC and, for the classif.+local. error, scored as the original code) vs paper, ±1 std error bars when several seeds ran |
//! | `landmark_ap.png/svg` | per-landmark AP bars of the four ablations, ours and the paper's |
//! | `class_balance.png/svg` | training images per class before/after balancing (`/data/class_counts` of the `ad` run) |
//! | `val_grid.png` | validation images of the last logged epoch with predicted and ground-truth boxes and landmarks, GarmNet (S.C.) above GarmNet above the ground truth |
//! | `real_photos.csv`, `real_photos.png` | the real photos each run predicted after training (`RUN/real/`, [`real`]): per run and photo the predicted class, its confidence, right or wrong and PCK@0.1 as issue 39 defines it; the overlays the runs drew beside the ground truth |
//! | `index.md`, `index.html` | everything above with definitions; the HTML is self-contained (PNGs as base64 data URIs) |
//!
//! CSV files hold percentages rounded to 3 decimals (`*_pct` columns), empty cells for
//! missing values. Markdown tables print one decimal and `-` for missing values (AP of a
//! landmark class without ground truth in our validation set, no run of an ablation, or
//! logs that predate the original protocol's metrics). Plot axes are labelled at their
//! ticks' exact values ([`plot::ticks`]).
//!
//! # Determinism
//!
//! The report is a pure function of the logs' content: no timestamps or absolute paths are
//! written, runs are iterated sorted by (ablation, seed, folder name), maps are `BTreeMap`s,
//! numbers are printed with fixed formats, CSV is written by one thread, and the plots' text
//! is drawn with the embedded DejaVu Sans font ([`plot::font`]), never a system font. Two
//! reports of the same logs are byte-identical on any machine running the same build.
//!
//! # Overwriting
//!
//! [`generate`] writes into a missing or empty folder; a non-empty folder is refused unless
//! [`ReportOptions::force`], which overwrites the report's own files and leaves any other file
//! there alone. The runs folder and run folders are never accepted as output. All files are
//! built in memory first, so a failing report writes nothing; they are then written into a
//! staged folder `OUT.tmp-PID` (removed on error and on Ctrl-C) that replaces a missing or
//! empty `OUT` in one rename, or whose files are renamed one by one into a non-empty `OUT`
//! ([`output::write_report_files`]).
//!
//! # Damaged or implausible logs
//!
//! Every value the report uses is checked against its documented range before anything is
//! built ([`runs::check_values`], which calls the run-log reader's [`garm_runlog::RunLog::check_ranges`]): rates, AP and PCK must be fractions in [0, 1], losses,
//! learning rates, throughputs and duplicate counts finite and non-negative, epochs
//! numbered from 1, the training epochs non-decreasing with the step, no validation epoch
//! beyond the last trained one, validation images of a sane size with finite coordinates.
//! A violation is an error naming the run log, the topic, the epoch and the field.

#![deny(missing_docs)]

pub mod ablation;
pub mod appendix;
pub mod augmentation;
pub mod ceiling;
pub mod claims;
pub mod decoding;
pub mod departures;
pub mod document;
pub mod error;
pub mod output;
pub mod paper;
pub mod plot;
pub mod real;
pub mod report;
pub mod runs;
pub mod stats;
pub mod table;
pub mod table1;
#[cfg(test)]
mod test_data;
pub mod unseen;

use std::path::{Path, PathBuf};

pub use ablation::Ablation;
pub use appendix::{Appendix, AppendixRow, Interpolation, appendix};
pub use ceiling::{CEILING_FILE, Ceiling, Ceilings};
pub use claims::{Claim, Claims, Verdict, claims};
pub use error::ReportError;
pub use report::{REPORT_FILES, Report, ReportOptions, build_report};
pub use runs::{RunSummary, UNSEEN_SPLIT, VisualSample, load_runs};
pub use stats::Spread;
pub use table::TextTable;
pub use table1::{Table1, Table1Row, table1};

/// What [`generate`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportSummary {
    /// The output folder.
    pub out_dir: PathBuf,
    /// The runs read, as (folder name, ablation, seed, epochs done), in report order.
    pub runs: Vec<(String, Ablation, u64, u32)>,
    /// The files written, relative to `out_dir`, sorted.
    pub files: Vec<&'static str>,
    /// Problems that degraded the report (also listed in `index.md`).
    pub warnings: Vec<String>,
}

/// Reads every run log under `runs_dir` (and its `ceiling.json`, if any) and writes the
/// report into `out_dir`.
pub fn generate(
    runs_dir: &Path,
    out_dir: &Path,
    options: &ReportOptions,
) -> Result<ReportSummary, ReportError> {
    let (runs, warnings) = load_runs(runs_dir)?;
    let ceiling = Ceilings::load(runs_dir)?;
    let report = build_report(&runs, ceiling.as_ref(), warnings, options)?;
    output::write_report_files(out_dir, runs_dir, options.force, &report.files)?;
    Ok(ReportSummary {
        out_dir: out_dir.to_path_buf(),
        runs: runs
            .iter()
            .map(|r| (r.name.clone(), r.ablation, r.seed, r.epochs_done()))
            .collect(),
        files: report.files.keys().copied().collect(),
        warnings: report.warnings,
    })
}
