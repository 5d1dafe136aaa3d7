//! `garm predict --mcap`: GarmNet over the camera frames of a robot log (a ROS 2 bag, a
//! Foxglove recording, a run log), written as an annotated copy a viewer overlays.
//!
//! Frames are read in file order, gathered into batches, decoded in parallel (rayon) and
//! predicted a batch at a time; the formats live in `garm_runlog::robot`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

use garm_runlog::robot::{
    AnnotatedLogWriter, EncodedFormat, Frame, FrameError, FramePrediction, ImageSchema, InputEnd,
    Pixels, RobotLogError, RobotLogReader, RobotMessage,
};
use image::RgbImage;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::predict::Predictor;
use crate::train::messages::runlog_prediction;

/// What [`predict_mcap`] needs.
#[derive(Debug, Clone)]
pub struct McapPredictOptions {
    /// The input MCAP file.
    pub input: PathBuf,
    /// Where to write the annotated copy (the caller stages it).
    pub output: PathBuf,
    /// Topics to annotate; empty: every topic whose schema is an image.
    pub topics: Vec<String>,
    /// Count and skip messages of unsupported schemas or encodings instead of failing.
    pub skip_unsupported: bool,
    /// Frames per forward pass.
    pub batch: usize,
    /// What the annotations write beside each landmark.
    pub labels: garm_layout::Labels,
    /// Show a progress bar (by bytes of the input).
    pub progress: bool,
}

/// What [`predict_mcap`] did.
#[derive(Debug, Clone)]
pub struct McapSummary {
    /// Frames annotated, per topic.
    pub frames: BTreeMap<String, u64>,
    /// Messages skipped with `skip_unsupported`, per `topic (schema, encoding)`.
    pub skipped: BTreeMap<String, u64>,
    /// How reading the input ended.
    pub end: InputEnd,
    /// Wall time of the whole command, seconds.
    pub elapsed_secs: f64,
}

impl McapSummary {
    /// Frames annotated, all topics.
    pub fn total_frames(&self) -> u64 {
        self.frames.values().sum()
    }
}

/// Error of [`predict_mcap`].
#[derive(Debug, thiserror::Error)]
pub enum McapPredictError {
    /// Reading or writing MCAP failed.
    #[error(transparent)]
    Log(#[from] RobotLogError),
    /// A chosen topic carries messages this command does not understand.
    #[error(
        "topic {topic} ({what}) is not a supported image: {reason} (pass --skip-unsupported to \
         count and skip such messages) in {}",
        path.display()
    )]
    Unsupported {
        /// The topic.
        topic: String,
        /// Its schema and message encoding.
        what: String,
        /// What is unsupported.
        reason: String,
        /// The input.
        path: PathBuf,
    },
    /// A message that should be an image is malformed.
    #[error("topic {topic}: message at log time {log_time_ns} ns is malformed ({source}) in {}", path.display())]
    Malformed {
        /// The topic.
        topic: String,
        /// Its log time.
        log_time_ns: u64,
        /// What is wrong.
        source: FrameError,
        /// The input.
        path: PathBuf,
    },
    /// A frame's picture could not be decoded.
    #[error("topic {topic}: cannot decode the image at log time {log_time_ns} ns ({message}) in {}", path.display())]
    Decode {
        /// The topic.
        topic: String,
        /// Its log time.
        log_time_ns: u64,
        /// The decoder's message.
        message: String,
        /// The input.
        path: PathBuf,
    },
    /// Reading stopped at a damaged record (not at a cut: that is tolerated).
    #[error(
        "the input is damaged {position}: {damage}; the {frames_before} frames before it \
         are sound, but no annotated copy is written from a damaged log in {}",
        path.display()
    )]
    Damaged {
        /// What is wrong ([`garm_runlog::robot::InputEnd::damage`]).
        damage: String,
        /// Where ([`garm_runlog::robot::InputEnd::position`]).
        position: String,
        /// Frames of the chosen topics read before the damage.
        frames_before: u64,
        /// The input.
        path: PathBuf,
    },
    /// No topic to annotate.
    #[error("{message} in {}", path.display())]
    NoTopics {
        /// What was looked for and found.
        message: String,
        /// The input.
        path: PathBuf,
    },
}

/// The most bytes of decoded RGB a batch holds: a batch is predicted as soon as its
/// frames would exceed it, so eight 8000 x 8000 frames never sit in memory at once (a
/// single frame larger than the budget is a batch of its own).
pub const DECODED_BATCH_BUDGET_BYTES: u64 = 256 << 20;

/// The RGB bytes a frame decodes to: from its header for raw and PNG/JPEG frames; the
/// encoded size times 10 when the header cannot be read (decoding will then say why).
pub fn decoded_bytes(frame: &Frame) -> u64 {
    let (w, h) = match &frame.pixels {
        Pixels::Raw { width, height, .. } => (*width, *height),
        Pixels::Encoded { format, data } => {
            let format = image_format(*format);
            match image::ImageReader::with_format(std::io::Cursor::new(data), format)
                .into_dimensions()
            {
                Ok(dims) => dims,
                Err(_) => return data.len() as u64 * 10,
            }
        }
    };
    u64::from(w) * u64::from(h) * 3
}

/// The `image` crate's name of an encoded frame's format.
fn image_format(format: EncodedFormat) -> image::ImageFormat {
    match format {
        EncodedFormat::Png => image::ImageFormat::Png,
        EncodedFormat::Jpeg => image::ImageFormat::Jpeg,
    }
}

/// A frame waiting for its batch.
struct Pending {
    message: RobotMessage,
    frame: Frame,
}

/// Runs the model over every chosen frame of `options.input`; see the module docs.
pub fn predict_mcap(
    predictor: &Predictor,
    options: &McapPredictOptions,
) -> Result<McapSummary, McapPredictError> {
    let started = Instant::now();
    let path = &options.input;
    let mut reader = RobotLogReader::open(path)?;
    let mut writer = AnnotatedLogWriter::create(&options.output)?
        .with_labels(options.labels)
        .with_taxonomy(predictor.taxonomy.clone());
    let chosen: BTreeSet<&str> = options.topics.iter().map(String::as_str).collect();
    let total_bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let bar = if options.progress {
        let bar = ProgressBar::new(total_bytes);
        bar.set_style(
            ProgressStyle::with_template(
                "predict [{bar:30}] {bytes}/{total_bytes} {msg} (eta {eta})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut summary = McapSummary {
        frames: BTreeMap::new(),
        skipped: BTreeMap::new(),
        end: InputEnd::default(),
        elapsed_secs: 0.0,
    };
    let mut image_topics_seen = BTreeSet::new();
    let mut pending: Vec<Pending> = Vec::with_capacity(options.batch);
    let mut pending_bytes = 0u64;
    while let Some(message) = reader.next_message()? {
        let topic = message.channel.topic.clone();
        if ImageSchema::looks_like_image(&message.channel) {
            image_topics_seen.insert(topic.clone());
        }
        let wanted = if chosen.is_empty() {
            ImageSchema::looks_like_image(&message.channel)
        } else {
            chosen.contains(topic.as_str())
        };
        if !wanted {
            continue;
        }
        let what = garm_runlog::robot::frame::describe_channel(&message.channel);
        let parsed = match ImageSchema::classify(&message.channel) {
            Err(reason) => Err(format!("{reason} ({what})")),
            Ok(schema) => match Frame::parse(schema, &message.data) {
                Ok(frame) => Ok(frame),
                Err(FrameError::Encoding(encoding)) => Err(format!("encoding {encoding}")),
                Err(source) => {
                    return Err(McapPredictError::Malformed {
                        topic,
                        log_time_ns: message.log_time_ns,
                        source,
                        path: path.clone(),
                    });
                }
            },
        };
        match parsed {
            Ok(frame) => {
                let bytes = decoded_bytes(&frame);
                if !pending.is_empty() && pending_bytes + bytes > DECODED_BATCH_BUDGET_BYTES {
                    flush(predictor, &mut pending, &mut writer, &mut summary, path)?;
                    pending_bytes = 0;
                }
                pending.push(Pending { message, frame });
                pending_bytes += bytes;
                if pending.len() == options.batch {
                    flush(predictor, &mut pending, &mut writer, &mut summary, path)?;
                    pending_bytes = 0;
                    bar.set_position(reader.end().bytes_read);
                    bar.set_message(format!("{} frames", summary.total_frames()));
                }
            }
            Err(reason) if options.skip_unsupported => {
                // Still one of the chosen image topics: copied unchanged, not annotated.
                writer.copy(&message)?;
                *summary
                    .skipped
                    .entry(format!("{topic} ({reason})"))
                    .or_insert(0) += 1;
            }
            Err(reason) => {
                return Err(McapPredictError::Unsupported {
                    topic,
                    what,
                    reason,
                    path: path.clone(),
                });
            }
        }
    }
    if let Some(damage) = &reader.end().damage {
        bar.finish_and_clear();
        return Err(McapPredictError::Damaged {
            damage: damage.clone(),
            position: reader.end().position(),
            frames_before: summary.total_frames() + pending.len() as u64,
            path: path.clone(),
        });
    }
    flush(predictor, &mut pending, &mut writer, &mut summary, path)?;
    bar.finish_and_clear();
    let missing: Vec<&str> = chosen
        .iter()
        .filter(|t| {
            !summary.frames.contains_key(**t)
                && !summary
                    .skipped
                    .keys()
                    .any(|k| k.starts_with(&format!("{t} (")))
        })
        .copied()
        .collect();
    if !missing.is_empty() || (chosen.is_empty() && image_topics_seen.is_empty()) {
        let found: Vec<&str> = image_topics_seen.iter().map(String::as_str).collect();
        let end = reader.end();
        let cut = if end.truncated {
            format!(
                ", before the file ends {}: a recording cut short",
                end.position()
            )
        } else {
            String::new()
        };
        return Err(McapPredictError::NoTopics {
            message: format!(
                "{} (image topics found: {}){cut}",
                if missing.is_empty() {
                    "no image topic".to_string()
                } else {
                    format!("no message on topic {}", missing.join(", "))
                },
                if found.is_empty() {
                    "none".to_string()
                } else {
                    found.join(", ")
                }
            ),
            path: path.clone(),
        });
    }
    summary.end = reader.end().clone();
    summary.elapsed_secs = started.elapsed().as_secs_f64();
    let extra = BTreeMap::from([
        ("frames".to_string(), summary.total_frames().to_string()),
        (
            "skipped".to_string(),
            summary.skipped.values().sum::<u64>().to_string(),
        ),
        (
            "decode".to_string(),
            predictor.selection.mode.as_str().to_string(),
        ),
        (
            "min_distance_px".to_string(),
            predictor.selection.min_distance_px.to_string(),
        ),
    ]);
    writer.finish(path, &summary.end, extra)?;
    Ok(summary)
}

/// Decodes the pending frames in parallel, predicts them as one batch and writes each
/// image followed by its annotations and prediction.
fn flush(
    predictor: &Predictor,
    pending: &mut Vec<Pending>,
    writer: &mut AnnotatedLogWriter,
    summary: &mut McapSummary,
    path: &Path,
) -> Result<(), McapPredictError> {
    if pending.is_empty() {
        return Ok(());
    }
    let images: Vec<RgbImage> = pending
        .par_iter()
        .map(|p| {
            to_rgb(&p.frame).map_err(|message| McapPredictError::Decode {
                topic: p.message.channel.topic.clone(),
                log_time_ns: p.message.log_time_ns,
                message,
                path: path.to_path_buf(),
            })
        })
        .collect::<Result<_, _>>()?;
    let refs: Vec<&RgbImage> = images.iter().collect();
    let predictions = predictor.predict(&refs);
    for ((p, image), prediction) in pending.iter().zip(&images).zip(&predictions) {
        writer.copy(&p.message)?;
        writer.annotate(
            &p.message,
            &FramePrediction {
                timestamp: p.frame.stamp,
                frame_id: p.frame.frame_id.clone(),
                width_px: image.width(),
                height_px: image.height(),
                prediction: runlog_prediction(prediction, &predictor.taxonomy),
            },
        )?;
        *summary
            .frames
            .entry(p.message.channel.topic.clone())
            .or_insert(0) += 1;
    }
    pending.clear();
    Ok(())
}

/// The frame as RGB: raw layouts converted, PNG and JPEG decoded (the same decoder as
/// `garm predict` on files).
pub fn to_rgb(frame: &Frame) -> Result<RgbImage, String> {
    match &frame.pixels {
        Pixels::Raw { .. } => {
            let (w, h, rgb) = frame.raw_rgb().expect("a raw frame");
            RgbImage::from_raw(w, h, rgb).ok_or_else(|| "raw image size mismatch".to_string())
        }
        Pixels::Encoded { format, data } => {
            let format = image_format(*format);
            image::load_from_memory_with_format(data, format)
                .map(|i| i.to_rgb8())
                .map_err(|e| e.to_string())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use garm_runlog::robot::RawEncoding;

    fn frame(pixels: Pixels) -> Frame {
        Frame {
            stamp: garm_runlog::Time { sec: 0, nsec: 0 },
            frame_id: "camera".into(),
            pixels,
        }
    }

    /// The batch budget counts decoded RGB bytes, read from each frame's header: a raw
    /// 8000 x 8000 frame is 8000 * 8000 * 3 = 192 000 000 bytes, a 10 x 7 PNG 210, and a
    /// header that cannot be read counts as 10 times its encoded size.
    #[test]
    fn decoded_bytes_come_from_the_frame_headers() {
        let raw = frame(Pixels::Raw {
            width: 8000,
            height: 8000,
            encoding: RawEncoding::Rgb8,
            step: 24000,
            data: Vec::new(),
        });
        assert_eq!(decoded_bytes(&raw), 192_000_000);
        let mut png = Vec::new();
        RgbImage::new(10, 7)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let png = frame(Pixels::Encoded {
            format: EncodedFormat::Png,
            data: png,
        });
        assert_eq!(decoded_bytes(&png), 210);
        let broken = frame(Pixels::Encoded {
            format: EncodedFormat::Jpeg,
            data: vec![1, 2, 3],
        });
        assert_eq!(decoded_bytes(&broken), 30);
        // Two such raw frames exceed the budget: the second starts a new batch.
        assert!(2 * decoded_bytes(&raw) > DECODED_BATCH_BUDGET_BYTES);
    }
}
