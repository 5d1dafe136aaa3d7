//! `garm-eval`: scores a prediction file against a ground-truth file and prints the
//! metrics as tables or, with `--json`, as one JSON object.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use garm_eval::{EvalConfig, EvalSet, evaluate, table};

/// Score garment and landmark predictions against ground truth (GarmNet metrics:
/// classification error, classification+localization error, landmark AP/mAP, PCK).
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Ground-truth JSON file ({"images": [{"id", "garment", "landmarks"}]}).
    #[arg(long)]
    gt: PathBuf,
    /// Prediction JSON file, same shape, with scores.
    #[arg(long)]
    pred: PathBuf,
    /// Side in pixels of the square that stands for a landmark when matching: a finite
    /// number > 0 (up to 1e6).
    #[arg(long, default_value_t = 26.0)]
    landmark_box: f64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    json: bool,
}

fn run(args: &Args) -> anyhow::Result<String> {
    let gt = EvalSet::from_json_file(&args.gt).context("cannot load the ground truth")?;
    gt.validate_ground_truth(&args.gt.display().to_string())?;
    let pred = EvalSet::from_json_file(&args.pred).context("cannot load the predictions")?;
    pred.validate_predictions(&gt, &args.pred.display().to_string())?;
    let config = EvalConfig {
        landmark_box: args.landmark_box,
        ..EvalConfig::paper()
    };
    let metrics = evaluate(&gt, &pred, &config)?;
    Ok(if args.json {
        serde_json::to_string_pretty(&metrics)? + "\n"
    } else {
        table::render(&metrics)
    })
}

fn main() -> ExitCode {
    // garm-eval writes nothing but stdout; installed for the house rule that every binary
    // handles Ctrl-C the same way (exit 130).
    garm_io::interrupt::install();
    restore_default_sigpipe();
    let args = Args::parse();
    match run(&args) {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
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
