//! `garm-data`: the command line of the dataset crate (synthetic CTU data, import,
//! split, statistics, augmentation, and a picture of one sample).

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Parser;

use garm_data::augment::AugmentConfig;
use garm_data::augment_bundle::{self, AugmentBundleConfig, Balance};
use garm_data::bundle::{self, Bundle, BundleWriter, OutputKind};
use garm_data::coco::{CocoImportConfig, SeveralGarments};
use garm_data::export::{self, ExportConfig};
use garm_data::import::{self, ImportConfig, ImportReport};
use garm_data::{split, stats};
use garm_synth as synth;

mod cli;

use cli::{Cli, Command, ImportArgs, SHOW_MAX_SIZE_PX};

fn main() -> ExitCode {
    garm_io::run_main(|| run(Cli::parse()))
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
        Command::Import(args) => import_command(args),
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
            labels,
            force,
        } => run_show(&bundle, &id, &out, size, labels, force),
        Command::Export {
            bundle,
            format,
            out,
            force,
        } => run_export(ExportConfig {
            bundle_dir: bundle,
            out_dir: out,
            format,
            force,
        }),
    }
}

fn run_export(config: ExportConfig) -> Result<()> {
    let record = export::export(&config)
        .with_context(|| format!("cannot export bundle {}", config.bundle_dir.display()))?;
    let counts: Vec<String> = record
        .splits
        .iter()
        .map(|(name, n)| format!("{name} {n}"))
        .collect();
    println!(
        "exported {} ({}) to {}",
        config.bundle_dir.display(),
        counts.join(", "),
        config.out_dir.display()
    );
    Ok(())
}

fn rate(n: usize, secs: f64) -> f64 {
    if secs > 0.0 { n as f64 / secs } else { 0.0 }
}

fn run_synth(out: &Path, config: &synth::SynthConfig, force: bool) -> Result<()> {
    config.validate().context("invalid synth options")?;
    bundle::check_output(out, force, &[], OutputKind::SynthCtuTree)?;
    garm_io::space::ensure_free(out, config.estimated_bytes())
        .context("refusing to start the synthetic dataset")?;
    let writer = BundleWriter::create_empty(out, force, &[], OutputKind::SynthCtuTree)
        .with_context(|| format!("cannot write the synthetic dataset {}", out.display()))?;
    let summary = synth::generate(config, writer.dir(), true)
        .with_context(|| format!("synthetic generation into {} failed", out.display()))?;
    let written = writer.finish()?;
    println!("{summary}");
    println!("wrote {}", written.display());
    Ok(())
}

/// `garm-data import`: a CTU tree, or a COCO file with its images.
fn import_command(args: ImportArgs) -> Result<()> {
    let ImportArgs {
        ctu,
        coco,
        images,
        flip_pairs,
        largest,
        out,
        size,
        skip_invalid,
        force,
    } = args;
    match (ctu, coco, images) {
        (_, Some(coco_file), Some(images_dir)) => run_import_coco(CocoImportConfig {
            coco_file,
            images_dir,
            out_dir: out,
            size_px: size,
            flip_pairs,
            several: if largest {
                SeveralGarments::Largest
            } else {
                SeveralGarments::Refuse
            },
            skip_invalid,
            force,
            progress: true,
        }),
        (Some(ctu), _, _) => run_import(ImportConfig {
            ctu_dir: ctu,
            out_dir: out,
            size_px: size,
            skip_invalid,
            force,
            progress: true,
        }),
        _ => unreachable!("clap requires --ctu, or --coco with --images"),
    }
}

fn run_import_coco(config: CocoImportConfig) -> Result<()> {
    let start = Instant::now();
    let report = garm_data::coco::import_coco(&config).with_context(|| {
        format!(
            "import of {} into {} failed",
            config.coco_file.display(),
            config.out_dir.display()
        )
    })?;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "imported {} of {} images into {} in {secs:.1} s ({:.1} images/s)",
        report.samples,
        report.annotations_found,
        config.out_dir.display(),
        rate(report.samples, secs)
    );
    print_import_summary(&report);
    Ok(())
}

/// The per-class counts and the skipped samples of an import.
fn print_import_summary(report: &ImportReport) {
    for (name, n) in &report.per_class {
        println!("  {name:<12} {n}");
    }
    if !report.skipped.is_empty() {
        println!("skipped {} (see import-report.json):", report.skipped.len());
        for s in &report.skipped {
            println!("  {}", s.reason);
        }
    }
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
            garm_data::bundle::WARDROBE_FILE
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

fn print_counts(label: &str, classes: &[String], counts: &[usize]) {
    let cells: Vec<String> = classes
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
    print_counts("before", &s.classes, &s.train_before);
    println!(
        "factors {}",
        s.classes
            .iter()
            .zip(&s.factors)
            .map(|(n, f)| format!("{n}={f}"))
            .collect::<Vec<_>>()
            .join(",")
    );
    print_counts("after", &s.classes, &s.train_after);
    println!(
        "wrote {copies} training copies ({} flipped) and {} validation samples to {} in {secs:.1} s ({:.1} images/s)",
        s.flipped,
        s.val_samples,
        config.out_dir.display(),
        rate(copies, secs)
    );
    Ok(())
}

fn run_show(
    dir: &Path,
    id: &str,
    out: &Path,
    size: u32,
    labels: garm_layout::Labels,
    force: bool,
) -> Result<()> {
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
    let [x1, y1, x2, y2] = box_px.map(|v| v.round() as i64);
    let n = landmarks.len();
    let caption = format!(
        "{}, box {x1},{y1} - {x2},{y2} px, {n} landmark{}",
        sample.garment_name(&b.taxonomy),
        if n == 1 { "" } else { "s" }
    );
    let picture =
        garm_data::overlay::draw_overlay(&image, &landmarks, &b.taxonomy, box_px, &caption, labels);
    let staged = garm_io::Staged::file(out, force, &[dir])?;
    bundle::save_png(&picture, staged.path())?;
    staged.commit()?;
    println!("wrote {}", out.display());
    Ok(())
}
