//! `garm ceiling`: the detector's ceiling of each config on a bundle split.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use garm_model::train::TrainConfig;

use super::{split_of, stage_text};
use crate::cli::CeilingArgs;

/// Prints the ceiling of every config of `args` (and writes `--json`).
pub fn run(args: CeilingArgs) -> Result<()> {
    let CeilingArgs {
        data,
        configs,
        split,
        json,
        force,
    } = args;
    if let Some(path) = &json {
        let inputs: Vec<&Path> = configs
            .iter()
            .map(PathBuf::as_path)
            .chain([data.as_path()])
            .collect();
        garm_io::check_output(path, force, &inputs)?;
    }
    let bundle = garm_data::bundle::Bundle::open(&data)?;
    let split = split_of(split);
    let mut ceilings = Vec::new();
    for path in &configs {
        let cfg = TrainConfig::from_file(path)?;
        let profile = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let samples =
            garm_model::ceiling::landmark_samples(&bundle, split, cfg.model.image_size as u32)?;
        let c = garm_model::ceiling::ceiling(&profile, &cfg.model, &samples, &bundle.taxonomy)?
            .with_context(|| format!("no anchor grid in {}", path.display()))?;
        println!(
            "profile={} detector_map={} image_size_px={} grid={} stride_px={:.3} \
             box_px={:.3} images={} map_11pt={:.4} map_all={:.4} cls_loc_error={:.4} \
             duplicates_per_image={:.4}",
            c.profile,
            c.detector_map,
            c.image_size_px,
            c.grid,
            c.stride_px,
            c.box_px,
            c.images,
            c.map_11pt,
            c.map_all,
            c.cls_loc_error,
            c.duplicates_per_image
        );
        ceilings.push(c);
    }
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&serde_json::json!({ "ceilings": ceilings }))?;
        let inputs = [data.as_path()];
        stage_text(&path, &(text + "\n"), force, &inputs)?.commit()?;
    }
    Ok(())
}
