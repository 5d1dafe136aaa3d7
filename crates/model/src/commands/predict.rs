//! `garm predict`: a run's predictions on image files (JSON, overlays) or on the camera
//! frames of a robot log (`--mcap`, an annotated copy).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use burn::prelude::Device;
use garm_eval::{EvalSet, GarmentRecord, ImageRecord, LandmarkRecord};
use garm_io::Staged;
use garm_model::predict::{Predictor, read_image};
use garm_model::train::validate::{prediction_record, recorded_taxonomy};
use garm_taxonomy::Taxonomy;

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

/// Image files (or the photos of a `--ctu` tree): the predictions as garm-eval JSON (to
/// `--out` or stdout), overlays, and with `--gt` the tree's ground truth.
fn predict_files(args: PredictArgs, device: Device) -> Result<()> {
    let PredictArgs {
        run,
        images,
        ctu,
        gt,
        out,
        overlay,
        labels,
        decoding,
        format,
        coco_images,
        force,
        ..
    } = args;
    let annotations = match &ctu {
        Some(dir) => Some(ctu_annotations(dir)?),
        None => None,
    };
    let (images, ids) = match &annotations {
        Some(found) => (
            found.iter().map(|a| a.color_image.clone()).collect(),
            found.iter().map(|a| a.id.clone()).collect(),
        ),
        None => {
            let ids = image_ids(&images);
            (images, ids)
        }
    };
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
        .chain(ctu.as_deref())
        .collect();
    // The outputs are checked before the (slow) model load and the first image;
    // one inside another would be replaced by it on commit.
    let outputs: Vec<&Path> = [&out, &overlay, &gt]
        .into_iter()
        .filter_map(|p| p.as_deref())
        .collect();
    if outputs.len() > 1 {
        garm_io::check_distinct(&outputs)?;
    }
    for path in [&out, &gt].into_iter().flatten() {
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
    if let Some(dir) = &ctu
        && let Some(reason) = taxonomy.mismatch(garm_taxonomy::Taxonomy::ctu_ref())
    {
        bail!(
            "run {} was trained on other classes than CTU's ({reason}): --ctu needs a run of \
             CTU's classes {}",
            run.display(),
            dir.display()
        );
    }
    let mut set = EvalSet {
        decoding: Some(decoding.record()),
        images: Vec::new(),
        taxonomy: recorded_taxonomy(taxonomy),
    };
    for (i, (path, id)) in images.iter().zip(ids).enumerate() {
        let image = read_image(path)?;
        let p = predictor.predict(&[&image]).remove(0);
        if let Some(dir) = &overlay_dir {
            let drawn = garm_model::overlay::draw_prediction(&image, &p, taxonomy, labels);
            save_png(&drawn, &dir.path().join(format!("{id}.png")))?;
            if let Some(a) = annotations.as_ref().map(|found| &found[i]) {
                let truth = ground_truth_overlay(&image, a, taxonomy, labels);
                save_png(&truth, &dir.path().join(format!("{id}.gt.png")))?;
            }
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
    let staged_gt = match (&gt, &annotations) {
        (Some(path), Some(found)) => {
            let truth = ground_truth_set(found, taxonomy);
            truth.validate_ground_truth(&path.display().to_string())?;
            let text = serde_json::to_string_pretty(&truth)? + "\n";
            Some(stage_text(path, &text, force, &inputs)?)
        }
        _ => None,
    };
    if let Some(dir) = overlay_dir {
        let dir = dir.commit()?;
        eprintln!("{} overlays -> {}", images.len(), dir.display());
    }
    if let Some(staged) = staged_gt {
        staged.commit()?;
    }
    match staged_out {
        Some(staged) => {
            staged.commit()?;
        }
        None => println!("{json}"),
    }
    Ok(())
}

fn save_png(picture: &image::RgbImage, file: &Path) -> Result<()> {
    picture
        .save_with_format(file, image::ImageFormat::Png)
        .with_context(|| format!("cannot write {}", file.display()))
}

/// The annotated samples of the CTU tree `dir`, sorted by path; ids must be unique.
fn ctu_annotations(dir: &Path) -> Result<Vec<garm_data::ctu::Annotation>> {
    let files = garm_data::ctu::discover(dir)?;
    if let Some((i, first)) = garm_data::ctu::duplicate_ids(&files).into_iter().next() {
        bail!(
            "sample id {} appears twice, in {} and {}",
            files[i].id,
            first.display(),
            files[i].path.display()
        );
    }
    files
        .iter()
        .map(|f| garm_data::ctu::load_annotation(f).map_err(anyhow::Error::from))
        .collect()
}

/// The ground truth of `found` in each photo's pixels: the class, the box spanning the
/// landmarks (`garm_data::sample::box_of`, as the import makes it) and every landmark.
fn ground_truth_set(found: &[garm_data::ctu::Annotation], taxonomy: &Taxonomy) -> EvalSet {
    let name = |id: Option<&str>| id.unwrap_or("?").to_string();
    EvalSet {
        decoding: None,
        taxonomy: recorded_taxonomy(taxonomy),
        images: found
            .iter()
            .map(|a| ImageRecord {
                id: a.id.clone(),
                width_px: Some(f64::from(a.width_px)),
                height_px: Some(f64::from(a.height_px)),
                garment: Some(GarmentRecord {
                    class: name(taxonomy.garment_name(a.garment_id)),
                    r#box: garm_data::sample::box_of(&a.landmarks)
                        .unwrap_or([0.0; 4])
                        .map(f64::from),
                    score: None,
                }),
                landmarks: a
                    .landmarks
                    .iter()
                    .map(|l| LandmarkRecord {
                        class: name(taxonomy.landmark_name(l.landmark_id)),
                        x: f64::from(l.x_px),
                        y: f64::from(l.y_px),
                        score: None,
                    })
                    .collect(),
            })
            .collect(),
    }
}

/// The photo with its ground truth drawn as `garm-data show` draws a sample.
fn ground_truth_overlay(
    image: &image::RgbImage,
    a: &garm_data::ctu::Annotation,
    taxonomy: &Taxonomy,
    labels: garm_layout::Labels,
) -> image::RgbImage {
    let b = garm_data::sample::box_of(&a.landmarks).unwrap_or([0.0; 4]);
    let [x1, y1, x2, y2] = b.map(|v| v.round() as i64);
    let n = a.landmarks.len();
    let caption = format!(
        "{} (ground truth), box {x1},{y1} - {x2},{y2} px, {n} landmark{}",
        taxonomy.garment_name(a.garment_id).unwrap_or("?"),
        if n == 1 { "" } else { "s" }
    );
    garm_data::overlay::draw_overlay(image, &a.landmarks, taxonomy, b, &caption, labels)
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
