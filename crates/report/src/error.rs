//! The error type of every fallible operation of the report library.

use std::path::PathBuf;

/// Everything that can stop a report from being written.
///
/// Problems that only degrade the report (a truncated log, an undecodable validation image,
/// a run without finished epochs) are not errors: they are collected as warnings in
/// [`crate::ReportSummary::warnings`] and listed in `index.md`.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file-system operation failed.
    #[error("cannot {action} {path}")]
    Io {
        /// What was being done, e.g. `list run folders in`.
        action: &'static str,
        /// The file or folder concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The runs folder has no sub-folder with a `run.mcap`.
    #[error("no run logs (*/run.mcap) found in {path}")]
    NoRuns {
        /// The runs folder.
        path: PathBuf,
    },
    /// A run log could not be read at all (not an MCAP file, unreadable, no `run` record).
    #[error("cannot read run log {path}")]
    RunLog {
        /// The `run.mcap` file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: garm_runlog::RunLogError,
    },
    /// A run log's taxonomy attachment is not a valid taxonomy.
    #[error("{reason} in {path}")]
    Taxonomy {
        /// What is wrong with it.
        reason: String,
        /// The `run.mcap` file.
        path: PathBuf,
    },
    /// Two runs of one report trained on different classes: their tables cannot be read
    /// side by side.
    #[error(
        "runs {first} and {other} trained on different classes ({reason}); report them from separate runs folders"
    )]
    MixedTaxonomies {
        /// The first run (its folder name).
        first: String,
        /// The run that differs.
        other: String,
        /// The first class that differs.
        reason: String,
    },
    /// The `run` metadata record names an ablation the report does not know.
    #[error("unknown ablation {ablation:?} (expected base, sc, bridge or ad) in {path}")]
    UnknownAblation {
        /// The ablation id found.
        ablation: String,
        /// The `run.mcap` file.
        path: PathBuf,
    },
    /// A run's config has a `departures_from_paper` that is not an array of strings.
    #[error("cannot read the departures from the paper: {reason} in {path}")]
    Departures {
        /// What is wrong.
        reason: String,
        /// The `run.mcap` file.
        path: PathBuf,
    },
    /// A logged value outside its documented range (a NaN, a rate above 1, a negative
    /// loss, epochs that do not add up).
    #[error("implausible run log value: {field} is {value}, expected {expected}, in {path}")]
    OutOfRange {
        /// Where the value is, e.g. `/val/metrics epoch 3 map_11pt`.
        field: String,
        /// The value found.
        value: String,
        /// The documented range, e.g. `a fraction in [0, 1]`.
        expected: &'static str,
        /// The `run.mcap` file.
        path: PathBuf,
    },
    /// A staged output could not be created or renamed into place.
    #[error(transparent)]
    Output(#[from] garm_io::IoError),
    /// The runs folder's `ceiling.json` is unreadable or malformed.
    #[error("malformed detector ceiling file: {reason} in {path}")]
    Ceiling {
        /// What is wrong.
        reason: String,
        /// The `ceiling.json` file.
        path: PathBuf,
    },
    /// The output folder holds files and `--force` was not given.
    #[error("output folder is not empty (pass --force to overwrite the report files in it) {path}")]
    OutputExists {
        /// The output folder.
        path: PathBuf,
    },
    /// The output folder is one of the inputs' folders or the runs folder itself.
    #[error("output folder must not be the runs folder or a run folder {path}")]
    OutputIsInput {
        /// The output folder.
        path: PathBuf,
    },
    /// Building or writing a polars table failed.
    #[error("cannot write table {table}")]
    Table {
        /// The table's file name, e.g. `table1.csv`.
        table: &'static str,
        /// The underlying error.
        #[source]
        source: polars::error::PolarsError,
    },
    /// Drawing a plot failed.
    #[error("cannot draw plot {plot}: {message}")]
    Plot {
        /// The plot's file stem, e.g. `loss`.
        plot: &'static str,
        /// The drawing backend's message.
        message: String,
    },
    /// Encoding a plot as PNG failed.
    #[error("cannot encode plot {plot} as png")]
    Png {
        /// The plot's file stem, e.g. `loss`.
        plot: &'static str,
        /// The underlying error.
        #[source]
        source: image::ImageError,
    },
    /// A run's real-photo file (`RUN/real/predictions.json` or `ground_truth.json`) is not
    /// a valid garm-eval file, or the predictions are not in the ground truth's frame.
    #[error("unusable real-photo file {path}")]
    RealPhotos {
        /// The file.
        path: PathBuf,
        /// What garm-eval found wrong.
        #[source]
        source: garm_eval::EvalError,
    },
    /// The embedded font could not be parsed (a broken build).
    #[error("the embedded font {name} is not a valid truetype font")]
    Font {
        /// The font file name.
        name: &'static str,
    },
}

impl ReportError {
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Self {
        Self::Io {
            action,
            path: path.into(),
            source,
        }
    }

    pub(crate) fn plot(plot: &'static str, error: impl std::fmt::Display) -> Self {
        Self::Plot {
            plot,
            message: error.to_string(),
        }
    }
}
