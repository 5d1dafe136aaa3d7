//! COCO keypoints: one `annotations/SPLIT.json` per split (images, annotations and the
//! garment categories with their keypoint names) and the images in `images/SPLIT/`.
//!
//! Each category's keypoints are its garment's landmarks in polygon order and then the
//! four fold ends ([`KeypointLayout::garment`]); a keypoint is `x, y, v` in pixels of the
//! exported image, `v` the point's flag (2, visible, where the bundle has none; a COCO
//! import's 1 or 2) or `0, 0, 0` (absent), as the COCO format defines. The file also
//! carries the bundle's taxonomy (`garmnet_taxonomy`), which other readers ignore.

use std::path::Path;

use garm_taxonomy::Taxonomy;
use serde::{Deserialize, Serialize};

use super::slots::KeypointLayout;
use super::{SplitSamples, link_image, round3, sample_slots, unexportable};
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
    /// The bundle's taxonomy, so that `garm-data import --coco` restores its twins and
    /// ids exactly (COCO readers ignore keys they do not know).
    pub garmnet_taxonomy: Taxonomy,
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

/// COCO's `keypoints`: `x, y, 2` per filled slot (to 1/1000 px), `0, 0, 0` per empty one.
fn keypoint_triples(slots: &[Option<[f32; 2]>], visibility: &[u8]) -> Vec<f64> {
    slots
        .iter()
        .zip(visibility)
        .flat_map(|(slot, v)| match slot {
            Some([x, y]) => [round3(*x), round3(*y), f64::from(*v)],
            None => [0.0; 3],
        })
        .collect()
}

/// The categories: every garment class of the taxonomy, ids from 1.
pub fn categories(taxonomy: &Taxonomy) -> Vec<CocoCategory> {
    (0..taxonomy.n_garments())
        .map(|g| CocoCategory {
            id: g as u64 + 1,
            name: taxonomy.garments[g].name.clone(),
            supercategory: "garment".to_string(),
            keypoints: KeypointLayout::garment(taxonomy, g).names(),
            skeleton: Vec::new(),
        })
        .collect()
}

/// The COCO file of one split (checks every sample, writes nothing).
pub fn split_file(b: &Bundle, split: &SplitSamples<'_>) -> Result<CocoFile, DataError> {
    let side = b.image_size_px();
    let layouts: Vec<KeypointLayout> = (0..b.taxonomy.n_garments())
        .map(|g| KeypointLayout::garment(&b.taxonomy, g))
        .collect();
    let mut images = Vec::with_capacity(split.samples.len());
    let mut annotations = Vec::with_capacity(split.samples.len());
    for (i, s) in split.samples.iter().enumerate() {
        let id = i as u64 + 1;
        let layout = layouts
            .get(s.garment_id)
            .ok_or_else(|| unexportable(b, &s.id, format!("garment id {}", s.garment_id)))?;
        let sample = sample_slots(b, s, layout)?;
        let [x1, y1, x2, y2] = sample.box_px;
        let keypoints = keypoint_triples(&sample.points, &sample.visibility);
        let slots = sample.points;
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
        categories: categories(&b.taxonomy),
        garmnet_taxonomy: b.taxonomy.clone(),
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

/// One image of a ground truth that is not a bundle (`garm export --format coco`: the
/// validation set in the paper frame).
#[derive(Debug, Clone, Copy)]
pub struct GroundTruthImage<'a> {
    /// `images[].file_name`.
    pub file_name: &'a str,
    /// Width and height of the frame, pixels.
    pub size_px: (u32, u32),
    /// The garment class name, of the taxonomy.
    pub class: &'a str,
    /// The garment box `[x1, y1, x2, y2]`, pixels.
    pub box_px: [f64; 4],
    /// The landmarks `(class, x, y)`, pixels.
    pub landmarks: &'a [(&'a str, f64, f64)],
}

/// A COCO keypoints ground-truth file of `images` (ids from 1 in order), in the
/// categories of `taxonomy`: what `COCO(...)` loads beside [`result`]s for `COCOeval`.
/// Errors name the image.
pub fn ground_truth_file(
    taxonomy: &Taxonomy,
    description: &str,
    images: &[GroundTruthImage<'_>],
) -> Result<CocoFile, String> {
    let mut file = CocoFile {
        info: CocoInfo {
            description: description.to_string(),
        },
        images: Vec::with_capacity(images.len()),
        annotations: Vec::with_capacity(images.len()),
        categories: categories(taxonomy),
        garmnet_taxonomy: taxonomy.clone(),
    };
    for (i, image) in images.iter().enumerate() {
        let id = i as u64 + 1;
        let as_result = result(
            taxonomy,
            id,
            image.class,
            1.0,
            image.box_px,
            image.landmarks,
        )
        .map_err(|e| format!("image {}: {e}", image.file_name))?;
        let [_, _, w, h] = as_result.bbox;
        file.images.push(CocoImage {
            id,
            file_name: image.file_name.to_string(),
            width: image.size_px.0,
            height: image.size_px.1,
        });
        file.annotations.push(CocoAnnotation {
            id,
            image_id: id,
            category_id: as_result.category_id,
            bbox: as_result.bbox,
            area: (w * h * 1000.0).round() / 1000.0,
            iscrowd: 0,
            num_keypoints: as_result.keypoints.chunks(3).filter(|k| k[2] > 0.0).count(),
            keypoints: as_result.keypoints,
        });
    }
    Ok(file)
}

/// One entry of a COCO results file, the list COCO's keypoint evaluation
/// (`COCO.loadRes`, `COCOeval(..., "keypoints")`) reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CocoResult {
    /// The image (`images[].id` of the ground-truth file).
    pub image_id: u64,
    /// The predicted garment class (`categories[].id`: garment id + 1).
    pub category_id: u64,
    /// `x, y, v` per keypoint of the category, `v` 2 for a predicted point, `0, 0, 0`
    /// for none.
    pub keypoints: Vec<f64>,
    /// The garment class's confidence.
    pub score: f64,
    /// The predicted garment box `[x, y, width, height]`, pixels.
    pub bbox: [f64; 4],
}

/// The COCO result of one prediction: garment `class` (a name in `taxonomy`) with its
/// `score` and `box_px` (`[x1, y1, x2, y2]`), and the decoded `landmarks` (name, x, y),
/// pixels of the image, written in the class's keypoints ([`KeypointLayout::garment`]). Errors name an
/// unknown class or landmark, a landmark the garment does not have, or more points of a
/// class than its keypoints (decode one point per class first).
pub fn result(
    taxonomy: &Taxonomy,
    image_id: u64,
    class: &str,
    score: f64,
    box_px: [f64; 4],
    landmarks: &[(&str, f64, f64)],
) -> Result<CocoResult, String> {
    let garment_id = taxonomy
        .garment_id(class)
        .ok_or_else(|| format!("unknown garment class {class:?}"))?;
    let points = landmarks
        .iter()
        .map(|&(name, x, y)| {
            taxonomy
                .landmark_id(name)
                .map(|id| (id, [x as f32, y as f32]))
                .ok_or_else(|| format!("unknown landmark class {name:?}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let slots = KeypointLayout::garment(taxonomy, garment_id).assign(&points)?;
    let keypoints = keypoint_triples(&slots, &vec![2; slots.len()]);
    let [x1, y1, x2, y2] = box_px;
    let r = |v: f64| (v * 1000.0).round() / 1000.0;
    Ok(CocoResult {
        image_id,
        category_id: garment_id as u64 + 1,
        keypoints,
        score,
        bbox: [r(x1), r(y1), r(x2 - x1), r(y2 - y1)],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_result_writes_the_points_in_the_category_keypoints() {
        // A towel (garment id 6, category 7): keypoints bottom-left, bottom-right,
        // top-right, top-left, fold_1-a, fold_1-b, fold_2-a, fold_2-b.
        let ctu = Taxonomy::ctu();
        let r = result(
            &ctu,
            4,
            "towel",
            0.9,
            [10.0, 20.0, 110.0, 70.0],
            &[
                ("top-left", 10.0, 20.0),
                ("fold_1", 60.5, 70.0),
                ("fold_1", 12.0, 40.0),
            ],
        )
        .unwrap();
        assert_eq!((r.image_id, r.category_id), (4, 7));
        // bbox: x = 10, y = 20, w = 110 - 10, h = 70 - 20.
        assert_eq!(r.bbox, [10.0, 20.0, 100.0, 50.0]);
        #[rustfmt::skip]
        let want = [
            0.0, 0.0, 0.0,  0.0, 0.0, 0.0,  0.0, 0.0, 0.0,  10.0, 20.0, 2.0,
            12.0, 40.0, 2.0,  60.5, 70.0, 2.0,  0.0, 0.0, 0.0,  0.0, 0.0, 0.0,
        ];
        assert_eq!(r.keypoints, want);
        let err = result(&ctu, 1, "towel", 0.5, [0.0; 4], &[("crotch", 1.0, 1.0)]).unwrap_err();
        assert!(err.contains("crotch"), "{err}");
        let twice = [("top-left", 1.0, 1.0), ("top-left", 2.0, 2.0)];
        assert!(result(&ctu, 1, "towel", 0.5, [0.0; 4], &twice).is_err());
        assert!(
            result(&ctu, 1, "sock", 0.5, [0.0; 4], &[])
                .unwrap_err()
                .contains("sock")
        );
    }
}
