//! The training loop: epochs of shuffled batches, validation, checkpoint and a flushed
//! run log after every epoch, and resumption from the last checkpoint.
//!
//! [`train`] reads as its steps, each in its own module: the checks (`preflight.rs`), the
//! run folder and its log (`run_folder.rs`), one optimisation step (`step.rs`), the
//! validation of an epoch (`validate.rs`) and the run-log messages (`messages.rs`).
//!
//! A run folder holds:
//!
//! ```text
//! RUN/config.json        the exact configuration (ablation switches applied, seed set,
//!                        heads sized for the bundle's taxonomy)
//! RUN/taxonomy.json      the bundle's classes the run was trained on
//! RUN/run.mcap           the run log (topics in the garm-runlog crate)
//! RUN/checkpoint/        model, optimizer and loop state after the last epoch
//! RUN/model.bpk          final weights, for `garm predict`
//! ```
//!
//! Determinism: initialisation is seeded on the device; the shuffle of epoch `e` and the
//! background anchors of the sample at position `p` come from generators seeded by
//! `(seed, e)` and `(seed, e, p)`, and with `train_augment` enabled the transform of that
//! sample from `(train_augment.seed, e, p)` (`crate::augment`). A run resumed after epoch
//! `e` therefore takes the same steps as an uninterrupted one.

use std::path::PathBuf;
use std::time::Instant;

use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use garm_runlog::{RunLogWriter, TrainLoss, ValMetrics};
use indicatif::{ProgressBar, ProgressStyle};

use super::checkpoint::{self, LoopState};
use super::config::{Ablation, TrainConfig};
use super::data::DataLoadError;
use super::preflight::{check_run, load_samples, refused};
use super::run_folder::RunFolder;
use super::step::{batch_rngs, epoch_order, train_step};
use super::validate::{ValidationPlan, validate_epoch};
use crate::anchors::AnchorGrid;
use crate::augment::Augmenter;
use crate::batch::{BatchLayout, InputSample, build_batch};
use crate::decode::DecodeOptions;
use crate::model::GarmNet;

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
    /// Another process is writing the same run folder.
    #[error(transparent)]
    Claim(#[from] garm_io::IoError),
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

/// The configuration a run actually uses: the ablation's switches applied, the heads
/// sized for `taxonomy` (the bundle's: `model.n_landmarks`, `model.n_garments`), and, when
/// `train_augment` is enabled, its sentence ([`crate::augment::TrainAugment::departure`])
/// in `departures_from_paper` in place of any earlier one (so a run's own config.json
/// given again gets it once), which the report prints.
pub fn effective_config(
    config: &TrainConfig,
    ablation: Ablation,
    taxonomy: &garm_taxonomy::Taxonomy,
) -> TrainConfig {
    let mut c = config.clone();
    c.model = super::config::apply_ablation(ablation, c.model.clone());
    c.model.n_landmarks = taxonomy.n_landmarks();
    c.model.n_garments = taxonomy.n_garments();
    c.departures_from_paper
        .retain(|d| !d.starts_with(crate::augment::DEPARTURE_PREFIX));
    c.departures_from_paper.extend(c.train_augment.departure());
    c
}

/// Trains one run; see the module docs.
pub fn train(options: &TrainOptions) -> Result<TrainSummary, TrainError> {
    let started = Instant::now();
    // The bundle's classes size the heads; a bundle that is not one fails in the checks.
    let taxonomy = garm_data::bundle::read_taxonomy(&options.data)?;
    let config = effective_config(&options.config, options.ablation, &taxonomy);
    let (bundle, resume_state) = check_run(options, &config)?;
    // Held until this invocation ends: a second `train` (or `--resume`) of the same folder
    // is refused by name instead of writing into this one's log and checkpoint.
    let _claim = claim_run_folder(&options.out)?;
    let (train_samples, val_samples) = load_samples(&bundle, &config, &options.data)?;
    let grid = config
        .model
        .anchor_grid()
        .ok_or_else(|| refused("image size too small for an anchor grid", &options.data))?;
    let layout = batch_layout(&config, grid);
    let augmenter = Augmenter::new(&config.train_augment, &bundle.taxonomy);
    let device = options.device.clone();
    let ad_device = device.clone().autodiff();
    let mut model = config.model.init_seeded(config.seed, &ad_device);
    if let Some(path) = &config.pretrained {
        crate::weights::load_torchvision_trunk(&mut model.trunk, std::path::Path::new(path))?;
    }
    let (mut run, mut optim) = RunFolder::open(
        options,
        &config,
        &bundle,
        &train_samples,
        &val_samples,
        resume_state,
        &mut model,
        config.optimizer.init(),
    )?;

    let schedule = Schedule::new(&config, train_samples.len(), options, run.state);
    let bar = progress_bar(options, &schedule, run.state);
    let plan = validation_plan(&config, &grid, &device, &bundle.taxonomy);
    let mut throughput = Throughput {
        images_seen: 0,
        started: Instant::now(),
    };
    let mut final_metrics = None;
    for epoch in run.state.epochs_done..schedule.last_epoch {
        let epoch_run = EpochRun {
            config: &config,
            samples: &train_samples,
            layout: &layout,
            augmenter: augmenter.as_ref(),
            device: &ad_device,
            schedule: &schedule,
            bar: &bar,
            epoch,
        };
        model = epoch_run.train(
            model,
            &mut optim,
            &mut run.state,
            &mut run.writer,
            &mut throughput,
        )?;
        let message = validate_epoch(
            &model.valid(),
            &val_samples,
            &plan,
            epoch as u32 + 1,
            &mut run.writer,
        )?;
        print_epoch_line(&bar, options.ablation, epoch, config.epochs, &message);
        final_metrics = Some(message);
        run.checkpoint(epoch + 1, &model, &optim)?;
    }
    bar.finish_and_clear();
    let state = run.finish(&model, config.epochs)?;
    Ok(TrainSummary {
        epochs_done: state.epochs_done,
        final_metrics,
        elapsed_secs: started.elapsed().as_secs_f64(),
        train_images_per_sec: throughput.images_per_sec(),
    })
}

/// Claims the run folder `out` for this process (`OUT.lock` beside it; the parent folder
/// is created for it). A fresh run's folder is then made with `create_dir`, which fails
/// if another process made it since the checks ([`RunFolder::open`]).
fn claim_run_folder(out: &std::path::Path) -> Result<garm_io::OutputLock, TrainError> {
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|source| TrainError::Io {
            source,
            path: parent.to_path_buf(),
        })?;
    }
    Ok(garm_io::OutputLock::acquire(out)?)
}

/// The targets' layout of the training batches.
fn batch_layout(config: &TrainConfig, grid: AnchorGrid) -> BatchLayout {
    BatchLayout {
        grid,
        n_landmarks: config.model.n_landmarks,
        n_garments: config.model.n_garments,
        spatial_constraint: config.model.spatial_constraint,
        background_per_image: config.background_per_image,
    }
}

/// How each epoch is validated: decoded as the config says, in training-sized batches.
fn validation_plan<'a>(
    config: &TrainConfig,
    grid: &'a AnchorGrid,
    device: &'a Device,
    taxonomy: &'a garm_taxonomy::Taxonomy,
) -> ValidationPlan<'a> {
    ValidationPlan {
        grid,
        decode: DecodeOptions {
            spatial_constraint: config.model.spatial_constraint,
            score_threshold: config.score_threshold,
        },
        batch_size: config.batch_size,
        logged_images: config.logged_val_images,
        device,
        taxonomy,
    }
}

/// The steps of the whole run and of this invocation.
struct Schedule {
    /// Optimizer steps per epoch: full batches, and the remainder when it has two samples.
    steps_per_epoch: usize,
    /// Steps of all `config.epochs` (the learning-rate schedule's length).
    total_steps: u64,
    /// The epoch this invocation stops after (`stop_after_epochs` shortens it).
    last_epoch: usize,
}

impl Schedule {
    fn new(
        config: &TrainConfig,
        n_train: usize,
        options: &TrainOptions,
        state: LoopState,
    ) -> Schedule {
        let batch = config.batch_size;
        let steps_per_epoch = n_train / batch + usize::from(n_train % batch >= 2);
        let last_epoch = match options.stop_after_epochs {
            Some(n) => (state.epochs_done + n).min(config.epochs),
            None => config.epochs,
        };
        Schedule {
            steps_per_epoch,
            total_steps: (config.epochs * steps_per_epoch) as u64,
            last_epoch,
        }
    }
}

/// The progress bar of this invocation's steps (hidden unless `options.progress`).
fn progress_bar(options: &TrainOptions, schedule: &Schedule, state: LoopState) -> ProgressBar {
    if !options.progress {
        return ProgressBar::hidden();
    }
    let steps = (schedule.last_epoch - state.epochs_done) * schedule.steps_per_epoch;
    let bar = ProgressBar::new(steps as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} steps {msg} (eta {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("{} ", options.ablation.id()));
    bar
}

/// Training images per second over this invocation.
struct Throughput {
    images_seen: usize,
    started: Instant,
}

impl Throughput {
    fn images_per_sec(&self) -> f64 {
        self.images_seen as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
    }
}

/// One epoch's training pass and what it reads.
struct EpochRun<'a> {
    config: &'a TrainConfig,
    samples: &'a [InputSample],
    layout: &'a BatchLayout,
    /// The training-time augmentation, when enabled.
    augmenter: Option<&'a Augmenter>,
    /// The autodiff device.
    device: &'a Device,
    schedule: &'a Schedule,
    bar: &'a ProgressBar,
    /// Numbered from 0.
    epoch: usize,
}

impl EpochRun<'_> {
    /// The epoch's batches in its seeded order, one [`train_step`] each, the losses logged
    /// every `log_every_steps` steps. Returns the updated model.
    fn train(
        &self,
        mut model: GarmNet,
        optim: &mut ModuleOptimizer,
        state: &mut LoopState,
        writer: &mut RunLogWriter,
        throughput: &mut Throughput,
    ) -> Result<GarmNet, TrainError> {
        let config = self.config;
        let batch = config.batch_size;
        let base_lr = config.optimizer.learning_rate();
        let order = epoch_order(config.seed, self.epoch, self.samples.len());
        for (step_in_epoch, chunk) in order.chunks(batch).enumerate() {
            if chunk.len() < 2 {
                continue; // batch norm needs two samples; the remainder is dropped
            }
            let samples: Vec<&InputSample> = chunk.iter().map(|&i| &self.samples[i]).collect();
            let first_position = step_in_epoch * batch;
            // Each sample transformed by (train_augment.seed, epoch, its position).
            let augmented = self
                .augmenter
                .map(|a| a.batch(&samples, self.epoch as u64, first_position as u64));
            let samples = match &augmented {
                Some(a) => a.iter().collect(),
                None => samples,
            };
            let mut rngs = batch_rngs(config.seed, self.epoch, first_position, chunk.len());
            let b = build_batch(&samples, self.layout, &mut rngs, self.device);
            let lr = config
                .lr_schedule
                .at(base_lr, state.global_step, self.schedule.total_steps);
            let (next, terms) = train_step(model, optim, &b, &config.loss, lr);
            model = next;
            state.global_step += 1;
            throughput.images_seen += chunk.len();
            if state
                .global_step
                .is_multiple_of(config.log_every_steps as u64)
            {
                let ips = throughput.images_per_sec();
                let values = terms.values();
                self.bar.set_message(format!(
                    "epoch {}/{} loss {:.4} {:.1} img/s",
                    self.epoch + 1,
                    config.epochs,
                    values.total,
                    ips
                ));
                writer.log_train_loss(&TrainLoss {
                    epoch: self.epoch as u32 + 1, // epochs are numbered from 1 in the log
                    step: state.global_step,
                    total: values.total,
                    terms: values.terms,
                    learning_rate: lr,
                    images_per_sec: ips,
                })?;
            }
            self.bar.inc(1);
        }
        Ok(model)
    }
}

/// The line an epoch ends with: on the bar, or on stderr when the bar is hidden (not a
/// terminal, or `--quiet`).
fn print_epoch_line(
    bar: &ProgressBar,
    ablation: Ablation,
    epoch: usize,
    epochs: usize,
    m: &ValMetrics,
) {
    let (original_cls_loc, original_map) = m
        .original
        .as_ref()
        .map_or((0.0, 0.0), |o| (o.cls_loc_error, o.map));
    let line = format!(
        "{} epoch {}/{}: cls err {:.3}, cls+loc err {:.3}, mAP(11pt) {:.3} (original code: cls+loc err {:.3}, mAP {:.3})",
        ablation.id(),
        epoch + 1,
        epochs,
        m.classification_error,
        m.cls_loc_error,
        m.map_11pt,
        original_cls_loc,
        original_map
    );
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::{DEPARTURE_PREFIX, TrainAugment};

    fn config() -> TrainConfig {
        let mut c = crate::bench::as_train_config(
            &crate::GarmNetConfig::new(crate::TrunkConfig::resnet18()),
            4,
        );
        c.departures_from_paper = vec!["input 128 px".into()];
        c
    }

    #[test]
    fn an_enabled_section_adds_its_departure_once() {
        let ctu = garm_taxonomy::Taxonomy::ctu();
        let off = effective_config(&config(), Ablation::Base, &ctu);
        assert_eq!(off.departures_from_paper, ["input 128 px"]);
        let mut c = config();
        c.train_augment = TrainAugment {
            enabled: true,
            seed: 7,
            ..TrainAugment::default()
        };
        let on = effective_config(&c, Ablation::Base, &ctu);
        assert_eq!(on.departures_from_paper.len(), 2);
        assert!(on.departures_from_paper[1].starts_with(DEPARTURE_PREFIX));
        assert!(on.departures_from_paper[1].contains("seed 7"));
        // A run's own config.json given again: the line is replaced, not repeated; with
        // another seed it says the new one.
        let again = effective_config(&on, Ablation::Base, &ctu);
        assert_eq!(again.departures_from_paper, on.departures_from_paper);
        let mut reseeded = on.clone();
        reseeded.train_augment.seed = 8;
        let d = effective_config(&reseeded, Ablation::Base, &ctu).departures_from_paper;
        assert_eq!(d.len(), 2);
        assert!(d[1].contains("seed 8"), "{d:?}");
        // Turned off again, the line goes.
        reseeded.train_augment.enabled = false;
        let d = effective_config(&reseeded, Ablation::Base, &ctu).departures_from_paper;
        assert_eq!(d, ["input 128 px"]);
    }
}
