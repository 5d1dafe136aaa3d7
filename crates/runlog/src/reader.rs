//! The tolerant run-log reader: every complete record before the end of the file (or before a
//! cut left by SIGKILL), decoded into the message types.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{Result, RunLogError};
use crate::foxglove::{CompressedImage, ImageAnnotations};
use crate::messages::{ClassCounts, RunMeta, TrainLoss, ValMetrics, ValSample};
use crate::schema::{
    ATTACHMENT_AUGMENT, ATTACHMENT_CONFIG, ATTACHMENT_TAXONOMY, METADATA_CONFIG, METADATA_RUN,
    TOPIC_CLASS_COUNTS, TOPIC_TRAIN_LOSS, TOPIC_VAL_ANNOTATIONS, TOPIC_VAL_IMAGE,
    TOPIC_VAL_METRICS, TOPIC_VAL_SAMPLE,
};

/// A schema record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// Schema name, e.g. `garm.TrainLoss`.
    pub name: String,
    /// Schema encoding, `jsonschema` here.
    pub encoding: String,
    /// The schema document.
    pub data: Vec<u8>,
}

/// A channel record with its schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic.
    pub topic: String,
    /// Message encoding, `json` here.
    pub message_encoding: String,
    /// Channel metadata (empty here).
    pub metadata: BTreeMap<String, String>,
    /// The schema, if the channel has one.
    pub schema: Option<SchemaInfo>,
}

/// One message as stored, with the epoch the reader attributed to it.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMessage {
    /// Its channel.
    pub channel: Arc<ChannelInfo>,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// Log time, nanoseconds since the Unix epoch.
    pub log_time_ns: u64,
    /// Publish time, nanoseconds since the Unix epoch (equal to the log time here).
    pub publish_time_ns: u64,
    /// The epoch of the message: its `epoch` field, or for `/val/image` and
    /// `/val/annotations` the epoch of the `/val/sample` whose log time is their timestamp.
    /// `None` for messages without an epoch (`/data/class_counts`, unknown topics, undecodable
    /// or unpaired messages).
    pub epoch: Option<u32>,
    /// The JSON payload.
    pub data: Vec<u8>,
}

/// A metadata record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataRecord {
    /// Record name, e.g. `config`.
    pub name: String,
    /// Its key/value pairs.
    pub entries: BTreeMap<String, String>,
}

/// An attachment record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentRecord {
    /// Attachment name, e.g. `config.json`.
    pub name: String,
    /// Media type, e.g. `application/json`.
    pub media_type: String,
    /// Log time, nanoseconds since the Unix epoch.
    pub log_time_ns: u64,
    /// Creation time, nanoseconds since the Unix epoch.
    pub create_time_ns: u64,
    /// Content.
    pub data: Vec<u8>,
}

/// A validation image with its epoch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ValImage {
    /// Epoch (from the paired `/val/sample`).
    pub epoch: u32,
    /// Sample id (the image's `frame_id`).
    pub id: String,
    /// Log time, nanoseconds since the Unix epoch.
    pub log_time_ns: u64,
    /// Image format, `png`.
    pub format: String,
    /// The encoded image (PNG bytes).
    pub data: Vec<u8>,
}

/// A validation overlay with its epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct ValAnnotations {
    /// Epoch (from the paired `/val/sample`).
    pub epoch: u32,
    /// Sample id (from the paired `/val/sample`).
    pub id: String,
    /// Log time, nanoseconds since the Unix epoch.
    pub log_time_ns: u64,
    /// The annotations.
    pub annotations: ImageAnnotations,
}

/// Everything readable from a run log.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// The file does not end with a complete summary, footer and end magic (a write was cut
    /// short); every complete record before the cut was read.
    pub truncated: bool,
    /// Why reading stopped before a proper end, when `truncated`.
    pub stop_reason: Option<String>,
    /// The file holds a complete MCAP header record after its magic; false for an
    /// empty file, a cut or foreign-looking start, or a file cut inside its header
    /// (such a log holds nothing, and [`crate::recover()`] refuses it).
    pub has_header: bool,
    /// Metadata records in file order (`config`, `run`, then one `resume` per resume).
    pub metadata: Vec<MetadataRecord>,
    /// Attachments in file order (`config.json`).
    pub attachments: Vec<AttachmentRecord>,
    /// `/train/loss`, in log order.
    pub train_loss: Vec<TrainLoss>,
    /// `/val/metrics`, in log order.
    pub val_metrics: Vec<ValMetrics>,
    /// `/val/sample`, in log order.
    pub val_samples: Vec<ValSample>,
    /// `/val/image`, in log order (images without a paired sample are left out and warned about).
    pub val_images: Vec<ValImage>,
    /// `/val/annotations`, in log order (unpaired ones are left out and warned about).
    pub val_annotations: Vec<ValAnnotations>,
    /// `/data/class_counts`, in log order.
    pub class_counts: Vec<ClassCounts>,
    /// Every message as stored, in file order, all topics.
    pub messages: Vec<RawMessage>,
    /// Problems that did not stop reading: undecodable messages, unknown channels, unpaired
    /// images.
    pub warnings: Vec<String>,
}

impl RunLog {
    /// Reads a run log, tolerating a file cut at any byte.
    ///
    /// Fails only when the file cannot be read or does not start like an MCAP file.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| RunLogError::io("read run log", path, e))?;
        scan(&bytes, || path.display().to_string())
    }

    /// Like [`Self::read`], from bytes in memory.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        scan(bytes, || "in-memory data".to_owned())
    }

    /// The first metadata record called `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|m| m.name == name)
            .map(|m| &m.entries)
    }

    /// Every metadata record called `name`, in file order.
    pub fn metadata_all<'a>(
        &'a self,
        name: &'a str,
    ) -> impl Iterator<Item = &'a BTreeMap<String, String>> + 'a {
        self.metadata
            .iter()
            .filter(move |m| m.name == name)
            .map(|m| &m.entries)
    }

    /// The hyperparameters (`config` record).
    pub fn config(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata(METADATA_CONFIG)
    }

    /// The run description (`run` record).
    pub fn run_meta(&self) -> Result<RunMeta> {
        let map = self
            .metadata(METADATA_RUN)
            .ok_or(RunLogError::MissingMetadata { name: METADATA_RUN })?;
        RunMeta::from_metadata(METADATA_RUN, map)
    }

    /// The first attachment called `name`.
    pub fn attachment(&self, name: &str) -> Option<&AttachmentRecord> {
        self.attachments.iter().find(|a| a.name == name)
    }

    /// The first attachment called `name` as text, if present and UTF-8.
    pub fn attachment_text(&self, name: &str) -> Option<&str> {
        self.attachment(name)
            .and_then(|a| std::str::from_utf8(&a.data).ok())
    }

    /// The config file (`config.json` attachment), if present and UTF-8.
    pub fn config_json(&self) -> Option<&str> {
        self.attachment_text(ATTACHMENT_CONFIG)
    }

    /// The `augment.json` of the augmented bundle the run trained on, if attached and UTF-8.
    pub fn augment_json(&self) -> Option<&str> {
        self.attachment_text(ATTACHMENT_AUGMENT)
    }

    /// The classes the run trained on (the `taxonomy.json` attachment); CTU's for a log
    /// without one (written before runs recorded it). An attachment that is not a valid
    /// taxonomy is an error naming the problem.
    pub fn taxonomy(&self) -> Result<garm_taxonomy::Taxonomy, String> {
        let Some(text) = self.attachment_text(ATTACHMENT_TAXONOMY) else {
            return Ok(garm_taxonomy::Taxonomy::ctu());
        };
        let taxonomy: garm_taxonomy::Taxonomy = serde_json::from_str(text)
            .map_err(|e| format!("its taxonomy.json attachment is malformed: {e}"))?;
        taxonomy
            .check()
            .map_err(|e| format!("its taxonomy.json attachment is invalid: {e}"))?;
        Ok(taxonomy)
    }

    /// The last finished epoch: the highest epoch with a `/val/metrics` message.
    pub fn epochs_done(&self) -> Option<u32> {
        self.val_metrics.iter().map(|m| m.epoch).max()
    }

    /// The metrics of the last finished epoch.
    pub fn final_metrics(&self) -> Option<&ValMetrics> {
        self.val_metrics.iter().max_by_key(|m| m.epoch)
    }

    /// The latest log time of any message.
    pub fn last_log_time_ns(&self) -> Option<u64> {
        self.messages.iter().map(|m| m.log_time_ns).max()
    }
}

/// Record lengths above this are treated as damage rather than allocated.
const MAX_RECORD_BYTES: usize = 1 << 30;

fn scan(bytes: &[u8], origin: impl FnOnce() -> String) -> Result<RunLog> {
    let head = bytes.len().min(mcap::MAGIC.len());
    if bytes[..head] != mcap::MAGIC[..head] {
        return Err(RunLogError::NotMcap { origin: origin() });
    }
    let mut state = ScanState::default();
    let options = LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_record_length_limit(MAX_RECORD_BYTES);
    let mut reader = LinearReader::new_with_options(options);
    let mut position = 0usize;
    let mut stop = None;
    while let Some(event) = reader.next_event() {
        match event {
            Err(e) => {
                stop = Some(e.to_string());
                break;
            }
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let n = n.min(bytes.len() - position);
                reader
                    .insert(n)
                    .copy_from_slice(&bytes[position..position + n]);
                reader.notify_read(n);
                position += n;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                match mcap::parse_record(opcode, data) {
                    Ok(record) => state.record(record),
                    Err(e) => {
                        stop = Some(e.to_string());
                        break;
                    }
                }
            }
        }
    }
    let mut log = state.finish();
    log.truncated = stop.is_some();
    log.stop_reason = stop;
    Ok(log)
}

#[derive(Default)]
struct ScanState {
    has_header: bool,
    schemas: HashMap<u16, SchemaInfo>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    in_summary: bool,
    messages: Vec<RawMessage>,
    metadata: Vec<MetadataRecord>,
    attachments: Vec<AttachmentRecord>,
    warnings: Vec<String>,
}

impl ScanState {
    fn record(&mut self, record: Record<'_>) {
        match record {
            Record::Header(_) => self.has_header = true,
            // The summary repeats schemas and channels; the data section defined them already.
            Record::Schema { .. } | Record::Channel(_) if self.in_summary => {}
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    SchemaInfo {
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned(),
                    },
                );
            }
            Record::Channel(c) => {
                let schema = if c.schema_id == 0 {
                    None
                } else {
                    let found = self.schemas.get(&c.schema_id).cloned();
                    if found.is_none() {
                        self.warnings.push(format!(
                            "channel {} refers to unknown schema {}",
                            c.topic, c.schema_id
                        ));
                    }
                    found
                };
                self.channels.insert(
                    c.id,
                    Arc::new(ChannelInfo {
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                        schema,
                    }),
                );
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(channel) => self.messages.push(RawMessage {
                    channel: channel.clone(),
                    sequence: header.sequence,
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    epoch: None,
                    data: data.into_owned(),
                }),
                None => self.warnings.push(format!(
                    "message at log time {} refers to unknown channel {}",
                    header.log_time, header.channel_id
                )),
            },
            Record::Metadata(m) => self.metadata.push(MetadataRecord {
                name: m.name,
                entries: m.metadata,
            }),
            Record::Attachment { header, data, .. } => self.attachments.push(AttachmentRecord {
                name: header.name,
                media_type: header.media_type,
                log_time_ns: header.log_time,
                create_time_ns: header.create_time,
                data: data.into_owned(),
            }),
            Record::DataEnd(_) => self.in_summary = true,
            _ => {}
        }
    }

    fn finish(self) -> RunLog {
        let mut log = RunLog {
            has_header: self.has_header,
            metadata: self.metadata,
            attachments: self.attachments,
            warnings: self.warnings,
            ..RunLog::default()
        };
        let mut messages = self.messages;
        // Samples first: images and annotations take their epoch from them.
        let mut samples_by_time: HashMap<u64, (u32, String)> = HashMap::new();
        for m in &mut messages {
            if m.channel.topic == TOPIC_VAL_SAMPLE
                && let Some(s) = decode::<ValSample>(m, &mut log.warnings)
            {
                m.epoch = Some(s.epoch);
                samples_by_time.insert(m.log_time_ns, (s.epoch, s.id.clone()));
                log.val_samples.push(s);
            }
        }
        for m in &mut messages {
            match m.channel.topic.as_str() {
                TOPIC_TRAIN_LOSS => {
                    if let Some(x) = decode::<TrainLoss>(m, &mut log.warnings) {
                        m.epoch = Some(x.epoch);
                        log.train_loss.push(x);
                    }
                }
                TOPIC_VAL_METRICS => {
                    if let Some(x) = decode::<ValMetrics>(m, &mut log.warnings) {
                        m.epoch = Some(x.epoch);
                        log.val_metrics.push(x);
                    }
                }
                TOPIC_CLASS_COUNTS => {
                    if let Some(x) = decode::<ClassCounts>(m, &mut log.warnings) {
                        log.class_counts.push(x);
                    }
                }
                TOPIC_VAL_IMAGE => {
                    let Some(x) = decode::<CompressedImage>(m, &mut log.warnings) else {
                        continue;
                    };
                    match samples_by_time.get(&x.timestamp.to_unix_ns()) {
                        Some((epoch, id)) if *id == x.frame_id => {
                            m.epoch = Some(*epoch);
                            log.val_images.push(ValImage {
                                epoch: *epoch,
                                id: x.frame_id,
                                log_time_ns: m.log_time_ns,
                                format: x.format,
                                data: x.data,
                            });
                        }
                        _ => log.warnings.push(format!(
                            "image {} at log time {} has no /val/sample with its timestamp",
                            x.frame_id, m.log_time_ns
                        )),
                    }
                }
                TOPIC_VAL_ANNOTATIONS => {
                    let Some(x) = decode::<ImageAnnotations>(m, &mut log.warnings) else {
                        continue;
                    };
                    let stamp = x
                        .points
                        .first()
                        .map(|p| p.timestamp)
                        .or_else(|| x.texts.first().map(|t| t.timestamp))
                        .or_else(|| x.circles.first().map(|c| c.timestamp));
                    match stamp.and_then(|t| samples_by_time.get(&t.to_unix_ns())) {
                        Some((epoch, id)) => {
                            m.epoch = Some(*epoch);
                            log.val_annotations.push(ValAnnotations {
                                epoch: *epoch,
                                id: id.clone(),
                                log_time_ns: m.log_time_ns,
                                annotations: x,
                            });
                        }
                        None => log.warnings.push(format!(
                            "annotations at log time {} have no /val/sample with their timestamp",
                            m.log_time_ns
                        )),
                    }
                }
                _ => {}
            }
        }
        log.messages = messages;
        log
    }
}

fn decode<T: serde::de::DeserializeOwned>(m: &RawMessage, warnings: &mut Vec<String>) -> Option<T> {
    match serde_json::from_slice(&m.data) {
        Ok(x) => Some(x),
        Err(e) => {
            warnings.push(format!(
                "cannot decode the {} message at log time {}: {e}",
                m.channel.topic, m.log_time_ns
            ));
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_and_partial_magic_are_truncated_logs() {
        for bytes in [&[][..], &mcap::MAGIC[..3], mcap::MAGIC] {
            let log = RunLog::from_bytes(bytes).unwrap();
            assert!(log.truncated);
            assert!(log.messages.is_empty());
        }
    }

    #[test]
    fn foreign_bytes_are_not_mcap() {
        let err = RunLog::from_bytes(b"PK\x03\x04 zip file").unwrap_err();
        assert_eq!(
            err.to_string(),
            "not an mcap file (bad magic bytes) in-memory data"
        );
    }
}
