//! The run-log writer used by the training loop: creates `run.mcap`, logs every topic with
//! strictly increasing log times, flushes readable prefixes, and resumes a cut log.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions};

use crate::error::{Result, RunLogError};
use crate::foxglove::{CompressedImage, ImageAnnotations, OverlayStyle, Time};
use crate::messages::{ClassCounts, RunMeta, TrainLoss, ValMetrics, ValSample};
use crate::reader::{ChannelInfo, RawMessage, RunLog};
use crate::schema::{
    ATTACHMENT_CONFIG, CONFIG_MEDIA_TYPE, MESSAGE_ENCODING, METADATA_CONFIG, METADATA_RESUME,
    METADATA_RUN, SCHEMA_ENCODING, TOPICS, Topic,
};
use crate::sink::AppendOnlyFile;

/// Writes one run log. Dropping it without [`Self::finish`] still finishes the file.
pub struct RunLogWriter {
    mcap: mcap::Writer<AppendOnlyFile>,
    path: PathBuf,
    /// Channel id of each known topic.
    known: HashMap<&'static str, u16>,
    /// Next sequence number of each channel.
    sequences: HashMap<u16, u32>,
    last_log_time_ns: u64,
    style: OverlayStyle,
}

/// What [`RunLogWriter::append_resume`] kept and dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResumeReport {
    /// Messages with an epoch up to `keep_through_epoch`, or without an epoch.
    pub kept_messages: usize,
    /// Messages of later epochs.
    pub dropped_messages: usize,
    /// The epoch given.
    pub keep_through_epoch: u32,
    /// Whether the old log was cut short (no summary), as after SIGKILL.
    pub input_truncated: bool,
}

/// Nanoseconds since the Unix epoch, now.
pub fn now_unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// The temporary file next to `path` that a rewrite goes through before its rename.
pub(crate) fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

impl RunLogWriter {
    /// Creates `path` (refusing an existing file) and writes the `config` and `run` metadata
    /// records, the `config.json` attachment and every channel, then flushes.
    pub fn create(
        path: &Path,
        meta: &RunMeta,
        config_json: &str,
        config_kv: &BTreeMap<String, String>,
    ) -> Result<Self> {
        let run = meta.to_metadata()?;
        let file = File::create_new(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                RunLogError::OutputExists { path: path.into() }
            } else {
                RunLogError::io("create run log", path, e)
            }
        })?;
        let mut w = Self::from_file(file, path)?;
        w.write_metadata(METADATA_CONFIG, config_kv)?;
        w.write_metadata(METADATA_RUN, &run)?;
        w.attach_config(config_json)?;
        w.register_known_channels()?;
        w.flush()?;
        Ok(w)
    }

    /// Continues the log at `path` after a restart from the checkpoint of epoch
    /// `keep_through_epoch`.
    ///
    /// The rule: the readable part of the old log is copied into `path.partial`, keeping every
    /// metadata record, every attachment, and every message whose epoch (see
    /// [`RawMessage::epoch`]) is at most `keep_through_epoch` or that has no epoch; messages of
    /// later epochs (logged after the checkpoint, then lost with the process) are dropped. A
    /// `resume` metadata record with `meta` and the counts is added, as are the `config`, `run`
    /// and `config.json` records if the old log had lost them. The copy is flushed and renamed
    /// over `path`, so a crash at any point leaves either the old or the new log; the writer
    /// then goes on appending to it. Log times continue after the latest kept one.
    pub fn append_resume(
        path: &Path,
        keep_through_epoch: u32,
        meta: &RunMeta,
        config_json: &str,
        config_kv: &BTreeMap<String, String>,
    ) -> Result<(Self, ResumeReport)> {
        let mut resume = meta.to_metadata()?;
        let log = RunLog::read(path)?;
        let keep = |m: &RawMessage| m.epoch.is_none_or(|e| e <= keep_through_epoch);
        let kept_messages = log.messages.iter().filter(|m| keep(m)).count();
        let report = ResumeReport {
            kept_messages,
            dropped_messages: log.messages.len() - kept_messages,
            keep_through_epoch,
            input_truncated: log.truncated,
        };
        let tmp = temporary_path(path);
        let file = File::create(&tmp).map_err(|e| RunLogError::io("create", &tmp, e))?;
        let mut w = Self::from_file(file, &tmp)?;
        w.copy_records(&log)?;
        if log.config().is_none() {
            w.write_metadata(METADATA_CONFIG, config_kv)?;
        }
        if log.metadata(METADATA_RUN).is_none() {
            w.write_metadata(METADATA_RUN, &meta.to_metadata()?)?;
        }
        if log.attachment(ATTACHMENT_CONFIG).is_none() {
            w.attach_config(config_json)?;
        }
        resume.insert("keep_through_epoch".into(), keep_through_epoch.to_string());
        resume.insert("kept_messages".into(), report.kept_messages.to_string());
        resume.insert(
            "dropped_messages".into(),
            report.dropped_messages.to_string(),
        );
        w.write_metadata(METADATA_RESUME, &resume)?;
        w.register_known_channels()?;
        w.copy_messages(log.messages.iter().filter(|m| keep(m)))?;
        w.flush()?;
        fs::rename(&tmp, path).map_err(|e| RunLogError::io("replace run log", path, e))?;
        w.path = path.to_path_buf();
        Ok((w, report))
    }

    /// A writer on `file` with nothing written but the MCAP header.
    pub(crate) fn from_file(file: File, path: &Path) -> Result<Self> {
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .disable_seeking(true)
            .library(concat!("garm-runlog/", env!("CARGO_PKG_VERSION")));
        let mcap = options
            .create(AppendOnlyFile::new(file))
            .map_err(|source| RunLogError::Mcap {
                path: path.into(),
                source,
            })?;
        Ok(Self {
            mcap,
            path: path.into(),
            known: HashMap::new(),
            sequences: HashMap::new(),
            last_log_time_ns: 0,
            style: OverlayStyle::default(),
        })
    }

    fn mcap_error(&self, source: mcap::McapError) -> RunLogError {
        RunLogError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Registers the schema and channel of every topic of [`TOPICS`].
    pub(crate) fn register_known_channels(&mut self) -> Result<()> {
        for t in TOPICS {
            let schema = (t.schema_json)();
            let id = self
                .mcap
                .add_schema(t.schema_name, SCHEMA_ENCODING, schema.as_bytes())
                .and_then(|schema_id| {
                    self.mcap
                        .add_channel(schema_id, t.topic, MESSAGE_ENCODING, &BTreeMap::new())
                })
                .map_err(|e| self.mcap_error(e))?;
            self.known.insert(t.topic, id);
        }
        Ok(())
    }

    fn write_metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> Result<()> {
        let record = Metadata {
            name: name.into(),
            metadata: entries.clone(),
        };
        self.mcap
            .write_metadata(&record)
            .map_err(|e| self.mcap_error(e))
    }

    fn attach_config(&mut self, config_json: &str) -> Result<()> {
        self.attach_json(ATTACHMENT_CONFIG, config_json.as_bytes())
    }

    /// Attaches a JSON file as it is, named `name` (e.g. [`crate::schema::ATTACHMENT_AUGMENT`]),
    /// with the `application/json` media type. The bytes are not checked.
    pub fn attach_json(&mut self, name: &str, json: &[u8]) -> Result<()> {
        let now = now_unix_ns();
        self.attach(&Attachment {
            log_time: now,
            create_time: now,
            name: name.into(),
            media_type: CONFIG_MEDIA_TYPE.into(),
            data: Cow::Borrowed(json),
        })
    }

    fn attach(&mut self, attachment: &Attachment<'_>) -> Result<()> {
        self.mcap.attach(attachment).map_err(|e| self.mcap_error(e))
    }

    /// Copies every metadata record and attachment of `log`.
    pub(crate) fn copy_records(&mut self, log: &RunLog) -> Result<()> {
        for m in &log.metadata {
            self.write_metadata(&m.name, &m.entries)?;
        }
        for a in &log.attachments {
            self.attach(&Attachment {
                log_time: a.log_time_ns,
                create_time: a.create_time_ns,
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                data: Cow::Borrowed(&a.data),
            })?;
        }
        Ok(())
    }

    /// Copies messages verbatim (channel, sequence, times, payload).
    pub(crate) fn copy_messages<'a>(
        &mut self,
        messages: impl Iterator<Item = &'a RawMessage>,
    ) -> Result<()> {
        let mut ids: HashMap<*const ChannelInfo, u16> = HashMap::new();
        for m in messages {
            let key = std::sync::Arc::as_ptr(&m.channel);
            let channel_id = match ids.get(&key) {
                Some(&id) => id,
                None => {
                    let id = self.add_channel(&m.channel)?;
                    ids.insert(key, id);
                    id
                }
            };
            let header = MessageHeader {
                channel_id,
                sequence: m.sequence,
                log_time: m.log_time_ns,
                publish_time: m.publish_time_ns,
            };
            self.mcap
                .write_to_known_channel(&header, &m.data)
                .map_err(|e| self.mcap_error(e))?;
            let next = self.sequences.entry(channel_id).or_insert(0);
            *next = (*next).max(m.sequence.saturating_add(1));
            self.last_log_time_ns = self.last_log_time_ns.max(m.log_time_ns);
        }
        Ok(())
    }

    /// Registers a channel read from another file; identical content maps onto the same id.
    fn add_channel(&mut self, channel: &ChannelInfo) -> Result<u16> {
        let schema_id = match &channel.schema {
            Some(s) => self
                .mcap
                .add_schema(&s.name, &s.encoding, &s.data)
                .map_err(|e| self.mcap_error(e))?,
            None => 0,
        };
        self.mcap
            .add_channel(
                schema_id,
                &channel.topic,
                &channel.message_encoding,
                &channel.metadata,
            )
            .map_err(|e| self.mcap_error(e))
    }

    /// The log time to use for a message asked for at `requested_ns`: strictly after the
    /// previous message.
    fn next_log_time(&mut self, requested_ns: u64) -> u64 {
        let t = requested_ns.max(self.last_log_time_ns.saturating_add(1));
        self.last_log_time_ns = t;
        t
    }

    /// Logs `message` on its topic at `log_time_ns` (nanoseconds since the Unix epoch), or at
    /// one nanosecond after the previous message if that is not later. Returns the log time
    /// used.
    pub fn log_at<M: Topic>(&mut self, log_time_ns: u64, message: &M) -> Result<u64> {
        let data = serde_json::to_vec(message).map_err(|source| RunLogError::Encode {
            topic: M::TOPIC,
            source,
        })?;
        let channel_id = self.known[M::TOPIC];
        let log_time = self.next_log_time(log_time_ns);
        let sequence = self.sequences.entry(channel_id).or_insert(0);
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time,
            publish_time: log_time,
        };
        *sequence = sequence.wrapping_add(1);
        self.mcap
            .write_to_known_channel(&header, &data)
            .map_err(|e| self.mcap_error(e))?;
        Ok(log_time)
    }

    /// Logs `message` on its topic now. Returns the log time used.
    pub fn log<M: Topic>(&mut self, message: &M) -> Result<u64> {
        self.log_at(now_unix_ns(), message)
    }

    /// Logs a `/train/loss` message now.
    pub fn log_train_loss(&mut self, loss: &TrainLoss) -> Result<()> {
        self.log(loss).map(drop)
    }

    /// Logs a `/val/metrics` message now (it marks its epoch as done).
    pub fn log_val_metrics(&mut self, metrics: &ValMetrics) -> Result<()> {
        self.log(metrics).map(drop)
    }

    /// Logs a `/data/class_counts` message now.
    pub fn log_class_counts(&mut self, counts: &ClassCounts) -> Result<()> {
        self.log(counts).map(drop)
    }

    /// Logs a `/val/sample` message alone; returns its log time, which is the `timestamp` to
    /// give to a hand-made `/val/image` or `/val/annotations` of the same sample.
    pub fn log_val_sample(&mut self, sample: &ValSample) -> Result<u64> {
        self.log(sample)
    }

    /// Logs one validation image of `sample.epoch`: the `/val/sample` at time `t`, then the
    /// PNG on `/val/image` and the overlay of [`ImageAnnotations::for_sample`] on
    /// `/val/annotations`, both stamped `t` with `frame_id`/pairing by `sample.id`.
    pub fn log_val_image(&mut self, sample: &ValSample, png: &[u8]) -> Result<()> {
        let t = self.log_val_sample(sample)?;
        let timestamp = Time::from_unix_ns(t);
        self.log_at(
            t,
            &CompressedImage {
                timestamp,
                frame_id: sample.id.clone(),
                data: png.to_vec(),
                format: "png".into(),
            },
        )?;
        let annotations = ImageAnnotations::for_sample(sample, timestamp, &self.style);
        self.log_at(t, &annotations).map(drop)
    }

    /// Sets the colours and sizes used by [`Self::log_val_image`].
    pub fn set_overlay_style(&mut self, style: OverlayStyle) {
        self.style = style;
    }

    /// Ends the current chunk and pushes everything written so far to the disk: after this,
    /// a reader of the file (even one cut by SIGKILL later) sees every message logged so far.
    /// Call it at the end of every epoch.
    pub fn flush(&mut self) -> Result<()> {
        self.mcap.flush().map_err(|e| self.mcap_error(e))
    }

    /// Writes the summary and footer, making the file a complete, indexed MCAP.
    pub fn finish(mut self) -> Result<()> {
        self.mcap.finish().map(drop).map_err(|e| self.mcap_error(e))
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The log time of the latest message, nanoseconds since the Unix epoch (0 before any).
    pub fn last_log_time_ns(&self) -> u64 {
        self.last_log_time_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writer_and_log_can_move_to_another_thread() {
        // A compile-time check: the training loop may log from a worker thread.
        fn send<T: Send>() {}
        send::<RunLogWriter>();
        send::<RunLog>();
    }

    #[test]
    fn temporary_path_sits_next_to_the_target() {
        let tmp = temporary_path(Path::new("runs/a/run.mcap"));
        assert_eq!(tmp, Path::new("runs/a/run.mcap.partial"));
    }
}
