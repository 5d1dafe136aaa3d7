//! `garm-report`: writes the GarmNet report (tables, plots, index.md, index.html) from the
//! MCAP run logs of a runs folder.

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use garm_report::{ReportOptions, generate};

mod cli;

use cli::Args;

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
    garm_io::run_main(run)
}
