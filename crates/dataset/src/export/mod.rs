//! `garm-data export`: a bundle's splits in the formats the peers train from, COCO
//! keypoints (`coco.rs`, MMPose and pycocotools) and YOLO-pose (`yolo.rs`, Ultralytics),
//! in the bundle's image frame, with the keypoint layouts of `slots.rs`.
//!
//! The output folder gets `export.json` (what wrote it, from which bundle), so that
//! `--force` replaces only an earlier export (`bundle::identify`).

pub mod coco;
pub mod slots;
pub mod yolo;

use std::path::{Path, PathBuf};

use crate::bundle::{self, Bundle, BundleWriter, OutputKind};
pub use crate::bundle::{EXPORT_FILE, ExportFormat, ExportRecord};
use crate::error::DataError;
use crate::sample::{SampleRecord, Split};

/// What `garm-data export` writes.
#[derive(Debug, Clone)]
pub struct ExportConfig {
    /// The bundle to export (it needs a split).
    pub bundle_dir: PathBuf,
    /// The output folder.
    pub out_dir: PathBuf,
    /// The format.
    pub format: ExportFormat,
    /// Replace an earlier export of the same format.
    pub force: bool,
}

/// One split of the export: its name (`train`, `val`, or `dev` for the validation role
/// of a development bundle) and its samples, sorted by id.
pub struct SplitSamples<'a> {
    /// The split's name in the export.
    pub name: &'static str,
    /// Its samples.
    pub samples: Vec<&'a SampleRecord>,
}

/// The bundle's splits as the export names them.
pub fn export_splits(b: &Bundle) -> Result<Vec<SplitSamples<'_>>, DataError> {
    let dev = crate::dev::read_dev_record(&b.dir)?.is_some();
    let mut out = Vec::new();
    for (split, name) in [
        (Split::Train, "train"),
        (Split::Val, if dev { "dev" } else { "val" }),
    ] {
        let mut samples = b.samples_in(split)?;
        samples.sort_by(|a, b| a.id.cmp(&b.id));
        out.push(SplitSamples { name, samples });
    }
    Ok(out)
}

/// The error for a sample the format cannot hold, naming the bundle's manifest.
pub(crate) fn unexportable(b: &Bundle, id: &str, reason: String) -> DataError {
    DataError::Unexportable {
        id: id.to_string(),
        reason,
        path: b.dir.join(bundle::MANIFEST_FILE),
    }
}

/// A sample's points by slot of a layout, in the exported image's pixels, with the
/// visibility flag each format writes beside a point (COCO's 1 or 2; 2 where the bundle
/// has none, as for CTU).
pub(crate) struct SampleSlots {
    /// The point in each slot (`None`: absent).
    pub points: slots::SlotPoints,
    /// The flag of each slot's point (2 for an empty slot, never written).
    pub visibility: Vec<u8>,
    /// The box `[x1, y1, x2, y2]`.
    pub box_px: [f32; 4],
}

/// The points of sample `s` in the frame of its `side`-px image, by slot of `layout`, and
/// its box in that frame; an error names the sample.
pub(crate) fn sample_slots(
    b: &Bundle,
    s: &SampleRecord,
    layout: &slots::KeypointLayout,
) -> Result<SampleSlots, DataError> {
    let side = b.image_size_px();
    let (points, box_px) = s.to_image_frame(side, side);
    let xy: Vec<(usize, [f32; 2])> = points
        .iter()
        .map(|p| (p.landmark_id, [p.x_px, p.y_px]))
        .collect();
    let slot_points = layout
        .assign(&xy)
        .map_err(|reason| unexportable(b, &s.id, reason))?;
    // The point a slot got is one of the sample's: its flag is that point's.
    let visibility = slot_points
        .iter()
        .zip(&layout.slots)
        .map(|(slot, def)| {
            slot.and_then(|at| {
                points
                    .iter()
                    .find(|p| p.landmark_id == def.landmark_id && [p.x_px, p.y_px] == at)
                    .and_then(|p| p.visibility)
            })
            .unwrap_or(2)
        })
        .collect();
    Ok(SampleSlots {
        points: slot_points,
        visibility,
        box_px,
    })
}

/// `v` rounded to 1/1000 (of a pixel, or of the image side), so that the files carry
/// short decimals that read back within 1e-3.
pub(crate) fn round3(v: f32) -> f64 {
    (f64::from(v) * 1000.0).round() / 1000.0
}

/// Hard-links the bundle image of `s` to `dst` (copies it across file systems).
pub(crate) fn link_image(b: &Bundle, s: &SampleRecord, dst: &Path) -> Result<(), DataError> {
    let src = b.image_path(s);
    if std::fs::hard_link(&src, dst).is_err() {
        std::fs::copy(&src, dst).map_err(|e| DataError::io("copy image", src, e))?;
    }
    Ok(())
}

/// Exports the bundle: checks every sample first (nothing is written when one cannot be
/// exported), then writes into `OUT.tmp-PID` and renames it. Returns the record written
/// to `export.json`.
pub fn export(config: &ExportConfig) -> Result<ExportRecord, DataError> {
    let b = Bundle::open(&config.bundle_dir)?;
    let splits = export_splits(&b)?;
    let kind = OutputKind::Export(config.format);
    let writer = BundleWriter::create_empty(&config.out_dir, config.force, &[&b.dir], kind)?;
    match config.format {
        ExportFormat::Coco => coco::write(&b, &splits, writer.dir())?,
        ExportFormat::YoloPose => {
            let root = std::path::absolute(&config.out_dir)
                .map_err(|e| DataError::io("resolve", config.out_dir.clone(), e))?;
            yolo::write(&b, &splits, writer.dir(), &root)?
        }
    }
    let record = ExportRecord {
        writer: "garm-data export".to_string(),
        format: config.format,
        bundle: config.bundle_dir.clone(),
        image_size_px: b.image_size_px(),
        splits: splits
            .iter()
            .map(|s| (s.name.to_string(), s.samples.len()))
            .collect(),
    };
    bundle::write_json(&writer.dir().join(EXPORT_FILE), &record)?;
    writer.finish()?;
    Ok(record)
}
