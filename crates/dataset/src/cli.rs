//! The command line of `garm-data`: clap's types, whose doc comments are the `--help`
//! text; `main.rs` runs each command.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use garm_data::augment::HueMode;
use garm_data::import;
use garm_synth as synth;

/// Dataset tool of the GarmNet workspace: CTU garment import, synthetic CTU data,
/// train/val split, class balancing and augmentation.
#[derive(Debug, Parser)]
#[command(name = "garm-data", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Write a synthetic dataset in the exact CTU layout (FlatAndWrinkled/ and
    /// Folded/ with cloA*.yaml, cloC*.png colour and cloD*.png depth images),
    /// plus wardrobe.json at the root: which garment instance (e.g. polo-03) each
    /// sample shows. Written into OUT.tmp-PID and renamed at the end (removed on
    /// error and Ctrl-C); refused up front when the disk cannot hold the
    /// estimated output.
    Synth {
        /// Output directory (a CTU tree).
        #[arg(long)]
        out: PathBuf,
        /// Number of samples (1..=99999).
        #[arg(long, default_value_t = 600, value_parser = clap::value_parser!(u32).range(1..=99_999))]
        count: u32,
        /// Seed of every random choice: same seed, same bytes.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Width of the colour images in pixels (32..=8192).
        #[arg(long, default_value_t = 1280, value_parser = clap::value_parser!(u32).range(32..=8192))]
        width: u32,
        /// Height of the colour images in pixels (32..=8192).
        #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(32..=8192))]
        height: u32,
        /// Physical garments per class (1..=1000). Each keeps its colours,
        /// pattern, size, proportions and details in all its photos; only pose,
        /// wrinkles, folds, lighting and noise change. The k-th sample of a class
        /// shows its garment k mod N.
        #[arg(long, default_value_t = synth::wardrobe::DEFAULT_GARMENTS_PER_CLASS as u32,
            value_parser = clap::value_parser!(u32).range(1..=synth::wardrobe::MAX_GARMENTS_PER_CLASS as i64))]
        garments_per_class: u32,
        /// Share of folded samples, in [0, 1]; the default is the real set's
        /// 1280/3330, so --count 3330 gives 2050 flat and wrinkled and 1280 folded.
        #[arg(long, default_value_t = synth::CTU_FOLDED_SHARE)]
        folded_share: f64,
        /// Replace an existing output directory: only a CTU tree that synth wrote
        /// (its groups of cloX*.yaml/.png files and wardrobe.json, nothing else) or an
        /// empty folder.
        #[arg(long)]
        force: bool,
    },
    /// Import a CTU tree (FlatAndWrinkled/ and Folded/, or a flat folder of
    /// cloA*.yaml files), or a COCO keypoints file (CVAT, Label Studio, the aRTF
    /// set) with --coco FILE --images DIR, into a dataset bundle: manifest.parquet,
    /// landmarks.parquet, taxonomy.json, resized images/ and import-report.json.
    ///
    /// A COCO file's categories become the garment classes and their keypoint
    /// names the landmark classes (merged across categories by name); left/right
    /// twins come from the names (left/right, l_/r_, ...) or --flip-pairs.
    Import(ImportArgs),
    /// Write BUNDLE/split.parquet: a seeded random train/val split, a pure
    /// function of the sample ids and the seed, and BUNDLE/split.json
    /// ({"kind": "random"|"stratified"|"unseen-garments", "seed", "val_count"}).
    Split {
        /// The bundle.
        bundle: PathBuf,
        /// Number of validation samples (the paper uses 300): at least 1 and
        /// fewer than the bundle's samples.
        #[arg(long, default_value_t = 300)]
        val: usize,
        /// Seed of the shuffle.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Keep the class proportions in the validation set (every class with at
        /// least 2 samples gets at least 1 validation sample).
        #[arg(long, conflicts_with = "unseen_garments")]
        stratify: bool,
        /// Put whole garments in validation (no garment instance on both sides):
        /// shuffled garments are moved until the count reaches --val, so the
        /// final count is at least --val (short of --val plus the last garment's
        /// photos); every class keeps a training garment. Needs a bundle with
        /// garment_instance (imported from a synthetic tree with wardrobe.json).
        #[arg(long)]
        unseen_garments: bool,
        /// Replace an existing split.
        #[arg(long)]
        force: bool,
    },
    /// Write a development bundle DEV: the training samples of BUNDLE (images
    /// hard-linked, or copied), split at random into train and --count dev samples
    /// that take the validation role, and DEV/dev.json saying where they came from.
    /// BUNDLE's validation samples are not in DEV, so settings chosen by training
    /// and scoring on DEV (model size, epochs, augmentation) never see the images
    /// that the report's tables score. Augment DEV itself for augmented runs.
    Dev {
        /// The bundle to carve from (imported, with a split; only read).
        bundle: PathBuf,
        /// The development bundle to write.
        #[arg(long)]
        out: PathBuf,
        /// Number of development samples: at least 1 and fewer than BUNDLE's
        /// training samples.
        #[arg(long, default_value_t = 300)]
        count: usize,
        /// Seed of the shuffle.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Replace an existing output: only a development bundle that dev wrote,
        /// holding nothing its writer did not write, or an empty folder; never the input.
        #[arg(long)]
        force: bool,
    },
    /// Print sample counts per class and shape (and per split) of a bundle.
    Stats {
        /// The bundle.
        bundle: PathBuf,
    },
    /// Write a new bundle AUG: the training split of BUNDLE balanced by
    /// repetition and augmented (Gaussian noise, hue noise, optional flip), plus
    /// the validation split unchanged. BUNDLE is only read. Written into
    /// AUG.tmp-PID and renamed at the end (removed on error and Ctrl-C); refused
    /// up front when the disk cannot hold the estimated output.
    Augment {
        /// The bundle to augment (needs a split).
        bundle: PathBuf,
        /// The augmented bundle to write.
        #[arg(long)]
        out: PathBuf,
        /// Class balancing: `auto` (repeat factors that make the classes as even
        /// as whole repeats allow: the largest count over the class's, rounded),
        /// `sqrt` (halfway on a log scale: the square root of that ratio, rounded,
        /// so a class 8 times rarer is repeated 3 times), `none`, or explicit
        /// factors such as
        /// `pants=1,polo=2,hoody=5,tshirt=3,tshirt-long=3,polo-long=5,towel=6,skirt=8,bluse=8`
        /// (the original GarmNet's factors). Factors are whole numbers in
        /// 0..=100 (auto and sqrt too); classes not listed get 1.
        #[arg(long, default_value = "auto")]
        balance: String,
        /// Standard deviation of the i.i.d. Gaussian pixel noise, in 0-255 units
        /// (result clamped to 0-255), in [0, 255]; 0 disables it.
        #[arg(long, default_value_t = 10.0)]
        noise_sigma: f32,
        /// Hue noise: `hsv` rotates the hue in HSV space by an angle drawn per
        /// image from N(0, sigma) degrees, keeping saturation and value;
        /// `channel-offset` reproduces the original code: one N(0, sigma) offset
        /// per image added to each RGB channel.
        #[arg(long, value_enum, default_value = "hsv")]
        hue_mode: HueMode,
        /// Sigma of the hue noise: degrees in [0, 360] for `hsv`, 0-255 units in
        /// [0, 255] for `channel-offset`; 0 disables it.
        #[arg(long, default_value_t = 10.0)]
        hue_sigma: f32,
        /// Probability of a horizontal flip per copy, in [0, 1] (mirrors the
        /// landmarks and swaps left/right classes).
        #[arg(long, default_value_t = 0.0)]
        flip: f32,
        /// Seed; each image's randomness comes from (seed, source id, copy).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Replace an existing output: only an augmented bundle that augment wrote,
        /// holding nothing its writer did not write, or an empty folder; never the input.
        #[arg(long)]
        force: bool,
    },
    /// Export a bundle's splits (train, and val, or dev for a development bundle) in a
    /// format the peers train from, in the bundle's image frame: `coco` writes COCO
    /// keypoints (annotations/SPLIT.json with per-garment keypoint names, images/SPLIT/),
    /// `yolo-pose` Ultralytics' layout (data.yaml with kpt_shape and flip_idx,
    /// images/SPLIT/, labels/SPLIT/ID.txt). A fold line's two ends are two keypoints,
    /// `fold_1-a` (the end with the smaller x) and `fold_1-b`. Every sample is checked
    /// before anything is written; images are hard-linked where possible.
    Export {
        /// The bundle (with a split).
        bundle: PathBuf,
        /// The format to write.
        #[arg(long, value_enum)]
        format: garm_data::export::ExportFormat,
        /// The new output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace an earlier export of the same format (nothing else).
        #[arg(long)]
        force: bool,
    },
    /// Draw one sample into a PNG: the image with its box and landmarks (keyed, named or
    /// bare: --labels), and below it a legend with the class, the box and each landmark
    /// class shown.
    Show {
        /// The bundle.
        bundle: PathBuf,
        /// The sample id (e.g. cloA00023, or cloA00023-c1 in an augmented bundle).
        id: String,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Side of the image drawn, pixels (1..=4096; the bundle image is scaled to it);
        /// the legend is added below it.
        #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=SHOW_MAX_SIZE_PX as i64))]
        size: u32,
        /// What is written beside each landmark: `short` its key (the initials of its
        /// name, `LSO` for left-sleeve-outer, explained in the legend below the image),
        /// `full` its name, `none` nothing.
        #[arg(long, value_enum, default_value = "short")]
        labels: garm_layout::Labels,
        /// Replace an existing file (never one inside the bundle).
        #[arg(long)]
        force: bool,
    },
}

/// Largest `show --size`.
pub const SHOW_MAX_SIZE_PX: u32 = 4096;

/// The arguments of `garm-data import` (its help text is the variant's doc comment).
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["ctu", "coco"])))]
pub struct ImportArgs {
    /// The CTU directory (only read).
    #[arg(long)]
    pub ctu: Option<PathBuf>,
    /// A COCO keypoints file (only read); needs --images.
    #[arg(long, requires = "images")]
    pub coco: Option<PathBuf>,
    /// The folder the COCO file's images[].file_name are relative to.
    #[arg(long, requires = "coco")]
    pub images: Option<PathBuf>,
    /// A JSON list of keypoint-name pairs that swap when an image is mirrored,
    /// `[["l_wrist", "r_wrist"], ...]`, instead of twins read off the names.
    #[arg(long, requires = "coco")]
    pub flip_pairs: Option<PathBuf>,
    /// Of an image with several annotations, take the one with the largest
    /// box (GarmNet sees one garment per image); without it such an image is
    /// an error naming its annotations.
    #[arg(long, requires = "coco")]
    pub largest: bool,
    /// The bundle directory to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Side of the square bundle images in pixels (1..=4096; aspect ratio
    /// ignored, as in the original GarmNet).
    #[arg(long, default_value_t = 224, value_parser = clap::value_parser!(u32).range(1..=import::MAX_SIZE_PX as i64))]
    pub size: u32,
    /// Skip invalid samples and list them in import-report.json instead of
    /// failing on the first one.
    #[arg(long)]
    pub skip_invalid: bool,
    /// Replace an existing output: only a bundle that import wrote, holding nothing
    /// its writer did not write, or an empty folder.
    #[arg(long)]
    pub force: bool,
}
