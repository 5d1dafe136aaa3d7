//! A streaming reader of any MCAP file (a ROS 2 bag, a Foxglove recording, a run log):
//! one message at a time with its channel, in file order, tolerating a file cut short.
//!
//! A chunk's CRC is verified before any of its messages is returned, so a message never
//! comes from a damaged chunk. Reading stops at the first damaged record; [`InputEnd`]
//! then says whether the file was cut short (a recording that was killed: what came
//! before is sound) or damaged (a CRC mismatch, an unsupported compression, a record
//! longer than the limit, an unparsable record), what is wrong and where.

use std::collections::HashMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::RobotLogError;
use crate::reader::{ChannelInfo, SchemaInfo};

/// One message as stored.
#[derive(Debug, Clone)]
pub struct RobotMessage {
    /// Its channel (topic, encodings, metadata, schema).
    pub channel: Arc<ChannelInfo>,
    /// The channel id in the input file.
    pub channel_id: u16,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// Log time, nanoseconds.
    pub log_time_ns: u64,
    /// Publish time, nanoseconds.
    pub publish_time_ns: u64,
    /// The serialised message.
    pub data: Vec<u8>,
}

/// How reading ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InputEnd {
    /// The file does not end with a complete MCAP footer: a recording cut short.
    pub truncated: bool,
    /// Why reading stopped early, when `truncated`.
    pub stop_reason: Option<String>,
    /// What is damaged, when reading stopped at a damaged record rather than at the end of
    /// the bytes (then `truncated` is set too and `stop_reason` says the same).
    pub damage: Option<String>,
    /// Bytes of the input consumed when reading stopped.
    pub bytes_read: u64,
    /// Messages read (all topics).
    pub messages: u64,
    /// Log time of the last message read, nanoseconds.
    pub last_log_time_ns: Option<u64>,
}

/// Largest record accepted (a 4K RGBA frame is 33 MB).
const MAX_RECORD_BYTES: usize = 1 << 30;
/// Bytes read from the file per request at most.
const READ_BYTES: usize = 1 << 20;

/// See the module docs.
pub struct RobotLogReader {
    file: File,
    path: PathBuf,
    reader: LinearReader,
    schemas: HashMap<u16, SchemaInfo>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    in_summary: bool,
    end: InputEnd,
    done: bool,
}

impl std::fmt::Debug for RobotLogReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotLogReader")
            .field("path", &self.path)
            .field("end", &self.end)
            .finish()
    }
}

impl RobotLogReader {
    /// Opens `path`; fails if it cannot be read or does not start like an MCAP file.
    pub fn open(path: &Path) -> Result<Self, RobotLogError> {
        let mut file = File::open(path).map_err(|e| RobotLogError::io("open", path, e))?;
        let mut magic = [0u8; 8];
        let n = read_full(&mut file, &mut magic).map_err(|e| RobotLogError::io("read", path, e))?;
        if n < magic.len() || magic != *mcap::MAGIC {
            return Err(RobotLogError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        std::io::Seek::rewind(&mut file).map_err(|e| RobotLogError::io("rewind", path, e))?;
        let options = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES);
        Ok(Self {
            file,
            path: path.to_path_buf(),
            reader: LinearReader::new_with_options(options),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            in_summary: false,
            end: InputEnd::default(),
            done: false,
        })
    }

    /// How reading ended (complete once [`Self::next_message`] returned `None`).
    pub fn end(&self) -> &InputEnd {
        &self.end
    }

    /// Every channel seen so far, by input id.
    pub fn channels(&self) -> &HashMap<u16, Arc<ChannelInfo>> {
        &self.channels
    }

    /// The next message, `None` at the end of the file or at the first damaged record (then
    /// [`InputEnd::truncated`] is set). Only a failing read of the file is an error.
    pub fn next_message(&mut self) -> Result<Option<RobotMessage>, RobotLogError> {
        while !self.done {
            let Some(event) = self.reader.next_event() else {
                self.done = true;
                break;
            };
            match event {
                Err(e) => self.damaged(describe_damage(&e)),
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let n = n.min(READ_BYTES);
                    let buf = self.reader.insert(n);
                    let got = read_full(&mut self.file, buf)
                        .map_err(|e| RobotLogError::io("read", &self.path, e))?;
                    self.reader.notify_read(got);
                    self.end.bytes_read += got as u64;
                    if got == 0 {
                        // The reader asked for more than the file has: cut short.
                        self.stop("the file ends inside a record".into());
                    }
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(record) => record,
                        Err(e) => {
                            self.damaged(format!(
                                "a record of opcode {opcode:#04x} cannot be parsed ({e})"
                            ));
                            continue;
                        }
                    };
                    let message = record_message(
                        record,
                        &mut self.schemas,
                        &mut self.channels,
                        &mut self.in_summary,
                    );
                    if let Some(message) = message {
                        self.end.messages += 1;
                        self.end.last_log_time_ns = Some(message.log_time_ns);
                        return Ok(Some(message));
                    }
                }
            }
        }
        Ok(None)
    }

    fn stop(&mut self, reason: String) {
        self.end.truncated = true;
        self.end.stop_reason = Some(reason);
        self.done = true;
    }

    fn damaged(&mut self, what: String) {
        self.end.damage = Some(what.clone());
        self.stop(what);
    }
}

impl InputEnd {
    /// Where reading stopped, for messages: `in the first B bytes, after M messages (the
    /// last at log time T ns)`.
    pub fn position(&self) -> String {
        format!(
            "in the first {} bytes, after {} messages{}",
            self.bytes_read,
            self.messages,
            self.last_log_time_ns
                .map_or(String::new(), |t| format!(" (the last at log time {t} ns)"))
        )
    }
}

/// What a reader error says about the file, in this crate's words.
fn describe_damage(e: &mcap::McapError) -> String {
    use mcap::McapError as E;
    match e {
        E::BadChunkCrc { saved, calculated } => format!(
            "a chunk's crc does not match its records (stored {saved:08x}, computed \
             {calculated:08x}): none of its messages is used"
        ),
        E::BadDataCrc { saved, calculated } => format!(
            "the data section's crc does not match (stored {saved:08x}, computed {calculated:08x})"
        ),
        E::BadSummaryCrc { saved, calculated } => format!(
            "the summary section's crc does not match (stored {saved:08x}, computed \
             {calculated:08x})"
        ),
        E::UnsupportedCompression(name) => {
            format!(
                "a chunk is compressed with `{name}`, which this build cannot read (zstd or none)"
            )
        }
        E::RecordTooLarge { opcode, len } => format!(
            "a record of opcode {opcode:#04x} declares {len} bytes, over the limit of \
             {MAX_RECORD_BYTES} bytes"
        ),
        E::ChunkTooLarge(len) => {
            format!("a chunk declares {len} bytes, over the limit of {MAX_RECORD_BYTES} bytes")
        }
        other => format!("a damaged record ({other})"),
    }
}

/// Tracks schemas and channels; returns the message a record holds, if any.
fn record_message(
    record: Record<'_>,
    schemas: &mut HashMap<u16, SchemaInfo>,
    channels: &mut HashMap<u16, Arc<ChannelInfo>>,
    in_summary: &mut bool,
) -> Option<RobotMessage> {
    match record {
        Record::Schema { .. } | Record::Channel(_) if *in_summary => None,
        Record::Schema { header, data } => {
            schemas.insert(
                header.id,
                SchemaInfo {
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                },
            );
            None
        }
        Record::Channel(c) => {
            let schema = schemas.get(&c.schema_id).cloned();
            channels.insert(
                c.id,
                Arc::new(ChannelInfo {
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                    schema,
                }),
            );
            None
        }
        Record::Message { header, data } => {
            let channel = channels.get(&header.channel_id)?.clone();
            Some(RobotMessage {
                channel,
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                data: data.into_owned(),
            })
        }
        Record::DataEnd(_) => {
            *in_summary = true;
            None
        }
        _ => None,
    }
}

fn read_full(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match file.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}
