//! The annotated copy of a robot log: the chosen image channels and messages unchanged,
//! plus per image a `foxglove.ImageAnnotations` on `TOPIC/garmnet/annotations` and a
//! `garm.FramePrediction` on `TOPIC/garmnet/prediction`, both at the image's log time and
//! stamped with the image's own timestamp (what a viewer matches overlays by).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::RobotLogError;
use super::read::{InputEnd, RobotMessage};
use garm_layout::{LabelBox, Labels, point_radius_px};
use garm_taxonomy::Taxonomy;

use crate::foxglove::{
    Color, ImageAnnotations, Point2, PointsAnnotation, TextAnnotation, Time, annotation_font_px,
    landmark_texts, px16, text_at, text_box,
};
use crate::messages::Prediction;
use crate::schema::{MESSAGE_ENCODING, SCHEMA_ENCODING, Topic};

/// Suffix of the annotation topic of an image topic.
pub const ANNOTATIONS_SUFFIX: &str = "/garmnet/annotations";
/// Suffix of the raw prediction topic of an image topic.
pub const PREDICTION_SUFFIX: &str = "/garmnet/prediction";
/// Schema name of [`FramePrediction`].
pub const FRAME_PREDICTION_SCHEMA: &str = "garm.FramePrediction";
/// Metadata record that says how the input was read.
pub const METADATA_INPUT: &str = "garmnet.input";

/// `TOPIC/garmnet/prediction`: GarmNet's output for one frame, in the frame's pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramePrediction {
    /// The image's own timestamp.
    pub timestamp: Time,
    /// The image's frame id.
    pub frame_id: String,
    /// The image's width, pixels.
    pub width_px: u32,
    /// The image's height, pixels.
    pub height_px: u32,
    /// Garment class, score, box and landmarks, pixels of the image.
    pub prediction: Prediction,
}

fn frame_prediction_schema() -> String {
    let point = json!({"type": "object", "properties": {
        "class": {"type": "string"}, "x_px": {"type": "number"}, "y_px": {"type": "number"},
        "score": {"type": "number"}}});
    let doc = json!({
        "title": FRAME_PREDICTION_SCHEMA,
        "type": "object",
        "properties": {
            "timestamp": {"type": "object", "properties": {
                "sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "frame_id": {"type": "string"},
            "width_px": {"type": "integer"},
            "height_px": {"type": "integer"},
            "prediction": {"type": "object", "properties": {
                "class": {"type": "string"},
                "score": {"type": "number", "minimum": 0, "maximum": 1},
                "box_px": {"type": "object", "properties": {
                    "x_min": {"type": "number"}, "y_min": {"type": "number"},
                    "x_max": {"type": "number"}, "y_max": {"type": "number"}}},
                "landmarks": {"type": "array", "items": point}}}
        }
    });
    serde_json::to_string_pretty(&doc).expect("a json value always serialises")
}

/// The colour of a landmark class name of `taxonomy`: `garm_layout::class_rgb` of its id,
/// the colour every overlay of the workspace gives it; a name outside the taxonomy gets a
/// hue from an FNV-1a hash of the name, stable across runs.
pub fn landmark_color(class: &str, taxonomy: &Taxonomy) -> Color {
    let [r, g, b] = match taxonomy.landmark_id(class) {
        Some(id) => garm_layout::class_rgb(taxonomy, id),
        None => {
            let mut hash: u32 = 0x811c_9dc5;
            for b in class.bytes() {
                hash = (hash ^ u32::from(b)).wrapping_mul(0x0100_0193);
            }
            // Ids past the taxonomy's continue the golden-ratio sequence.
            garm_layout::landmark_rgb(taxonomy.n_landmarks() + 1 + (hash % 997) as usize)
        }
    };
    Color::rgb(
        f64::from(r) / 255.0,
        f64::from(g) / 255.0,
        f64::from(b) / 255.0,
    )
}

/// The overlay of one prediction on a `canvas` (width, height) image, every element
/// stamped `timestamp`, laid out as `garm predict --overlay` lays out its PNG
/// (`garm_layout`):
///
/// * `points[0]`: the garment box (`LINE_LOOP`), then one `POINTS` per landmark in its
///   class colour ([`landmark_color`]), its size 1.6 % of the image's shorter side;
/// * `texts[0]`: the caption, `class score, N landmarks`, in the image corner that
///   covers the fewest landmarks; with `labels` short or none, under it one legend line
///   per landmark class present (`LSO left-sleeve-outer`, in the class colour);
/// * then each landmark's label (its key, or its name with [`Labels::Full`]), beside
///   its point where it overlaps no other label, no point and not the legend, and stays
///   on the image; the best scores are placed first, and a label that fits nowhere is
///   left out (the legend still names its class).
pub fn prediction_annotations(
    prediction: &Prediction,
    timestamp: Time,
    canvas: (u32, u32),
    labels: Labels,
    taxonomy: &Taxonomy,
) -> ImageAnnotations {
    let box_color = Color::rgb(0.95, 0.15, 0.15);
    let radius = point_radius_px(canvas.0, canvas.1);
    let font_px = annotation_font_px(canvas.0, canvas.1);
    let mut points = vec![PointsAnnotation::box_loop(
        timestamp,
        &prediction.box_px,
        box_color,
        px16(f64::from(radius / 2.0).max(1.0)),
    )];
    points.extend(prediction.landmarks.iter().map(|l| {
        PointsAnnotation::points(
            timestamp,
            vec![Point2 {
                x: l.x_px,
                y: l.y_px,
            }],
            landmark_color(&l.class, taxonomy),
            px16(f64::from(2.0 * radius)),
        )
    }));
    let centres: Vec<[f32; 2]> = prediction
        .landmarks
        .iter()
        .map(|l| [l.x_px as f32, l.y_px as f32])
        .collect();
    let lines = legend_lines(prediction, labels, box_color, taxonomy);
    let (mut texts, occupied) = stack_legend(timestamp, lines, canvas, &centres, radius, font_px);
    if labels != Labels::None {
        let label_texts = prediction.landmarks.iter().zip(&centres).map(|(l, &c)| {
            let key = garm_taxonomy::landmark_key(&l.class);
            let text = labels.text(&key, &l.class).to_string();
            (c, l.score, text, landmark_color(&l.class, taxonomy))
        });
        texts.extend(landmark_texts(
            timestamp,
            label_texts.collect(),
            radius,
            font_px,
            canvas,
            &occupied,
        ));
    }
    ImageAnnotations {
        circles: Vec::new(),
        points,
        texts,
    }
}

/// The caption (`class score, N landmarks`, in `box_color`) and, unless `labels` is
/// full, one line per landmark class present (`LSO left-sleeve-outer`, in its colour),
/// in taxonomy order.
fn legend_lines(
    prediction: &Prediction,
    labels: Labels,
    box_color: Color,
    taxonomy: &Taxonomy,
) -> Vec<(String, Color)> {
    let n = prediction.landmarks.len();
    let mut lines = vec![(
        format!(
            "{} {:.2}, {n} landmark{}",
            prediction.class,
            prediction.score,
            if n == 1 { "" } else { "s" }
        ),
        box_color,
    )];
    if labels != Labels::Full {
        let mut classes: Vec<&str> = prediction
            .landmarks
            .iter()
            .map(|l| l.class.as_str())
            .collect();
        classes.sort_unstable_by_key(|c| (taxonomy.landmark_id(c), *c));
        classes.dedup();
        lines.extend(classes.into_iter().map(|c| {
            (
                format!("{} {c}", garm_taxonomy::landmark_key(c)),
                landmark_color(c, taxonomy),
            )
        }));
    }
    lines
}

/// The legend's `lines` stacked, one text each, in the canvas corner whose block covers
/// the fewest of the point discs (`centres`, `radius`): the texts and their boxes. A
/// legend taller than the image keeps the lines that fit, the caption first.
fn stack_legend(
    timestamp: Time,
    lines: Vec<(String, Color)>,
    canvas: (u32, u32),
    centres: &[[f32; 2]],
    radius: f32,
    font_px: f64,
) -> (Vec<TextAnnotation>, Vec<LabelBox>) {
    let sizes: Vec<(u32, u32)> = lines
        .iter()
        .map(|(t, _)| text_box(t.chars().count(), font_px))
        .collect();
    let block = (
        sizes.iter().map(|s| s.0).max().unwrap_or(0),
        sizes.iter().map(|s| s.1).sum::<u32>(),
    );
    let corner = legend_corner(block, canvas, centres, radius);
    let mut occupied = Vec::with_capacity(lines.len());
    let mut texts = Vec::with_capacity(lines.len());
    let mut y = corner.y;
    for ((text, color), size) in lines.into_iter().zip(&sizes) {
        if y + i64::from(size.1) > i64::from(canvas.1) && !occupied.is_empty() {
            break;
        }
        let b = LabelBox {
            x: corner.x,
            y,
            w: size.0,
            h: size.1,
        };
        texts.push(text_at(timestamp, &b, text, color, font_px));
        occupied.push(b);
        y += i64::from(size.1);
    }
    (texts, occupied)
}

/// The top-left corner of a `block` (width, height) in the canvas corner whose block
/// covers the fewest point discs; ties go to top-left, top-right, bottom-left,
/// bottom-right in that order. A block larger than the canvas goes top-left.
fn legend_corner(
    block: (u32, u32),
    canvas: (u32, u32),
    centres: &[[f32; 2]],
    radius: f32,
) -> LabelBox {
    let right = (i64::from(canvas.0) - i64::from(block.0)).max(0);
    let bottom = (i64::from(canvas.1) - i64::from(block.1)).max(0);
    [(0, 0), (right, 0), (0, bottom), (right, bottom)]
        .into_iter()
        .map(|(x, y)| LabelBox {
            x,
            y,
            w: block.0,
            h: block.1,
        })
        .min_by_key(|b| {
            centres
                .iter()
                .filter(|&&c| b.touches_disc(c, radius))
                .count()
        })
        .expect("four corners")
}

/// See the module docs.
pub struct AnnotatedLogWriter {
    mcap: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    /// Input channel id -> output channel id.
    copied: HashMap<u16, u16>,
    /// Image topic -> (annotation channel, prediction channel).
    outputs: HashMap<String, (u16, u16)>,
    sequences: HashMap<u16, u32>,
    labels: Labels,
    taxonomy: Taxonomy,
}

impl std::fmt::Debug for AnnotatedLogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AnnotatedLogWriter")
            .field("path", &self.path)
            .finish()
    }
}

impl AnnotatedLogWriter {
    /// Creates `path` (the caller stages it; an existing file is replaced).
    pub fn create(path: &Path) -> Result<Self, RobotLogError> {
        let file = File::create(path).map_err(|e| RobotLogError::io("create", path, e))?;
        // zstd at its fastest level: camera payloads are mostly JPEG or PNG already, and
        // the default level cost 15 % of a run's time for little gain (profiled).
        let mcap = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .library(concat!("garm-runlog/", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|source| RobotLogError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            mcap,
            path: path.to_path_buf(),
            copied: HashMap::new(),
            outputs: HashMap::new(),
            sequences: HashMap::new(),
            labels: Labels::default(),
            taxonomy: Taxonomy::ctu(),
        })
    }

    /// The classes the predictions name, for their colours and legend order (default:
    /// CTU's; `garm predict --mcap` passes the run's).
    pub fn with_taxonomy(mut self, taxonomy: Taxonomy) -> Self {
        self.taxonomy = taxonomy;
        self
    }

    /// What the annotations write beside each landmark (default: its short key).
    pub fn with_labels(mut self, labels: Labels) -> Self {
        self.labels = labels;
        self
    }

    fn err(&self, source: mcap::McapError) -> RobotLogError {
        RobotLogError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Writes `message` unchanged (its channel and schema registered on first use).
    pub fn copy(&mut self, message: &RobotMessage) -> Result<(), RobotLogError> {
        let id = match self.copied.get(&message.channel_id) {
            Some(id) => *id,
            None => {
                let c = &message.channel;
                let schema_id = match &c.schema {
                    Some(s) => self
                        .mcap
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(|e| self.err(e))?,
                    None => 0,
                };
                let id = self
                    .mcap
                    .add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(|e| self.err(e))?;
                self.copied.insert(message.channel_id, id);
                id
            }
        };
        let header = MessageHeader {
            channel_id: id,
            sequence: message.sequence,
            log_time: message.log_time_ns,
            publish_time: message.publish_time_ns,
        };
        self.mcap
            .write_to_known_channel(&header, &message.data)
            .map_err(|e| self.err(e))
    }

    fn output_channels(&mut self, topic: &str) -> Result<(u16, u16), RobotLogError> {
        if let Some(ids) = self.outputs.get(topic) {
            return Ok(*ids);
        }
        let none = BTreeMap::new();
        let ann_schema = self
            .mcap
            .add_schema(
                ImageAnnotations::SCHEMA_NAME,
                SCHEMA_ENCODING,
                ImageAnnotations::schema_json().as_bytes(),
            )
            .map_err(|e| self.err(e))?;
        let ann = self
            .mcap
            .add_channel(
                ann_schema,
                &format!("{topic}{ANNOTATIONS_SUFFIX}"),
                MESSAGE_ENCODING,
                &none,
            )
            .map_err(|e| self.err(e))?;
        let pred_schema = self
            .mcap
            .add_schema(
                FRAME_PREDICTION_SCHEMA,
                SCHEMA_ENCODING,
                frame_prediction_schema().as_bytes(),
            )
            .map_err(|e| self.err(e))?;
        let pred = self
            .mcap
            .add_channel(
                pred_schema,
                &format!("{topic}{PREDICTION_SUFFIX}"),
                MESSAGE_ENCODING,
                &none,
            )
            .map_err(|e| self.err(e))?;
        self.outputs.insert(topic.to_string(), (ann, pred));
        Ok((ann, pred))
    }

    fn write_json(
        &mut self,
        channel_id: u16,
        log_time_ns: u64,
        value: &impl Serialize,
    ) -> Result<(), RobotLogError> {
        let data = serde_json::to_vec(value).expect("messages serialise");
        let sequence = self.sequences.entry(channel_id).or_insert(0);
        *sequence += 1;
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.mcap
            .write_to_known_channel(&header, &data)
            .map_err(|e| self.err(e))
    }

    /// Writes the annotations and the prediction of the image `message`, at its log time.
    pub fn annotate(
        &mut self,
        message: &RobotMessage,
        prediction: &FramePrediction,
    ) -> Result<(), RobotLogError> {
        let (ann, pred) = self.output_channels(&message.channel.topic)?;
        let annotations = prediction_annotations(
            &prediction.prediction,
            prediction.timestamp,
            (prediction.width_px, prediction.height_px),
            self.labels,
            &self.taxonomy,
        );
        self.write_json(ann, message.log_time_ns, &annotations)?;
        self.write_json(pred, message.log_time_ns, prediction)
    }

    /// Records how the input was read (`garmnet.input` metadata: `input`, `truncated`,
    /// `stop_reason`, `bytes_read`, `messages_read`, `last_log_time_ns`, plus `extra`) and
    /// completes the file.
    pub fn finish(
        mut self,
        input: &Path,
        end: &InputEnd,
        extra: BTreeMap<String, String>,
    ) -> Result<(), RobotLogError> {
        let mut metadata = extra;
        metadata.insert("input".into(), input.display().to_string());
        metadata.insert("truncated".into(), end.truncated.to_string());
        if let Some(reason) = &end.stop_reason {
            metadata.insert("stop_reason".into(), reason.clone());
        }
        metadata.insert("bytes_read".into(), end.bytes_read.to_string());
        metadata.insert("messages_read".into(), end.messages.to_string());
        if let Some(t) = end.last_log_time_ns {
            metadata.insert("last_log_time_ns".into(), t.to_string());
        }
        self.mcap
            .write_metadata(&Metadata {
                name: METADATA_INPUT.into(),
                metadata,
            })
            .map_err(|e| self.err(e))?;
        self.mcap.finish().map_err(|e| self.err(e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foxglove::TextAnnotation;
    use crate::messages::{BoxPx, PredLandmark};

    /// 30 landmarks of ten classes crowded into a 128-px image (a fixed pseudo-random
    /// pattern), as a weak model predicts them.
    fn crowded() -> Prediction {
        let mut state = 11u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 40) as f64 / (1u64 << 24) as f64
        };
        let names = garm_taxonomy::LANDMARK_NAMES;
        Prediction {
            class: "tshirt".into(),
            score: 0.91,
            box_px: BoxPx {
                x_min: 18.0,
                y_min: 20.0,
                x_max: 110.0,
                y_max: 112.0,
            },
            landmarks: (0..30)
                .map(|i| PredLandmark {
                    class: names[(i * 7) % 10].to_string(),
                    x_px: 24.0 + 80.0 * next(),
                    y_px: 24.0 + 80.0 * next(),
                    score: next(),
                })
                .collect(),
        }
    }

    fn box_of(t: &TextAnnotation) -> LabelBox {
        crate::foxglove::text_box_of(t)
    }

    /// On the crowded 128-px case (font 4 px, legend lines 7 px: 11 fit): one point per
    /// landmark sized to the image (2 x 1.5 px: [`point_radius_px`] at 128), the caption first, then one legend line per class
    /// present (10), then the labels; no two texts overlap, every text lies on the
    /// image and no label covers a point. Labels are keys (`LSO`), never full names.
    #[test]
    fn short_labels_overlap_nothing_and_the_legend_names_each_class() {
        let p = crowded();
        let a = prediction_annotations(
            &p,
            Time::from_unix_ns(0),
            (128, 128),
            Labels::Short,
            Taxonomy::ctu_ref(),
        );
        assert_eq!(a.points.len(), 1 + 30);
        assert!(a.points[1..].iter().all(|q| q.thickness == 3.0));
        // Every size and text position is a multiple of 1/16 px (exact in JSON).
        assert!(a.texts.iter().all(|t| (t.position.y * 16.0).fract() == 0.0));
        assert_eq!(a.texts[0].text, "tshirt 0.91, 30 landmarks");
        let legend = &a.texts[1..11];
        assert!(legend.iter().all(|t| {
            let (key, name) = t.text.split_once(' ').unwrap();
            garm_taxonomy::landmark_key(name) == key
        }));
        let labels = &a.texts[11..];
        assert!(!labels.is_empty() && labels.len() <= 30);
        assert!(labels.iter().all(|t| t.text.len() <= 3), "keys only");
        let boxes: Vec<LabelBox> = a.texts.iter().map(box_of).collect();
        for (i, b) in boxes.iter().enumerate() {
            assert!(b.inside(128, 128), "{:?} {b:?}", a.texts[i].text);
            for o in &boxes[i + 1..] {
                assert!(!b.overlaps(o), "{b:?} {o:?}");
            }
        }
        let r = point_radius_px(128, 128);
        for b in &boxes[11..] {
            assert!(
                p.landmarks
                    .iter()
                    .all(|l| !b.touches_disc([l.x_px as f32, l.y_px as f32], r))
            );
        }
    }

    /// `none`: caption and legend only; `full`: the names beside the points and no
    /// legend (the labels say it all). The legend goes to the corner with the fewest
    /// points: with every point in the top-left quarter of a 400-px image it leaves it.
    #[test]
    fn label_choices_and_the_legend_corner() {
        let p = crowded();
        let none = prediction_annotations(
            &p,
            Time::from_unix_ns(0),
            (128, 128),
            Labels::None,
            Taxonomy::ctu_ref(),
        );
        assert_eq!(none.texts.len(), 1 + 10);
        let full = prediction_annotations(
            &p,
            Time::from_unix_ns(0),
            (128, 128),
            Labels::Full,
            Taxonomy::ctu_ref(),
        );
        assert!(
            full.texts[1..]
                .iter()
                .all(|t| garm_taxonomy::landmark_id(&t.text).is_some())
        );

        let mut corner = p.clone();
        for l in &mut corner.landmarks {
            l.x_px = 10.0 + l.x_px / 4.0;
            l.y_px = 10.0 + l.y_px / 4.0;
        }
        let a = prediction_annotations(
            &corner,
            Time::from_unix_ns(0),
            (400, 400),
            Labels::Short,
            Taxonomy::ctu_ref(),
        );
        let caption = box_of(&a.texts[0]);
        assert!(caption.x > 200, "moved right: {caption:?}");
        assert_eq!(caption.y, 0);
    }
}
