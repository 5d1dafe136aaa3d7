//! Training: the run configuration, the in-memory data, checkpoints, validation and the
//! loop that writes the MCAP run log.

pub mod checkpoint;
pub mod config;
pub mod data;
pub mod json_leaves;
pub mod limits;
pub mod memory;
pub mod messages;
mod preflight;
mod run_folder;
mod step;
pub mod trainer;
pub mod validate;

pub use config::{Ablation, LrSchedule, OptimizerConfig, TrainConfig};
pub use trainer::{TrainOptions, TrainSummary, train};
