//! The error type of every fallible operation of this crate.

use std::path::PathBuf;

/// Everything that can go wrong while writing, reading or rewriting a run log.
///
/// A truncated file is *not* an error for the reader: [`crate::RunLog::read`] reports it
/// through [`crate::RunLog::truncated`].
#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    /// A file-system operation failed.
    #[error("cannot {action} {path}")]
    Io {
        /// What was being done, e.g. `create run log`.
        action: &'static str,
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed (usually an I/O error underneath).
    #[error("cannot write mcap data to {path}")]
    Mcap {
        /// The file being written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: mcap::McapError,
    },
    /// A message could not be serialised to JSON.
    #[error("cannot encode a message for topic {topic} as json")]
    Encode {
        /// The topic the message was meant for.
        topic: &'static str,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// The data does not start with the MCAP magic bytes.
    #[error("not an mcap file (bad magic bytes) {origin}")]
    NotMcap {
        /// The file path, or `in-memory data`.
        origin: String,
    },
    /// The output file exists already; this crate never overwrites a file silently.
    #[error("refusing to overwrite existing file {path}")]
    OutputExists {
        /// The file that exists.
        path: PathBuf,
    },
    /// [`crate::recover()`] was given a file with nothing to recover: empty, or
    /// without a complete MCAP header record.
    #[error("nothing to recover: {reason} {path}")]
    NothingToRecover {
        /// `the file is empty`, `the file has no mcap header record`.
        reason: &'static str,
        /// The input file.
        path: PathBuf,
    },
    /// An entry of [`crate::RunMeta::extra`] uses a key the `run` record reserves.
    #[error("run metadata key {key:?} is reserved and cannot be set through `extra`")]
    ReservedMetadataKey {
        /// The offending key.
        key: String,
    },
    /// A metadata record that must exist is absent.
    #[error("metadata record {name:?} is missing from the run log")]
    MissingMetadata {
        /// The record name, e.g. `run`.
        name: &'static str,
    },
    /// A metadata record lacks a required key.
    #[error("metadata record {record:?} has no key {key:?}")]
    MissingMetadataKey {
        /// The record name.
        record: String,
        /// The missing key.
        key: &'static str,
    },
    /// A metadata value does not parse as the expected type.
    #[error(
        "metadata record {record:?} key {key:?} has an invalid value {value:?}: expected {expected}"
    )]
    BadMetadataValue {
        /// The record name.
        record: String,
        /// The key.
        key: &'static str,
        /// The value found.
        value: String,
        /// What was expected, e.g. `an unsigned integer`.
        expected: &'static str,
    },
}

/// Result alias of this crate.
pub type Result<T, E = RunLogError> = std::result::Result<T, E>;

impl RunLogError {
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Self {
        Self::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
