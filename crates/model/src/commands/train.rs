//! `garm train`: one ablation trained on a bundle (the loop is `garm_model::train`).

use anyhow::{Context, Result, bail};
use burn::prelude::Device;
use garm_model::train::{TrainConfig, TrainOptions, train};

use crate::cli::TrainArgs;

/// Trains the run of `args` on `device` and prints where it ended.
pub fn run(args: TrainArgs, device: Device) -> Result<()> {
    let TrainArgs {
        data,
        ablation,
        config,
        out,
        seed,
        pretrained,
        resume,
        stop_after,
        quiet,
    } = args;
    let ablation = ablation.0;
    let mut cfg = TrainConfig::from_file(&config)?;
    if let Some(seed) = seed {
        cfg.seed = seed;
    }
    if let Some(file) = pretrained {
        if !file.is_file() {
            bail!("pretrained weights not found: {}", file.display());
        }
        cfg.pretrained = Some(file.display().to_string());
    }
    let summary = train(&TrainOptions {
        data,
        ablation,
        config: cfg,
        out: out.clone(),
        resume,
        stop_after_epochs: stop_after.map(|n| n as usize),
        device,
        progress: !quiet,
    })
    .with_context(|| format!("training {} failed", ablation.id()))?;
    println!(
        "{}: {} epochs in {:.1} s ({:.1} train img/s) -> {}",
        ablation.id(),
        summary.epochs_done,
        summary.elapsed_secs,
        summary.train_images_per_sec,
        out.display()
    );
    if let Some(m) = summary.final_metrics {
        println!(
            "classification_error={:.4} cls_loc_error={:.4} map_11pt={:.4} map_all={:.4}",
            m.classification_error, m.cls_loc_error, m.map_11pt, m.map_all
        );
    }
    Ok(())
}
