//! The command line of `garm-eval`: clap's types, whose doc comments are the `--help`
//! text.

use std::path::PathBuf;

use clap::Parser;

/// How the predictions are scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Protocol {
    /// Pascal VOC matching of decoded landmarks, corner IoU of garment boxes (ours).
    Voc,
    /// As the GarmNet authors' code scored the paper's tables (crate README, "The
    /// original protocol"); its mAP needs --anchors.
    Original,
}

/// Score garment and landmark predictions against ground truth (GarmNet metrics:
/// classification error, classification+localization error, landmark AP/mAP, PCK).
#[derive(Parser, Debug)]
#[command(version)]
pub struct Args {
    /// Ground-truth JSON file ({"images": [{"id", "garment", "landmarks"}]}).
    #[arg(long)]
    pub gt: PathBuf,
    /// Prediction JSON file, same shape, with scores.
    #[arg(long)]
    pub pred: PathBuf,
    /// Side in pixels of the square that stands for a landmark when matching: a finite
    /// number > 0 (up to 1e6).
    #[arg(long, default_value_t = 26.0)]
    pub landmark_box: f64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// `voc` (the default) or `original`: classification+localization error and, with
    /// --anchors, the landmark mAP computed as the original code computed the paper's
    /// numbers. Coordinates must be in the 224-px paper frame (as `garm export` writes).
    #[arg(long, value_enum, default_value = "voc")]
    pub protocol: Protocol,
    /// Per-anchor predictions for the original mAP (`garm export --anchors`; format in
    /// the crate README). Only with --protocol original.
    #[arg(long)]
    pub anchors: Option<PathBuf>,
    /// Leave the ground-truth landmarks of these classes out of PCK (names of the ground
    /// truth's taxonomy, comma-separated or repeated), e.g. `fold_1,fold_2` for issue 39's
    /// PCK, which counts no fold point.
    #[arg(long, value_name = "LANDMARK", value_delimiter = ',')]
    pub pck_exclude: Vec<String>,
    /// Which predictions of a ground-truth landmark's class PCK tries: `best`, the
    /// highest-scoring one (the default, as the training loop logs it), or `any`, every one
    /// (a landmark counts when any predicted point of its class is close enough; the same
    /// as `best` with `--decode per-class` predictions, except for the fold points).
    #[arg(long, value_enum, default_value = "best")]
    pub pck_match: PckMatchArg,
}

/// `--pck-match`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PckMatchArg {
    /// The highest-scoring prediction of the class.
    Best,
    /// Any prediction of the class.
    Any,
}

impl PckMatchArg {
    /// The library's value.
    pub fn matching(self) -> garm_eval::pck::PckMatch {
        match self {
            PckMatchArg::Best => garm_eval::pck::PckMatch::Best,
            PckMatchArg::Any => garm_eval::pck::PckMatch::Any,
        }
    }
}
