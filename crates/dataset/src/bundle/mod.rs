//! The dataset bundle: the on-disk format that `import` and `augment` write and
//! training reads, with its reader ([`Bundle::open`]) and the atomic writer
//! ([`BundleWriter`]).
//!
//! # Format (version 1)
//!
//! ```text
//! BUNDLE/
//!   taxonomy.json        the garment and landmark classes the ids mean
//!                        (`garm_taxonomy::Taxonomy`; since COCO imports; a bundle
//!                        without it has CTU's)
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

mod files;
mod format;
mod ownership;
mod tables;
mod writer;

pub use files::*;
pub use format::*;
pub use ownership::{DEV_FILE, OutputKind, identify};
pub use tables::*;
pub use writer::*;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use garm_taxonomy::Taxonomy;
use image::RgbImage;

use crate::error::DataError;
use crate::sample::{SampleRecord, Split};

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
    /// `taxonomy.json`: the classes the ids mean; CTU's for a bundle without the file.
    pub taxonomy: Taxonomy,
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
        if !(1..=MAX_SIZE_PX).contains(&meta.image_size_px) {
            return Err(DataError::InvalidBundle {
                reason: format!(
                    "image_size_px {} is outside 1..={}",
                    meta.image_size_px, MAX_SIZE_PX
                ),
                path: dir.join(META_FILE),
            });
        }
        verify_tables(&dir, &meta.tables)?;
        let taxonomy = read_taxonomy(&dir)?;
        let augmented = meta.kind == BundleKind::Augmented;
        let mut samples = read_manifest(&dir.join(MANIFEST_FILE), augmented, &taxonomy)?;
        attach_landmarks(&dir.join(LANDMARKS_FILE), &mut samples, &taxonomy)?;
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
            taxonomy,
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

    /// Decodes a sample's bundle image as 8-bit RGB; an image that is not the
    /// `image_size_px` square `bundle.json` promises is an error naming it.
    pub fn load_image(&self, sample: &SampleRecord) -> Result<RgbImage, DataError> {
        let path = self.image_path(sample);
        let image = load_rgb(&path)?;
        let side = self.meta.image_size_px;
        if image.dimensions() != (side, side) {
            return Err(DataError::InvalidBundle {
                reason: format!(
                    "the image is {} x {} px, bundle.json says {side} x {side}",
                    image.width(),
                    image.height()
                ),
                path,
            });
        }
        Ok(image)
    }
}

/// The bundle's `taxonomy.json`, or CTU's when it has none (bundles written before the
/// file existed are CTU imports).
pub fn read_taxonomy(dir: &Path) -> Result<Taxonomy, DataError> {
    Ok(Taxonomy::read_or_ctu(&dir.join(TAXONOMY_FILE))?)
}

#[cfg(test)]
mod tests;
