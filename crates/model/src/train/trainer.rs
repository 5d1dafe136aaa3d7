//! The training loop: epochs of shuffled batches, validation, checkpoint and a flushed
//! run log after every epoch, and resumption from the last checkpoint.
//!
//! A run folder holds:
//!
//! ```text
//! RUN/config.json        the exact configuration (ablation switches applied, seed set)
//! RUN/run.mcap           the run log (topics in the garm-runlog crate)
//! RUN/checkpoint/        model, optimizer and loop state after the last epoch
//! RUN/model.bpk          final weights, for `garm predict`
//! ```
//!
//! Determinism: initialisation is seeded on the device; the shuffle of epoch `e` and the
//! background anchors of the sample at position `p` come from generators seeded by
//! `(seed, e)` and `(seed, e, p)`. A run resumed after epoch `e` therefore takes the same
//! steps as an uninterrupted one.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::optim::GradientsParams;
use burn::prelude::*;
use garm_data::bundle::Bundle;
use garm_data::sample::Split;
use garm_runlog::{
    BoxPx, ClassCounts, CountStage, GroundTruth, GtLandmark, PredLandmark, RunLogWriter, RunMeta,
    TrainLoss, ValMetrics, ValSample,
};
use garm_taxonomy::{GARMENT_NAMES, landmark_name};
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::checkpoint::{self, LoopState};
use super::config::{Ablation, TrainConfig};
use super::data::{DataLoadError, load_split};
use super::validate::{predict_samples, score, score_original};
use crate::batch::{BatchLayout, InputSample, build_batch, sample_rng};
use crate::decode::{DecodeOptions, Prediction};
use crate::loss;

/// Error of [`train`].
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The data could not be loaded.
    #[error(transparent)]
    Data(#[from] DataLoadError),
    /// The bundle could not be opened.
    #[error(transparent)]
    Bundle(#[from] garm_data::DataError),
    /// The run log failed.
    #[error(transparent)]
    RunLog(#[from] garm_runlog::RunLogError),
    /// A checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    /// Pretrained weights failed.
    #[error(transparent)]
    Weights(#[from] crate::weights::WeightsError),
    /// Validation scoring failed.
    #[error(transparent)]
    Eval(#[from] garm_eval::EvalError),
    /// A request that cannot be carried out.
    #[error("{message}: {}", path.display())]
    Refused {
        /// Why.
        message: String,
        /// The path concerned.
        path: PathBuf,
    },
    /// File system error.
    #[error("{source}: {}", path.display())]
    Io {
        /// The cause.
        source: std::io::Error,
        /// The path.
        path: PathBuf,
    },
}

/// What [`train`] needs.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The dataset bundle (with a split).
    pub data: PathBuf,
    /// Which ablation.
    pub ablation: Ablation,
    /// The configuration (the ablation switches are applied by [`train`]).
    pub config: TrainConfig,
    /// The run folder.
    pub out: PathBuf,
    /// Continue the run in `out` from its last checkpoint.
    pub resume: bool,
    /// Stop after this many epochs in this invocation (for tests of resumption).
    pub stop_after_epochs: Option<usize>,
    /// The (non-autodiff) device.
    pub device: Device,
    /// Show a progress bar.
    pub progress: bool,
}

/// What a finished run reached.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// Epochs completed.
    pub epochs_done: usize,
    /// Metrics after the last epoch.
    pub final_metrics: Option<ValMetrics>,
    /// Wall time of this invocation.
    pub elapsed_secs: f64,
    /// Training throughput of this invocation.
    pub train_images_per_sec: f64,
}

fn refused(message: impl Into<String>, path: &Path) -> TrainError {
    TrainError::Refused {
        message: message.into(),
        path: path.to_path_buf(),
    }
}

/// The configuration a run actually uses: the ablation's switches applied.
pub fn effective_config(config: &TrainConfig, ablation: Ablation) -> TrainConfig {
    let mut c = config.clone();
    c.model = ablation.apply(c.model.clone());
    c
}

fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

fn class_counts(samples: &[InputSample], stage: CountStage) -> ClassCounts {
    let mut counts: BTreeMap<String, u32> =
        GARMENT_NAMES.iter().map(|n| (n.to_string(), 0)).collect();
    for s in samples {
        *counts
            .get_mut(GARMENT_NAMES[s.garment_id])
            .expect("known class") += 1;
    }
    ClassCounts { stage, counts }
}

/// Converts eval metrics (VOC and, where computed, the original protocol's) into the
/// run-log message of an epoch.
pub fn val_metrics_message(
    epoch: u32,
    m: &garm_eval::Metrics,
    original: Option<&garm_eval::original::OriginalMetrics>,
) -> ValMetrics {
    ValMetrics {
        epoch,
        classification_error: m.classification_error,
        cls_loc_error: m.cls_loc_error,
        map_11pt: m.map_11pt.unwrap_or(0.0),
        map_all: m.map_all.unwrap_or(0.0),
        ap_11pt: m.ap_11pt.clone(),
        ap_all: m.ap_all.clone(),
        pck: m
            .pck
            .iter()
            .map(|(k, v)| (k.clone(), v.unwrap_or(0.0)))
            .collect(),
        images: m.images as u32,
        duplicates_per_image: Some(m.duplicates_per_image),
        original: original.map(|o| garm_runlog::OriginalMetrics {
            cls_loc_error: o.cls_loc_error,
            map: o.map.unwrap_or(0.0),
            ap: o.ap.clone(),
        }),
    }
}

fn box_px(b: [f32; 4]) -> BoxPx {
    BoxPx {
        x_min: b[0] as f64,
        y_min: b[1] as f64,
        x_max: b[2] as f64,
        y_max: b[3] as f64,
    }
}

/// The logged view of one validation sample (input-frame pixels).
pub fn val_sample_message(epoch: u32, s: &InputSample, p: &Prediction) -> ValSample {
    let name = |id: usize| landmark_name(id).unwrap_or("?").to_string();
    ValSample {
        epoch,
        id: s.id.clone(),
        width_px: s.image.width(),
        height_px: s.image.height(),
        gt: GroundTruth {
            class: GARMENT_NAMES[s.garment_id].to_string(),
            box_px: box_px(s.box_px),
            landmarks: s
                .landmarks
                .iter()
                .map(|l| GtLandmark {
                    class: name(l.class_id),
                    x_px: l.x_px as f64,
                    y_px: l.y_px as f64,
                })
                .collect(),
        },
        pred: runlog_prediction(p),
    }
}

/// A decoded prediction as the run-log message type (the same pixels).
pub fn runlog_prediction(p: &Prediction) -> garm_runlog::Prediction {
    garm_runlog::Prediction {
        class: GARMENT_NAMES[p.garment_id].to_string(),
        score: p.garment_score as f64,
        box_px: box_px(p.box_px),
        landmarks: p
            .landmarks
            .iter()
            .map(|l| PredLandmark {
                class: landmark_name(l.class_id).unwrap_or("?").to_string(),
                x_px: l.x_px as f64,
                y_px: l.y_px as f64,
                score: l.score as f64,
            })
            .collect(),
    }
}

fn encode_png(image: &image::RgbImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .expect("png encoding to memory cannot fail");
    bytes
}

/// Trains one run; see the module docs.
pub fn train(options: &TrainOptions) -> Result<TrainSummary, TrainError> {
    let started = Instant::now();
    let config = effective_config(&options.config, options.ablation);
    config
        .check()
        .map_err(|m| refused(format!("invalid config: {m}"), &options.out))?;
    let bundle = Bundle::open(&options.data)?;
    if options.ablation.needs_augmented_data() && !bundle.is_augmented() {
        return Err(refused(
            "ablation `ad` trains on an augmented bundle (make one with `garm-data augment`), this bundle is not augmented",
            &options.data,
        ));
    }
    let out = &options.out;
    let log_path = out.join("run.mcap");
    // A run folder inside the bundle (or the bundle inside it) would write into an input.
    let mut inputs = vec![options.data.as_path()];
    inputs.extend(config.pretrained.as_deref().map(Path::new));
    if let Err(garm_io::IoError::OverlapsInput { input, .. }) =
        garm_io::check_output(out, true, &inputs)
    {
        return Err(refused(
            format!(
                "run folder overlaps input {}; choose another --out",
                input.display()
            ),
            out,
        ));
    }
    let resume_state = if options.resume {
        let state = checkpoint::read_state(out)?.ok_or_else(|| {
            refused(
                "nothing to resume: the run has no checkpoint (it stopped before its first \
                 epoch ended; remove the folder and start it again)",
                out,
            )
        })?;
        check_resume(out, &config, options)?;
        Some(state)
    } else {
        if out.exists() {
            return Err(refused(
                "run folder already exists (pass --resume to continue it, or choose another --out)",
                out,
            ));
        }
        None
    };
    if config.model.image_size as u32 > bundle.image_size_px() {
        return Err(refused(
            format!(
                "model.image_size {} is larger than the bundle's images ({} px); import the \
                 data at that size or lower model.image_size",
                config.model.image_size,
                bundle.image_size_px()
            ),
            &options.data,
        ));
    }
    if let Some(path) = &config.pretrained
        && !Path::new(path).is_file()
    {
        return Err(refused("pretrained weights not found", Path::new(path)));
    }

    let size = config.model.image_size as u32;
    let train_samples = load_split(&bundle, Split::Train, size)?;
    let val_samples = load_split(&bundle, Split::Val, size)?;
    if train_samples.len() < 2 || val_samples.is_empty() {
        return Err(refused(
            format!(
                "need at least 2 training and 1 validation sample, found {} and {}",
                train_samples.len(),
                val_samples.len()
            ),
            &options.data,
        ));
    }
    if config.batch_size > train_samples.len() {
        return Err(refused(
            format!(
                "batch_size {} is larger than the training split ({} samples)",
                config.batch_size,
                train_samples.len()
            ),
            &options.data,
        ));
    }

    let grid = config
        .model
        .anchor_grid()
        .ok_or_else(|| refused("image size too small for an anchor grid", &options.data))?;
    let layout = BatchLayout {
        grid,
        n_landmarks: config.model.n_landmarks,
        n_garments: config.model.n_garments,
        spatial_constraint: config.model.spatial_constraint,
        background_per_image: config.background_per_image,
    };
    let decode_options = DecodeOptions {
        spatial_constraint: config.model.spatial_constraint,
        score_threshold: config.score_threshold,
    };

    let device = options.device.clone();
    let ad_device = device.clone().autodiff();
    let mut model = config.model.init_seeded(config.seed, &ad_device);
    if let Some(path) = &config.pretrained {
        crate::weights::load_torchvision_trunk(&mut model.trunk, Path::new(path))?;
    }
    let mut optim = config.optimizer.init();

    let config_json = serde_json::to_string_pretty(&config).expect("config serialises");
    let meta = RunMeta {
        ablation: options.ablation.id().to_string(),
        seed: config.seed,
        git_commit: git_commit(),
        start_time_unix_ns: garm_runlog::now_unix_ns(),
        backend: crate::backend::describe(&device),
        threads: rayon::current_num_threads() as u32,
        extra: {
            let mut extra =
                BTreeMap::from([("data".to_string(), options.data.display().to_string())]);
            // How the validation set was drawn (`random`, `stratified`, `unseen-garments`):
            // the report keeps unseen-garment runs apart from the paper's random split.
            if let Some(kind) = bundle.split_kind() {
                extra.insert("split".to_string(), kind.as_str().to_string());
            }
            extra
        },
    };
    // A fresh run folder is removed again (on error, panic or Ctrl-C) until its first
    // checkpoint exists: a run that never finished an epoch can be neither resumed nor
    // rerun under the same name, so it must not be left behind.
    let mut fresh_run: Option<FreshRun> = None;
    let (mut writer, mut state) = match resume_state {
        Some(state) => {
            optim = checkpoint::restore(out, &mut model, optim)?;
            let (writer, _) = RunLogWriter::append_resume(
                &log_path,
                state.epochs_done as u32,
                &meta,
                &config_json,
                &config.flatten(),
            )?;
            (writer, state)
        }
        None => {
            std::fs::create_dir_all(out).map_err(|source| TrainError::Io {
                source,
                path: out.clone(),
            })?;
            fresh_run = Some(FreshRun::new(out));
            let path = out.join("config.json");
            std::fs::write(&path, &config_json)
                .map_err(|source| TrainError::Io { source, path })?;
            let mut writer =
                RunLogWriter::create(&log_path, &meta, &config_json, &config.flatten())?;
            writer.log_class_counts(&class_counts(&train_samples, CountStage::Train))?;
            writer.log_class_counts(&class_counts(&val_samples, CountStage::Val))?;
            if bundle.is_augmented() {
                // The exact augmentation, so that the report can say how it departs from
                // the paper's without the bundle at hand.
                let path = bundle.dir.join(garm_data::bundle::AUGMENT_FILE);
                let augment_json =
                    std::fs::read(&path).map_err(|source| TrainError::Io { source, path })?;
                writer.attach_json(garm_runlog::schema::ATTACHMENT_AUGMENT, &augment_json)?;
                let mut before: BTreeMap<String, u32> =
                    GARMENT_NAMES.iter().map(|n| (n.to_string(), 0)).collect();
                let mut seen = std::collections::BTreeSet::new();
                for r in bundle.samples_in(Split::Train)? {
                    if seen.insert(r.source_id.clone().unwrap_or_else(|| r.id.clone())) {
                        *before.get_mut(r.garment_name()).expect("known class") += 1;
                    }
                }
                writer.log_class_counts(&ClassCounts {
                    stage: CountStage::BeforeBalance,
                    counts: before,
                })?;
                let mut after = class_counts(&train_samples, CountStage::AfterBalance);
                after.stage = CountStage::AfterBalance;
                writer.log_class_counts(&after)?;
            }
            writer.flush()?;
            (
                writer,
                LoopState {
                    epochs_done: 0,
                    global_step: 0,
                },
            )
        }
    };

    let batch = config.batch_size;
    let steps_per_epoch = {
        let full = train_samples.len() / batch;
        let rest = train_samples.len() % batch;
        full + usize::from(rest >= 2)
    };
    let last_epoch = match options.stop_after_epochs {
        Some(n) => (state.epochs_done + n).min(config.epochs),
        None => config.epochs,
    };
    let bar = if options.progress {
        let bar = ProgressBar::new(((last_epoch - state.epochs_done) * steps_per_epoch) as u64);
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} steps {msg} (eta {eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_prefix(format!("{} ", options.ablation.id()));
        bar
    } else {
        ProgressBar::hidden()
    };
    let base_lr = config.optimizer.learning_rate();
    let total_steps = (config.epochs * steps_per_epoch) as u64;
    let mut images_seen = 0usize;
    let train_started = Instant::now();
    let mut final_metrics = None;

    for epoch in state.epochs_done..last_epoch {
        let mut order: Vec<usize> = (0..train_samples.len()).collect();
        let mut shuffle_rng = ChaCha8Rng::seed_from_u64(config.seed);
        shuffle_rng.set_stream(epoch as u64);
        order.shuffle(&mut shuffle_rng);
        for (step_in_epoch, chunk) in order.chunks(batch).enumerate() {
            if chunk.len() < 2 {
                continue; // batch norm needs two samples; the remainder is dropped
            }
            let samples: Vec<&InputSample> = chunk.iter().map(|&i| &train_samples[i]).collect();
            let mut rngs: Vec<ChaCha8Rng> = (0..chunk.len())
                .map(|k| {
                    sample_rng(
                        config.seed,
                        epoch as u64,
                        (step_in_epoch * batch + k) as u64,
                    )
                })
                .collect();
            let b = build_batch(&samples, &layout, &mut rngs, &ad_device);
            let output = model.forward(b.images.clone());
            let terms = loss::compute(&output, &b, &config.loss);
            let grads = terms.total.backward();
            let grads = GradientsParams::from_grads(grads, &model);
            let lr = config
                .lr_schedule
                .at(base_lr, state.global_step, total_steps);
            model = optim.step(lr, model, grads);
            state.global_step += 1;
            images_seen += chunk.len();
            let ips = images_seen as f64 / train_started.elapsed().as_secs_f64().max(1e-9);
            if state.global_step % config.log_every_steps as u64 == 0 {
                let values = terms.values();
                bar.set_message(format!(
                    "epoch {}/{} loss {:.4} {:.1} img/s",
                    epoch + 1,
                    config.epochs,
                    values.total,
                    ips
                ));
                writer.log_train_loss(&TrainLoss {
                    epoch: epoch as u32 + 1, // epochs are numbered from 1 in the log
                    step: state.global_step,
                    total: values.total,
                    terms: values.terms,
                    learning_rate: lr,
                    images_per_sec: ips,
                })?;
            }
            bar.inc(1);
        }

        let valid = model.valid();
        let predictions =
            predict_samples(&valid, &val_samples, &grid, decode_options, batch, &device);
        let metrics = score(&val_samples, &predictions, size as f32)?;
        let original = score_original(&val_samples, &predictions, &grid, &metrics)?;
        let message = val_metrics_message(epoch as u32 + 1, &metrics, Some(&original));
        writer.log_val_metrics(&message)?;
        for (s, p) in val_samples
            .iter()
            .zip(&predictions)
            .take(config.logged_val_images)
        {
            writer.log_val_image(
                &val_sample_message(epoch as u32 + 1, s, p),
                &encode_png(&s.image),
            )?;
        }
        let line = format!(
            "{} epoch {}/{}: cls err {:.3}, cls+loc err {:.3}, mAP(11pt) {:.3} (original code: cls+loc err {:.3}, mAP {:.3})",
            options.ablation.id(),
            epoch + 1,
            config.epochs,
            message.classification_error,
            message.cls_loc_error,
            message.map_11pt,
            original.cls_loc_error,
            original.map.unwrap_or(0.0)
        );
        // A hidden bar (not a terminal, or --quiet) prints nothing: keep the epoch line.
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
        final_metrics = Some(message);
        state.epochs_done = epoch + 1;
        checkpoint::save(out, &model, &optim, state)?;
        writer.flush()?;
        if let Some(run) = fresh_run.take() {
            run.keep();
        }
    }
    bar.finish_and_clear();
    if state.epochs_done == config.epochs {
        checkpoint::save_model(&model, &out.join("model.bpk"))?;
    }
    writer.finish()?;
    Ok(TrainSummary {
        epochs_done: state.epochs_done,
        final_metrics,
        elapsed_secs: started.elapsed().as_secs_f64(),
        train_images_per_sec: images_seen as f64 / train_started.elapsed().as_secs_f64().max(1e-9),
    })
}

/// A run folder created by this invocation: removed on drop (and on Ctrl-C) unless
/// [`FreshRun::keep`] was called once the first checkpoint exists.
struct FreshRun {
    path: PathBuf,
    keep: bool,
}

impl FreshRun {
    fn new(path: &Path) -> FreshRun {
        garm_io::interrupt::register(path);
        FreshRun {
            path: path.to_path_buf(),
            keep: false,
        }
    }

    fn keep(mut self) {
        self.keep = true;
        garm_io::interrupt::unregister(&self.path);
    }
}

impl Drop for FreshRun {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
            garm_io::interrupt::unregister(&self.path);
        }
    }
}

/// `--resume` continues the run only with the configuration, ablation and data it was
/// started with: anything else would silently mix two experiments in one log.
fn check_resume(
    out: &Path,
    config: &TrainConfig,
    options: &TrainOptions,
) -> Result<(), TrainError> {
    let saved_path = out.join("config.json");
    let saved = TrainConfig::from_file(&saved_path).map_err(|e| {
        refused(
            format!("cannot resume: the run's config.json is unreadable ({e})"),
            &saved_path,
        )
    })?;
    let (was, now) = (saved.flatten(), config.flatten());
    let keys: std::collections::BTreeSet<&String> = was.keys().chain(now.keys()).collect();
    let differing: Vec<String> = keys
        .into_iter()
        .filter(|k| was.get(*k) != now.get(*k))
        .map(|k| {
            format!(
                "{k} (run: {}, given: {})",
                was.get(k).map_or("absent", String::as_str),
                now.get(k).map_or("absent", String::as_str)
            )
        })
        .collect();
    if !differing.is_empty() {
        return Err(refused(
            format!(
                "cannot resume with a different configuration; differing keys: {}",
                differing.join("; ")
            ),
            out,
        ));
    }
    let log_path = out.join("run.mcap");
    let log = garm_runlog::RunLog::read(&log_path)?;
    let meta = log.run_meta()?;
    if meta.ablation != options.ablation.id() {
        return Err(refused(
            format!(
                "cannot resume: the run trains ablation `{}`, not `{}`",
                meta.ablation,
                options.ablation.id()
            ),
            out,
        ));
    }
    if let Some(data) = meta.extra.get("data") {
        let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => a == b,
        };
        if !same(Path::new(data), &options.data) {
            return Err(refused(
                format!(
                    "cannot resume: the run trains on {data}, not on {}",
                    options.data.display()
                ),
                out,
            ));
        }
    }
    Ok(())
}
