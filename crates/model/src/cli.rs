//! The command line of `garm`: clap's types, whose doc comments are the `--help` text.
//! Each command's work is in `commands/`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use garm_model::train::Ablation;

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
pub struct Cli {
    /// Compute backend: cpu (burn flex), cuda or wgpu (when built with that feature).
    #[arg(long, global = true, default_value = "cpu")]
    pub backend: String,
    /// CPU threads, 1 to 1024 (default: all cores, or RAYON_NUM_THREADS).
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub threads: Option<u16>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train one ablation on a dataset bundle; writes RUN/run.mcap, checkpoints and RUN/model.bpk.
    Train(TrainArgs),
    /// Predict garment and landmarks on images; coordinates in each image's pixels.
    Predict(PredictArgs),
    /// Write the ground truth and the predictions of a bundle split as garm-eval JSON
    /// (paper frame: 224 x 224 pixels).
    Export(ExportArgs),
    /// The detector's ceiling: the ground-truth targets of a split decoded as if they were
    /// predictions (every positive anchor at score 1, its exact offset) and scored like a
    /// model. The best any model can reach with that anchor grid and box.
    Ceiling(CeilingArgs),
    /// Inspect run logs.
    Runs {
        #[command(subcommand)]
        command: RunsCommand,
    },
    /// Measure training throughput or inference speed on random data (key=value lines);
    /// `train` also times steps whose batch is transformed by `train_augment` (the
    /// config's when enabled, else the section's defaults) and prints the ratio.
    Bench(BenchArgs),
}

// The arguments of `garm train` (its help text is the variant's doc comment).
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Dataset bundle with a split (`garm-data import` + `garm-data split`; `ad` needs
    /// `garm-data augment`).
    #[arg(long)]
    pub data: PathBuf,
    /// Which ablation of the paper to train.
    #[arg(long, value_enum)]
    pub ablation: AblationArg,
    /// Training configuration (JSON, e.g. configs/quick.json, which augments every training
    /// image anew each epoch: its `train_augment` section); every field's allowed range is in configs/README.md, and an out-of-range value is
    /// refused before anything is written.
    #[arg(long)]
    pub config: PathBuf,
    /// Run folder (refused if it exists, unless --resume). It is created only once the
    /// run can start, and removed again if the run fails or is interrupted before its
    /// first epoch ends.
    #[arg(long)]
    pub out: PathBuf,
    /// Override the config's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Initialise the trunk from a torchvision ResNet state dict (`.pth` or
    /// `.safetensors`, e.g. torchvision's `resnet50` ImageNet weights); overrides the
    /// config's `pretrained`, and the run's saved config records it.
    #[arg(long)]
    pub pretrained: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint; refused unless the config
    /// (seed and pretrained weights included), the ablation and the data are those the
    /// run was started with.
    #[arg(long)]
    pub resume: bool,
    /// Stop after this many epochs, at least 1 (the run can be resumed later).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub stop_after: Option<u32>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

// The arguments of `garm predict` (its help text is the variant's doc comment).
#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("drawn").args(["overlay", "mcap"]).multiple(true)))]
pub struct PredictArgs {
    /// Trained run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// Images, PNG or JPEG (recognised by their content, not their name). Each
    /// prediction's id is the file stem; images whose stems collide get their path
    /// instead (`a/img.png`, `b/img.png` -> `a_img`, `b_img`).
    #[arg(required_unless_present_any = ["mcap", "ctu"], conflicts_with_all = ["mcap", "ctu"])]
    pub images: Vec<PathBuf>,
    /// Predict the colour photo of every annotated sample of a CTU tree (FlatAndWrinkled/
    /// and Folded/ with cloA*.yaml, or a flat folder of them) instead of image files; each
    /// prediction's id is the sample's (`cloA00023`). With --overlay, each photo's ground
    /// truth is drawn too (`ID.gt.png`). The run must have CTU's classes.
    #[arg(long, value_name = "CTU_DIR", conflicts_with = "mcap")]
    pub ctu: Option<PathBuf>,
    /// With --ctu: also write the tree's ground truth here, as garm-eval JSON in each
    /// photo's pixels (the garment box spans the landmarks, as `garm-data import` makes it).
    #[arg(long, value_name = "GT.json", requires = "ctu")]
    pub gt: Option<PathBuf>,
    /// Write predictions here (garm-eval JSON) instead of stdout; with --mcap, the
    /// annotated MCAP file (required).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write one overlay PNG per image (`ID.png`) into this new folder; it appears only
    /// when every image has been predicted.
    #[arg(long, conflicts_with = "mcap")]
    pub overlay: Option<PathBuf>,
    /// What the overlay (--overlay, or the annotations of --mcap) writes beside each
    /// point: `short` its key (the initials of its name, `LSO` for left-sleeve-outer,
    /// explained in the legend), `full` its name, `none` nothing.
    #[arg(long, value_enum, default_value = "short", requires = "drawn")]
    pub labels: garm_layout::Labels,
    /// Predict on the camera frames of a robot log instead of image files: every
    /// `sensor_msgs/msg/Image` (rgb8, bgr8, rgba8, bgra8, mono8) and
    /// `sensor_msgs/msg/CompressedImage` (jpeg, png) in CDR, and `foxglove.CompressedImage`
    /// in JSON. --out gets the chosen topics' messages unchanged plus, per image,
    /// `TOPIC/garmnet/annotations` (foxglove.ImageAnnotations) and
    /// `TOPIC/garmnet/prediction` (JSON), stamped with the image's timestamp.
    #[arg(long, value_name = "IN.mcap")]
    pub mcap: Option<PathBuf>,
    /// With --mcap: the topics to annotate (repeatable; default: every topic whose
    /// schema is an image).
    #[arg(long = "topic", requires = "mcap")]
    pub topics: Vec<String>,
    /// With --mcap: count and skip messages of unsupported schemas or encodings on the
    /// chosen topics (copied unannotated) instead of failing.
    #[arg(long, requires = "mcap")]
    pub skip_unsupported: bool,
    /// With --mcap: frames per forward pass, 1 to 256.
    #[arg(long, default_value_t = 8, requires = "mcap", value_parser = clap::value_parser!(u16).range(1..=256))]
    pub batch: u16,
    #[command(flatten)]
    pub decoding: DecodeArgs,
    /// What --out (or stdout) gets: `json`, garm-eval's prediction JSON; `coco`, a COCO
    /// results list (`image_id`, `category_id`, `keypoints`, `score`, `bbox`; keypoints in
    /// the predicted garment's layout of `garm-data export --format coco`) for COCO's
    /// keypoint evaluation, which needs --decode per-class (one point per keypoint).
    #[arg(long, value_enum, default_value = "json", conflicts_with = "mcap")]
    pub format: PredictFormat,
    /// With --format coco: each image's `image_id` from this COCO file, by file name
    /// (`images[].file_name`; `annotations/val.json` of `garm-data export`), instead of
    /// 1, 2, ... in the order the images are given.
    #[arg(long, value_name = "COCO.json", conflicts_with = "mcap")]
    pub coco_images: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Replace an existing --out file or --overlay folder.
    #[arg(long)]
    pub force: bool,
}

// The arguments of `garm export` (its help text is the variant's doc comment).
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Trained run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// Dataset bundle with a split.
    #[arg(long)]
    pub data: PathBuf,
    /// Which split.
    #[arg(long, value_enum, default_value = "val")]
    pub split: SplitArg,
    /// Ground-truth output file.
    #[arg(long)]
    pub gt: PathBuf,
    /// Predictions output file (must differ from --gt).
    #[arg(long)]
    pub pred: PathBuf,
    /// Also write the per-anchor predictions (every cell's argmax class, its
    /// probability and its offset, paper frame) that the original code's landmark
    /// mAP ranks: `garm-eval --protocol original --anchors FILE` scores the paper's
    /// way (format in crates/eval/README.md).
    #[arg(long)]
    pub anchors: Option<PathBuf>,
    #[command(flatten)]
    pub decoding: DecodeArgs,
    /// What --gt and --pred get: `json`, garm-eval's files; `coco`, a COCO keypoints
    /// ground truth (images `ID.png` in the paper frame, the run's categories) and the
    /// COCO results list for it, which pycocotools' `COCOeval(gt, gt.loadRes(pred),
    /// "keypoints")` scores; needs --decode per-class (one point per keypoint).
    #[arg(long, value_enum, default_value = "json")]
    pub format: PredictFormat,
    /// Overwrite existing output files (all are checked before any is written).
    #[arg(long)]
    pub force: bool,
}

// The arguments of `garm ceiling` (its help text is the variant's doc comment).
#[derive(Args, Debug)]
pub struct CeilingArgs {
    /// Dataset bundle with a split (only its landmarks are read).
    #[arg(long)]
    pub data: PathBuf,
    /// Training configurations to measure (e.g. configs/quick.json configs/paper.json);
    /// each is named by its file stem.
    #[arg(long = "config", required = true, num_args = 1..)]
    pub configs: Vec<PathBuf>,
    /// Which split.
    #[arg(long, value_enum, default_value = "val")]
    pub split: SplitArg,
    /// Also write the results as `ceiling.json` (the format `garm-report` reads).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Overwrite an existing --json file.
    #[arg(long)]
    pub force: bool,
}

// The arguments of `garm bench` (its help text is the variant's doc comment).
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(value_enum)]
    pub what: BenchWhat,
    /// Trunk: resnet18, resnet34, resnet50 (not with --config).
    #[arg(long, default_value = "resnet50", conflicts_with = "config")]
    pub trunk: String,
    /// Base width of the trunk, 1 to 1024 (64 in torchvision; not with --config).
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u16).range(1..=1024), conflicts_with = "config")]
    pub width: u16,
    /// Input side in pixels: a multiple of 16 from 64 to 2048 (not with --config).
    #[arg(long, default_value_t = 224, value_parser = clap::value_parser!(u16).range(64..=2048), conflicts_with = "config")]
    pub size: u16,
    /// Batch size, 2 to 4096 (batch norm needs two samples to train).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u16).range(2..=4096))]
    pub batch: u16,
    /// Timed training steps, 1 to 10000.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=10000))]
    pub steps: u16,
    /// Timed batch-1 forward passes, 1 to 10000.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u16).range(1..=10000))]
    pub iters: u16,
    /// GarmNet-B (the bridge), as the PyTorch reference.
    #[arg(long)]
    pub bridge: bool,
    /// Take the model and the optimizer from a training config instead of
    /// --trunk/--width/--size and the paper's Adadelta 1.0.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// CPU convolution: this crate's im2col + gemm kernels, or burn-flex's own (to
    /// measure the difference).
    #[arg(long, value_enum, default_value_t = ConvArg::Garm)]
    pub conv: ConvArg,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ConvArg {
    Garm,
    Burn,
}

#[derive(Subcommand, Debug)]
pub enum RunsCommand {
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

/// Which decoded landmarks `garm predict` and `garm export` keep.
#[derive(Args, Debug, Clone, Copy)]
pub struct DecodeArgs {
    /// `all`: every cell whose landmark class scores above the run's threshold (the
    /// paper's decoding; duplicates included, what the mAP is measured on). `per-class`:
    /// per landmark class at most as many points as the predicted garment can have of it
    /// (one; two for each fold line; none for a landmark it lacks), the best-scoring:
    /// one point per landmark, for a robot that grasps them.
    #[arg(long, value_enum, default_value = "all")]
    pub decode: DecodeArg,
    /// Keep no two points of one class closer than this many pixels (the better
    /// scoring wins): of the image given (`garm predict`) or of the 224-px paper frame
    /// (`garm export`); 0 keeps them all.
    #[arg(long, default_value_t = 0.0, value_name = "PX", value_parser = min_distance)]
    pub min_distance: f32,
}

fn min_distance(text: &str) -> Result<f32, String> {
    let v: f32 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if !(0.0..=100_000.0).contains(&v) {
        return Err(format!("{v} is outside [0, 100000] px"));
    }
    Ok(v)
}

/// `garm predict --format`, `garm export --format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PredictFormat {
    Json,
    Coco,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DecodeArg {
    All,
    PerClass,
}

impl DecodeArgs {
    /// The selection, with the least distance multiplied by `scale` (into the frame the
    /// predictions are decoded in).
    pub fn selection(&self, scale: f32) -> garm_model::decode::Selection {
        garm_model::decode::Selection {
            mode: match self.decode {
                DecodeArg::All => garm_model::decode::DecodeMode::All,
                DecodeArg::PerClass => garm_model::decode::DecodeMode::PerClass,
            },
            min_distance_px: self.min_distance * scale,
        }
    }

    /// What a prediction file records of it.
    pub fn record(&self) -> garm_eval::DecodingRecord {
        garm_eval::DecodingRecord {
            mode: self.selection(1.0).mode.as_str().to_string(),
            min_distance_px: f64::from(self.min_distance),
        }
    }
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SplitArg {
    Train,
    Val,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum BenchWhat {
    Train,
    Infer,
}

/// `--ablation`: its values and their help come from [`Ablation`] (`garm-taxonomy`).
#[derive(Debug, Clone, Copy)]
pub struct AblationArg(pub Ablation);

impl ValueEnum for AblationArg {
    fn value_variants<'a>() -> &'a [Self] {
        const VARIANTS: [AblationArg; 4] = {
            let all = Ablation::ALL;
            [
                AblationArg(all[0]),
                AblationArg(all[1]),
                AblationArg(all[2]),
                AblationArg(all[3]),
            ]
        };
        &VARIANTS
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.0.id()).help(self.0.description()))
    }
}
