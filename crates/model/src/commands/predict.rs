//! `garm predict`: a run's predictions on image files (JSON, overlays) or on the camera
//! frames of a robot log (`--mcap`, an annotated copy).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::prelude::Device;
use garm_eval::EvalSet;
use garm_io::Staged;
use garm_model::predict::{Predictor, read_image};
use garm_model::train::validate::{prediction_record, recorded_taxonomy};

use super::{coco_result, stage_text};
use crate::cli::{DecodeArg, PredictArgs, PredictFormat};

/// Predicts with the run of `args` on its images, or on its `--mcap` log's frames.
pub fn run(args: PredictArgs, device: Device) -> Result<()> {
    match args.mcap.clone() {
        Some(input) => predict_mcap(args, input, device),
        None => predict_files(args, device),
    }
}

/// `--mcap IN --out OUT`: the frames of `input` predicted in batches, the annotated copy
/// staged and committed.
fn predict_mcap(args: PredictArgs, input: PathBuf, device: Device) -> Result<()> {
    let PredictArgs {
        run,
        images,
        out,
        overlay,
        topics,
        skip_unsupported,
        batch,
        decoding,
        labels,
        quiet,
        force,
        ..
    } = args;
    let out = out.context("--mcap needs --out OUT.mcap")?;
    let staged = Staged::file(&out, force, &[input.as_path(), run.as_path()])?;
    debug_assert!(images.is_empty() && overlay.is_none());
    let mut predictor = Predictor::load(&run, &device)
        .with_context(|| format!("cannot load run {}", run.display()))?;
    predictor.selection = decoding.selection(1.0);
    let summary = garm_model::robotlog::predict_mcap(
        &predictor,
        &garm_model::robotlog::McapPredictOptions {
            input: input.clone(),
            output: staged.path().to_path_buf(),
            topics,
            skip_unsupported,
            batch: batch as usize,
            labels,
            progress: !quiet,
        },
    )?;
    staged.commit()?;
    for (topic, n) in &summary.frames {
        println!("{topic}: {n} frames annotated");
    }
    for (what, n) in &summary.skipped {
        println!("skipped {n} messages on {what}");
    }
    if summary.end.truncated {
        println!(
            "input ended early after {} bytes and {} messages (last log time {} ns): {}",
            summary.end.bytes_read,
            summary.end.messages,
            summary
                .end
                .last_log_time_ns
                .map_or("-".to_string(), |t| t.to_string()),
            summary.end.stop_reason.as_deref().unwrap_or("cut short")
        );
    }
    println!(
        "{} frames in {:.2} s ({:.1} frames/s) -> {}",
        summary.total_frames(),
        summary.elapsed_secs,
        summary.total_frames() as f64 / summary.elapsed_secs.max(1e-9),
        out.display()
    );
    Ok(())
}

/// Image files: the predictions as garm-eval JSON (to `--out` or stdout), and overlays.
fn predict_files(args: PredictArgs, device: Device) -> Result<()> {
    let PredictArgs {
        run,
        images,
        out,
        overlay,
        labels,
        decoding,
        format,
        coco_images,
        force,
        ..
    } = args;
    if format == PredictFormat::Coco && decoding.decode != DecodeArg::PerClass {
        bail!("--format coco holds one point per keypoint: add --decode per-class");
    }
    if coco_images.is_some() && format != PredictFormat::Coco {
        bail!("--coco-images is for --format coco");
    }
    let coco_ids = match &coco_images {
        Some(file) => Some(coco_image_ids(file, &images)?),
        None => None,
    };
    let inputs: Vec<&Path> = images
        .iter()
        .map(PathBuf::as_path)
        .chain([run.as_path()])
        .collect();
    // Both outputs are checked before the (slow) model load and the first image;
    // one inside the other would be replaced by it on commit.
    if let (Some(path), Some(dir)) = (&out, &overlay) {
        garm_io::check_distinct(&[path, dir])?;
    }
    if let Some(path) = &out {
        garm_io::check_output(path, force, &inputs)?;
    }
    let overlay_dir = match &overlay {
        Some(dir) => Some(Staged::dir(dir, force, &inputs)?),
        None => None,
    };
    let mut predictor = Predictor::load(&run, &device)
        .with_context(|| format!("cannot load run {}", run.display()))?;
    predictor.selection = decoding.selection(1.0);
    let taxonomy = &predictor.taxonomy;
    let mut set = EvalSet {
        decoding: Some(decoding.record()),
        images: Vec::new(),
        taxonomy: recorded_taxonomy(taxonomy),
    };
    for (path, id) in images.iter().zip(image_ids(&images)) {
        let image = read_image(path)?;
        let p = predictor.predict(&[&image]).remove(0);
        if let Some(dir) = &overlay_dir {
            let drawn = garm_model::overlay::draw_prediction(&image, &p, taxonomy, labels);
            let file = dir.path().join(format!("{id}.png"));
            drawn
                .save_with_format(&file, image::ImageFormat::Png)
                .with_context(|| format!("cannot write {}", file.display()))?;
        }
        let frame_px = (f64::from(image.width()), f64::from(image.height()));
        set.images
            .push(prediction_record(&id, &p, 1.0, frame_px, taxonomy));
    }
    let json = match format {
        PredictFormat::Json => serde_json::to_string_pretty(&set)?,
        PredictFormat::Coco => {
            let results = set
                .images
                .iter()
                .zip(&images)
                .enumerate()
                .map(|(i, (record, path))| {
                    let image_id = coco_ids.as_ref().map_or(i as u64 + 1, |ids| ids[i]);
                    coco_result(taxonomy, image_id, record)
                        .with_context(|| format!("cannot write {} as COCO", path.display()))
                })
                .collect::<Result<Vec<_>>>()?;
            serde_json::to_string_pretty(&results)?
        }
    };
    let staged_out = match &out {
        Some(path) => Some(stage_text(path, &(json.clone() + "\n"), force, &inputs)?),
        None => None,
    };
    if let Some(dir) = overlay_dir {
        let dir = dir.commit()?;
        eprintln!("{} overlays -> {}", images.len(), dir.display());
    }
    match staged_out {
        Some(staged) => {
            staged.commit()?;
        }
        None => println!("{json}"),
    }
    Ok(())
}

/// The `image_id` of each image in `file`'s `images`, matched by file name.
fn coco_image_ids(file: &Path, images: &[PathBuf]) -> Result<Vec<u64>> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let coco: CocoImages = serde_json::from_str(&text).with_context(|| {
        format!(
            "not a COCO file with images[].id and file_name {}",
            file.display()
        )
    })?;
    images
        .iter()
        .map(|path| {
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
            coco.images
                .iter()
                .find(|i| Some(&i.file_name) == name.as_ref())
                .map(|i| i.id)
                .with_context(|| {
                    format!(
                        "no image named {} in {}",
                        name.as_deref().unwrap_or("?"),
                        file.display()
                    )
                })
        })
        .collect()
}

/// The part of a COCO file that names its images.
#[derive(serde::Deserialize)]
struct CocoImages {
    images: Vec<CocoImageName>,
}

#[derive(serde::Deserialize)]
struct CocoImageName {
    id: u64,
    file_name: String,
}

/// Prediction ids: the file stem, or for stems that collide the path without its
/// extension, separators as `_` (and a `-N` suffix if even those collide).
fn image_ids(images: &[PathBuf]) -> Vec<String> {
    let stem = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| p.display().to_string())
    };
    let stems: Vec<String> = images.iter().map(|p| stem(p)).collect();
    let mut ids: Vec<String> = images
        .iter()
        .zip(&stems)
        .map(|(path, s)| {
            if stems.iter().filter(|t| *t == s).count() == 1 {
                return s.clone();
            }
            let no_ext = path.with_extension("");
            no_ext
                .components()
                .filter_map(|c| match c {
                    std::path::Component::Normal(n) => Some(n.to_string_lossy().into_owned()),
                    _ => None,
                })
                .collect::<Vec<_>>()
                .join("_")
        })
        .collect();
    let snapshot = ids.clone();
    for (i, id) in ids.iter_mut().enumerate() {
        if snapshot.iter().filter(|t| *t == id).count() > 1 {
            *id = format!("{id}-{}", i + 1);
        }
    }
    ids
}
