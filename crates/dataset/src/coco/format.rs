//! The part of a COCO keypoints file the import reads, as CVAT, Label Studio, the aRTF
//! clothes set and `garm-data export --format coco` write it. Fields other tools add
//! (`info`, `licenses`, `segmentation`, `attributes`, ...) are ignored.

use serde::Deserialize;

/// A COCO keypoints file.
#[derive(Debug, Clone, Deserialize)]
pub struct CocoInput {
    /// The images.
    pub images: Vec<CocoInputImage>,
    /// The annotations: one garment each.
    pub annotations: Vec<CocoInputAnnotation>,
    /// The categories: the garment classes with their keypoint names.
    pub categories: Vec<CocoInputCategory>,
    /// The taxonomy `garm-data export` records beside the categories, so that its own
    /// exports import with their twins and ids unchanged; other tools do not write it.
    #[serde(default)]
    pub garmnet_taxonomy: Option<garm_taxonomy::Taxonomy>,
}

/// `images[]`.
#[derive(Debug, Clone, Deserialize)]
pub struct CocoInputImage {
    /// The image id annotations refer to.
    pub id: u64,
    /// The image file, relative to the images folder (`--images`).
    pub file_name: String,
    /// Width in pixels, if given (checked against the file).
    #[serde(default)]
    pub width: Option<u32>,
    /// Height in pixels, if given.
    #[serde(default)]
    pub height: Option<u32>,
}

/// `annotations[]`.
#[derive(Debug, Clone, Deserialize)]
pub struct CocoInputAnnotation {
    /// The annotation id, named in every error about it.
    pub id: u64,
    /// The image it belongs to.
    pub image_id: u64,
    /// Its category (garment class).
    pub category_id: u64,
    /// `x, y, v` per keypoint of the category; `v` 0: absent, 1: labelled but not
    /// visible, 2: visible. `null` or absent: none labelled.
    #[serde(default)]
    pub keypoints: Option<Vec<f64>>,
    /// `[x, y, width, height]` in pixels, if given; else the keypoints' extent is used.
    #[serde(default)]
    pub bbox: Option<Vec<f64>>,
}

/// `categories[]`.
#[derive(Debug, Clone, Deserialize)]
pub struct CocoInputCategory {
    /// The category id annotations refer to.
    pub id: u64,
    /// The garment class name.
    pub name: String,
    /// The keypoint names, in the order of an annotation's `keypoints`.
    #[serde(default)]
    pub keypoints: Vec<String>,
}
