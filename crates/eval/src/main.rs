//! `garm-eval`: scores a prediction file against a ground-truth file and prints the
//! metrics as tables or, with `--json`, as one JSON object.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use garm_eval::original::{AnchorSet, OriginalMetrics, cls_loc_error, original_map};
use garm_eval::{EvalConfig, EvalSet, evaluate, table};

/// How the predictions are scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Protocol {
    /// Pascal VOC matching of decoded landmarks, corner IoU of garment boxes (ours).
    Voc,
    /// As the GarmNet authors' code scored the paper's tables (crate README, "The
    /// original protocol"); its mAP needs --anchors.
    Original,
}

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
    /// `voc` (the default) or `original`: classification+localization error and, with
    /// --anchors, the landmark mAP computed as the original code computed the paper's
    /// numbers. Coordinates must be in the 224-px paper frame (as `garm export` writes).
    #[arg(long, value_enum, default_value = "voc")]
    protocol: Protocol,
    /// Per-anchor predictions for the original mAP (`garm export --anchors`; format in
    /// the crate README). Only with --protocol original.
    #[arg(long)]
    anchors: Option<PathBuf>,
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
    if args.protocol == Protocol::Original {
        return run_original(args, &gt, &pred, metrics.classification_error);
    }
    if args.anchors.is_some() {
        anyhow::bail!("--anchors is only read with --protocol original");
    }
    Ok(if args.json {
        serde_json::to_string_pretty(&metrics)? + "\n"
    } else {
        table::render(&metrics)
    })
}

fn run_original(
    args: &Args,
    gt: &EvalSet,
    pred: &EvalSet,
    classification_error: f64,
) -> anyhow::Result<String> {
    let map = match &args.anchors {
        Some(path) => {
            let anchors = AnchorSet::from_json_file(path).context("cannot load the anchors")?;
            Some(original_map(gt, &anchors, &path.display().to_string())?)
        }
        None => None,
    };
    let metrics = OriginalMetrics {
        protocol: "original".into(),
        images: gt.images.len(),
        classification_error,
        cls_loc_error: cls_loc_error(gt, pred),
        map: map.as_ref().map(|m| m.map),
        ap: map.as_ref().map(|m| m.ap_by_name()).unwrap_or_default(),
    };
    if args.json {
        return Ok(serde_json::to_string_pretty(&metrics)? + "\n");
    }
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    let mut text = format!(
        "scored as the original code ({} images)\nclassification error           {}\nclassification+localization    {}\n",
        metrics.images,
        pct(metrics.classification_error),
        pct(metrics.cls_loc_error)
    );
    match metrics.map {
        Some(m) => {
            text += &format!("landmark mAP (all 27 classes)  {}\n", pct(m));
            for (name, ap) in &metrics.ap {
                text += &format!("  {name:<22} {}\n", pct(*ap));
            }
        }
        None => text += "landmark mAP                   (needs --anchors)\n",
    }
    Ok(text)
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
