//! `garm-report`: writes the GarmNet report (tables, plots, index.md, index.html) from the
//! MCAP run logs of a runs folder.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use garm_report::{ReportOptions, generate};

/// Regenerates the GarmNet paper's Table 1, appendix table and plots from run logs
/// (DIR/*/run.mcap), with the paper's numbers beside ours.
#[derive(Debug, Parser)]
#[command(name = "garm-report", version)]
struct Args {
    /// Folder of run folders, each holding one run.mcap.
    #[arg(long, value_name = "DIR")]
    runs: PathBuf,
    /// Output folder [default: RUNS/report].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write into a non-empty output folder, overwriting the report's files (other files
    /// there are left alone; never a run folder or the runs folder itself).
    #[arg(long)]
    force: bool,
    /// Most validation samples (columns) in val_grid.png (1..=64).
    #[arg(long, value_name = "N", default_value_t = 6,
          value_parser = clap::value_parser!(u32).range(1..=64))]
    grid_samples: u32,
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let out = args.out.unwrap_or_else(|| args.runs.join("report"));
    let options = ReportOptions {
        force: args.force,
        grid_samples: args.grid_samples as usize,
    };
    let summary = generate(&args.runs, &out, &options).with_context(|| {
        format!(
            "cannot write the report of {} into {}",
            args.runs.display(),
            out.display()
        )
    })?;
    for warning in &summary.warnings {
        eprintln!("warning: {warning}");
    }
    println!(
        "report of {} runs written to {} ({} files)",
        summary.runs.len(),
        summary.out_dir.display(),
        summary.files.len()
    );
    for (name, ablation, seed, epochs) in &summary.runs {
        println!("  {name}: {ablation}, seed {seed}, {epochs} epochs");
    }
    Ok(())
}

fn main() -> ExitCode {
    // First, before any thread exists: Ctrl-C removes the staged report folder.
    garm_io::interrupt::install();
    restore_default_sigpipe();
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A failure caused by Ctrl-C removing the output: exit 130, quietly.
            garm_io::interrupt::exit_if_interrupted();
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Dies quietly on a closed pipe (`garm ... | head`), as command-line tools do, instead of
/// panicking in `println!`: Rust ignores SIGPIPE by default.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
