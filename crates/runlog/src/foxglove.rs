//! The Foxglove well-known message types used by the image topics, with Foxglove's field
//! names, and helpers that turn a [`ValSample`] into an overlay.
//!
//! `foxglove.CompressedImage` carries the PNG (`data` is base64 in JSON, as the schema's
//! `contentEncoding` says); `foxglove.ImageAnnotations` carries points, line loops and texts
//! in image pixels with the origin at the top-left corner of the top-left pixel.

use serde::{Deserialize, Serialize};

use garm_layout::{LabelBox, place_labels, point_radius_px};

use crate::messages::{BoxPx, ValSample};

/// Foxglove `time`: seconds and nanoseconds since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds within the second, `0..=999_999_999`.
    pub nsec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the Unix epoch (seconds saturate at `u32::MAX`).
    pub fn from_unix_ns(ns: u64) -> Self {
        let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
        Self {
            sec,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the Unix epoch.
    pub fn to_unix_ns(self) -> u64 {
        u64::from(self.sec) * 1_000_000_000 + u64::from(self.nsec)
    }
}

/// `foxglove.CompressedImage`: a PNG (or JPEG, ...) image.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Timestamp of the image; the log time of the matching `/val/sample` message.
    pub timestamp: Time,
    /// The sample id (e.g. `cloA00023`).
    pub frame_id: String,
    /// The encoded image bytes; base64 in JSON.
    #[serde(with = "base64_bytes")]
    pub data: Vec<u8>,
    /// Image format: `png` here.
    pub format: String,
}

/// `foxglove.Point2`: a position in image pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point2 {
    /// Horizontal coordinate, pixels.
    pub x: f64,
    /// Vertical coordinate, pixels (down).
    pub y: f64,
}

/// `foxglove.Color`: RGBA, each channel in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha (opacity).
    pub a: f64,
}

impl Color {
    /// An opaque colour.
    pub const fn rgb(r: f64, g: f64, b: f64) -> Self {
        Self { r, g, b, a: 1.0 }
    }

    /// Fully transparent black, Foxglove's "no fill".
    pub const TRANSPARENT: Self = Self {
        r: 0.0,
        g: 0.0,
        b: 0.0,
        a: 0.0,
    };
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.PointsAnnotationType`, serialised as its integer value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(into = "u8", try_from = "u8")]
pub enum PointsAnnotationType {
    /// 0: unknown.
    Unknown,
    /// 1: individual points.
    Points,
    /// 2: closed polygon.
    LineLoop,
    /// 3: connected line segments.
    LineStrip,
    /// 4: separate segments, two points each.
    LineList,
}

impl From<PointsAnnotationType> for u8 {
    fn from(t: PointsAnnotationType) -> u8 {
        match t {
            PointsAnnotationType::Unknown => 0,
            PointsAnnotationType::Points => 1,
            PointsAnnotationType::LineLoop => 2,
            PointsAnnotationType::LineStrip => 3,
            PointsAnnotationType::LineList => 4,
        }
    }
}

impl TryFrom<u8> for PointsAnnotationType {
    type Error = String;

    fn try_from(v: u8) -> Result<Self, String> {
        Ok(match v {
            0 => Self::Unknown,
            1 => Self::Points,
            2 => Self::LineLoop,
            3 => Self::LineStrip,
            4 => Self::LineList,
            other => return Err(format!("unknown points annotation type {other}")),
        })
    }
}

/// `foxglove.CircleAnnotation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CircleAnnotation {
    /// Timestamp, equal to the image's.
    pub timestamp: Time,
    /// Centre, pixels.
    pub position: Point2,
    /// Diameter, pixels.
    pub diameter: f64,
    /// Line thickness, pixels.
    pub thickness: f64,
    /// Fill colour.
    pub fill_color: Color,
    /// Outline colour.
    pub outline_color: Color,
    /// Extra key/value pairs (unused here).
    #[serde(default)]
    pub metadata: Vec<KeyValuePair>,
}

/// `foxglove.PointsAnnotation`: points or a polyline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointsAnnotation {
    /// Timestamp, equal to the image's.
    pub timestamp: Time,
    /// How to draw `points`.
    #[serde(rename = "type")]
    pub kind: PointsAnnotationType,
    /// The points, pixels.
    pub points: Vec<Point2>,
    /// Outline colour.
    pub outline_color: Color,
    /// Per-point colours (empty: use `outline_color`).
    pub outline_colors: Vec<Color>,
    /// Fill colour.
    pub fill_color: Color,
    /// Stroke thickness (point size for `POINTS`), pixels.
    pub thickness: f64,
    /// Extra key/value pairs (unused here).
    #[serde(default)]
    pub metadata: Vec<KeyValuePair>,
}

/// `foxglove.TextAnnotation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextAnnotation {
    /// Timestamp, equal to the image's.
    pub timestamp: Time,
    /// Bottom-left corner of the text, pixels.
    pub position: Point2,
    /// The text.
    pub text: String,
    /// Font size, pixels.
    pub font_size: f64,
    /// Text colour.
    pub text_color: Color,
    /// Background colour.
    pub background_color: Color,
    /// Extra key/value pairs (unused here).
    #[serde(default)]
    pub metadata: Vec<KeyValuePair>,
}

/// `foxglove.ImageAnnotations`: everything drawn over one image.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ImageAnnotations {
    /// Circles.
    pub circles: Vec<CircleAnnotation>,
    /// Points and polylines.
    pub points: Vec<PointsAnnotation>,
    /// Texts.
    pub texts: Vec<TextAnnotation>,
}

/// Colours of the overlay built by [`ImageAnnotations::for_sample`] (its sizes follow
/// the image's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayStyle {
    /// Ground-truth box and landmarks.
    pub gt_color: Color,
    /// Predicted box.
    pub pred_color: Color,
    /// Predicted landmarks and their names.
    pub landmark_color: Color,
}

impl Default for OverlayStyle {
    fn default() -> Self {
        Self {
            gt_color: Color::rgb(0.1, 0.85, 0.2),
            pred_color: Color::rgb(0.95, 0.15, 0.15),
            landmark_color: Color::rgb(1.0, 0.85, 0.0),
        }
    }
}

/// Background of every text: translucent black so the labels read on any garment.
const TEXT_BACKGROUND: Color = Color {
    r: 0.0,
    g: 0.0,
    b: 0.0,
    a: 0.6,
};

impl PointsAnnotation {
    /// A box as a closed `LINE_LOOP` (top-left, top-right, bottom-right, bottom-left).
    pub fn box_loop(timestamp: Time, b: &BoxPx, color: Color, thickness_px: f64) -> Self {
        let corners = [
            (b.x_min, b.y_min),
            (b.x_max, b.y_min),
            (b.x_max, b.y_max),
            (b.x_min, b.y_max),
        ];
        Self {
            timestamp,
            kind: PointsAnnotationType::LineLoop,
            points: corners.iter().map(|&(x, y)| Point2 { x, y }).collect(),
            outline_color: color,
            outline_colors: Vec::new(),
            fill_color: Color::TRANSPARENT,
            thickness: thickness_px,
            metadata: Vec::new(),
        }
    }

    /// Points of one colour as a `POINTS` annotation; `size_px` is the point size.
    pub fn points(timestamp: Time, points: Vec<Point2>, color: Color, size_px: f64) -> Self {
        Self {
            timestamp,
            kind: PointsAnnotationType::Points,
            points,
            outline_color: color,
            outline_colors: Vec::new(),
            fill_color: color,
            thickness: size_px,
            metadata: Vec::new(),
        }
    }
}

impl TextAnnotation {
    /// A label whose bottom-left corner is at `(x, y)` pixels, on a translucent background.
    pub fn label(
        timestamp: Time,
        x: f64,
        y: f64,
        text: String,
        color: Color,
        font_px: f64,
    ) -> Self {
        Self {
            timestamp,
            position: Point2 { x, y },
            text,
            font_size: font_px,
            text_color: color,
            background_color: TEXT_BACKGROUND,
            metadata: Vec::new(),
        }
    }
}

/// Font size of the annotations on a `width` x `height` image, pixels: 2 % of the shorter
/// side, at least 4 and at most 28 (a viewer scales the image, and its texts with it, to
/// its panel: a 128-px image shown 600 px high draws a 4-px font about 19 px high).
pub fn annotation_font_px(width: u32, height: u32) -> f64 {
    px16((f64::from(width.min(height)) * 0.02).clamp(4.0, 28.0))
}

/// `v` rounded to 1/16 px. Sizes and positions the annotations compute are written so:
/// a multiple of 1/16 has a short exact decimal form, so it reads back from the JSON as
/// the same `f64` (serde_json's default float parser can miss the last bit of a long one).
pub(crate) fn px16(v: f64) -> f64 {
    (v * 16.0).round() / 16.0
}

/// The box a text of `chars` characters takes at `font_px`, pixels (width, height): a
/// viewer's sans-serif font is about 0.62 of its size wide a character and its line
/// 1.25 high, plus 2 px of background on the left and right and 1 px above and below.
/// An estimate: the viewer draws the text.
pub(crate) fn text_box(chars: usize, font_px: f64) -> (u32, u32) {
    (
        (0.62 * font_px * chars as f64).ceil() as u32 + 4,
        (1.25 * font_px).ceil() as u32 + 2,
    )
}

/// A text whose box is `b`: Foxglove anchors a text at its bottom-left corner.
pub(crate) fn text_at(
    timestamp: Time,
    b: &LabelBox,
    text: String,
    color: Color,
    font_px: f64,
) -> TextAnnotation {
    TextAnnotation::label(
        timestamp,
        b.x as f64 + 2.0,
        px16((b.y + i64::from(b.h)) as f64 - 1.0 - 0.25 * font_px),
        text,
        color,
        font_px,
    )
}

/// The texts beside predicted landmarks, each `(centre, score, text, color)`: placed by
/// [`place_labels`] in order of score, the best first (ties in the given order), clear of
/// `occupied` (a caption, a legend, other points), of each other and of every landmark's
/// disc of `radius`, on the `canvas`; a text that fits nowhere is left out (the legend
/// still names its class).
pub(crate) fn landmark_texts(
    timestamp: Time,
    landmarks: Vec<([f32; 2], f64, String, Color)>,
    radius: f32,
    font_px: f64,
    canvas: (u32, u32),
    occupied: &[LabelBox],
) -> Vec<TextAnnotation> {
    let mut landmarks = landmarks;
    // A stable sort: ties keep the given order.
    landmarks.sort_by(|a, b| b.1.total_cmp(&a.1));
    let centres: Vec<[f32; 2]> = landmarks.iter().map(|l| l.0).collect();
    let sizes: Vec<(u32, u32)> = landmarks
        .iter()
        .map(|l| text_box(l.2.chars().count(), font_px))
        .collect();
    let boxes = place_labels(&centres, &sizes, radius, canvas, occupied);
    boxes
        .iter()
        .zip(landmarks)
        .filter_map(|(b, (_, _, text, color))| {
            b.as_ref()
                .map(|b| text_at(timestamp, b, text, color, font_px))
        })
        .collect()
}

/// The box of a text made by [`text_at`], recovered from its anchor (for tests).
#[cfg(test)]
pub(crate) fn text_box_of(t: &TextAnnotation) -> LabelBox {
    let (w, h) = text_box(t.text.chars().count(), t.font_size);
    LabelBox {
        x: (t.position.x - 2.0).round() as i64,
        y: (t.position.y + 1.0 + 0.25 * t.font_size).round() as i64 - i64::from(h),
        w,
        h,
    }
}

impl ImageAnnotations {
    /// The overlay of one validation sample, every element stamped `timestamp`, sized to
    /// the sample's image as `garm predict`'s overlays are (`garm_layout`):
    ///
    /// * `points[0]`: ground-truth box, `LINE_LOOP` in `gt_color`;
    /// * `points[1]`: predicted box, `LINE_LOOP` in `pred_color`;
    /// * `points[2]`: ground-truth landmarks, `POINTS` in `gt_color`, 2/3 of the size of
    ///   the predicted ones;
    /// * `points[3]`: predicted landmarks, `POINTS` in `landmark_color`, 1.6 % of the
    ///   image's shorter side;
    /// * `texts`: `gt <class>` and `pred <class> <score>` stacked in the top-left corner,
    ///   then each predicted landmark's key (`LSO`: `garm_taxonomy::landmark_key`) beside
    ///   its point where it overlaps no other text, no point and stays on the image (the
    ///   best scores first; a key that fits nowhere is left out).
    pub fn for_sample(sample: &ValSample, timestamp: Time, style: &OverlayStyle) -> Self {
        let gt = &sample.gt;
        let pred = &sample.pred;
        let canvas = (sample.width_px, sample.height_px);
        let radius = point_radius_px(canvas.0, canvas.1);
        let font_px = annotation_font_px(canvas.0, canvas.1);
        let line_px = px16(f64::from(radius / 2.0).max(1.0));
        let point_px = px16(f64::from(2.0 * radius));
        let point = |x: f64, y: f64| Point2 { x, y };
        let gt_points = gt.landmarks.iter().map(|l| point(l.x_px, l.y_px)).collect();
        let pred_points = pred
            .landmarks
            .iter()
            .map(|l| point(l.x_px, l.y_px))
            .collect();
        let points = vec![
            PointsAnnotation::box_loop(timestamp, &gt.box_px, style.gt_color, line_px),
            PointsAnnotation::box_loop(timestamp, &pred.box_px, style.pred_color, line_px),
            PointsAnnotation::points(
                timestamp,
                gt_points,
                style.gt_color,
                px16(point_px * 2.0 / 3.0),
            ),
            PointsAnnotation::points(timestamp, pred_points, style.landmark_color, point_px),
        ];
        let mut texts = Vec::new();
        let mut occupied = Vec::new();
        let mut y = 0i64;
        for (text, color) in [
            (format!("gt {}", gt.class), style.gt_color),
            (
                format!("pred {} {:.2}", pred.class, pred.score),
                style.pred_color,
            ),
        ] {
            let (w, h) = text_box(text.chars().count(), font_px);
            let b = LabelBox { x: 0, y, w, h };
            texts.push(text_at(timestamp, &b, text, color, font_px));
            occupied.push(b);
            y += i64::from(h);
        }
        // Ground-truth and predicted points alike are kept clear of the keys.
        occupied.extend(
            gt.landmarks
                .iter()
                .map(|l| LabelBox::disc([l.x_px as f32, l.y_px as f32], radius)),
        );
        let keys = pred.landmarks.iter().map(|l| {
            (
                [l.x_px as f32, l.y_px as f32],
                l.score,
                garm_taxonomy::landmark_key(&l.class),
                style.landmark_color,
            )
        });
        texts.extend(landmark_texts(
            timestamp,
            keys.collect(),
            radius,
            font_px,
            canvas,
            &occupied,
        ));
        Self {
            circles: Vec::new(),
            points,
            texts,
        }
    }
}

/// Serde adapter: bytes as a standard (padded) base64 string.
mod base64_bytes {
    use base64::Engine;
    use base64::engine::general_purpose::STANDARD;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&STANDARD.encode(bytes))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let text = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        STANDARD
            .decode(text.as_bytes())
            .map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{GroundTruth, GtLandmark, PredLandmark, Prediction};

    #[test]
    fn image_data_is_base64_in_json() {
        let image = CompressedImage {
            timestamp: Time { sec: 1, nsec: 2 },
            frame_id: "cloA00023".into(),
            data: vec![0x89, b'P', b'N', b'G'],
            format: "png".into(),
        };
        let json = serde_json::to_value(&image).unwrap();
        // base64 of the bytes 89 50 4E 47: 100010 010101 000001 001110 | 010001 11(0000) ->
        // i V B O R w, padded to "iVBORw==".
        assert_eq!(json["data"], "iVBORw==");
        assert_eq!(json["timestamp"]["nsec"], 2);
        let back: CompressedImage = serde_json::from_value(json).unwrap();
        assert_eq!(back, image);
    }

    #[test]
    fn points_annotation_type_is_an_integer_named_type() {
        let a = PointsAnnotation::box_loop(
            Time { sec: 0, nsec: 0 },
            &BoxPx {
                x_min: 1.0,
                y_min: 2.0,
                x_max: 3.0,
                y_max: 4.0,
            },
            Color::rgb(1.0, 0.0, 0.0),
            2.0,
        );
        let json = serde_json::to_value(&a).unwrap();
        assert_eq!(json["type"], 2);
        assert_eq!(json["points"][2]["x"], 3.0);
        assert_eq!(json["points"][2]["y"], 4.0);
        assert!(serde_json::from_str::<PointsAnnotationType>("5").is_err());
    }

    #[test]
    fn time_splits_nanoseconds() {
        let t = Time::from_unix_ns(1_700_000_000_123_456_789);
        assert_eq!(
            t,
            Time {
                sec: 1_700_000_000,
                nsec: 123_456_789
            }
        );
        assert_eq!(t.to_unix_ns(), 1_700_000_000_123_456_789);
    }

    #[test]
    fn overlay_has_two_boxes_in_different_colours_and_keyed_landmarks() {
        let b = BoxPx {
            x_min: 10.0,
            y_min: 20.0,
            x_max: 100.0,
            y_max: 200.0,
        };
        let sample = ValSample {
            epoch: 1,
            id: "cloA00001".into(),
            width_px: 224,
            height_px: 224,
            gt: GroundTruth {
                class: "towel".into(),
                box_px: b,
                landmarks: vec![GtLandmark {
                    class: "top-left".into(),
                    x_px: 10.0,
                    y_px: 20.0,
                }],
            },
            pred: Prediction {
                class: "skirt".into(),
                score: 0.75,
                box_px: b,
                landmarks: vec![
                    PredLandmark {
                        class: "top-left".into(),
                        x_px: 11.0,
                        y_px: 21.0,
                        score: 0.9,
                    },
                    PredLandmark {
                        class: "bottom-right".into(),
                        x_px: 99.0,
                        y_px: 198.0,
                        score: 0.8,
                    },
                ],
            },
        };
        let style = OverlayStyle::default();
        let t = Time { sec: 5, nsec: 0 };
        let a = ImageAnnotations::for_sample(&sample, t, &style);
        assert_eq!(a.points.len(), 4);
        assert_eq!(a.points[0].kind, PointsAnnotationType::LineLoop);
        assert_eq!(a.points[1].kind, PointsAnnotationType::LineLoop);
        assert_ne!(a.points[0].outline_color, a.points[1].outline_color);
        assert_eq!(a.points[3].kind, PointsAnnotationType::Points);
        assert_eq!(a.points[3].points.len(), 2);
        // The keys of top-left (TL) and bottom-right (BR), best score first; the
        // points sized to the image: 0.8 % of 224 px = 1.792 px radius, 3.584 px across,
        // written to the 1/16 px: 3.5625.
        let texts: Vec<&str> = a.texts.iter().map(|t| t.text.as_str()).collect();
        assert_eq!(texts, ["gt towel", "pred skirt 0.75", "TL", "BR"]);
        assert!(a.points[3].thickness == 3.5625);
        assert!(a.points.iter().all(|p| p.timestamp == t));
        assert!(a.texts.iter().all(|x| x.timestamp == t));
    }
}
