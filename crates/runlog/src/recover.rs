//! Rewrites a cut run log (no summary, no footer) into a complete, indexed MCAP file.

use std::fs::{self, File};
use std::path::Path;

use crate::error::{Result, RunLogError};
use crate::reader::RunLog;
use crate::writer::{RunLogWriter, temporary_path};

/// What [`recover`] found and wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecoverReport {
    /// Whether the input was cut short (false: it was complete and is copied as is).
    pub input_truncated: bool,
    /// Why reading the input stopped, when it was cut short.
    pub stop_reason: Option<String>,
    /// Messages written.
    pub messages: usize,
    /// Metadata records written.
    pub metadata: usize,
    /// Attachments written.
    pub attachments: usize,
    /// The last finished epoch of the recovered log.
    pub epochs_done: Option<u32>,
    /// Reader warnings about the input.
    pub warnings: Vec<String>,
}

/// Reads `input` tolerantly and writes every complete record into `output`, a complete MCAP
/// with summary and footer (channels, schemas, times and payloads unchanged).
///
/// Refuses an existing `output`; writes `output.partial` first and renames it, so `output`
/// only ever appears complete. An input with nothing to recover (an empty file, or one
/// without a complete MCAP header record after the magic) is an error
/// ([`RunLogError::NothingToRecover`]), not an empty "recovered" log.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport> {
    if output.exists() {
        return Err(RunLogError::OutputExists {
            path: output.into(),
        });
    }
    let log = RunLog::read(input)?;
    if !log.has_header {
        let empty = std::fs::metadata(input)
            .map(|m| m.len() == 0)
            .unwrap_or(false);
        return Err(RunLogError::NothingToRecover {
            reason: if empty {
                "the file is empty"
            } else {
                "the file has no mcap header record"
            },
            path: input.into(),
        });
    }
    let tmp = temporary_path(output);
    let file = File::create(&tmp).map_err(|e| RunLogError::io("create", &tmp, e))?;
    let mut w = RunLogWriter::from_file(file, &tmp)?;
    w.copy_records(&log)?;
    w.register_known_channels()?;
    w.copy_messages(log.messages.iter())?;
    w.finish()?;
    if output.exists() {
        return Err(RunLogError::OutputExists {
            path: output.into(),
        });
    }
    fs::rename(&tmp, output).map_err(|e| RunLogError::io("rename recovered log to", output, e))?;
    Ok(RecoverReport {
        input_truncated: log.truncated,
        stop_reason: log.stop_reason.clone(),
        messages: log.messages.len(),
        metadata: log.metadata.len(),
        attachments: log.attachments.len(),
        epochs_done: log.epochs_done(),
        warnings: log.warnings,
    })
}
