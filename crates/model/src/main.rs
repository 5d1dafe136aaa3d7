//! `garm`: train the GarmNet ablations, predict on images, export predictions for
//! `garm-eval`, list and recover runs, and benchmark the model.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use garm_eval::EvalSet;
mod runs;

use garm_io::Staged;
use garm_model::backend;
use garm_model::bench::{BenchOptions, bench_infer, bench_train};
use garm_model::predict::{Predictor, read_image};
use garm_model::train::validate::{
    ground_truth_set, predict_samples, prediction_record, prediction_set,
};
use garm_model::train::{Ablation, TrainConfig, TrainOptions, train};
use garm_model::{GarmNetConfig, TrunkConfig};

/// Large tensors are reused across training steps instead of being mapped and cleared by
/// the kernel every time (see `garm_kernels::alloc`).
#[global_allocator]
static ALLOC: garm_kernels::alloc::BlockCache =
    garm_kernels::alloc::BlockCache::new(garm_kernels::alloc::DEFAULT_BUDGET);

/// GarmNet: garment class, box and landmarks from one top-view image.
#[derive(Parser, Debug)]
#[command(
    version,
    about,
    long_about = None,
    after_help = "Environment (a value that is not a number is an error):\n  \
        GARM_ALLOC_CACHE_MB  freed large blocks kept for the next training step, MiB \
        (default 3072)\n  \
        GARM_CONV_KEEP_MB    largest im2col matrix a training convolution keeps for its \
        weight gradient, MiB (default 64; 0 rebuilds every one)\n  \
        GARM_SPIN_MS         how long an idle CPU thread spins for work before it sleeps \
        for the rest of the command, ms (default 1000; 0 never spins)"
)]
struct Cli {
    /// Compute backend: cpu (burn flex), cuda or wgpu (when built with that feature).
    #[arg(long, global = true, default_value = "cpu")]
    backend: String,
    /// CPU threads, 1 to 1024 (default: all cores, or RAYON_NUM_THREADS).
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..=1024))]
    threads: Option<u16>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Train one ablation on a dataset bundle; writes RUN/run.mcap, checkpoints and RUN/model.bpk.
    Train {
        /// Dataset bundle with a split (`garm-data import` + `garm-data split`; `ad` needs
        /// `garm-data augment`).
        #[arg(long)]
        data: PathBuf,
        /// Which ablation of the paper to train.
        #[arg(long, value_enum)]
        ablation: Ablation,
        /// Training configuration (JSON, e.g. configs/quick.json); every field's allowed
        /// range is in configs/README.md, and an out-of-range value is refused before
        /// anything is written.
        #[arg(long)]
        config: PathBuf,
        /// Run folder (refused if it exists, unless --resume). It is created only once the
        /// run can start, and removed again if the run fails or is interrupted before its
        /// first epoch ends.
        #[arg(long)]
        out: PathBuf,
        /// Override the config's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Initialise the trunk from a torchvision ResNet state dict (`.pth` or
        /// `.safetensors`, e.g. torchvision's `resnet50` ImageNet weights); overrides the
        /// config's `pretrained`, and the run's saved config records it.
        #[arg(long)]
        pretrained: Option<PathBuf>,
        /// Continue the run in --out from its last checkpoint; refused unless the config
        /// (seed and pretrained weights included), the ablation and the data are those the
        /// run was started with.
        #[arg(long)]
        resume: bool,
        /// Stop after this many epochs, at least 1 (the run can be resumed later).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        stop_after: Option<u32>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Predict garment and landmarks on images; coordinates in each image's pixels.
    Predict {
        /// Trained run folder.
        #[arg(long)]
        run: PathBuf,
        /// Images, PNG or JPEG (recognised by their content, not their name). Each
        /// prediction's id is the file stem; images whose stems collide get their path
        /// instead (`a/img.png`, `b/img.png` -> `a_img`, `b_img`).
        #[arg(required_unless_present = "mcap", conflicts_with = "mcap")]
        images: Vec<PathBuf>,
        /// Write predictions here (garm-eval JSON) instead of stdout; with --mcap, the
        /// annotated MCAP file (required).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write one overlay PNG per image (`ID.png`) into this new folder; it appears only
        /// when every image has been predicted.
        #[arg(long, conflicts_with = "mcap")]
        overlay: Option<PathBuf>,
        /// Predict on the camera frames of a robot log instead of image files: every
        /// `sensor_msgs/msg/Image` (rgb8, bgr8, rgba8, bgra8, mono8) and
        /// `sensor_msgs/msg/CompressedImage` (jpeg, png) in CDR, and `foxglove.CompressedImage`
        /// in JSON. --out gets the chosen topics' messages unchanged plus, per image,
        /// `TOPIC/garmnet/annotations` (foxglove.ImageAnnotations) and
        /// `TOPIC/garmnet/prediction` (JSON), stamped with the image's timestamp.
        #[arg(long, value_name = "IN.mcap")]
        mcap: Option<PathBuf>,
        /// With --mcap: the topics to annotate (repeatable; default: every topic whose
        /// schema is an image).
        #[arg(long = "topic", requires = "mcap")]
        topics: Vec<String>,
        /// With --mcap: count and skip messages of unsupported schemas or encodings on the
        /// chosen topics (copied unannotated) instead of failing.
        #[arg(long, requires = "mcap")]
        skip_unsupported: bool,
        /// With --mcap: frames per forward pass, 1 to 256.
        #[arg(long, default_value_t = 8, requires = "mcap", value_parser = clap::value_parser!(u16).range(1..=256))]
        batch: u16,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Replace an existing --out file or --overlay folder.
        #[arg(long)]
        force: bool,
    },
    /// Write the ground truth and the predictions of a bundle split as garm-eval JSON
    /// (paper frame: 224 x 224 pixels).
    Export {
        /// Trained run folder.
        #[arg(long)]
        run: PathBuf,
        /// Dataset bundle with a split.
        #[arg(long)]
        data: PathBuf,
        /// Which split.
        #[arg(long, value_enum, default_value = "val")]
        split: SplitArg,
        /// Ground-truth output file.
        #[arg(long)]
        gt: PathBuf,
        /// Predictions output file (must differ from --gt).
        #[arg(long)]
        pred: PathBuf,
        /// Also write the per-anchor predictions (every cell's argmax class, its
        /// probability and its offset, paper frame) that the original code's landmark
        /// mAP ranks: `garm-eval --protocol original --anchors FILE` scores the paper's
        /// way (format in crates/eval/README.md).
        #[arg(long)]
        anchors: Option<PathBuf>,
        /// Overwrite existing output files (all are checked before any is written).
        #[arg(long)]
        force: bool,
    },
    /// The detector's ceiling: the ground-truth targets of a split decoded as if they were
    /// predictions (every positive anchor at score 1, its exact offset) and scored like a
    /// model. The best any model can reach with that anchor grid and box.
    Ceiling {
        /// Dataset bundle with a split (only its landmarks are read).
        #[arg(long)]
        data: PathBuf,
        /// Training configurations to measure (e.g. configs/quick.json configs/paper.json);
        /// each is named by its file stem.
        #[arg(long = "config", required = true, num_args = 1..)]
        configs: Vec<PathBuf>,
        /// Which split.
        #[arg(long, value_enum, default_value = "val")]
        split: SplitArg,
        /// Also write the results as `ceiling.json` (the format `garm-report` reads).
        #[arg(long)]
        json: Option<PathBuf>,
        /// Overwrite an existing --json file.
        #[arg(long)]
        force: bool,
    },
    /// Inspect run logs.
    Runs {
        #[command(subcommand)]
        command: RunsCommand,
    },
    /// Measure training throughput or inference speed on random data (key=value lines).
    Bench {
        /// What to measure.
        #[arg(value_enum)]
        what: BenchWhat,
        /// Trunk: resnet18, resnet34, resnet50 (not with --config).
        #[arg(long, default_value = "resnet50", conflicts_with = "config")]
        trunk: String,
        /// Base width of the trunk, 1 to 1024 (64 in torchvision; not with --config).
        #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u16).range(1..=1024), conflicts_with = "config")]
        width: u16,
        /// Input side in pixels: a multiple of 16 from 64 to 2048 (not with --config).
        #[arg(long, default_value_t = 224, value_parser = clap::value_parser!(u16).range(64..=2048), conflicts_with = "config")]
        size: u16,
        /// Batch size, 2 to 4096 (batch norm needs two samples to train).
        #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u16).range(2..=4096))]
        batch: u16,
        /// Timed training steps, 1 to 10000.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=10000))]
        steps: u16,
        /// Timed batch-1 forward passes, 1 to 10000.
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u16).range(1..=10000))]
        iters: u16,
        /// GarmNet-B (the bridge), as the PyTorch reference.
        #[arg(long)]
        bridge: bool,
        /// Take the model and the optimizer from a training config instead of
        /// --trunk/--width/--size and the paper's Adadelta 1.0.
        #[arg(long)]
        config: Option<PathBuf>,
        /// CPU convolution: this crate's im2col + gemm kernels, or burn-flex's own (to
        /// measure the difference).
        #[arg(long, value_enum, default_value_t = ConvArg::Garm)]
        conv: ConvArg,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ConvArg {
    Garm,
    Burn,
}

#[derive(Subcommand, Debug)]
enum RunsCommand {
    /// List the runs under a folder with ablation, epochs done and final metrics.
    List {
        /// Folder holding run folders.
        #[arg(default_value = "runs")]
        dir: PathBuf,
    },
    /// Rewrite a truncated run log (e.g. after a kill) into a complete MCAP file.
    Recover {
        /// The damaged run.mcap.
        file: PathBuf,
        /// Output file (default: FILE with .recovered.mcap).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing output file (never the input).
        #[arg(long)]
        force: bool,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum SplitArg {
    Train,
    Val,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum BenchWhat {
    Train,
    Infer,
}

fn main() {
    // First, before any thread exists: Ctrl-C then removes staged outputs (garm-io).
    garm_io::interrupt::install();
    restore_default_sigpipe();
    if let Err(err) = memory_limits_from_env().and_then(|()| run(Cli::parse())) {
        // A failure caused by Ctrl-C removing the output: exit 130, quietly.
        garm_io::interrupt::exit_if_interrupted();
        eprintln!("error: {err}");
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

/// Stages `text` for `path` (refused if it exists without `force`); the caller commits
/// it once every output of the command is ready.
fn stage_text(path: &Path, text: &str, force: bool, inputs: &[&Path]) -> Result<Staged> {
    let staged = Staged::file(path, force, inputs)?;
    std::fs::write(staged.path(), text)
        .with_context(|| format!("cannot write {}", staged.path().display()))?;
    Ok(staged)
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

/// `GARM_ALLOC_CACHE_MB` (freed large blocks the allocator keeps, default 3072) and
/// `GARM_CONV_KEEP_MB` (the largest im2col matrix a training convolution keeps for its
/// weight gradient, default 64; 0 rebuilds every one), both in MiB.
fn memory_limits_from_env() -> Result<()> {
    let mib = |name: &str| -> Result<Option<usize>> {
        match std::env::var(name) {
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(_)) => bail!("{name} is not valid UTF-8"),
            Ok(v) => v
                .trim()
                .parse::<usize>()
                .ok()
                .filter(|mb| mb.checked_shl(20).is_some_and(|b| b >> 20 == *mb))
                .map(Some)
                .with_context(|| format!("{name}={v:?} is not a size in MiB (0 or more)")),
        }
    };
    if let Some(mb) = mib("GARM_ALLOC_CACHE_MB")? {
        ALLOC.set_budget(mb << 20);
    }
    if let Some(mb) = mib("GARM_CONV_KEEP_MB")? {
        garm_kernels::conv::keep::set_limit_bytes(mb << 20);
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    let spin = spin_limit_from_env()?;
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build_global()
            .context("cannot set the thread count")?;
    }
    // The command runs on one of the pool's workers, not on the main thread: a parallel
    // kernel called from outside the pool is handed to a worker while the caller sleeps
    // until it is done (two thread switches per call, hundreds of calls per training
    // step); from a worker, the other workers steal parts of it and the caller computes
    // too. Meanwhile the other workers spin for work instead of sleeping between calls
    // (`garm_kernels::spin`). The work is cut by shape either way, so the results are the
    // same bits.
    garm_kernels::spin::with_spinning_workers(spin, || run_command(cli))
}

/// `GARM_SPIN_MS`: how long an idle worker spins for work before it sleeps for the rest
/// of the command (default 1000; 0 never spins).
fn spin_limit_from_env() -> Result<std::time::Duration> {
    match std::env::var("GARM_SPIN_MS") {
        Err(std::env::VarError::NotPresent) => Ok(garm_kernels::spin::DEFAULT_IDLE_LIMIT),
        Err(std::env::VarError::NotUnicode(_)) => bail!("GARM_SPIN_MS is not valid UTF-8"),
        Ok(v) => v
            .trim()
            .parse::<u64>()
            .map(std::time::Duration::from_millis)
            .with_context(|| format!("GARM_SPIN_MS={v:?} is not a number of milliseconds")),
    }
}

fn run_command(cli: Cli) -> Result<()> {
    let device = backend::select(&cli.backend)?;
    match cli.command {
        Command::Train {
            data,
            ablation,
            config,
            out,
            seed,
            pretrained,
            resume,
            stop_after,
            quiet,
        } => {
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
        Command::Predict {
            run,
            images,
            out,
            overlay,
            mcap: Some(input),
            topics,
            skip_unsupported,
            batch,
            quiet,
            force,
        } => {
            let out = out.context("--mcap needs --out OUT.mcap")?;
            let staged = Staged::file(&out, force, &[input.as_path(), run.as_path()])?;
            debug_assert!(images.is_empty() && overlay.is_none());
            let predictor = Predictor::load(&run, &device)
                .with_context(|| format!("cannot load run {}", run.display()))?;
            let summary = garm_model::robotlog::predict_mcap(
                &predictor,
                &garm_model::robotlog::McapPredictOptions {
                    input: input.clone(),
                    output: staged.path().to_path_buf(),
                    topics,
                    skip_unsupported,
                    batch: batch as usize,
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
        Command::Predict {
            run,
            images,
            out,
            overlay,
            mcap: None,
            force,
            ..
        } => {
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
            let predictor = Predictor::load(&run, &device)
                .with_context(|| format!("cannot load run {}", run.display()))?;
            let mut set = EvalSet { images: Vec::new() };
            for (path, id) in images.iter().zip(image_ids(&images)) {
                let image = read_image(path)?;
                let p = predictor.predict(&[&image]).remove(0);
                if let Some(dir) = &overlay_dir {
                    let drawn = garm_model::overlay::draw_prediction(&image, &p);
                    let file = dir.path().join(format!("{id}.png"));
                    drawn
                        .save_with_format(&file, image::ImageFormat::Png)
                        .with_context(|| format!("cannot write {}", file.display()))?;
                }
                set.images.push(prediction_record(&id, &p, 1.0));
            }
            let json = serde_json::to_string_pretty(&set)?;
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
        Command::Export {
            run,
            data,
            split,
            gt,
            pred,
            anchors,
            force,
        } => {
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
            let split = match split {
                SplitArg::Train => garm_data::sample::Split::Train,
                SplitArg::Val => garm_data::sample::Split::Val,
            };
            let size = predictor.config.model.image_size;
            let samples = garm_model::train::data::load_split(&bundle, split, size as u32)?;
            let predictions = predict_samples(
                &predictor.model,
                &samples,
                &predictor.grid,
                predictor.decode_options(),
                predictor.config.batch_size,
                &device,
            );
            let gt_file = stage_text(
                &gt,
                &serde_json::to_string_pretty(&ground_truth_set(&samples, size as f32))?,
                force,
                &inputs,
            )?;
            let pred_file = stage_text(
                &pred,
                &serde_json::to_string_pretty(&prediction_set(
                    &samples,
                    &predictions,
                    size as f32,
                ))?,
                force,
                &inputs,
            )?;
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
        Command::Ceiling {
            data,
            configs,
            split,
            json,
            force,
        } => {
            if let Some(path) = &json {
                let inputs: Vec<&Path> = configs
                    .iter()
                    .map(PathBuf::as_path)
                    .chain([data.as_path()])
                    .collect();
                garm_io::check_output(path, force, &inputs)?;
            }
            let bundle = garm_data::bundle::Bundle::open(&data)?;
            let split = match split {
                SplitArg::Train => garm_data::sample::Split::Train,
                SplitArg::Val => garm_data::sample::Split::Val,
            };
            let mut ceilings = Vec::new();
            for path in &configs {
                let cfg = TrainConfig::from_file(path)?;
                let profile = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                let samples = garm_model::ceiling::landmark_samples(
                    &bundle,
                    split,
                    cfg.model.image_size as u32,
                )?;
                let c = garm_model::ceiling::ceiling(&profile, &cfg.model, &samples)?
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
                let text =
                    serde_json::to_string_pretty(&serde_json::json!({ "ceilings": ceilings }))?;
                let inputs = [data.as_path()];
                stage_text(&path, &(text + "\n"), force, &inputs)?.commit()?;
            }
            Ok(())
        }
        Command::Runs { command } => match command {
            RunsCommand::List { dir } => runs::list(&dir),
            RunsCommand::Recover { file, out, force } => {
                let out = out.unwrap_or_else(|| file.with_extension("recovered.mcap"));
                let staged = Staged::file(&out, force, &[file.as_path()])?;
                let report = garm_runlog::recover(&file, staged.path())
                    .with_context(|| format!("cannot recover {}", file.display()))?;
                staged.commit()?;
                println!("{report:?}");
                println!("wrote {}", out.display());
                Ok(())
            }
        },
        Command::Bench {
            what,
            trunk,
            width,
            size,
            batch,
            steps,
            iters,
            bridge,
            config,
            conv,
        } => {
            garm_kernels::conv::set_impl(match conv {
                ConvArg::Garm => garm_kernels::conv::ConvImpl::Garm,
                ConvArg::Burn => garm_kernels::conv::ConvImpl::Burn,
            });
            let (model, optimizer) = match config {
                Some(path) => {
                    let train = TrainConfig::from_file(&path)?;
                    (train.model.with_bridge(bridge), train.optimizer)
                }
                None => {
                    let trunk = TrunkConfig::by_name(&trunk)
                        .with_context(|| {
                            format!("unknown trunk {trunk} (resnet18, resnet34, resnet50)")
                        })?
                        .with_base_width(width as usize);
                    let model = GarmNetConfig::new(trunk)
                        .with_image_size(size as usize)
                        .with_bridge(bridge);
                    // The same ranges as a training config's `model` (e.g. --size a
                    // multiple of 16 with room for an anchor grid).
                    garm_model::bench::as_train_config(&model, batch as usize)
                        .check()
                        .context("invalid benchmark model")?;
                    (model, garm_model::bench::paper_optimizer())
                }
            };
            let options = BenchOptions {
                model: model.clone(),
                batch: batch as usize,
                steps: steps as usize,
                infer_iters: iters as usize,
                optimizer: optimizer.clone(),
            };
            println!("backend={}", backend::describe(&device));
            println!("threads={}", rayon::current_num_threads());
            println!("conv={conv:?}");
            println!(
                "trunk={:?}{:?}x{} size={} batch={} bridge={}",
                model.trunk.block,
                model.trunk.blocks,
                model.trunk.base_width,
                model.image_size,
                batch,
                model.bridge
            );
            // The config's own name for the optimizer (its serde `kind` tag).
            let kind = serde_json::to_value(&optimizer)?["kind"].clone();
            println!(
                "optimizer={} lr={}",
                kind.as_str().unwrap_or("?"),
                optimizer.learning_rate()
            );
            let lines = match what {
                BenchWhat::Train => bench_train(&options, &device),
                BenchWhat::Infer => bench_infer(&options, &device),
            };
            for (k, v) in lines {
                println!("{k}={v}");
            }
            let stats = ALLOC.stats();
            println!("alloc_cache_hits={}", stats.hits);
            println!("alloc_cache_misses={}", stats.misses);
            Ok(())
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
