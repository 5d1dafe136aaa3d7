//! The dataset bundle: the on-disk format that `import` and `augment` write and
//! training reads, with its reader ([`Bundle::open`]) and the atomic writer
//! ([`BundleWriter`]).
//!
//! # Format (version 1)
//!
//! ```text
//! BUNDLE/
//!   bundle.json          {"format_version": 1, "kind": "imported"|"augmented",
//!                         "image_size_px": 224, "samples": N,
//!                         "tables": {"manifest.parquet": {"bytes", "fnv1a64"},
//!                                    "landmarks.parquet": {...}}}
//!                        (`tables` since the damage checks; optional)
//!   manifest.parquet     one row per sample, sorted by id
//!   landmarks.parquet    one row per landmark point, sorted by (id, index)
//!   images/<id>.png      the colour image resized to image_size_px^2 (RGB 8-bit,
//!                        aspect ratio ignored as in the original GarmNet)
//!   split.parquet        optional: id, split ("train" | "val"), sorted by id
//!   split.json           with split.parquet (written since split kinds exist):
//!                        {"kind": "random"|"stratified"|"unseen-garments",
//!                         "seed": u64, "val_count": usize,
//!                         "table": {"bytes", "fnv1a64"} (optional: split.parquet's check)}
//!   import-report.json   imported bundles: counts and skipped files
//!   augment.json         augmented bundles: the exact options used
//! ```
//!
//! `manifest.parquet` columns: `id` (str), `group` (str: `FlatAndWrinkled` |
//! `Folded`), `shape` (str: `flat` | `wrinkled` | `folded`), `facing` (str:
//! `front` | `back`), `garment` (str, canonical class name), `garment_id` (u32,
//! 0..9 in `garm_taxonomy::GARMENT_NAMES` order), `image` (str, relative path
//! `images/<id>.png`), `source_image` (str, the colour image relative to the
//! imported CTU directory), `source_width_px`, `source_height_px` (u32),
//! `box_x1_px`, `box_y1_px`, `box_x2_px`, `box_y2_px` (f32, the min/max of the
//! sample's landmark points, paper eq. 3-4). Augmented bundles add `source_id`
//! (str: the imported sample a copy was made from; the sample's own id for
//! carried-through validation samples), `copy` (u32, null for validation
//! samples, which are not augmented) and `flipped` (bool). Every bundle written
//! now also has `garment_instance` (nullable str: the physical garment, such as
//! `polo-03`, from the CTU tree's `wardrobe.json`; null for the real CTU set);
//! reading a bundle without the column gives `None`.
//!
//! `landmarks.parquet` columns: `id` (str), `index` (u32, vertex order of
//! `poly_c`), `landmark` (str, canonical name), `landmark_id` (u32, 1..=27 in
//! `garm_taxonomy::LANDMARK_NAMES` order), `x_px`, `y_px` (f32).
//!
//! **Frames.** Every coordinate in the tables is in *source-image pixels*
//! (continuous: pixel `(i, j)` covers `[i, i+1) x [j, j+1)`); the bundle image is
//! the source image scaled by `image_size_px / source_width_px` horizontally and
//! `image_size_px / source_height_px` vertically
//! ([`crate::sample::SampleRecord::to_image_frame`]). Coordinates are stored as
//! `f32` (about 1e-4 px of rounding at 1280 px).
//!
//! **Writing** goes into a sibling `OUT.tmp-<pid>` directory (a
//! [`garm_io::Staged`] directory) that is renamed to `OUT` only when complete,
//! and removed on any error and on Ctrl-C, so a failed or interrupted command
//! leaves nothing half-written. An existing `OUT` is replaced only with `force`,
//! and only if it is a bundle (or an empty directory).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use image::RgbImage;
use polars::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::sample::{Facing, LandmarkPoint, SampleRecord, Shape, Split};
use crate::split::{SplitInfo, SplitKind};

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
/// Import counts and skipped files.
pub const IMPORT_REPORT_FILE: &str = "import-report.json";
/// Options of the augmentation that made a bundle.
pub const AUGMENT_FILE: &str = "augment.json";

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
    /// [`crate::augment::fnv1a64`] of the content, 16 lower-case hex digits.
    pub fnv1a64: String,
}

impl FileCheck {
    /// The check of `bytes`.
    pub fn of(bytes: &[u8]) -> FileCheck {
        FileCheck {
            bytes: bytes.len() as u64,
            fnv1a64: format!("{:016x}", crate::augment::fnv1a64(bytes)),
        }
    }
}

/// The files of a bundle that [`BundleMeta::tables`] may name.
const CHECKED_TABLES: [&str; 2] = [MANIFEST_FILE, LANDMARKS_FILE];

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
fn verify_file(path: &Path, want: &FileCheck) -> Result<(), DataError> {
    let found = file_check(path)?;
    if &found != want {
        return Err(DataError::InvalidBundle {
            reason: format!(
                "the table is damaged: {} bytes with hash {}, the bundle records {} bytes with hash {}",
                found.bytes, found.fnv1a64, want.bytes, want.fnv1a64
            ),
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Compares the tables of `dir` with the checks of its `bundle.json`.
fn verify_tables(dir: &Path, tables: &BTreeMap<String, FileCheck>) -> Result<(), DataError> {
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

/// A bundle read into memory (the images stay on disk).
#[derive(Debug, Clone)]
pub struct Bundle {
    /// The bundle directory.
    pub dir: PathBuf,
    /// `bundle.json`.
    pub meta: BundleMeta,
    /// The samples, sorted by id, each with its landmarks in vertex order.
    pub samples: Vec<SampleRecord>,
    /// `split.parquet`, if the bundle has one: every sample id to its split.
    pub split: Option<BTreeMap<String, Split>>,
    /// `split.json`, if the bundle has one (bundles split before it existed do not).
    pub split_info: Option<SplitInfo>,
}

impl Bundle {
    /// Reads `bundle.json`, the manifest, the landmarks and the split (if any),
    /// checking that they agree with each other.
    pub fn open(dir: impl AsRef<Path>) -> Result<Bundle, DataError> {
        let mut bundle = Bundle::open_without_split(dir)?;
        let dir = bundle.dir.clone();
        let samples = &bundle.samples;
        let split_path = dir.join(SPLIT_FILE);
        let info_path = dir.join(SPLIT_INFO_FILE);
        let info: Option<SplitInfo> = if split_path.is_file() && info_path.is_file() {
            Some(read_json(&info_path)?)
        } else {
            None
        };
        if let Some(want) = info.as_ref().and_then(|i| i.table.as_ref()) {
            verify_file(&split_path, want)?;
        }
        let split = if split_path.is_file() {
            let split = read_split(&split_path)?;
            check_split_covers(&split, samples, &split_path)?;
            Some(split)
        } else {
            None
        };
        let split_info = match (&split, info) {
            (Some(split), Some(info)) => {
                let val = split.values().filter(|s| **s == Split::Val).count();
                if info.val_count != val {
                    return Err(DataError::InvalidBundle {
                        reason: format!(
                            "split.json says {} validation samples but split.parquet has {val}",
                            info.val_count
                        ),
                        path: info_path,
                    });
                }
                Some(info)
            }
            _ => None,
        };
        bundle.split = split;
        bundle.split_info = split_info;
        Ok(bundle)
    }

    /// Like [`Bundle::open`] without reading `split.parquet` and `split.json`
    /// (`split` and `split_info` are `None`): for `split --force`, which must
    /// be able to replace a damaged split.
    pub fn open_without_split(dir: impl AsRef<Path>) -> Result<Bundle, DataError> {
        let dir = dir.as_ref().to_path_buf();
        let meta: BundleMeta = read_json(&dir.join(META_FILE))?;
        if meta.format_version != FORMAT_VERSION {
            return Err(DataError::InvalidBundle {
                reason: format!(
                    "format version {} (this build reads {FORMAT_VERSION})",
                    meta.format_version
                ),
                path: dir.join(META_FILE),
            });
        }
        if !(1..=crate::import::MAX_SIZE_PX).contains(&meta.image_size_px) {
            return Err(DataError::InvalidBundle {
                reason: format!(
                    "image_size_px {} is outside 1..={}",
                    meta.image_size_px,
                    crate::import::MAX_SIZE_PX
                ),
                path: dir.join(META_FILE),
            });
        }
        verify_tables(&dir, &meta.tables)?;
        let augmented = meta.kind == BundleKind::Augmented;
        let mut samples = read_manifest(&dir.join(MANIFEST_FILE), augmented)?;
        attach_landmarks(&dir.join(LANDMARKS_FILE), &mut samples)?;
        if samples.len() != meta.samples {
            return Err(DataError::InvalidBundle {
                reason: format!(
                    "bundle.json says {} samples but the manifest has {}",
                    meta.samples,
                    samples.len()
                ),
                path: dir.clone(),
            });
        }
        Ok(Bundle {
            dir,
            meta,
            samples,
            split: None,
            split_info: None,
        })
    }

    /// How the bundle's split was made (`split.json`): `None` without a split or
    /// for splits written before `split.json` existed. `kind.as_str()` is
    /// `random`, `stratified` or `unseen-garments`.
    pub fn split_kind(&self) -> Option<SplitKind> {
        self.split_info.as_ref().map(|i| i.kind)
    }

    /// Whether any sample names its garment instance (`garment_instance`).
    pub fn has_garment_instances(&self) -> bool {
        self.samples.iter().any(|s| s.garment_instance.is_some())
    }

    /// Whether the bundle was written by `augment`.
    pub fn is_augmented(&self) -> bool {
        self.meta.kind == BundleKind::Augmented
    }

    /// Side of the square bundle images in pixels.
    pub fn image_size_px(&self) -> u32 {
        self.meta.image_size_px
    }

    /// The sample with this id.
    pub fn sample(&self, id: &str) -> Option<&SampleRecord> {
        self.samples
            .binary_search_by(|s| s.id.as_str().cmp(id))
            .ok()
            .map(|i| &self.samples[i])
    }

    /// The split of a sample; `None` without a split.
    pub fn split_of(&self, id: &str) -> Option<Split> {
        self.split.as_ref().and_then(|m| m.get(id).copied())
    }

    /// The samples of one split, in id order; an error if the bundle has no split.
    pub fn samples_in(&self, split: Split) -> Result<Vec<&SampleRecord>, DataError> {
        let map = self.split.as_ref().ok_or_else(|| DataError::NoSplit {
            path: self.dir.clone(),
        })?;
        Ok(self
            .samples
            .iter()
            .filter(|s| map.get(&s.id) == Some(&split))
            .collect())
    }

    /// Absolute path of a sample's bundle image.
    pub fn image_path(&self, sample: &SampleRecord) -> PathBuf {
        self.dir.join(&sample.image)
    }

    /// Decodes a sample's bundle image as 8-bit RGB.
    pub fn load_image(&self, sample: &SampleRecord) -> Result<RgbImage, DataError> {
        load_rgb(&self.image_path(sample))
    }
}

/// Opens an image for decoding with the format its first bytes show (PNG or
/// JPEG, whatever the file name says); anything else is an
/// [`garm_io::IoError::UnsupportedImage`] naming what the file looks like.
pub fn open_image(path: &Path) -> Result<image::ImageReader<std::io::BufReader<File>>, DataError> {
    let format = match garm_io::ImageFormat::of_file(path)? {
        garm_io::ImageFormat::Png => image::ImageFormat::Png,
        garm_io::ImageFormat::Jpeg => image::ImageFormat::Jpeg,
    };
    let mut reader = image::ImageReader::open(path).map_err(|e| DataError::io("open", path, e))?;
    reader.set_format(format);
    Ok(reader)
}

/// Decodes a PNG or JPEG file as 8-bit RGB (the format comes from the content,
/// [`open_image`]).
pub fn load_rgb(path: &Path) -> Result<RgbImage, DataError> {
    let reader = open_image(path)?;
    let img = reader.decode().map_err(|source| DataError::Image {
        action: "decode",
        path: path.to_path_buf(),
        source,
    })?;
    Ok(img.into_rgb8())
}

/// Encodes an RGB image as PNG.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<(), DataError> {
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|source| DataError::Image {
            action: "encode",
            path: path.to_path_buf(),
            source,
        })
}

/// An upper bound of the size of a PNG of `width x height` pixels of
/// `bytes_per_pixel` bytes, whatever the content: the raw bytes, one filter
/// byte per row, 0.1 % for deflate's stored blocks and 1 KiB of chunks.
pub fn png_size_bound(width: u32, height: u32, bytes_per_pixel: u32) -> u64 {
    let raw = u64::from(width) * u64::from(height) * u64::from(bytes_per_pixel);
    raw + u64::from(height) + raw / 1000 + 1024
}

/// Writes a value as pretty JSON with a trailing newline.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), DataError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|source| DataError::Json {
        action: "serialise",
        path: path.to_path_buf(),
        source,
    })?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| DataError::io("write", path, e))
}

/// Writes a value as pretty JSON through a temporary file renamed into place
/// (replacing an existing file; removed on error and on Ctrl-C).
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<(), DataError> {
    let staged = garm_io::Staged::file(path, true, &[])?;
    write_json(staged.path(), value)?;
    staged.commit()?;
    Ok(())
}

/// Reads a JSON file.
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, DataError> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError::io("read", path, e))?;
    serde_json::from_str(&text).map_err(|source| DataError::Json {
        action: "parse",
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `manifest.parquet` and `landmarks.parquet` of `samples` into `dir`
/// (rows in the order given; callers pass samples sorted by id). With
/// `augmented`, the manifest gets the `source_id`, `copy` and `flipped` columns.
pub fn write_tables(
    dir: &Path,
    samples: &[SampleRecord],
    augmented: bool,
) -> Result<(), DataError> {
    let manifest_path = dir.join(MANIFEST_FILE);
    let mut manifest = manifest_frame(samples, augmented)
        .map_err(|e| DataError::parquet("build", &manifest_path, e))?;
    write_parquet(&manifest_path, &mut manifest)?;
    let landmarks_path = dir.join(LANDMARKS_FILE);
    let mut landmarks =
        landmarks_frame(samples).map_err(|e| DataError::parquet("build", &landmarks_path, e))?;
    write_parquet(&landmarks_path, &mut landmarks)
}

/// Writes a split (`id`, `split`, sorted by id) to `path`, through a temporary
/// file renamed into place.
pub fn write_split(path: &Path, split: &BTreeMap<String, Split>) -> Result<(), DataError> {
    let ids: Vec<&str> = split.keys().map(String::as_str).collect();
    let names: Vec<&str> = split.values().map(|s| s.as_str()).collect();
    let mut df =
        df!("id" => ids, "split" => names).map_err(|e| DataError::parquet("build", path, e))?;
    let staged = garm_io::Staged::file(path, true, &[])?;
    write_parquet(staged.path(), &mut df)?;
    staged.commit()?;
    Ok(())
}

/// Reads a split file.
pub fn read_split(path: &Path) -> Result<BTreeMap<String, Split>, DataError> {
    let df = read_parquet(path)?;
    let ids = str_column(&df, "id", path)?;
    let names = str_column(&df, "split", path)?;
    let mut map = BTreeMap::new();
    for (id, name) in ids.into_iter().zip(names) {
        let split = Split::parse(&name).ok_or_else(|| DataError::InvalidValue {
            field: "split",
            value: name.clone(),
            path: path.to_path_buf(),
        })?;
        if map.insert(id.clone(), split).is_some() {
            return Err(DataError::InvalidBundle {
                reason: format!("id {id} listed twice"),
                path: path.to_path_buf(),
            });
        }
    }
    Ok(map)
}

fn check_split_covers(
    split: &BTreeMap<String, Split>,
    samples: &[SampleRecord],
    path: &Path,
) -> Result<(), DataError> {
    if let Some(s) = samples.iter().find(|s| !split.contains_key(&s.id)) {
        return Err(DataError::InvalidBundle {
            reason: format!("sample {} has no split", s.id),
            path: path.to_path_buf(),
        });
    }
    if split.len() != samples.len() {
        let extra = split
            .keys()
            .find(|id| samples.binary_search_by(|s| s.id.as_str().cmp(id)).is_err());
        return Err(DataError::InvalidBundle {
            reason: format!(
                "split lists unknown id {}",
                extra.map_or("?", |s| s.as_str())
            ),
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

fn manifest_frame(samples: &[SampleRecord], augmented: bool) -> PolarsResult<DataFrame> {
    let strs = |f: &dyn Fn(&SampleRecord) -> &str| -> Vec<String> {
        samples.iter().map(|s| f(s).to_string()).collect()
    };
    let u32s = |f: &dyn Fn(&SampleRecord) -> u32| -> Vec<u32> { samples.iter().map(f).collect() };
    let f32s = |k: usize| -> Vec<f32> { samples.iter().map(|s| s.box_px[k]).collect() };
    let mut columns: Vec<Column> = vec![
        Column::new("id".into(), strs(&|s| &s.id)),
        Column::new("group".into(), strs(&|s| &s.group)),
        Column::new("shape".into(), strs(&|s| s.shape.as_str())),
        Column::new("facing".into(), strs(&|s| s.facing.as_str())),
        Column::new("garment".into(), strs(&|s| s.garment_name())),
        Column::new("garment_id".into(), u32s(&|s| s.garment_id as u32)),
        Column::new("image".into(), strs(&|s| &s.image)),
        Column::new("source_image".into(), strs(&|s| &s.source_image)),
        Column::new("source_width_px".into(), u32s(&|s| s.source_width_px)),
        Column::new("source_height_px".into(), u32s(&|s| s.source_height_px)),
        Column::new("box_x1_px".into(), f32s(0)),
        Column::new("box_y1_px".into(), f32s(1)),
        Column::new("box_x2_px".into(), f32s(2)),
        Column::new("box_y2_px".into(), f32s(3)),
        Column::new(
            "garment_instance".into(),
            samples
                .iter()
                .map(|s| s.garment_instance.clone())
                .collect::<Vec<Option<String>>>(),
        ),
    ];
    if augmented {
        let source_ids: Vec<Option<String>> = samples.iter().map(|s| s.source_id.clone()).collect();
        let copies: Vec<Option<u32>> = samples.iter().map(|s| s.copy).collect();
        let flipped: Vec<Option<bool>> = samples.iter().map(|s| s.flipped).collect();
        columns.push(Column::new("source_id".into(), source_ids));
        columns.push(Column::new("copy".into(), copies));
        columns.push(Column::new("flipped".into(), flipped));
    }
    DataFrame::new(samples.len(), columns)
}

fn landmarks_frame(samples: &[SampleRecord]) -> PolarsResult<DataFrame> {
    let n: usize = samples.iter().map(|s| s.landmarks.len()).sum();
    let mut ids = Vec::with_capacity(n);
    let mut index = Vec::with_capacity(n);
    let mut names = Vec::with_capacity(n);
    let mut landmark_ids = Vec::with_capacity(n);
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    for s in samples {
        for (i, p) in s.landmarks.iter().enumerate() {
            ids.push(s.id.as_str());
            index.push(i as u32);
            names.push(garm_taxonomy::landmark_name(p.landmark_id).unwrap_or("unknown"));
            landmark_ids.push(p.landmark_id as u32);
            xs.push(p.x_px);
            ys.push(p.y_px);
        }
    }
    df!(
        "id" => ids,
        "index" => index,
        "landmark" => names,
        "landmark_id" => landmark_ids,
        "x_px" => xs,
        "y_px" => ys,
    )
}

fn read_manifest(path: &Path, augmented: bool) -> Result<Vec<SampleRecord>, DataError> {
    let df = read_parquet(path)?;
    let ids = str_column(&df, "id", path)?;
    let groups = str_column(&df, "group", path)?;
    let shapes = str_column(&df, "shape", path)?;
    let facings = str_column(&df, "facing", path)?;
    let garment_ids = u32_column(&df, "garment_id", path)?;
    let images = str_column(&df, "image", path)?;
    let source_images = str_column(&df, "source_image", path)?;
    let widths = u32_column(&df, "source_width_px", path)?;
    let heights = u32_column(&df, "source_height_px", path)?;
    let boxes = [
        f32_column(&df, "box_x1_px", path)?,
        f32_column(&df, "box_y1_px", path)?,
        f32_column(&df, "box_x2_px", path)?,
        f32_column(&df, "box_y2_px", path)?,
    ];
    let n = df.height();
    let instances = if df.column("garment_instance").is_ok() {
        opt_str_column(&df, "garment_instance", path)?
    } else {
        vec![None; n]
    };
    let (source_ids, copies, flipped) = if augmented {
        (
            opt_str_column(&df, "source_id", path)?,
            opt_u32_column(&df, "copy", path)?,
            opt_bool_column(&df, "flipped", path)?,
        )
    } else {
        (vec![None; n], vec![None; n], vec![None; n])
    };
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let invalid = |field: &'static str, value: &str| DataError::InvalidValue {
            field,
            value: value.to_string(),
            path: path.to_path_buf(),
        };
        let garment_id = garment_ids[i] as usize;
        if garment_id >= garm_taxonomy::N_GARMENTS {
            return Err(invalid("garment_id", &garment_id.to_string()));
        }
        // The image must lie in the bundle's own images/ folder: a manifest
        // naming `../x.png` or an absolute path would read outside the bundle.
        let image = Path::new(&images[i]);
        let inside = image.starts_with(IMAGES_DIR)
            && image
                .components()
                .all(|c| matches!(c, std::path::Component::Normal(_)));
        if !inside {
            return Err(invalid("image", &images[i]));
        }
        samples.push(SampleRecord {
            id: ids[i].clone(),
            group: groups[i].clone(),
            shape: Shape::parse(&shapes[i]).ok_or_else(|| invalid("shape", &shapes[i]))?,
            facing: Facing::parse(&facings[i]).ok_or_else(|| invalid("facing", &facings[i]))?,
            garment_id,
            image: images[i].clone(),
            source_image: source_images[i].clone(),
            source_width_px: widths[i],
            source_height_px: heights[i],
            box_px: [boxes[0][i], boxes[1][i], boxes[2][i], boxes[3][i]],
            landmarks: Vec::new(),
            source_id: source_ids[i].clone(),
            copy: copies[i],
            flipped: flipped[i],
            garment_instance: instances[i].clone(),
        });
    }
    samples.sort_by(|a, b| a.id.cmp(&b.id));
    if let Some(w) = samples.windows(2).find(|w| w[0].id == w[1].id) {
        return Err(DataError::InvalidBundle {
            reason: format!("id {} listed twice", w[0].id),
            path: path.to_path_buf(),
        });
    }
    Ok(samples)
}

fn attach_landmarks(path: &Path, samples: &mut [SampleRecord]) -> Result<(), DataError> {
    let df = read_parquet(path)?;
    let ids = str_column(&df, "id", path)?;
    let index = u32_column(&df, "index", path)?;
    let landmark_ids = u32_column(&df, "landmark_id", path)?;
    let xs = f32_column(&df, "x_px", path)?;
    let ys = f32_column(&df, "y_px", path)?;
    let mut rows: Vec<usize> = (0..ids.len()).collect();
    rows.sort_by(|&a, &b| ids[a].cmp(&ids[b]).then(index[a].cmp(&index[b])));
    for &r in &rows {
        let pos = samples
            .binary_search_by(|s| s.id.as_str().cmp(&ids[r]))
            .map_err(|_| DataError::InvalidBundle {
                reason: format!("landmark row for unknown id {}", ids[r]),
                path: path.to_path_buf(),
            })?;
        let sample = &mut samples[pos];
        if index[r] as usize != sample.landmarks.len() {
            return Err(DataError::InvalidBundle {
                reason: format!("landmark indices of {} are not 0..n", ids[r]),
                path: path.to_path_buf(),
            });
        }
        let landmark_id = landmark_ids[r] as usize;
        if garm_taxonomy::landmark_name(landmark_id).is_none() {
            return Err(DataError::InvalidValue {
                field: "landmark_id",
                value: landmark_id.to_string(),
                path: path.to_path_buf(),
            });
        }
        sample.landmarks.push(LandmarkPoint {
            landmark_id,
            x_px: xs[r],
            y_px: ys[r],
        });
    }
    if let Some(s) = samples.iter().find(|s| s.landmarks.is_empty()) {
        return Err(DataError::InvalidBundle {
            reason: format!("sample {} has no landmarks", s.id),
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Reads a whole Parquet file. Damaged files give an error naming the file,
/// never a panic: polars' reader is run under `catch_unwind`, as some
/// corruptions (a flipped byte in a page header or in the footer's lengths)
/// make it panic instead of returning an error.
pub fn read_parquet(path: &Path) -> Result<DataFrame, DataError> {
    let file = File::open(path).map_err(|e| DataError::io("open", path, e))?;
    let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        ParquetReader::new(file).finish()
    }));
    match read {
        Ok(frame) => frame.map_err(|e| DataError::parquet("read", path, e)),
        Err(panic) => Err(DataError::ReaderPanic {
            action: "read parquet",
            message: panic_message(panic.as_ref()),
            path: path.to_path_buf(),
        }),
    }
}

/// The text of a caught panic's payload (`&str` or `String`), or a placeholder.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "no message".to_string()
    }
}

/// Writes a Parquet file (zstd, statistics on; the bytes depend only on the frame).
pub fn write_parquet(path: &Path, df: &mut DataFrame) -> Result<(), DataError> {
    let file = File::create(path).map_err(|e| DataError::io("create", path, e))?;
    ParquetWriter::new(file)
        .finish(df)
        .map_err(|e| DataError::parquet("write", path, e))?;
    Ok(())
}

fn column_error(name: &str, path: &Path, e: PolarsError) -> DataError {
    DataError::parquet(format!("read column {name:?} of"), path, e)
}

fn null_error(name: &str, path: &Path) -> DataError {
    DataError::InvalidBundle {
        reason: format!("null in column {name:?}"),
        path: path.to_path_buf(),
    }
}

fn opt_str_column(
    df: &DataFrame,
    name: &str,
    path: &Path,
) -> Result<Vec<Option<String>>, DataError> {
    let col = df.column(name).map_err(|e| column_error(name, path, e))?;
    // An all-null column may come back typed Null: read it as String.
    let col = if col.dtype() == &DataType::Null {
        col.cast(&DataType::String)
            .map_err(|e| column_error(name, path, e))?
    } else {
        col.clone()
    };
    let ca = col.str().map_err(|e| column_error(name, path, e))?;
    Ok(ca.iter().map(|v| v.map(str::to_string)).collect())
}

fn str_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<String>, DataError> {
    opt_str_column(df, name, path)?
        .into_iter()
        .map(|v| v.ok_or_else(|| null_error(name, path)))
        .collect()
}

fn opt_u32_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<Option<u32>>, DataError> {
    let col = df
        .column(name)
        .and_then(|c| c.cast(&DataType::UInt32))
        .map_err(|e| column_error(name, path, e))?;
    let ca = col.u32().map_err(|e| column_error(name, path, e))?;
    Ok(ca.iter().collect())
}

fn u32_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<u32>, DataError> {
    opt_u32_column(df, name, path)?
        .into_iter()
        .map(|v| v.ok_or_else(|| null_error(name, path)))
        .collect()
}

fn f32_column(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<f32>, DataError> {
    let col = df
        .column(name)
        .and_then(|c| c.cast(&DataType::Float32))
        .map_err(|e| column_error(name, path, e))?;
    let ca = col.f32().map_err(|e| column_error(name, path, e))?;
    ca.iter()
        .map(|v| v.ok_or_else(|| null_error(name, path)))
        .collect()
}

fn opt_bool_column(
    df: &DataFrame,
    name: &str,
    path: &Path,
) -> Result<Vec<Option<bool>>, DataError> {
    let col = df.column(name).map_err(|e| column_error(name, path, e))?;
    let ca = col.bool().map_err(|e| column_error(name, path, e))?;
    Ok(ca.iter().collect())
}

/// Builds a bundle (or any output directory) in `OUT.tmp-<pid>` (a
/// [`garm_io::Staged`] directory, so Ctrl-C removes it once
/// [`garm_io::interrupt::install`] has run) and renames it to `OUT` in
/// [`BundleWriter::finish`]; dropping it unfinished removes the temporary
/// directory.
#[derive(Debug)]
pub struct BundleWriter {
    staged: garm_io::Staged,
}

impl BundleWriter {
    /// Checks that `out` may be written (absent, or `force` and replaceable; not
    /// overlapping any of `inputs`) and creates the temporary directory with its
    /// `images/` folder.
    pub fn create(out: &Path, force: bool, inputs: &[&Path]) -> Result<BundleWriter, DataError> {
        let writer = BundleWriter::create_empty(out, force, inputs)?;
        std::fs::create_dir(writer.images_dir())
            .map_err(|e| DataError::io("create directory", writer.images_dir(), e))?;
        Ok(writer)
    }

    /// Like [`BundleWriter::create`] but without the `images/` folder (for other
    /// output trees, such as a synthetic CTU tree).
    pub fn create_empty(
        out: &Path,
        force: bool,
        inputs: &[&Path],
    ) -> Result<BundleWriter, DataError> {
        check_output(out, force, inputs)?;
        if out.file_name().is_none() {
            return Err(DataError::InvalidParameter {
                what: "output path",
                reason: format!("{} has no file name", out.display()),
            });
        }
        let staged = garm_io::Staged::dir(out, force, inputs)?;
        Ok(BundleWriter { staged })
    }

    /// The directory to write into (the temporary one).
    pub fn dir(&self) -> &Path {
        self.staged.path()
    }

    /// `dir()/images`.
    pub fn images_dir(&self) -> PathBuf {
        self.dir().join(IMAGES_DIR)
    }

    /// Moves the finished directory to its final place (replacing an existing
    /// output, which `create` has checked) and returns that path.
    pub fn finish(self) -> Result<PathBuf, DataError> {
        Ok(self.staged.commit()?)
    }
}

/// Checks that an output directory may be (re)written: it must not overlap an
/// input, and an existing one needs `force` and must be a bundle, a CTU tree we
/// generated (`FlatAndWrinkled/` or `Folded/` only) or an empty directory.
pub fn check_output(out: &Path, force: bool, inputs: &[&Path]) -> Result<(), DataError> {
    let out_abs = garm_io::staged::absolute(out);
    for input in inputs {
        let in_abs = garm_io::staged::absolute(input);
        if out_abs.starts_with(&in_abs) || in_abs.starts_with(&out_abs) {
            return Err(DataError::OutputOverlapsInput {
                output: out.to_path_buf(),
                input: input.to_path_buf(),
            });
        }
    }
    if !out.exists() {
        return Ok(());
    }
    if !force {
        return Err(DataError::OutputExists {
            path: out.to_path_buf(),
        });
    }
    if !out.is_dir() || !is_replaceable(out) {
        return Err(DataError::NotReplaceable {
            path: out.to_path_buf(),
        });
    }
    Ok(())
}

fn is_replaceable(dir: &Path) -> bool {
    if dir.join(META_FILE).is_file() {
        return true;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    let names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.iter().all(|n| {
        crate::ctu::GROUPS.contains(&n.as_str()) || n == crate::synth::wardrobe::WARDROBE_FILE
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(id: &str, n_points: usize) -> SampleRecord {
        let landmarks: Vec<LandmarkPoint> = (0..n_points)
            .map(|i| LandmarkPoint {
                landmark_id: 15 + i,
                x_px: 10.5 + i as f32,
                y_px: 20.25 * (i + 1) as f32,
            })
            .collect();
        SampleRecord {
            id: id.to_string(),
            group: "FlatAndWrinkled".into(),
            shape: Shape::Wrinkled,
            facing: Facing::Back,
            garment_id: 6,
            image: format!("images/{id}.png"),
            source_image: format!("FlatAndWrinkled/{id}.png"),
            source_width_px: 1280,
            source_height_px: 1024,
            box_px: crate::sample::box_of(&landmarks).unwrap(),
            landmarks,
            source_id: None,
            copy: None,
            flipped: None,
            garment_instance: None,
        }
    }

    fn write_bundle(dir: &Path, samples: &[SampleRecord], kind: BundleKind) {
        std::fs::create_dir_all(dir).unwrap();
        write_tables(dir, samples, kind == BundleKind::Augmented).unwrap();
        let meta = BundleMeta {
            format_version: FORMAT_VERSION,
            kind,
            image_size_px: 64,
            samples: samples.len(),
            tables: BTreeMap::new(),
        };
        write_json(&dir.join(META_FILE), &meta).unwrap();
    }

    #[test]
    fn tables_round_trip_exactly() {
        let tmp = tempfile::tempdir().unwrap();
        let samples = vec![record("cloA00001", 4), record("cloA00002", 3)];
        write_bundle(tmp.path(), &samples, BundleKind::Imported);
        let b = Bundle::open(tmp.path()).unwrap();
        assert_eq!(b.samples, samples);
        assert!(!b.is_augmented());
        assert_eq!(b.split, None);
        assert_eq!(b.sample("cloA00002").unwrap().landmarks.len(), 3);
        assert!(b.sample("cloA00003").is_none());
        assert!(matches!(
            b.samples_in(Split::Val),
            Err(DataError::NoSplit { .. })
        ));
    }

    #[test]
    fn garment_instances_round_trip_and_old_manifests_read_as_none() {
        let tmp = tempfile::tempdir().unwrap();
        let mut a = record("cloA00001", 2);
        a.garment_instance = Some("towel-03".into());
        let b = record("cloA00002", 2);
        write_bundle(tmp.path(), &[a.clone(), b.clone()], BundleKind::Imported);
        let opened = Bundle::open(tmp.path()).unwrap();
        assert_eq!(opened.samples, vec![a.clone(), b.clone()]);
        assert!(opened.has_garment_instances());

        // A manifest written before the column existed.
        let path = tmp.path().join(MANIFEST_FILE);
        let mut old = read_parquet(&path)
            .unwrap()
            .drop("garment_instance")
            .unwrap();
        write_parquet(&path, &mut old).unwrap();
        let opened = Bundle::open(tmp.path()).unwrap();
        assert!(opened.samples.iter().all(|s| s.garment_instance.is_none()));
        assert_eq!(opened.samples[1], b);
    }

    #[test]
    fn split_json_gives_the_split_kind_and_must_match_the_split() {
        let tmp = tempfile::tempdir().unwrap();
        write_bundle(
            tmp.path(),
            &[record("a", 1), record("b", 1), record("c", 1)],
            BundleKind::Imported,
        );
        let split: BTreeMap<String, Split> =
            [("a", Split::Val), ("b", Split::Train), ("c", Split::Val)]
                .into_iter()
                .map(|(id, s)| (id.to_string(), s))
                .collect();
        write_split(&tmp.path().join(SPLIT_FILE), &split).unwrap();
        assert_eq!(
            Bundle::open(tmp.path()).unwrap().split_kind(),
            None,
            "no split.json"
        );
        let info_path = tmp.path().join(SPLIT_INFO_FILE);
        let info = SplitInfo {
            kind: SplitKind::UnseenGarments,
            seed: 7,
            val_count: 2,
            table: None,
        };
        write_json_atomic(&info_path, &info).unwrap();
        let text = std::fs::read_to_string(&info_path).unwrap();
        assert!(text.contains(r#""kind": "unseen-garments""#), "{text}");
        let b = Bundle::open(tmp.path()).unwrap();
        assert_eq!(b.split_kind(), Some(SplitKind::UnseenGarments));
        assert_eq!(b.split_kind().unwrap().as_str(), "unseen-garments");
        assert_eq!(b.split_info, Some(info.clone()));
        write_json(
            &info_path,
            &SplitInfo {
                val_count: 1,
                ..info
            },
        )
        .unwrap();
        let err = Bundle::open(tmp.path()).unwrap_err().to_string();
        assert!(
            err.contains("split.json says 1 validation samples but split.parquet has 2"),
            "{err}"
        );
        assert!(err.ends_with("split.json"), "{err}");
    }

    #[test]
    fn augmented_columns_round_trip() {
        let tmp = tempfile::tempdir().unwrap();
        let mut a = record("cloA00001-c0", 4);
        a.source_id = Some("cloA00001".into());
        a.copy = Some(0);
        a.flipped = Some(true);
        let mut v = record("cloA00002", 2);
        v.source_id = Some("cloA00002".into());
        v.flipped = Some(false);
        write_bundle(tmp.path(), &[a.clone(), v.clone()], BundleKind::Augmented);
        let mut split = BTreeMap::new();
        split.insert(a.id.clone(), Split::Train);
        split.insert(v.id.clone(), Split::Val);
        write_split(&tmp.path().join(SPLIT_FILE), &split).unwrap();
        let b = Bundle::open(tmp.path()).unwrap();
        assert!(b.is_augmented());
        assert_eq!(b.samples, vec![a, v]);
        assert_eq!(b.split_of("cloA00002"), Some(Split::Val));
        let train: Vec<&str> = b
            .samples_in(Split::Train)
            .unwrap()
            .iter()
            .map(|s| s.id.as_str())
            .collect();
        assert_eq!(train, vec!["cloA00001-c0"]);
    }

    #[test]
    fn split_must_cover_the_manifest() {
        let tmp = tempfile::tempdir().unwrap();
        write_bundle(
            tmp.path(),
            &[record("a", 1), record("b", 1)],
            BundleKind::Imported,
        );
        let mut split = BTreeMap::new();
        split.insert("a".to_string(), Split::Train);
        write_split(&tmp.path().join(SPLIT_FILE), &split).unwrap();
        let err = Bundle::open(tmp.path()).unwrap_err().to_string();
        assert!(err.contains("sample b has no split"), "{err}");
        assert!(err.ends_with("split.parquet"), "{err}");
    }

    #[test]
    fn writing_the_same_tables_twice_gives_the_same_bytes() {
        let tmp = tempfile::tempdir().unwrap();
        let samples = vec![record("x", 5)];
        for sub in ["one", "two"] {
            let d = tmp.path().join(sub);
            std::fs::create_dir_all(&d).unwrap();
            write_tables(&d, &samples, false).unwrap();
        }
        for f in [MANIFEST_FILE, LANDMARKS_FILE] {
            let a = std::fs::read(tmp.path().join("one").join(f)).unwrap();
            let b = std::fs::read(tmp.path().join("two").join(f)).unwrap();
            assert_eq!(a, b, "{f}");
        }
    }

    #[test]
    fn writer_is_atomic_and_refuses_overwrites() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        {
            let w = BundleWriter::create(&out, false, &[]).unwrap();
            std::fs::write(w.dir().join("partial"), "x").unwrap();
            // dropped without finish: nothing remains
        }
        assert!(!out.exists());
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);

        let w = BundleWriter::create(&out, false, &[]).unwrap();
        write_json(&w.dir().join(META_FILE), &1).unwrap();
        w.finish().unwrap();
        assert!(out.join(META_FILE).is_file());

        let err = BundleWriter::create(&out, false, &[]).unwrap_err();
        assert!(matches!(err, DataError::OutputExists { .. }), "{err}");
        let w = BundleWriter::create(&out, true, &[]).unwrap();
        w.finish().unwrap();
        assert!(!out.join(META_FILE).exists(), "the old bundle was replaced");

        let foreign = tmp.path().join("home");
        std::fs::create_dir_all(&foreign).unwrap();
        std::fs::write(foreign.join("thesis.tex"), "x").unwrap();
        let err = BundleWriter::create(&foreign, true, &[]).unwrap_err();
        assert!(matches!(err, DataError::NotReplaceable { .. }), "{err}");

        let err =
            BundleWriter::create(&tmp.path().join("home/sub"), true, &[&foreign]).unwrap_err();
        assert!(
            matches!(err, DataError::OutputOverlapsInput { .. }),
            "{err}"
        );
        let err = BundleWriter::create(tmp.path(), true, &[&foreign]).unwrap_err();
        assert!(
            matches!(err, DataError::OutputOverlapsInput { .. }),
            "{err}"
        );
    }

    #[test]
    fn bundle_json_with_an_impossible_image_size_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        write_bundle(tmp.path(), &[record("a", 2)], BundleKind::Imported);
        let path = tmp.path().join(META_FILE);
        let mut meta: BundleMeta = read_json(&path).unwrap();
        meta.image_size_px = 0;
        write_json(&path, &meta).unwrap();
        let err = Bundle::open(tmp.path()).unwrap_err().to_string();
        assert!(err.contains("image_size_px 0 is outside 1..=4096"), "{err}");
        assert!(err.ends_with("bundle.json"), "{err}");
    }

    #[test]
    fn manifest_images_outside_the_bundle_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        for image in [
            "../../secret.png",
            "/etc/passwd",
            "images/../../x.png",
            "other/x.png",
        ] {
            let mut r = record("a", 2);
            r.image = image.to_string();
            write_bundle(tmp.path(), &[r], BundleKind::Imported);
            let err = Bundle::open(tmp.path()).unwrap_err();
            assert!(
                matches!(&err, DataError::InvalidValue { field: "image", .. }),
                "{image}: {err}"
            );
            assert!(err.to_string().ends_with("manifest.parquet"), "{err}");
        }
    }

    #[test]
    fn png_size_bound_holds_for_incompressible_images() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let img = RgbImage::from_fn(67, 45, |_, _| image::Rgb(rng.random()));
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("noise.png");
        save_png(&img, &path).unwrap();
        let size = std::fs::metadata(&path).unwrap().len();
        // 67 * 45 * 3 = 9045 raw bytes; + 45 + 9 + 1024 = 10123.
        assert_eq!(png_size_bound(67, 45, 3), 10123);
        assert!(size > 9045 && size <= png_size_bound(67, 45, 3), "{size}");
    }

    /// Seeded truncations and byte flips of each table of a valid bundle (with
    /// and without the checks of bundle.json and split.json): `Bundle::open`
    /// never panics; with the checks, a damaged manifest, landmarks or split
    /// table is always refused, naming the file.
    #[test]
    fn damaged_tables_give_clean_errors_never_panics() {
        use rand::{Rng, SeedableRng};
        let tmp = tempfile::tempdir().unwrap();
        let samples: Vec<SampleRecord> = (0..6)
            .map(|i| record(&format!("cloA0000{i}"), 3 + i % 3))
            .collect();
        let dir = tmp.path().join("b");
        write_bundle(&dir, &samples, BundleKind::Imported);
        let split: BTreeMap<String, Split> = samples
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id.clone(), if i < 2 { Split::Val } else { Split::Train }))
            .collect();
        write_split(&dir.join(SPLIT_FILE), &split).unwrap();
        let mut meta: BundleMeta = read_json(&dir.join(META_FILE)).unwrap();
        let unchecked = serde_json::to_string(&meta).unwrap();
        meta.tables = table_checks(&dir).unwrap();
        let checked = serde_json::to_string(&meta).unwrap();
        assert!(checked.contains("fnv1a64"), "{checked}");
        let split_info = SplitInfo {
            kind: SplitKind::Random,
            seed: 0,
            val_count: 2,
            table: Some(file_check(&dir.join(SPLIT_FILE)).unwrap()),
        };
        Bundle::open(&dir).unwrap();

        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xb0d1e);
        let files = [MANIFEST_FILE, LANDMARKS_FILE, SPLIT_FILE, META_FILE];
        let mut refused = 0;
        for case in 0..48 {
            let with_checks = case % 2 == 0;
            let name = files[(case / 2) % files.len()];
            let json = if with_checks { &checked } else { &unchecked };
            std::fs::write(dir.join(META_FILE), json).unwrap();
            let info_path = dir.join(SPLIT_INFO_FILE);
            if with_checks {
                write_json(&info_path, &split_info).unwrap();
                Bundle::open(&dir).unwrap();
            } else if info_path.exists() {
                std::fs::remove_file(&info_path).unwrap();
            }
            let path = dir.join(name);
            let valid = std::fs::read(&path).unwrap();
            let mut bytes = valid.clone();
            let what = if rng.random_bool(0.5) {
                let cut = rng.random_range(0..bytes.len());
                bytes.truncate(cut);
                format!("{name} cut at {cut}")
            } else {
                let at = rng.random_range(0..bytes.len());
                let mask = rng.random_range(1..=255u8);
                bytes[at] ^= mask;
                format!("{name} byte {at} xor {mask:#04x}")
            };
            std::fs::write(&path, &bytes).unwrap();
            let opened = std::panic::catch_unwind(|| Bundle::open(&dir));
            std::fs::write(&path, &valid).unwrap();
            match opened {
                Err(_) => {
                    panic!("case {case} ({what}, checks {with_checks}): Bundle::open panicked")
                }
                Ok(Ok(_)) => assert!(
                    !(with_checks && name != META_FILE),
                    "case {case} ({what}): a damaged checked table was accepted"
                ),
                Ok(Err(e)) => {
                    refused += 1;
                    let msg = e.to_string();
                    assert!(
                        msg.contains(dir.to_str().unwrap()),
                        "case {case} ({what}): {msg:?} names no file of the bundle"
                    );
                }
            }
        }
        assert!(
            refused > 24,
            "only {refused} of 48 damaged bundles were refused"
        );
    }
}
