//! `garm-data`: the command line of the dataset crate (synthetic CTU data, import,
//! split, statistics, augmentation, and a picture of one sample).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use garm_data::augment::{AugmentConfig, HueMode};
use garm_data::augment_bundle::{self, AugmentBundleConfig, Balance};
use garm_data::bundle::{self, Bundle, BundleWriter};
use garm_data::import::{self, ImportConfig};
use garm_data::{split, stats, synth};

/// Dataset tool of the GarmNet workspace: CTU garment import, synthetic CTU data,
/// train/val split, class balancing and augmentation.
#[derive(Debug, Parser)]
#[command(name = "garm-data", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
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
        /// Replace an existing output directory (only a CTU tree that synth
        /// wrote).
        #[arg(long)]
        force: bool,
    },
    /// Import a CTU tree (FlatAndWrinkled/ and Folded/, or a flat folder of
    /// cloA*.yaml files) into a dataset bundle: manifest.parquet,
    /// landmarks.parquet, resized images/ and import-report.json.
    Import {
        /// The CTU directory (only read).
        #[arg(long)]
        ctu: PathBuf,
        /// The bundle directory to write.
        #[arg(long)]
        out: PathBuf,
        /// Side of the square bundle images in pixels (1..=4096; aspect ratio
        /// ignored, as in the original GarmNet).
        #[arg(long, default_value_t = 224, value_parser = clap::value_parser!(u32).range(1..=import::MAX_SIZE_PX as i64))]
        size: u32,
        /// Skip invalid samples and list them in import-report.json instead of
        /// failing on the first one.
        #[arg(long)]
        skip_invalid: bool,
        /// Replace an existing bundle (only a bundle).
        #[arg(long)]
        force: bool,
    },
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
        /// Replace an existing output bundle (only a bundle; never the input).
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
        /// as whole repeats allow), `none`, or explicit factors such as
        /// `pants=1,polo=2,hoody=5,tshirt=3,tshirt-long=3,polo-long=5,towel=6,skirt=8,bluse=8`
        /// (the original GarmNet's factors). Factors are whole numbers in
        /// 0..=100 (auto too); classes not listed get 1.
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
        /// Replace an existing output bundle (only a bundle; never the input).
        #[arg(long)]
        force: bool,
    },
    /// Draw one sample (image, landmarks with names, box, class) into a PNG.
    Show {
        /// The bundle.
        bundle: PathBuf,
        /// The sample id (e.g. cloA00023, or cloA00023-c1 in an augmented bundle).
        id: String,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Side of the drawing in pixels (1..=4096; the bundle image is scaled
        /// to it).
        #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=SHOW_MAX_SIZE_PX as i64))]
        size: u32,
        /// Replace an existing file (never one inside the bundle).
        #[arg(long)]
        force: bool,
    },
}

/// Largest `show --size`.
const SHOW_MAX_SIZE_PX: u32 = 4096;

fn main() -> ExitCode {
    // First, before any thread (rayon's pool) exists: Ctrl-C removes staged outputs.
    garm_io::interrupt::install();
    restore_default_sigpipe();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // A failure caused by Ctrl-C removing the output: exit 130, quietly.
            garm_io::interrupt::exit_if_interrupted();
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Synth {
            out,
            count,
            seed,
            width,
            height,
            garments_per_class,
            folded_share,
            force,
        } => {
            let config = synth::SynthConfig {
                count: count as usize,
                seed,
                width_px: width,
                height_px: height,
                garments_per_class: garments_per_class as usize,
                folded_share,
            };
            run_synth(&out, &config, force)
        }
        Command::Import {
            ctu,
            out,
            size,
            skip_invalid,
            force,
        } => run_import(ImportConfig {
            ctu_dir: ctu,
            out_dir: out,
            size_px: size,
            skip_invalid,
            force,
            progress: true,
        }),
        Command::Split {
            bundle,
            val,
            seed,
            stratify,
            unseen_garments,
            force,
        } => {
            let kind = if unseen_garments {
                split::SplitKind::UnseenGarments
            } else if stratify {
                split::SplitKind::Stratified
            } else {
                split::SplitKind::Random
            };
            run_split(&bundle, val, seed, kind, force)
        }
        Command::Dev {
            bundle,
            out,
            count,
            seed,
            force,
        } => run_dev(&garm_data::dev::DevConfig {
            bundle_dir: bundle,
            out_dir: out,
            count,
            seed,
            force,
        }),
        Command::Stats { bundle } => run_stats(&bundle),
        Command::Augment {
            bundle,
            out,
            balance,
            noise_sigma,
            hue_mode,
            hue_sigma,
            flip,
            seed,
            force,
        } => {
            let config = AugmentBundleConfig {
                bundle_dir: bundle,
                out_dir: out,
                balance: Balance::parse(&balance).context("invalid --balance")?,
                augment: AugmentConfig {
                    noise_sigma,
                    hue_mode,
                    hue_sigma,
                    flip_prob: flip,
                    seed,
                },
                force,
                progress: true,
            };
            run_augment(&config)
        }
        Command::Show {
            bundle,
            id,
            out,
            size,
            force,
        } => run_show(&bundle, &id, &out, size, force),
    }
}

fn rate(n: usize, secs: f64) -> f64 {
    if secs > 0.0 { n as f64 / secs } else { 0.0 }
}

fn run_synth(out: &Path, config: &synth::SynthConfig, force: bool) -> Result<()> {
    config.validate().context("invalid synth options")?;
    bundle::check_output(out, force, &[])?;
    garm_io::space::ensure_free(out, config.estimated_bytes())
        .context("refusing to start the synthetic dataset")?;
    let writer = BundleWriter::create_empty(out, force, &[])
        .with_context(|| format!("cannot write the synthetic dataset {}", out.display()))?;
    let summary = synth::generate(config, writer.dir(), true)
        .with_context(|| format!("synthetic generation into {} failed", out.display()))?;
    let written = writer.finish()?;
    println!("{summary}");
    println!("wrote {}", written.display());
    Ok(())
}

fn run_import(config: ImportConfig) -> Result<()> {
    let start = Instant::now();
    let report = import::import_ctu(&config).with_context(|| {
        format!(
            "import of {} into {} failed",
            config.ctu_dir.display(),
            config.out_dir.display()
        )
    })?;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "imported {} of {} samples into {} in {secs:.1} s ({:.1} images/s)",
        report.samples,
        report.annotations_found,
        config.out_dir.display(),
        rate(report.samples, secs)
    );
    for name in garm_taxonomy::GARMENT_NAMES {
        println!(
            "  {name:<12} {}",
            report.per_class.get(name).copied().unwrap_or(0)
        );
    }
    if report.garment_instances > 0 {
        println!(
            "garment instances: {} (from {})",
            report.garment_instances,
            garm_data::synth::wardrobe::WARDROBE_FILE
        );
    }
    if !report.skipped.is_empty() {
        println!("skipped {} invalid samples:", report.skipped.len());
        for s in &report.skipped {
            println!("  {}: {}", s.file.display(), s.reason);
        }
    }
    Ok(())
}

fn run_split(dir: &Path, val: usize, seed: u64, kind: split::SplitKind, force: bool) -> Result<()> {
    let map = split::split_bundle_as(dir, val, seed, kind, force)
        .with_context(|| format!("cannot split {}", dir.display()))?;
    let n_val = map
        .values()
        .filter(|s| **s == garm_data::sample::Split::Val)
        .count();
    println!(
        "wrote {} ({kind} split: {} train, {n_val} val)",
        dir.join(bundle::SPLIT_FILE).display(),
        map.len() - n_val
    );
    Ok(())
}

fn run_stats(dir: &Path) -> Result<()> {
    let b = Bundle::open(dir).with_context(|| format!("cannot open bundle {}", dir.display()))?;
    println!(
        "{} ({} samples, {}x{} images{})",
        dir.display(),
        b.samples.len(),
        b.image_size_px(),
        b.image_size_px(),
        if b.is_augmented() { ", augmented" } else { "" }
    );
    if let Some(info) = &b.split_info {
        println!(
            "split: {} (seed {}, {} val)",
            info.kind, info.seed, info.val_count
        );
    }
    println!("{}", stats::class_table(&b)?);
    if let Some(t) = stats::garment_table(&b)? {
        println!("{t}");
    }
    println!("{}", stats::group_table(&b)?);
    Ok(())
}

fn print_counts(label: &str, counts: &[usize; garm_taxonomy::N_GARMENTS]) {
    let cells: Vec<String> = garm_taxonomy::GARMENT_NAMES
        .iter()
        .zip(counts)
        .map(|(n, c)| format!("{n}={c}"))
        .collect();
    println!(
        "{label:<7} {} (total {})",
        cells.join(" "),
        counts.iter().sum::<usize>()
    );
}

fn run_dev(config: &garm_data::dev::DevConfig) -> Result<()> {
    let record = garm_data::dev::carve_dev(config).with_context(|| {
        format!(
            "cannot carve a development bundle from {}",
            config.bundle_dir.display()
        )
    })?;
    println!(
        "wrote {} ({} train, {} dev; the {} validation samples of {} are not in it)",
        config.out_dir.display(),
        record.train,
        record.dev,
        record.held_out_val,
        config.bundle_dir.display()
    );
    Ok(())
}

fn run_augment(config: &AugmentBundleConfig) -> Result<()> {
    let start = Instant::now();
    let s = augment_bundle::augment_bundle(config).with_context(|| {
        format!(
            "augmentation of {} into {} failed",
            config.bundle_dir.display(),
            config.out_dir.display()
        )
    })?;
    let secs = start.elapsed().as_secs_f64();
    let copies: usize = s.train_after.iter().sum();
    print_counts("before", &s.train_before);
    println!(
        "factors {}",
        garm_taxonomy::GARMENT_NAMES
            .iter()
            .zip(s.factors)
            .map(|(n, f)| format!("{n}={f}"))
            .collect::<Vec<_>>()
            .join(",")
    );
    print_counts("after", &s.train_after);
    println!(
        "wrote {copies} training copies ({} flipped) and {} validation samples to {} in {secs:.1} s ({:.1} images/s)",
        s.flipped,
        s.val_samples,
        config.out_dir.display(),
        rate(copies, secs)
    );
    Ok(())
}

fn run_show(dir: &Path, id: &str, out: &Path, size: u32, force: bool) -> Result<()> {
    if !(1..=SHOW_MAX_SIZE_PX).contains(&size) {
        bail!("--size must be in 1..={SHOW_MAX_SIZE_PX}, got {size}");
    }
    garm_io::check_output(out, force, &[dir])?;
    let b = Bundle::open(dir).with_context(|| format!("cannot open bundle {}", dir.display()))?;
    let sample = b
        .sample(id)
        .ok_or_else(|| garm_data::DataError::UnknownId {
            id: id.to_string(),
            path: dir.to_path_buf(),
        })?;
    let image = b.load_image(sample)?;
    let image = image::imageops::resize(&image, size, size, import::RESIZE_FILTER);
    let (landmarks, box_px) = sample.to_image_frame(size, size);
    let picture = garm_data::draw::draw_sample(&image, &landmarks, box_px, sample.garment_name());
    let staged = garm_io::Staged::file(out, force, &[dir])?;
    bundle::save_png(&picture, staged.path())?;
    staged.commit()?;
    println!("wrote {}", out.display());
    Ok(())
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
