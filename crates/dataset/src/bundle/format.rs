//! The bundle's fixed facts: file names, `bundle.json` and `split.json`, the table checks.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::DataError;

/// Version written to `bundle.json`.
/// Version written to `bundle.json`.
pub const FORMAT_VERSION: u32 = 1;
/// The bundle marker and metadata file.
pub const META_FILE: &str = "bundle.json";
/// One row per sample.
pub const MANIFEST_FILE: &str = "manifest.parquet";
/// One row per landmark point.
pub const LANDMARKS_FILE: &str = "landmarks.parquet";
/// The optional train/val split.
pub const SPLIT_FILE: &str = "split.parquet";
/// How the split was made ([`crate::split::SplitInfo`]), next to [`SPLIT_FILE`].
pub const SPLIT_INFO_FILE: &str = "split.json";
/// The folder of resized images.
pub const IMAGES_DIR: &str = "images";
/// The bundle's garment and landmark classes ([`garm_taxonomy::Taxonomy`]); a bundle
/// without it (written before it existed) has CTU's.
pub const TAXONOMY_FILE: &str = "taxonomy.json";
/// Import counts and skipped files.
pub const IMPORT_REPORT_FILE: &str = "import-report.json";
/// Options of the augmentation that made a bundle.
pub const AUGMENT_FILE: &str = "augment.json";
/// Largest side of the bundle images (`garm-data import --size`; `bundle.json`'s
/// `image_size_px`).
pub const MAX_SIZE_PX: u32 = 4096;
/// The CTU group folders, in the order they are listed; the manifest's `group` column.
pub const GROUPS: [&str; 2] = ["FlatAndWrinkled", "Folded"];
/// The file, at the root of a generated CTU tree, naming each sample's garment
/// (`garm-data synth` writes it; `import` reads it into `garment_instance`).
pub use garm_synth::wardrobe::WARDROBE_FILE;

/// The marker `garm-data export` (`crate::export`) leaves at the top of its output.
pub const EXPORT_FILE: &str = "export.json";

/// The formats `garm-data export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ExportFormat {
    /// COCO keypoints: `annotations/SPLIT.json` and `images/SPLIT/`.
    Coco,
    /// YOLO-pose: `data.yaml`, `images/SPLIT/` and `labels/SPLIT/`.
    YoloPose,
}

impl ExportFormat {
    /// The files and folders this format puts at the top of its output.
    pub fn entries(self) -> &'static [&'static str] {
        match self {
            ExportFormat::Coco => &[EXPORT_FILE, "annotations", "images"],
            ExportFormat::YoloPose => &[EXPORT_FILE, "data.yaml", "images", "labels"],
        }
    }
}

/// The content of `export.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportRecord {
    /// Always `garm-data export`.
    pub writer: String,
    /// The format written.
    pub format: ExportFormat,
    /// The bundle exported.
    pub bundle: PathBuf,
    /// Side of the exported images, pixels (the bundle's).
    pub image_size_px: u32,
    /// Samples per split, in the order written.
    pub splits: Vec<(String, usize)>,
}

/// How a split was made; the `kind` of `split.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SplitKind {
    /// Random samples (`random`).
    Random,
    /// Random samples in proportion to the class sizes (`stratified`).
    Stratified,
    /// Whole garment instances (`unseen-garments`).
    UnseenGarments,
}

impl SplitKind {
    /// `random`, `stratified` or `unseen-garments` (the spelling of `split.json`).
    pub fn as_str(self) -> &'static str {
        match self {
            SplitKind::Random => "random",
            SplitKind::Stratified => "stratified",
            SplitKind::UnseenGarments => "unseen-garments",
        }
    }
}

impl std::fmt::Display for SplitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The content of `BUNDLE/split.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitInfo {
    /// How the split was made.
    pub kind: SplitKind,
    /// The seed of the shuffle.
    pub seed: u64,
    /// Number of validation samples in `split.parquet`.
    pub val_count: usize,
    /// Size and hash of `split.parquet` as written, checked by
    /// [`super::Bundle::open`] before it is parsed; absent in splits
    /// written before the check existed (and then not written).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<FileCheck>,
}

/// Whether a bundle was imported from a CTU tree or made by `augment`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BundleKind {
    /// Written by `garm-data import`.
    Imported,
    /// Written by `garm-data augment` (has `source_id`, `copy`, `flipped`).
    Augmented,
}

/// The content of `bundle.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleMeta {
    /// Format version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// Imported or augmented.
    pub kind: BundleKind,
    /// Side of the square bundle images in pixels.
    pub image_size_px: u32,
    /// Number of samples in the manifest.
    pub samples: usize,
    /// Size and hash of `manifest.parquet` and `landmarks.parquet` as written
    /// ([`table_checks`]), checked by [`Bundle::open`] before the tables are
    /// parsed. Bundles written before the field existed have none (nothing is
    /// checked); written only when non-empty.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub tables: BTreeMap<String, FileCheck>,
}

/// The size and FNV-1a 64 hash of a file, to tell a damaged table from a
/// valid one before parsing it (a guard against accidental damage such as a
/// truncated copy or a flipped bit, not against tampering).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileCheck {
    /// File size in bytes.
    pub bytes: u64,
    /// [`fnv1a64`] of the content, 16 lower-case hex digits.
    pub fnv1a64: String,
}

impl FileCheck {
    /// How `found` differs from this check as `recorder` recorded it (`B bytes with hash
    /// H, the bundle records B' bytes with hash H'`); `None` when they agree.
    pub fn mismatch(&self, found: &FileCheck, recorder: &str) -> Option<String> {
        (found != self).then(|| {
            format!(
                "{} bytes with hash {}, {recorder} {} bytes with hash {}",
                found.bytes, found.fnv1a64, self.bytes, self.fnv1a64
            )
        })
    }

    /// The check of `bytes`.
    pub fn of(bytes: &[u8]) -> FileCheck {
        FileCheck {
            bytes: bytes.len() as u64,
            fnv1a64: format!("{:016x}", fnv1a64(bytes)),
        }
    }
}

/// The files of a bundle that [`BundleMeta::tables`] may name.
const CHECKED_TABLES: [&str; 3] = [MANIFEST_FILE, LANDMARKS_FILE, TAXONOMY_FILE];

/// The [`FileCheck`]s of `dir/manifest.parquet` and `dir/landmarks.parquet`,
/// for [`BundleMeta::tables`] (call after [`write_tables`]).
pub fn table_checks(dir: &Path) -> Result<BTreeMap<String, FileCheck>, DataError> {
    let mut checks = BTreeMap::new();
    for name in CHECKED_TABLES {
        checks.insert(name.to_string(), file_check(&dir.join(name))?);
    }
    Ok(checks)
}

/// The [`FileCheck`] of a file.
pub fn file_check(path: &Path) -> Result<FileCheck, DataError> {
    let bytes = std::fs::read(path).map_err(|e| DataError::io("read", path, e))?;
    Ok(FileCheck::of(&bytes))
}

/// Compares a file with its recorded check.
pub(super) fn verify_file(path: &Path, want: &FileCheck) -> Result<(), DataError> {
    if let Some(mismatch) = want.mismatch(&file_check(path)?, "the bundle records") {
        return Err(DataError::InvalidBundle {
            reason: format!("the table is damaged: {mismatch}"),
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Compares the tables of `dir` with the checks of its `bundle.json`.
pub(super) fn verify_tables(
    dir: &Path,
    tables: &BTreeMap<String, FileCheck>,
) -> Result<(), DataError> {
    for (name, want) in tables {
        if !CHECKED_TABLES.contains(&name.as_str()) {
            return Err(DataError::InvalidBundle {
                reason: format!("bundle.json checks an unknown table {name:?}"),
                path: dir.join(META_FILE),
            });
        }
        verify_file(&dir.join(name), want)?;
    }
    Ok(())
}

/// 64-bit FNV-1a hash (stable across platforms and Rust versions, unlike std's
/// `DefaultHasher`).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_the_reference_values() {
        // Published FNV-1a 64 test vectors: "" and "a".
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
