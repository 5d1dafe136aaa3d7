//! COCO keypoints: one `annotations/SPLIT.json` per split (images, annotations and the
//! garment categories with their keypoint names) and the images in `images/SPLIT/`.
//!
//! Each category's keypoints are its garment's landmarks in polygon order and then the
//! four fold ends ([`KeypointLayout::garment`]); a keypoint is `x, y, v` in pixels of the
//! exported image, `v` 2 (labelled) or `0, 0, 0` (absent), as the COCO format defines.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::slots::KeypointLayout;
use super::{SplitSamples, link_image, round3, unexportable};
use crate::bundle::{self, Bundle};
use crate::error::DataError;

/// A COCO keypoints file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CocoFile {
    /// Where it came from.
    pub info: CocoInfo,
    /// The images.
    pub images: Vec<CocoImage>,
    /// One annotation per image (GarmNet sees one garment per image).
    pub annotations: Vec<CocoAnnotation>,
    /// The garment classes, ids from 1.
    pub categories: Vec<CocoCategory>,
}

/// `info`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CocoInfo {
    /// What the file holds.
    pub description: String,
}

/// An entry of `images`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CocoImage {
    /// The image id (1-based, in sample-id order).
    pub id: u64,
    /// The image file, relative to `images/SPLIT/`.
    pub file_name: String,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
}

/// An entry of `annotations`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CocoAnnotation {
    /// The annotation id (the image's).
    pub id: u64,
    /// The image it annotates.
    pub image_id: u64,
    /// The garment class (`categories[].id`).
    pub category_id: u64,
    /// The garment box `[x, y, width, height]`, pixels.
    pub bbox: [f64; 4],
    /// The box's area, pixels².
    pub area: f64,
    /// Always 0.
    pub iscrowd: u8,
    /// `x, y, v` per keypoint of the category.
    pub keypoints: Vec<f64>,
    /// The keypoints with `v > 0`.
    pub num_keypoints: usize,
}

/// An entry of `categories`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CocoCategory {
    /// The category id (garment id + 1).
    pub id: u64,
    /// The garment class name.
    pub name: String,
    /// Always `garment`.
    pub supercategory: String,
    /// The keypoint names, in the order of `keypoints`.
    pub keypoints: Vec<String>,
    /// Left empty: no skeleton is defined.
    pub skeleton: Vec<[u32; 2]>,
}

/// The categories: every garment class of the taxonomy, ids from 1.
pub fn categories() -> Vec<CocoCategory> {
    (0..garm_taxonomy::N_GARMENTS)
        .map(|g| CocoCategory {
            id: g as u64 + 1,
            name: garm_taxonomy::GARMENT_NAMES[g].to_string(),
            supercategory: "garment".to_string(),
            keypoints: KeypointLayout::garment(g).names(),
            skeleton: Vec::new(),
        })
        .collect()
}

/// The COCO file of one split (checks every sample, writes nothing).
pub fn split_file(b: &Bundle, split: &SplitSamples<'_>) -> Result<CocoFile, DataError> {
    let side = b.image_size_px();
    let layouts: Vec<KeypointLayout> = (0..garm_taxonomy::N_GARMENTS)
        .map(KeypointLayout::garment)
        .collect();
    let mut images = Vec::with_capacity(split.samples.len());
    let mut annotations = Vec::with_capacity(split.samples.len());
    for (i, s) in split.samples.iter().enumerate() {
        let id = i as u64 + 1;
        let layout = layouts
            .get(s.garment_id)
            .ok_or_else(|| unexportable(b, &s.id, format!("garment id {}", s.garment_id)))?;
        let (points, [x1, y1, x2, y2]) = s.to_image_frame(side, side);
        let points: Vec<(usize, [f32; 2])> = points
            .iter()
            .map(|p| (p.landmark_id, [p.x_px, p.y_px]))
            .collect();
        let slots = layout
            .assign(&points)
            .map_err(|reason| unexportable(b, &s.id, reason))?;
        let mut keypoints = Vec::with_capacity(3 * slots.len());
        for slot in &slots {
            match slot {
                Some([x, y]) => keypoints.extend([round3(*x), round3(*y), 2.0]),
                None => keypoints.extend([0.0, 0.0, 0.0]),
            }
        }
        let bbox = [round3(x1), round3(y1), round3(x2 - x1), round3(y2 - y1)];
        images.push(CocoImage {
            id,
            file_name: format!("{}.png", s.id),
            width: side,
            height: side,
        });
        annotations.push(CocoAnnotation {
            id,
            image_id: id,
            category_id: s.garment_id as u64 + 1,
            bbox,
            area: round3((x2 - x1) * (y2 - y1)),
            iscrowd: 0,
            keypoints,
            num_keypoints: slots.iter().filter(|s| s.is_some()).count(),
        });
    }
    Ok(CocoFile {
        info: CocoInfo {
            description: format!(
                "garm-data export of {} ({} split)",
                b.dir.display(),
                split.name
            ),
        },
        images,
        annotations,
        categories: categories(),
    })
}

/// Writes `annotations/SPLIT.json` and `images/SPLIT/` of every split into `dir`.
pub fn write(b: &Bundle, splits: &[SplitSamples<'_>], dir: &Path) -> Result<(), DataError> {
    let files = splits
        .iter()
        .map(|s| split_file(b, s))
        .collect::<Result<Vec<_>, _>>()?;
    let annotations = dir.join("annotations");
    std::fs::create_dir(&annotations)
        .map_err(|e| DataError::io("create directory", annotations.clone(), e))?;
    let bar = crate::import::progress_bar(
        splits.iter().map(|s| s.samples.len() as u64).sum(),
        true,
        "export",
    );
    for (split, file) in splits.iter().zip(&files) {
        bundle::write_json(&annotations.join(format!("{}.json", split.name)), file)?;
        let images = dir.join("images").join(split.name);
        std::fs::create_dir_all(&images)
            .map_err(|e| DataError::io("create directory", images.clone(), e))?;
        for s in &split.samples {
            link_image(b, s, &images.join(format!("{}.png", s.id)))?;
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(())
}
