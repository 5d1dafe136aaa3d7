//! `garm-data dev`: a development bundle carved from a bundle's training samples, so that
//! settings (model size, epochs, augmentation) are chosen on images that the validation
//! table never scores.
//!
//! The development bundle `DEV` holds **only** the training samples of `BUNDLE` (their
//! images hard-linked where the file system allows, copied otherwise), split at random
//! into `train` and `count` samples in the `val` role: everything downstream (augment,
//! `garm train`, `garm-report`) works on it unchanged, and the validation samples of
//! `BUNDLE` are not in it, so nothing tuned on `DEV` has seen them. `DEV/dev.json`
//! ([`DevRecord`]) says where it came from.
//!
//! The carve is a pure function of the set of training ids and the seed
//! ([`crate::split::split_ids`]).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::bundle::{self, Bundle, BundleKind, BundleWriter, OutputKind};
use crate::error::DataError;
use crate::sample::{SampleRecord, Split};
use crate::split::{SplitInfo, SplitKind, split_ids};

/// The provenance file of a development bundle.
pub use crate::bundle::DEV_FILE;

/// Options of [`carve_dev`].
#[derive(Debug, Clone)]
pub struct DevConfig {
    /// The bundle whose training samples are carved (imported, with a split; only read).
    pub bundle_dir: PathBuf,
    /// The development bundle to write.
    pub out_dir: PathBuf,
    /// Samples in the development (`val`) role.
    pub count: usize,
    /// Seed of the shuffle.
    pub seed: u64,
    /// Replace an existing output bundle.
    pub force: bool,
}

/// The content of `DEV/dev.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DevRecord {
    /// The bundle the development bundle was carved from, as given.
    pub source_bundle: PathBuf,
    /// The source's `split.parquet` check: which split the training samples came from.
    pub source_split: bundle::FileCheck,
    /// Validation samples of the source, none of which is in the development bundle.
    pub held_out_val: usize,
    /// Training samples of the development bundle.
    pub train: usize,
    /// Development samples (the `val` role of the development bundle).
    pub dev: usize,
    /// Seed of the shuffle.
    pub seed: u64,
}

/// Writes the development bundle (see the module documentation).
pub fn carve_dev(config: &DevConfig) -> Result<DevRecord, DataError> {
    let src = Bundle::open(&config.bundle_dir)?;
    if src.is_augmented() {
        return Err(DataError::InvalidParameter {
            what: "input bundle",
            reason: format!(
                "{} is augmented; carve the development split from the imported bundle, then augment it",
                src.dir.display()
            ),
        });
    }
    if src.split.is_none() {
        return Err(DataError::InvalidParameter {
            what: "input bundle",
            reason: format!(
                "{} has no split: run `garm-data split` first, so that its validation samples can be left out",
                src.dir.display()
            ),
        });
    }
    let train: Vec<&SampleRecord> = src.samples_in(Split::Train)?;
    let held_out_val = src.samples_in(Split::Val)?.len();
    if config.count == 0 || config.count >= train.len() {
        return Err(DataError::BadSplit {
            samples: train.len(),
            reason: format!(
                "--count must be at least 1 and below {} (the training samples), got {}",
                train.len(),
                config.count
            ),
        });
    }
    let items: Vec<(String, usize)> = train.iter().map(|s| (s.id.clone(), s.garment_id)).collect();
    let split = split_ids(&items, config.count, config.seed, false)?;

    let writer = BundleWriter::create(
        &config.out_dir,
        config.force,
        &[&config.bundle_dir],
        OutputKind::DevBundle,
    )?;
    let images_dir = writer.images_dir();
    let mut samples = Vec::with_capacity(train.len());
    for s in &train {
        let from = src.image_path(s);
        let to = images_dir.join(format!("{}.png", s.id));
        link_or_copy(&from, &to)?;
        let mut carried = (*s).clone();
        carried.image = format!("{}/{}.png", bundle::IMAGES_DIR, s.id);
        samples.push(carried);
    }
    samples.sort_by(|a, b| a.id.cmp(&b.id));
    bundle::write_samples(
        writer.dir(),
        &samples,
        BundleKind::Imported,
        src.image_size_px(),
        &src.taxonomy,
    )?;
    let info = SplitInfo {
        kind: SplitKind::Random,
        seed: config.seed,
        val_count: config.count,
        table: None,
    };
    bundle::write_split_files(writer.dir(), &split, info)?;
    let record = DevRecord {
        source_bundle: config.bundle_dir.clone(),
        source_split: bundle::file_check(&src.dir.join(bundle::SPLIT_FILE))?,
        held_out_val,
        train: samples.len() - config.count,
        dev: config.count,
        seed: config.seed,
    };
    bundle::write_json(&writer.dir().join(DEV_FILE), &record)?;
    writer.finish()?;
    Ok(record)
}

/// Reads `DIR/dev.json` when `dir` is a development bundle.
pub fn read_dev_record(dir: &Path) -> Result<Option<DevRecord>, DataError> {
    let path = dir.join(DEV_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    bundle::read_json(&path).map(Some)
}

/// Hard-links `from` to `to`, or copies it where a link is not possible (another file
/// system, a file system without links).
fn link_or_copy(from: &Path, to: &Path) -> Result<(), DataError> {
    if std::fs::hard_link(from, to).is_ok() {
        return Ok(());
    }
    std::fs::copy(from, to)
        .map(|_| ())
        .map_err(|e| DataError::io(format!("copy {} to", from.display()), to, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::{Facing, LandmarkPoint, Shape, box_of};
    use garm_taxonomy::Taxonomy;

    /// A bundle of `n` 8-px samples (class `i % 9`, two landmarks each) with a random
    /// split of `n_val` validation samples.
    fn write_test_bundle(dir: &Path, n: usize, n_val: usize) {
        std::fs::create_dir_all(dir.join(bundle::IMAGES_DIR)).unwrap();
        let samples: Vec<SampleRecord> = (0..n)
            .map(|i| {
                let id = format!("cloA{i:05}");
                let landmarks = vec![
                    LandmarkPoint {
                        landmark_id: 15,
                        x_px: 10.0 + i as f32,
                        y_px: 20.0,
                        visibility: None,
                    },
                    LandmarkPoint {
                        landmark_id: 17,
                        x_px: 90.0,
                        y_px: 70.0 + i as f32,
                        visibility: None,
                    },
                ];
                let image = image::RgbImage::from_pixel(8, 8, image::Rgb([i as u8, 0, 0]));
                bundle::save_png(&image, &dir.join(format!("images/{id}.png"))).unwrap();
                SampleRecord {
                    image: format!("images/{id}.png"),
                    source_image: format!("FlatAndWrinkled/cloC{i:05}.png"),
                    group: "FlatAndWrinkled".into(),
                    shape: Shape::Flat,
                    facing: Facing::Front,
                    garment_id: i % 9,
                    source_width_px: 128,
                    source_height_px: 128,
                    box_px: box_of(&landmarks).unwrap(),
                    landmarks,
                    source_id: None,
                    copy: None,
                    flipped: None,
                    garment_instance: None,
                    id,
                }
            })
            .collect();
        bundle::write_samples(dir, &samples, BundleKind::Imported, 8, &Taxonomy::ctu()).unwrap();
        crate::split::split_bundle(dir, n_val, 0, false, false).unwrap();
    }

    #[test]
    fn dev_bundle_holds_only_training_samples_and_is_seeded() {
        let tmp = tempfile::tempdir().unwrap();
        let src = tmp.path().join("bundle");
        // 12 samples, 4 of them validation.
        write_test_bundle(&src, 12, 4);
        let carve = |out: &str, seed: u64| {
            carve_dev(&DevConfig {
                bundle_dir: src.clone(),
                out_dir: tmp.path().join(out),
                count: 3,
                seed,
                force: false,
            })
            .unwrap()
        };
        let record = carve("dev", 7);
        assert_eq!((record.train, record.dev, record.held_out_val), (5, 3, 4));
        let source = Bundle::open(&src).unwrap();
        let dev = Bundle::open(tmp.path().join("dev")).unwrap();
        assert_eq!(dev.samples.len(), 8);
        // No validation sample of the source is in the development bundle.
        for s in &dev.samples {
            assert_eq!(source.split_of(&s.id), Some(Split::Train), "{}", s.id);
            assert!(dev.image_path(s).is_file());
        }
        assert_eq!(dev.samples_in(Split::Val).unwrap().len(), 3);
        assert_eq!(read_dev_record(&dev.dir).unwrap(), Some(record));
        // Same seed, same carve; another seed, another carve (3 of 8: 56 possible sets).
        carve("dev2", 7);
        carve("dev3", 8);
        let again = Bundle::open(tmp.path().join("dev2")).unwrap();
        assert_eq!(again.split, dev.split);
        let other = Bundle::open(tmp.path().join("dev3")).unwrap();
        assert_ne!(other.split, dev.split);
    }

    #[test]
    fn refuses_bad_counts_and_unsplit_bundles() {
        let tmp = tempfile::tempdir().unwrap();
        let src = tmp.path().join("bundle");
        write_test_bundle(&src, 6, 2);
        let config = |count| DevConfig {
            bundle_dir: src.clone(),
            out_dir: tmp.path().join("dev"),
            count,
            seed: 0,
            force: false,
        };
        // 4 training samples: 4 would leave none for training.
        let e = carve_dev(&config(4)).unwrap_err();
        assert!(e.to_string().contains("below 4"), "{e}");
        assert!(matches!(
            carve_dev(&config(0)),
            Err(DataError::BadSplit { .. })
        ));
        assert!(!tmp.path().join("dev").exists());
        std::fs::remove_file(src.join(bundle::SPLIT_FILE)).unwrap();
        let e = carve_dev(&config(1)).unwrap_err();
        assert!(e.to_string().contains("has no split"), "{e}");
    }
}
