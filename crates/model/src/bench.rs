//! `garm bench`: training throughput and inference speed of GarmNet on random data, with
//! the same architecture, batch and optimizer as the PyTorch reference
//! (`torch_garmnet.py`, which prints the same keys).
//!
//! The optimizer is the training config's with `--config` (Adam for the quick profile),
//! the paper's Adadelta 1.0 otherwise; the PyTorch peer takes the same (`--config` or
//! `--optimizer`).
//!
//! Output: one `key=value` per line: `backend`, `threads`, `trunk`, `size`, `batch`,
//! `optimizer`, `params`, `train_img_per_s`, `train_step_ms`, `forward_ms_bN`, `infer_fps_b1`,
//! `infer_img_per_s_bN` (inference with folded batch norms, as `garm predict` runs it),
//! and the same two with the `_unfused` suffix for the plain model.
//!
//! The training benchmark alternates plain steps with steps whose batch is first
//! transformed by `train_augment` (`crate::augment`), and also prints
//! `train_step_ms_augmented`, `step_augment_ms` (the transforms alone, per step),
//! `augment_step_ratio` (augmented over plain step) and `augment_share` (the transforms
//! over a plain step).

use std::time::Instant;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::anchors::AnchorGrid;
use crate::augment::{Augmenter, TrainAugment};
use crate::batch::{BatchLayout, InputSample, build_batch, sample_rng};
use crate::config::GarmNetConfig;
use crate::fuse::FusedGarmNet;
use crate::input::images_to_tensor;
use crate::loss::{self, LossWeights};
use crate::model::{GarmNet, GarmNetOutput};
use crate::train::OptimizerConfig;
use garm_kernels::conv;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// The network.
    pub model: GarmNetConfig,
    /// Training batch size (and the batched inference size).
    pub batch: usize,
    /// Timed training steps (after one warm-up step).
    pub steps: usize,
    /// Timed batch-1 forward passes (after one warm-up pass).
    pub infer_iters: usize,
    /// The training step's optimizer (its learning rate is used as is, no schedule).
    pub optimizer: OptimizerConfig,
    /// The training-time augmentation the augmented steps apply (taken as enabled).
    pub augment: TrainAugment,
}

/// The paper's optimizer, what `garm bench` uses without `--config`.
pub fn paper_optimizer() -> OptimizerConfig {
    OptimizerConfig::Adadelta {
        learning_rate: 1.0,
        rho: 0.95,
        epsilon: 1e-6,
    }
}

/// The training config a benchmark of `model` at `batch` amounts to (Adadelta 1.0, the
/// paper's loss weights), so that [`crate::train::TrainConfig::check`] applies the same
/// ranges to `garm bench --size/--width/--batch` as to a config file.
pub fn as_train_config(model: &GarmNetConfig, batch: usize) -> crate::train::TrainConfig {
    crate::train::TrainConfig::new(
        model.clone(),
        batch,
        1,
        paper_optimizer(),
        LossWeights::new(),
    )
}

/// Parameters that training updates: everything but the batch-norm running statistics
/// (which burn's `num_params` also counts), so the figure compares with PyTorch's
/// `sum(p.numel() for p in m.parameters())`.
pub fn trainable_params(model: &GarmNet) -> usize {
    let mut running = 0;
    let mut bn = |features: usize| running += 2 * features;
    let t = &model.trunk;
    bn(t.bn1.gamma.dims()[0]);
    for block in t
        .layer1
        .iter()
        .chain(&t.layer2)
        .chain(&t.layer3)
        .chain(&t.layer4)
    {
        bn(block.bn1.gamma.dims()[0]);
        bn(block.bn2.gamma.dims()[0]);
        if let Some(b3) = &block.bn3 {
            bn(b3.gamma.dims()[0]);
        }
        if let Some(d) = &block.downsample {
            bn(d.bn.gamma.dims()[0]);
        }
    }
    bn(model.localizer.bn.gamma.dims()[0]);
    model.num_params() - running
}

fn random_samples(n: usize, grid: &AnchorGrid, rng: &mut ChaCha8Rng) -> Vec<InputSample> {
    let s = grid.image_size_px as u32;
    (0..n)
        .map(|i| {
            let mut image = RgbImage::new(s, s);
            for p in image.pixels_mut() {
                p.0 = [rng.random(), rng.random(), rng.random()];
            }
            let landmarks = (0..8)
                .map(|_| crate::targets::InputLandmark {
                    class_id: rng.random_range(1..=27),
                    x_px: rng.random_range(0.0..s as f32),
                    y_px: rng.random_range(0.0..s as f32),
                })
                .collect();
            InputSample {
                id: format!("bench{i}"),
                image,
                landmarks,
                garment_id: rng.random_range(0..9),
                box_px: [10.0, 10.0, s as f32 - 10.0, s as f32 - 10.0],
            }
        })
        .collect()
}

/// The phases of a training step that [`bench_train`] times (`step_<phase>_ms`): the
/// batch built on the host, the forward pass, the loss terms, the backward pass and the
/// optimizer step.
const PHASES: [&str; 5] = ["batch", "forward", "loss", "backward", "optim"];

/// Runs the training benchmark; returns `key=value` lines.
pub fn bench_train(options: &BenchOptions, device: &Device) -> Vec<(String, String)> {
    let ad = device.clone().autodiff();
    ad.seed(0);
    let mut model = options.model.init(&ad);
    let grid = options.model.anchor_grid().expect("valid size");
    let layout = BatchLayout {
        grid,
        n_landmarks: options.model.n_landmarks,
        n_garments: options.model.n_garments,
        spatial_constraint: options.model.spatial_constraint,
        background_per_image: crate::batch::BACKGROUND_PER_IMAGE,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let samples = random_samples(options.batch, &grid, &mut rng);
    let refs: Vec<&InputSample> = samples.iter().collect();
    let augment = TrainAugment {
        enabled: true,
        ..options.augment.clone()
    };
    let augmenter = Augmenter::new(&augment, garm_taxonomy::Taxonomy::ctu_ref()).expect("enabled");
    let mut optim = options.optimizer.init();
    let learning_rate = options.optimizer.learning_rate();
    let weights = LossWeights::new();
    // Wall time of each phase of the step, summed over the timed steps. The CPU backend
    // runs every operation when it is called, so each phase's time is its own. A step with
    // `augmented` first transforms the batch, and returns the seconds that took.
    let mut step =
        |model: GarmNet, i: u64, augmented: bool, phase_secs: &mut [f64; PHASES.len()]| {
            let started = Instant::now();
            let transformed = augmented.then(|| augmenter.batch(&refs, i, 0));
            let augment_secs = started.elapsed().as_secs_f64();
            let batch_refs: Vec<&InputSample> = match &transformed {
                Some(t) => t.iter().collect(),
                None => refs.clone(),
            };
            let mut lap = Instant::now();
            let mut mark = |phase: usize| {
                phase_secs[phase] += lap.elapsed().as_secs_f64();
                lap = Instant::now();
            };
            let mut rngs: Vec<_> = (0..refs.len())
                .map(|k| sample_rng(0, i, k as u64))
                .collect();
            let b = build_batch(&batch_refs, &layout, &mut rngs, &ad);
            mark(0);
            let out = model.forward(b.images.clone());
            mark(1);
            let terms = loss::compute(&out, &b, &weights);
            mark(2);
            let grads = GradientsParams::from_grads(terms.total.backward(), &model);
            mark(3);
            let model = optim.step(learning_rate, model, grads);
            // Read a weight back so that the step has really been computed.
            let _ = model.localizer.reg.weight.val().sum().into_scalar::<f32>();
            mark(4);
            (model, augment_secs, started.elapsed().as_secs_f64())
        };
    let mut unused = [0.0; PHASES.len()];
    model = step(model, 0, false, &mut unused).0;
    model = step(model, 0, true, &mut unused).0;
    conv::timing::reset();
    let kept_before = conv::keep::kept_calls();
    // Plain and augmented steps alternate, so that a change of the machine's speed during
    // the run reaches both alike; the phase and convolution figures are the plain steps'
    // (the convolution timers, which cannot tell them apart, count both: their totals are
    // divided by both steps' count).
    let mut phase_secs = [0f64; PHASES.len()];
    let (mut secs, mut secs_augmented, mut augment_secs) = (0.0, 0.0, 0.0);
    let mut augmented_phases = [0.0; PHASES.len()];
    for i in 0..options.steps {
        let (next, _, plain) = step(model, i as u64 + 1, false, &mut phase_secs);
        let (next, transform, total) = step(next, i as u64 + 1, true, &mut augmented_phases);
        model = next;
        secs += plain;
        secs_augmented += total;
        augment_secs += transform;
    }
    let kept = (conv::keep::kept_calls() - kept_before) / (2 * options.steps.max(1)) as u64;
    let per_step = |secs: f64| secs * 1000.0 / options.steps.max(1) as f64;
    let mut lines = vec![
        ("params".into(), trainable_params(&model).to_string()),
        (
            "train_img_per_s".into(),
            format!("{:.2}", (options.batch * options.steps) as f64 / secs),
        ),
        (
            "train_step_ms".into(),
            format!("{:.1}", secs * 1000.0 / options.steps as f64),
        ),
    ];
    for (name, secs) in PHASES.iter().zip(phase_secs) {
        lines.push((
            format!("step_{name}_ms"),
            format!("{:.1}", secs * 1000.0 / options.steps.max(1) as f64),
        ));
    }
    lines.extend([
        (
            "train_step_ms_augmented".into(),
            format!("{:.1}", per_step(secs_augmented)),
        ),
        (
            "step_augment_ms".into(),
            format!("{:.2}", per_step(augment_secs)),
        ),
        (
            "augment_step_ratio".into(),
            format!("{:.4}", secs_augmented / secs.max(1e-12)),
        ),
        (
            "augment_share".into(),
            format!("{:.4}", augment_secs / secs.max(1e-12)),
        ),
    ]);
    lines.extend(conv_lines(2 * options.steps));
    lines.push(("conv_cols_kept_per_step".into(), kept.to_string()));
    lines.push((
        "conv_keep_limit_mb".into(),
        (conv::keep::limit_bytes() >> 20).to_string(),
    ));
    lines
}

/// Per-step wall time and achieved rate of this crate's convolution kernels, by pass
/// (all zero when another convolution runs, e.g. `--conv burn` or a GPU).
fn conv_lines(steps: usize) -> Vec<(String, String)> {
    use conv::timing::{Pass, totals};
    let mut lines = Vec::new();
    for (name, pass) in [
        ("fwd", Pass::Forward),
        ("dx", Pass::InputGrad),
        ("dw", Pass::WeightGrad),
    ] {
        let t = totals(pass);
        lines.push((
            format!("conv_{name}_ms_per_step"),
            format!("{:.1}", t.elapsed_secs * 1000.0 / steps.max(1) as f64),
        ));
        lines.push((
            format!("conv_{name}_gflop_per_s"),
            format!("{:.1}", t.gflop_per_s()),
        ));
    }
    lines
}

/// Runs the inference benchmark (batch 1 and batch N); returns `key=value` lines.
pub fn bench_infer(options: &BenchOptions, device: &Device) -> Vec<(String, String)> {
    device.seed(0);
    let model = options.model.init(device);
    let grid = options.model.anchor_grid().expect("valid size");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let samples = random_samples(options.batch, &grid, &mut rng);
    let size = options.model.image_size as u32;
    let params = trainable_params(&model);
    let fused = FusedGarmNet::new(model.clone());
    // (batch-1 images/s, batch-N seconds) of one forward function.
    let time = |forward: &dyn Fn(Tensor<4>) -> GarmNetOutput| {
        let run = |images: &[&RgbImage]| {
            let out = forward(images_to_tensor(images, size, device));
            out.garment_logits.sum().into_scalar::<f32>()
        };
        let one = [&samples[0].image];
        run(&one);
        conv::timing::reset();
        let t = Instant::now();
        for _ in 0..options.infer_iters {
            run(&one);
        }
        let fps1 = options.infer_iters as f64 / t.elapsed().as_secs_f64();
        let conv_ms_b1 = conv::timing::totals(conv::timing::Pass::Forward).elapsed_secs * 1000.0
            / options.infer_iters.max(1) as f64;
        let all: Vec<&RgbImage> = samples.iter().map(|s| &s.image).collect();
        run(&all);
        let t = Instant::now();
        run(&all);
        (fps1, conv_ms_b1, t.elapsed().as_secs_f64())
    };
    let (plain_fps1, _, plain_secs_n) = time(&|x| model.forward(x));
    let (fps1, conv_ms_b1, secs_n) = time(&|x| fused.forward(x));
    vec![
        ("params".into(), params.to_string()),
        ("infer_fps_b1".into(), format!("{fps1:.2}")),
        ("infer_b1_conv_ms".into(), format!("{conv_ms_b1:.1}")),
        ("infer_b1_ms".into(), format!("{:.1}", 1000.0 / fps1)),
        ("infer_fps_b1_unfused".into(), format!("{plain_fps1:.2}")),
        (
            format!("infer_img_per_s_b{}_unfused", options.batch),
            format!("{:.2}", options.batch as f64 / plain_secs_n),
        ),
        (
            format!("infer_img_per_s_b{}", options.batch),
            format!("{:.2}", options.batch as f64 / secs_n),
        ),
        (
            format!("forward_ms_b{}", options.batch),
            format!("{:.1}", secs_n * 1000.0),
        ),
    ]
}
