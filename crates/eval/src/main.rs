//! `garm-eval`: scores a prediction file against a ground-truth file and prints the
//! metrics as tables or, with `--json`, as one JSON object.

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use garm_eval::original::{AnchorSet, OriginalMetrics, cls_loc_error, original_map};
use garm_eval::pck::PckRule;
use garm_eval::{EvalConfig, EvalSet, evaluate, table};

mod cli;

use cli::{Args, Protocol};

fn run(args: &Args) -> anyhow::Result<String> {
    let gt = EvalSet::from_json_file(&args.gt).context("cannot load the ground truth")?;
    gt.validate_ground_truth(&args.gt.display().to_string())?;
    let pred = EvalSet::from_json_file(&args.pred).context("cannot load the predictions")?;
    pred.validate_predictions(&gt, &args.pred.display().to_string())?;
    let config = EvalConfig {
        landmark_box: args.landmark_box,
        pck_rule: PckRule {
            matching: args.pck_match.matching(),
            exclude: args.pck_exclude.clone(),
        },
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
        table::render(&metrics, gt.taxonomy())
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
        ap: map
            .as_ref()
            .map(|m| m.ap_by_name(gt.taxonomy()))
            .unwrap_or_default(),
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
    // garm-eval writes nothing but stdout; it shares every binary's main (Ctrl-C: exit 130).
    garm_io::run_main(|| {
        let text = run(&Args::parse())?;
        print!("{text}");
        anyhow::Ok(())
    })
}
