//! `garm export`: the ground truth, predictions and (optionally) per-anchor predictions of
//! a bundle split, in the paper frame, for `garm-eval`.

use anyhow::{Context, Result, bail};
use burn::prelude::Device;
use garm_model::predict::Predictor;
use garm_model::train::validate::{ground_truth_set, predict_samples, prediction_set};

use super::{coco_result, split_of, stage_text};
use crate::cli::{DecodeArg, ExportArgs, PredictFormat};

/// Writes the files of `args` (all checked before the model is loaded).
pub fn run(args: ExportArgs, device: Device) -> Result<()> {
    let ExportArgs {
        run,
        data,
        split,
        gt,
        pred,
        anchors,
        decoding,
        format,
        force,
    } = args;
    if format == PredictFormat::Coco && decoding.decode != DecodeArg::PerClass {
        bail!("--format coco holds one point per keypoint: add --decode per-class");
    }
    let mut outputs = vec![gt.as_path(), pred.as_path()];
    outputs.extend(anchors.as_deref());
    garm_io::check_distinct(&outputs)?;
    let inputs = [run.as_path(), data.as_path()];
    for output in &outputs {
        garm_io::check_output(output, force, &inputs)?;
    }
    let predictor = Predictor::load(&run, &device)
        .with_context(|| format!("cannot load run {}", run.display()))?;
    let bundle = garm_data::bundle::Bundle::open(&data)?;
    if let Some(reason) = predictor.taxonomy.mismatch(&bundle.taxonomy) {
        bail!(
            "run {} was trained on other classes than bundle {} has ({reason}); export a \
             bundle of the run's taxonomy",
            run.display(),
            data.display()
        );
    }
    let split = split_of(split);
    let size = predictor.config.model.image_size;
    let samples = garm_model::train::data::load_split(&bundle, split, size as u32)?;
    let mut predictions = predict_samples(
        &predictor.model,
        &samples,
        &predictor.grid,
        predictor.decode_options(),
        predictor.config.batch_size,
        &device,
    );
    // The least distance is given in the paper frame; the predictions are in input pixels.
    let selection = decoding.selection(size as f32 / garm_model::train::validate::PAPER_FRAME_PX);
    for p in &mut predictions {
        selection.apply(p, &predictor.taxonomy);
    }
    let taxonomy = &predictor.taxonomy;
    let mut pred_set = prediction_set(&samples, &predictions, size as f32, taxonomy);
    pred_set.decoding = Some(decoding.record());
    let gt_set = ground_truth_set(&samples, size as f32, taxonomy);
    let (gt_text, pred_text) = match format {
        PredictFormat::Json => (
            serde_json::to_string_pretty(&gt_set)?,
            serde_json::to_string_pretty(&pred_set)?,
        ),
        PredictFormat::Coco => coco_files(taxonomy, &gt_set, &pred_set, &data)?,
    };
    let gt_file = stage_text(&gt, &gt_text, force, &inputs)?;
    let pred_file = stage_text(&pred, &pred_text, force, &inputs)?;
    let anchors_file = match &anchors {
        Some(path) => Some(stage_text(
            path,
            &serde_json::to_string(&garm_model::train::validate::anchor_set(
                &samples,
                &predictions,
                &predictor.grid,
            ))?,
            force,
            &inputs,
        )?),
        None => None,
    };
    gt_file.commit()?;
    pred_file.commit()?;
    if let Some(file) = anchors_file {
        file.commit()?;
    }
    println!(
        "{} images -> {} and {}{}",
        samples.len(),
        gt.display(),
        pred.display(),
        anchors
            .map(|a| format!(" (anchors: {})", a.display()))
            .unwrap_or_default()
    );
    Ok(())
}

/// The ground truth as a COCO keypoints file (images `ID.png` of the paper frame, ids from
/// 1 in sample order) and the predictions as the COCO results list for it.
fn coco_files(
    taxonomy: &garm_taxonomy::Taxonomy,
    gt: &garm_eval::EvalSet,
    pred: &garm_eval::EvalSet,
    data: &std::path::Path,
) -> Result<(String, String)> {
    let names: Vec<String> = gt
        .images
        .iter()
        .map(|im| format!("{}.png", im.id))
        .collect();
    let points: Vec<Vec<(&str, f64, f64)>> = gt
        .images
        .iter()
        .map(|im| {
            im.landmarks
                .iter()
                .map(|l| (l.class.as_str(), l.x, l.y))
                .collect()
        })
        .collect();
    let images = gt
        .images
        .iter()
        .zip(&names)
        .zip(&points)
        .map(|((im, file_name), landmarks)| {
            let garment = im.garment.as_ref().expect("ground truth has a garment");
            let side = garm_model::train::validate::PAPER_FRAME_PX as u32;
            garm_data::export::coco::GroundTruthImage {
                file_name,
                size_px: (side, side),
                class: &garment.class,
                box_px: garment.r#box,
                landmarks,
            }
        })
        .collect::<Vec<_>>();
    let description = format!("garm export of {} (paper frame)", data.display());
    let file = garm_data::export::coco::ground_truth_file(taxonomy, &description, &images)
        .map_err(anyhow::Error::msg)?;
    let results = pred
        .images
        .iter()
        .enumerate()
        .map(|(i, record)| {
            coco_result(taxonomy, i as u64 + 1, record)
                .with_context(|| format!("cannot write the prediction of {} as COCO", record.id))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((
        serde_json::to_string_pretty(&file)?,
        serde_json::to_string_pretty(&results)?,
    ))
}
