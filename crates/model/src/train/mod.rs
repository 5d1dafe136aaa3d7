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

pub use config::{Ablation, LrSchedule, OptimizerConfig, TrainAugment, TrainConfig};

/// The run folder's copy of the bundle's taxonomy (`RUN/taxonomy.json`), and the run
/// log's attachment of the same name: the classes the run's ids mean.
pub const TAXONOMY_FILE: &str = "taxonomy.json";
pub use trainer::{TrainOptions, TrainSummary, train};
