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
use crate::foxglove::{Color, ImageAnnotations, Point2, PointsAnnotation, TextAnnotation, Time};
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

/// A colour per landmark class name, stable across runs (FNV-1a of the name as the hue).
pub fn landmark_color(class: &str) -> Color {
    let mut hash: u32 = 0x811c_9dc5;
    for b in class.bytes() {
        hash = (hash ^ u32::from(b)).wrapping_mul(0x0100_0193);
    }
    let hue = f64::from(hash % 360) / 60.0;
    let x = 1.0 - (hue % 2.0 - 1.0).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    Color::rgb(r, g, b)
}

/// The overlay of one prediction, every element stamped `timestamp`: `points[0]` the
/// garment box (`LINE_LOOP`), then one `POINTS` per landmark in its class colour;
/// `texts[0]` the garment class and score above the box, then each landmark's name.
pub fn prediction_annotations(prediction: &Prediction, timestamp: Time) -> ImageAnnotations {
    let box_color = Color::rgb(0.95, 0.15, 0.15);
    let (line_px, point_px, font_px) = (2.0, 6.0, 10.0);
    let mut points = vec![PointsAnnotation::box_loop(
        timestamp,
        &prediction.box_px,
        box_color,
        line_px,
    )];
    let mut texts = vec![TextAnnotation::label(
        timestamp,
        prediction.box_px.x_min,
        prediction.box_px.y_min - 2.0,
        format!("{} {:.2}", prediction.class, prediction.score),
        box_color,
        font_px,
    )];
    for l in &prediction.landmarks {
        let color = landmark_color(&l.class);
        points.push(PointsAnnotation::points(
            timestamp,
            vec![Point2 {
                x: l.x_px,
                y: l.y_px,
            }],
            color,
            point_px,
        ));
        texts.push(TextAnnotation::label(
            timestamp,
            l.x_px + point_px / 2.0 + 1.0,
            l.y_px - point_px / 2.0 - 1.0,
            format!("{} {:.2}", l.class, l.score),
            color,
            font_px,
        ));
    }
    ImageAnnotations {
        circles: Vec::new(),
        points,
        texts,
    }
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
        })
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
        let annotations = prediction_annotations(&prediction.prediction, prediction.timestamp);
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
