//! The command line of `garm-report`: clap's types, whose doc comments are the `--help`
//! text.

use std::path::PathBuf;

use clap::Parser;

/// Regenerates the GarmNet paper's Table 1, appendix table and plots from run logs
/// (DIR/*/run.mcap), with the paper's numbers beside ours.
#[derive(Debug, Parser)]
#[command(name = "garm-report", version)]
pub struct Args {
    /// Folder of run folders, each holding one run.mcap.
    #[arg(long, value_name = "DIR")]
    pub runs: PathBuf,
    /// Output folder [default: RUNS/report].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into a non-empty output folder, overwriting the report's files (other files
    /// there are left alone; never a run folder or the runs folder itself).
    #[arg(long)]
    pub force: bool,
    /// Most validation samples (columns) in val_grid.png (1..=64).
    #[arg(long, value_name = "N", default_value_t = 6,
          value_parser = clap::value_parser!(u32).range(1..=64))]
    pub grid_samples: u32,
}
