//! YOLO-pose (Ultralytics): `data.yaml` (`kpt_shape`, `flip_idx`, `names`), the images
//! in `images/SPLIT/` and one `labels/SPLIT/ID.txt` per image.
//!
//! Ultralytics needs one keypoint layout for every class, so all garments share
//! [`KeypointLayout::all`] (29 keypoints: every landmark class, the two ends of each fold
//! line as two); a garment's keypoints that its class never has are written absent. A
//! label line is `class cx cy w h` and then `x y v` per keypoint, every coordinate
//! divided by the image's side; `v` is 2 (labelled) or the keypoint is `0 0 0` (absent).

use std::fmt::Write as _;
use std::path::Path;

use garm_taxonomy::Taxonomy;
use serde::{Deserialize, Serialize};

use super::slots::KeypointLayout;
use super::{SplitSamples, link_image, sample_slots};
use crate::bundle::Bundle;
use crate::error::DataError;

/// The content of `data.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataYaml {
    /// The dataset root: the export's absolute path (Ultralytics resolves a relative
    /// `path` against its own datasets folder, not against `data.yaml`; rewrite it when
    /// the folder moves).
    pub path: String,
    /// The training images, relative to `path`.
    pub train: String,
    /// The validation images (a development bundle's `dev` split takes this role).
    pub val: String,
    /// Keypoints per object and values per keypoint: `[29, 3]`.
    pub kpt_shape: [usize; 2],
    /// The keypoint each one becomes in a left-right mirrored image.
    pub flip_idx: Vec<usize>,
    /// The garment classes by class index.
    pub names: std::collections::BTreeMap<usize, String>,
    /// The keypoint names in order (not read by Ultralytics; for people and other tools).
    pub kpt_names: Vec<String>,
}

/// The `data.yaml` of an export at `root` of a bundle of `taxonomy` whose splits are
/// named `splits`.
pub fn data_yaml(root: &Path, taxonomy: &Taxonomy, splits: &[SplitSamples<'_>]) -> DataYaml {
    let layout = KeypointLayout::all(taxonomy);
    let val = splits
        .iter()
        .map(|s| s.name)
        .find(|n| *n != "train")
        .unwrap_or("val");
    DataYaml {
        path: root.display().to_string(),
        train: "images/train".to_string(),
        val: format!("images/{val}"),
        kpt_shape: [layout.len(), 3],
        flip_idx: layout.flip_idx(),
        names: taxonomy
            .garment_names()
            .into_iter()
            .enumerate()
            .map(|(i, n)| (i, n.to_string()))
            .collect(),
        kpt_names: layout.names(),
    }
}

/// The label line of every sample of a split, in order (checks, writes nothing).
pub fn split_labels(b: &Bundle, split: &SplitSamples<'_>) -> Result<Vec<String>, DataError> {
    let side = b.image_size_px();
    let layout = KeypointLayout::all(&b.taxonomy);
    // A millionth of the side: 0.0001 px at 128 px.
    let norm = |v: f32| (f64::from(v) / f64::from(side) * 1e6).round() / 1e6;
    split
        .samples
        .iter()
        .map(|s| {
            let sample = sample_slots(b, s, &layout)?;
            let [x1, y1, x2, y2] = sample.box_px;
            let mut line = format!(
                "{} {} {} {} {}",
                s.garment_id,
                norm((x1 + x2) / 2.0),
                norm((y1 + y2) / 2.0),
                norm(x2 - x1),
                norm(y2 - y1)
            );
            for (slot, v) in sample.points.iter().zip(&sample.visibility) {
                match slot {
                    Some([x, y]) => write!(line, " {} {} {v}", norm(*x), norm(*y)),
                    None => write!(line, " 0 0 0"),
                }
                .expect("writing to a String cannot fail");
            }
            Ok(line)
        })
        .collect()
}

/// Writes `data.yaml` (naming `root`, where `dir` will be renamed to), `images/SPLIT/` and
/// `labels/SPLIT/` of every split into `dir`.
pub fn write(
    b: &Bundle,
    splits: &[SplitSamples<'_>],
    dir: &Path,
    root: &Path,
) -> Result<(), DataError> {
    let labels = splits
        .iter()
        .map(|s| split_labels(b, s))
        .collect::<Result<Vec<_>, _>>()?;
    let yaml_path = dir.join("data.yaml");
    let yaml = serde_norway::to_string(&data_yaml(root, &b.taxonomy, splits)).map_err(|e| {
        DataError::InvalidParameter {
            what: "data.yaml",
            reason: e.to_string(),
        }
    })?;
    let header = "# Ultralytics YOLO-pose dataset written by garm-data export: one keypoint \
                  layout for all garment classes; absent keypoints are 0 0 0.\n";
    std::fs::write(&yaml_path, format!("{header}{yaml}"))
        .map_err(|e| DataError::io("write", yaml_path.clone(), e))?;
    let bar = crate::import::progress_bar(
        splits.iter().map(|s| s.samples.len() as u64).sum(),
        true,
        "export",
    );
    for (split, lines) in splits.iter().zip(&labels) {
        let images = dir.join("images").join(split.name);
        let label_dir = dir.join("labels").join(split.name);
        for d in [&images, &label_dir] {
            std::fs::create_dir_all(d)
                .map_err(|e| DataError::io("create directory", d.to_path_buf(), e))?;
        }
        for (s, line) in split.samples.iter().zip(lines) {
            link_image(b, s, &images.join(format!("{}.png", s.id)))?;
            let path = label_dir.join(format!("{}.txt", s.id));
            std::fs::write(&path, format!("{line}\n"))
                .map_err(|e| DataError::io("write", path.clone(), e))?;
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(())
}
