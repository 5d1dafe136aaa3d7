//! `garm`: train the GarmNet ablations, predict on images, export predictions for
//! `garm-eval`, list and recover runs, and benchmark the model.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use garm_eval::EvalSet;
mod runs;

use garm_model::backend;
use garm_model::bench::{BenchOptions, bench_infer, bench_train};
use garm_model::predict::{Predictor, read_image};
use garm_model::train::validate::{
    ground_truth_set, predict_samples, prediction_record, prediction_set,
};
use garm_model::train::{Ablation, TrainConfig, TrainOptions, train};
use garm_model::{GarmNetConfig, TrunkConfig};

/// Large tensors are reused across training steps instead of being mapped and cleared by
/// the kernel every time (see `garm_model::alloc`).
#[global_allocator]
static ALLOC: garm_model::alloc::BlockCache =
    garm_model::alloc::BlockCache::new(garm_model::alloc::DEFAULT_BUDGET);

/// GarmNet: garment class, box and landmarks from one top-view image.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    /// Compute backend: cpu (burn flex), cuda or wgpu (when built with that feature).
    #[arg(long, global = true, default_value = "cpu")]
    backend: String,
    /// CPU threads (default: all cores, or RAYON_NUM_THREADS).
    #[arg(long, global = true)]
    threads: Option<usize>,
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
        /// Training configuration (JSON, e.g. configs/quick.json).
        #[arg(long)]
        config: PathBuf,
        /// Run folder (refused if it exists, unless --resume).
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
        /// Continue the run in --out from its last checkpoint.
        #[arg(long)]
        resume: bool,
        /// Stop after this many epochs (the run can be resumed later).
        #[arg(long)]
        stop_after: Option<usize>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Predict garment and landmarks on images; coordinates in each image's pixels.
    Predict {
        /// Trained run folder.
        #[arg(long)]
        run: PathBuf,
        /// Images (PNG or JPEG).
        #[arg(required = true)]
        images: Vec<PathBuf>,
        /// Write predictions here (garm-eval JSON) instead of stdout.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write one overlay PNG per image into this folder.
        #[arg(long)]
        overlay: Option<PathBuf>,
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
        /// Predictions output file.
        #[arg(long)]
        pred: PathBuf,
        /// Overwrite existing output files.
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
        /// Trunk: resnet18, resnet34, resnet50.
        #[arg(long, default_value = "resnet50")]
        trunk: String,
        /// Base width of the trunk (64 in torchvision).
        #[arg(long, default_value_t = 64)]
        width: usize,
        /// Input side in pixels.
        #[arg(long, default_value_t = 224)]
        size: usize,
        /// Batch size.
        #[arg(long, default_value_t = 30)]
        batch: usize,
        /// Timed training steps.
        #[arg(long, default_value_t = 3)]
        steps: usize,
        /// Timed batch-1 forward passes.
        #[arg(long, default_value_t = 10)]
        iters: usize,
        /// GarmNet-B (the bridge), as the PyTorch reference.
        #[arg(long)]
        bridge: bool,
        /// Take the model from a training config instead of --trunk/--width/--size.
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
    restore_default_sigpipe();
    if let Some(mb) = std::env::var("GARM_ALLOC_CACHE_MB")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        ALLOC.set_budget(mb << 20);
    }
    if let Err(err) = run(Cli::parse()) {
        eprintln!("error: {err}");
        for cause in err.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

fn write_new(path: &Path, text: &str, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!("refusing to overwrite {} (pass --force)", path.display());
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

fn run(cli: Cli) -> Result<()> {
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("cannot set the thread count")?;
    }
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
                stop_after_epochs: stop_after,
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
        } => {
            let predictor = Predictor::load(&run, &device)
                .with_context(|| format!("cannot load run {}", run.display()))?;
            let mut set = EvalSet { images: Vec::new() };
            if let Some(dir) = &overlay {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            for path in &images {
                let image = read_image(path)?;
                let p = predictor.predict(&[&image]).remove(0);
                let id = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| path.display().to_string());
                if let Some(dir) = &overlay {
                    let drawn = garm_model::overlay::draw_prediction(&image, &p);
                    let file = dir.join(format!("{id}.png"));
                    drawn
                        .save(&file)
                        .with_context(|| format!("cannot write {}", file.display()))?;
                }
                set.images.push(prediction_record(&id, &p, 1.0));
            }
            let json = serde_json::to_string_pretty(&set)?;
            match out {
                Some(path) => write_new(&path, &json, true)?,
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
            force,
        } => {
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
            write_new(
                &gt,
                &serde_json::to_string_pretty(&ground_truth_set(&samples, size as f32))?,
                force,
            )?;
            write_new(
                &pred,
                &serde_json::to_string_pretty(&prediction_set(
                    &samples,
                    &predictions,
                    size as f32,
                ))?,
                force,
            )?;
            println!(
                "{} images -> {} and {}",
                samples.len(),
                gt.display(),
                pred.display()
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
            if let Some(path) = &json
                && path.exists()
                && !force
            {
                bail!("refusing to overwrite {} (pass --force)", path.display());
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
                write_new(&path, &(text + "\n"), force)?;
            }
            Ok(())
        }
        Command::Runs { command } => match command {
            RunsCommand::List { dir } => runs::list(&dir),
            RunsCommand::Recover { file, out } => {
                let out = out.unwrap_or_else(|| file.with_extension("recovered.mcap"));
                if out.exists() {
                    bail!("refusing to overwrite {}", out.display());
                }
                let report = garm_runlog::recover(&file, &out)
                    .with_context(|| format!("cannot recover {}", file.display()))?;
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
            garm_model::conv::set_impl(match conv {
                ConvArg::Garm => garm_model::conv::ConvImpl::Garm,
                ConvArg::Burn => garm_model::conv::ConvImpl::Burn,
            });
            let model = match config {
                Some(path) => TrainConfig::from_file(&path)?.model.with_bridge(bridge),
                None => {
                    let trunk = TrunkConfig::by_name(&trunk)
                        .with_context(|| {
                            format!("unknown trunk {trunk} (resnet18, resnet34, resnet50)")
                        })?
                        .with_base_width(width);
                    GarmNetConfig::new(trunk)
                        .with_image_size(size)
                        .with_bridge(bridge)
                }
            };
            let options = BenchOptions {
                model: model.clone(),
                batch,
                steps,
                infer_iters: iters,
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
