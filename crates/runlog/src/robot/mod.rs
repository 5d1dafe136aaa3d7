//! Robot recordings: camera frames read from any MCAP file (ROS 2 bags included), and an
//! annotated copy with GarmNet's predictions that Foxglove or Lichtblick overlay on the
//! images. `garm predict --mcap` drives it; see the crate README's "Robot logs" section.

pub mod cdr;
pub mod frame;
pub mod read;
pub mod write;

use std::path::PathBuf;

pub use frame::{EncodedFormat, Frame, FrameError, ImageSchema, Pixels, RawEncoding};
pub use read::{InputEnd, RobotLogReader, RobotMessage};
pub use write::{AnnotatedLogWriter, FramePrediction};

/// Errors of reading or writing robot logs.
#[derive(Debug, thiserror::Error)]
pub enum RobotLogError {
    /// A file-system operation failed.
    #[error("cannot {action} {}", path.display())]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The input does not start with the MCAP magic.
    #[error("not an mcap file (bad magic bytes) {}", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The MCAP writer failed.
    #[error("cannot write mcap data to {}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: mcap::McapError,
    },
}

impl RobotLogError {
    fn io(action: &'static str, path: &std::path::Path, source: std::io::Error) -> Self {
        RobotLogError::Io {
            action,
            path: path.to_path_buf(),
            source,
        }
    }
}
