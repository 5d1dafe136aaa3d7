//! In-memory types shared by every stage of the dataset crate.

use garm_taxonomy::Taxonomy;
use serde::{Deserialize, Serialize};

/// One landmark point of one sample.
///
/// Coordinates are continuous pixel coordinates of the image they belong to: pixel
/// `(i, j)` covers `[i, i+1) x [j, j+1)`, so mirroring an image of width `W` maps
/// `x_px` to `W - x_px`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkPoint {
    /// Landmark class id, 1-based into the bundle's taxonomy (CTU's: 1..=27,
    /// `garm_taxonomy::LANDMARK_NAMES`).
    pub landmark_id: usize,
    /// Horizontal coordinate in pixels.
    pub x_px: f32,
    /// Vertical coordinate in pixels.
    pub y_px: f32,
    /// COCO's visibility flag of an imported keypoint: 1 labelled but not visible, 2
    /// visible (0, absent, is no point). `None` where the source has none (CTU).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visibility: Option<u8>,
}

/// How a garment lies on the table (the `shape` key of a CTU annotation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// Spread flat.
    Flat,
    /// Spread with wrinkles.
    Wrinkled,
    /// Partly folded (adds `fold_1`/`fold_2` points).
    Folded,
    /// Not recorded by the source (a COCO import).
    Unknown,
}

impl Shape {
    /// All shapes, in table order.
    pub const ALL: [Shape; 3] = [Shape::Flat, Shape::Wrinkled, Shape::Folded];

    /// The name used in CTU files and bundles.
    pub fn as_str(self) -> &'static str {
        match self {
            Shape::Flat => "flat",
            Shape::Wrinkled => "wrinkled",
            Shape::Folded => "folded",
            Shape::Unknown => "unknown",
        }
    }

    /// Parses the name used in CTU files and bundles (case-insensitive, surrounding space
    /// ignored); `unknown` is a bundle's name for a sample without one.
    pub fn parse(s: &str) -> Option<Shape> {
        let s = s.trim().to_ascii_lowercase();
        Shape::ALL
            .into_iter()
            .chain([Shape::Unknown])
            .find(|shape| shape.as_str() == s)
    }

    /// The CTU group folder a sample of this shape belongs to.
    pub fn ctu_group(self) -> &'static str {
        match self {
            Shape::Flat | Shape::Wrinkled | Shape::Unknown => "FlatAndWrinkled",
            Shape::Folded => "Folded",
        }
    }
}

/// Which side of the garment faces the camera (the `facing` key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Facing {
    /// Front side up.
    Front,
    /// Back side up.
    Back,
    /// Not recorded by the source (a COCO import).
    Unknown,
}

impl Facing {
    /// The name used in CTU files and bundles.
    pub fn as_str(self) -> &'static str {
        match self {
            Facing::Front => "front",
            Facing::Back => "back",
            Facing::Unknown => "unknown",
        }
    }

    /// Parses the name used in CTU files (case-insensitive, surrounding space ignored).
    pub fn parse(s: &str) -> Option<Facing> {
        match s.trim().to_ascii_lowercase().as_str() {
            "front" => Some(Facing::Front),
            "back" => Some(Facing::Back),
            "unknown" => Some(Facing::Unknown),
            _ => None,
        }
    }
}

/// Training or validation membership of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Used for training (and augmented).
    Train,
    /// Held out for validation (never augmented).
    Val,
}

impl Split {
    /// The name stored in `split.parquet`.
    pub fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
        }
    }

    /// Parses `train` / `val`.
    pub fn parse(s: &str) -> Option<Split> {
        match s {
            "train" => Some(Split::Train),
            "val" => Some(Split::Val),
            _ => None,
        }
    }
}

/// One sample of a bundle: the row of `manifest.parquet` with its landmark rows.
///
/// All coordinates (`box_px`, `landmarks`) are in **source-image pixels** (the
/// colour image of the CTU tree, e.g. 1280x1024); the bundle's own image
/// (`image`, e.g. 224x224) is the source image resized with the aspect ratio
/// ignored, so a point maps to it by [`SampleRecord::to_image_frame`].
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRecord {
    /// Sample id (`cloA00023`; `cloA00023-c2` for copy 2 in an augmented bundle).
    pub id: String,
    /// CTU group (`FlatAndWrinkled` or `Folded`).
    pub group: String,
    /// Flat, wrinkled or folded.
    pub shape: Shape,
    /// Front or back.
    pub facing: Facing,
    /// Garment class id, an index into the bundle's taxonomy (CTU's: 0..9,
    /// `garm_taxonomy::GARMENT_NAMES`).
    pub garment_id: usize,
    /// The bundle's image, relative to the bundle directory (`images/<id>.png`).
    pub image: String,
    /// The source colour image, relative to the imported CTU directory.
    pub source_image: String,
    /// Width of the source colour image in pixels.
    pub source_width_px: u32,
    /// Height of the source colour image in pixels.
    pub source_height_px: u32,
    /// Garment box `[x1, y1, x2, y2]` in source pixels: min/max of the landmarks.
    pub box_px: [f32; 4],
    /// Landmark points in polygon (vertex) order, source pixels.
    pub landmarks: Vec<LandmarkPoint>,
    /// Augmented bundles: the id of the sample this one was made from (its own id
    /// for carried-through validation samples). `None` in imported bundles.
    pub source_id: Option<String>,
    /// Augmented bundles: the copy index of a training sample (`None` for
    /// validation samples, which are not augmented, and in imported bundles).
    pub copy: Option<u32>,
    /// Augmented bundles: whether the copy was mirrored left-right.
    pub flipped: Option<bool>,
    /// The physical garment photographed (`polo-03`), from the CTU tree's
    /// `wardrobe.json`; `None` for the real CTU set (which has no such file) and
    /// in bundles written before the column existed. Copies keep their source's.
    pub garment_instance: Option<String>,
}

impl SampleRecord {
    /// The garment's class name in `taxonomy` (the bundle's; `unknown` for an id
    /// outside it, which a bundle read with [`crate::bundle::Bundle::open`] never has).
    pub fn garment_name<'t>(&self, taxonomy: &'t Taxonomy) -> &'t str {
        taxonomy.garment_name(self.garment_id).unwrap_or("unknown")
    }

    /// Scale factors `(sx, sy)` from source pixels to an image of `width_px x height_px`.
    pub fn scale_to(&self, width_px: u32, height_px: u32) -> (f32, f32) {
        (
            width_px as f32 / self.source_width_px as f32,
            height_px as f32 / self.source_height_px as f32,
        )
    }

    /// Landmarks and box mapped from source pixels to an image of the given size
    /// (the bundle image, or any resize of it).
    pub fn to_image_frame(&self, width_px: u32, height_px: u32) -> (Vec<LandmarkPoint>, [f32; 4]) {
        let (sx, sy) = self.scale_to(width_px, height_px);
        let landmarks = self
            .landmarks
            .iter()
            .map(|p| LandmarkPoint {
                landmark_id: p.landmark_id,
                x_px: p.x_px * sx,
                y_px: p.y_px * sy,
                visibility: p.visibility,
            })
            .collect();
        let [x1, y1, x2, y2] = self.box_px;
        (landmarks, [x1 * sx, y1 * sy, x2 * sx, y2 * sy])
    }
}

/// The garment box `[x1, y1, x2, y2]` of a set of points: their min/max (paper
/// eq. 3-4). `None` for no points.
pub fn box_of(points: &[LandmarkPoint]) -> Option<[f32; 4]> {
    let first = points.first()?;
    let mut b = [first.x_px, first.y_px, first.x_px, first.y_px];
    for p in &points[1..] {
        b[0] = b[0].min(p.x_px);
        b[1] = b[1].min(p.y_px);
        b[2] = b[2].max(p.x_px);
        b[3] = b[3].max(p.y_px);
    }
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(x_px: f32, y_px: f32) -> LandmarkPoint {
        LandmarkPoint {
            landmark_id: 1,
            x_px,
            y_px,
            visibility: None,
        }
    }

    #[test]
    fn box_is_min_max_of_points() {
        assert_eq!(box_of(&[]), None);
        let b = box_of(&[pt(10.0, 5.0), pt(2.0, 8.0), pt(7.0, -1.0)]).unwrap();
        assert_eq!(b, [2.0, -1.0, 10.0, 8.0]);
    }

    #[test]
    fn image_frame_scales_each_axis() {
        let rec = SampleRecord {
            id: "a".into(),
            group: "FlatAndWrinkled".into(),
            shape: Shape::Flat,
            facing: Facing::Front,
            garment_id: 0,
            image: "images/a.png".into(),
            source_image: "FlatAndWrinkled/cloC00001.png".into(),
            source_width_px: 1280,
            source_height_px: 1024,
            box_px: [128.0, 512.0, 640.0, 1024.0],
            landmarks: vec![pt(640.0, 256.0)],
            source_id: None,
            copy: None,
            flipped: None,
            garment_instance: None,
        };
        // 224/1280 = 0.175 and 224/1024 = 0.21875: 640*0.175 = 112, 256*0.21875 = 56,
        // box 128*0.175 = 22.4, 512*0.21875 = 112, 640*0.175 = 112, 1024*0.21875 = 224.
        let (lm, b) = rec.to_image_frame(224, 224);
        assert_eq!((lm[0].x_px, lm[0].y_px), (112.0, 56.0));
        assert!((b[0] - 22.4).abs() < 1e-4);
        assert_eq!(&b[1..], &[112.0, 112.0, 224.0]);
        assert_eq!(rec.garment_name(&Taxonomy::ctu()), "pants");
    }

    #[test]
    fn names_round_trip() {
        for s in Shape::ALL {
            assert_eq!(Shape::parse(s.as_str()), Some(s));
        }
        assert_eq!(Shape::parse(" Folded "), Some(Shape::Folded));
        assert_eq!(Shape::parse("crumpled"), None);
        assert_eq!(Facing::parse("back"), Some(Facing::Back));
        assert_eq!(Facing::parse("side"), None);
        assert_eq!(Split::parse("val"), Some(Split::Val));
        assert_eq!(Split::parse("test"), None);
    }
}
