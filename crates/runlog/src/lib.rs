//! The GarmNet run-log format: one MCAP file per training run (`runs/NAME/run.mcap`), written
//! by the training loop ([`RunLogWriter`]) and read by the report and `garm runs`
//! ([`RunLog`], [`recover()`]). This crate depends on neither burn nor the model crate.
//!
//! # File
//!
//! * Message encoding `json`, schema encoding `jsonschema` (each schema record holds a JSON
//!   Schema document, [`Topic::schema_json`]); chunks compressed with zstd; only well-known
//!   encodings, so a run opens in any MCAP viewer (Foxglove shows the images with overlays).
//! * Log time = publish time, nanoseconds since the Unix epoch, strictly increasing over the
//!   whole file: the writer moves a time that is not later than the previous one to one
//!   nanosecond after it.
//! * Epochs are numbered from 1.
//!
//! # Metadata and attachments
//!
//! | record | kind | content |
//! |---|---|---|
//! | `config` | metadata | every hyperparameter, as strings |
//! | `run` | metadata | [`RunMeta`]: `ablation`, `seed`, `git_commit` (if known), `start_time_unix_ns`, `backend`, `threads`, plus `extra` keys |
//! | `resume` | metadata | one per resume: the resuming process's [`RunMeta`] keys plus `keep_through_epoch`, `kept_messages`, `dropped_messages` |
//! | `config.json` | attachment, `application/json` | the config file as given |
//! | `augment.json` | attachment, `application/json` | runs on an augmented bundle only: the bundle's `augment.json` as written by `garm-data augment` (balance, factors, noise and hue settings, seed) |
//!
//! # Topics
//!
//! | topic | schema | fields (units) |
//! |---|---|---|
//! | `/train/loss` | `garm.TrainLoss` | `epoch`, `step` (global, from 0), `total`, `terms` {name: loss}, `learning_rate`, `images_per_sec` (images/s) |
//! | `/val/metrics` | `garm.ValMetrics` | `epoch`, `classification_error`, `cls_loc_error`, `map_11pt`, `map_all`, `ap_11pt` {landmark: AP}, `ap_all` {landmark: AP}, `pck` {threshold: fraction}, `images` (count), `duplicates_per_image` (optional, absent in older logs), `original` {`cls_loc_error`, `map`, `ap`} (the original code's protocol; optional, absent in older logs); all rates fractions in [0, 1] |
//! | `/val/sample` | `garm.ValSample` | `epoch`, `id`, `width_px`, `height_px`, `gt` {`class`, `box_px` {`x_min`, `y_min`, `x_max`, `y_max`}, `landmarks` [{`class`, `x_px`, `y_px`}]}, `pred` {`class`, `score`, `box_px`, `landmarks` [{`class`, `x_px`, `y_px`, `score`}]}; pixels of the logged image |
//! | `/val/image` | `foxglove.CompressedImage` | `timestamp` {`sec`, `nsec`}, `frame_id` (= sample id), `data` (PNG, base64 in JSON), `format` (`png`) |
//! | `/val/annotations` | `foxglove.ImageAnnotations` | `circles` (empty), `points` (GT box and predicted box as `LINE_LOOP`s, GT and predicted landmarks as `POINTS`), `texts` (classes and landmark names); pixels, origin at the top-left corner |
//! | `/data/class_counts` | `garm.ClassCounts` | `stage` (`before_balance`, `after_balance`, `train`, `val`), `counts` {class: images} |
//!
//! # Pairing images with epochs
//!
//! Foxglove's image messages have no epoch and `ImageAnnotations` has no `frame_id`, so
//! [`RunLogWriter::log_val_image`] writes three messages: a `/val/sample` at log time `t`,
//! then the image and its overlay, both with `timestamp` = `t` (their own log times are
//! `t + 1` and `t + 2`) and the image's `frame_id` = the sample id. The reader gives an image
//! or overlay the epoch and id of the `/val/sample` logged at its timestamp; the report can
//! redraw overlays from `/val/sample` alone.
//!
//! # Crash safety
//!
//! The writer never seeks: chunks are built in memory and appended whole, so the file on disk
//! is always a byte prefix of the finished MCAP. [`RunLogWriter::flush`] (once per epoch) ends
//! the current chunk and syncs the file. [`RunLog::read`] accepts a file cut at any byte and
//! returns every record of the complete, CRC-checked chunks before the cut, with
//! [`RunLog::truncated`] set; [`recover()`] rewrites such a file as a complete MCAP;
//! [`RunLogWriter::append_resume`] continues it after a restart from a checkpoint.

#![deny(missing_docs)]

pub mod error;
pub mod foxglove;
pub mod messages;
pub mod ranges;
pub mod reader;
pub mod recover;
pub mod robot;
pub mod schema;
mod sink;
pub mod writer;

pub use error::{Result, RunLogError};
pub use foxglove::{
    CircleAnnotation, Color, CompressedImage, ImageAnnotations, KeyValuePair, OverlayStyle, Point2,
    PointsAnnotation, PointsAnnotationType, TextAnnotation, Time,
};
pub use messages::{
    BoxPx, ClassCounts, CountStage, GroundTruth, GtLandmark, OriginalMetrics, PerClassMetrics,
    PredLandmark, Prediction, RunMeta, TrainLoss, ValMetrics, ValSample,
};
pub use ranges::{MAX_IMAGE_SIDE_PX, OutOfRange};
pub use reader::{
    AttachmentRecord, ChannelInfo, MetadataRecord, RawMessage, RunLog, SchemaInfo, ValAnnotations,
    ValImage,
};
pub use recover::{RecoverReport, recover};
pub use schema::{TOPICS, Topic, TopicInfo};
pub use writer::{ResumeReport, RunLogWriter, now_unix_ns};
