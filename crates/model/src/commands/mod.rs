//! One module per `garm` command; each exposes `run`, which takes the command's parsed
//! arguments (`crate::cli`) and, where it needs one, the device.

pub mod bench;
pub mod ceiling;
pub mod export;
pub mod predict;
pub mod train;

use std::path::Path;

use anyhow::{Context, Result};
use garm_data::export::coco::{self, CocoResult};
use garm_data::sample::Split;
use garm_eval::ImageRecord;
use garm_io::Staged;
use garm_taxonomy::Taxonomy;

use crate::cli::SplitArg;

/// Stages `text` for `path` (refused if it exists without `force`); the caller commits
/// it once every output of the command is ready.
pub fn stage_text(path: &Path, text: &str, force: bool, inputs: &[&Path]) -> Result<Staged> {
    let staged = Staged::file(path, force, inputs)?;
    std::fs::write(staged.path(), text)
        .with_context(|| format!("cannot write {}", staged.path().display()))?;
    Ok(staged)
}

/// The bundle split a `--split` argument names.
pub fn split_of(split: SplitArg) -> Split {
    match split {
        SplitArg::Train => Split::Train,
        SplitArg::Val => Split::Val,
    }
}

/// The COCO result of one prediction record, in the categories of `taxonomy`.
pub fn coco_result(taxonomy: &Taxonomy, image_id: u64, record: &ImageRecord) -> Result<CocoResult> {
    let garment = record
        .garment
        .as_ref()
        .context("the prediction has no garment")?;
    let landmarks: Vec<(&str, f64, f64)> = record
        .landmarks
        .iter()
        .map(|l| (l.class.as_str(), l.x, l.y))
        .collect();
    coco::result(
        taxonomy,
        image_id,
        &garment.class,
        garment.score.unwrap_or(0.0),
        garment.r#box,
        &landmarks,
    )
    .map_err(anyhow::Error::msg)
}
