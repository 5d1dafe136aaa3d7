//! `cargo xtask`: the whole GarmNet pipeline end to end, stage by stage (library part,
//! also used by the workspace end-to-end test in `tests/`).
//!
//! The xtask links none of the workspace crates: it builds the binaries (`garm-data`,
//! `garm`, `garm-report`) in release mode once and calls them, so it compiles in seconds.
//!
//! Stages, each also a subcommand: `synth` (the embedded default dataset, when no
//! `--data` is given) -> `import` -> `split` -> `augment` -> `train` (four ablations x
//! seeds) -> `real-photos` (each trained run predicts the real photos, [`real`]) ->
//! `report`. A stage whose outputs exist and whose inputs are unchanged (a stamp
//! file records a fingerprint of its inputs) is skipped, so a rerun after an interruption
//! continues where it stopped; an interrupted training run is resumed from its checkpoint.

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
pub mod architecture;
pub mod bench;
pub mod executor;
pub mod features;
pub mod gpu;
pub mod layers;
pub mod pipeline;
pub mod real;

use executor::{ExecutorArgs, ExecutorKind, TrainJob};
use pipeline::PipelineConfig;

/// Options shared by every stage.
#[derive(Args, Debug, Clone)]
pub struct Pipeline {
    /// Profile: configs/PROFILE.json (training) and configs/PROFILE.pipeline.json (data).
    #[arg(long, default_value = "quick")]
    pub profile: String,
    /// A real CTU tree to import instead of the synthetic dataset.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Output folder (default: runs/PROFILE).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Train every ablation this many times with seeds 0..N, 1..=100 (default: the
    /// pipeline config's `seeds`, 3 for quick).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub seeds: Option<u64>,
    /// Initialise every run's trunk from a torchvision ResNet state dict (`.pth` or
    /// `.safetensors`; for `--profile paper`, torchvision's ImageNet `resnet50` weights).
    #[arg(long)]
    pub pretrained: Option<PathBuf>,
    /// Compute backend of the training runs (`garm --backend`): cpu, or wgpu/cuda with
    /// binaries built with that feature (pass them with --bin-dir).
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    /// Training runs at a time, 1..=64 (default: the pipeline config's `jobs`, else 1);
    /// each gets cores / jobs threads. Results do not depend on it, only the wall time.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=64))]
    pub jobs: Option<u64>,
    /// Rerun the stages even when their stamps match.
    #[arg(long)]
    pub force: bool,
    /// Use the binaries in this folder instead of building them with cargo.
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Real photos every trained run predicts after training (`garm predict --ctu DIR
    /// --decode per-class`, into RUN/real/: predictions.json, ground_truth.json, overlays/),
    /// for the report's "On real photos": any CTU tree (FlatAndWrinkled/ and Folded/ with
    /// cloA*.yaml and cloC*.png, or a flat folder of them). A relative path is resolved
    /// against the workspace root. Default: the three real CTU photos in
    /// crates/dataset/tests/data/ctu; `none` skips the stage.
    #[arg(long, value_name = "DIR|none")]
    pub real_photos: Option<PathBuf>,
    #[command(flatten)]
    pub executor: ExecutorArgs,
}

pub struct Ctx {
    root: PathBuf,
    bin: PathBuf,
    build: bool,
    out: PathBuf,
    profile: String,
    train_config: PathBuf,
    pipeline: PipelineConfig,
    data: Option<PathBuf>,
    seeds: u64,
    pretrained: Option<PathBuf>,
    jobs: usize,
    backend: String,
    force: bool,
    executor: ExecutorArgs,
    real_photos: Option<PathBuf>,
}

/// The photos `--real-photos` names: the default tree, none, or the given folder (against
/// the workspace root when relative), which must exist.
fn real_photos_dir(root: &Path, given: Option<&Path>) -> Result<Option<PathBuf>> {
    let dir = match given {
        Some(p) if p == Path::new("none") => return Ok(None),
        Some(p) => root.join(p),
        None => root.join(real::DEFAULT_REAL_PHOTOS),
    };
    if !dir.is_dir() {
        bail!(
            "real photos not found (a CTU tree, or `--real-photos none` to skip) {}",
            dir.display()
        );
    }
    Ok(Some(dir))
}

/// The ablations in the order they are trained: `ad`, whose augmented set is about three
/// times the others', first, so that with `--jobs 2` it runs beside the other three
/// instead of alone at the end (longest job first).
const ABLATIONS: [&str; 4] = ["ad", "base", "sc", "bridge"];

/// The workspace folder (the parent of this crate).
///
/// `cargo xtask` (`cargo run`) sets `CARGO_MANIFEST_DIR` for the process: that is the
/// checkout the user runs in. The compile-time value is only the fallback, because two
/// checkouts that share one `CARGO_TARGET_DIR` share the binary too: cargo finds each
/// checkout's build fresh and runs whichever checkout's binary was copied out last, which
/// would otherwise read the other checkout's configs and build there.
pub fn workspace_root() -> PathBuf {
    manifest_dir_parent(std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from))
}

/// The parent of `runtime_manifest_dir` when it holds a `Cargo.toml`, else of the
/// compile-time one.
fn manifest_dir_parent(runtime_manifest_dir: Option<PathBuf>) -> PathBuf {
    let dir = runtime_manifest_dir
        .filter(|d| d.join("Cargo.toml").is_file())
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    dir.parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

/// The release binaries folder (`CARGO_TARGET_DIR` or `target`, then `release`).
pub fn release_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"))
        .join("release")
}

/// Resolves the profile files and output folders of a pipeline.
pub fn context(p: &Pipeline) -> Result<Ctx> {
    let root = workspace_root();
    let configs = root.join("configs");
    let train_config = configs.join(format!("{}.json", p.profile));
    let pipeline_path = configs.join(format!("{}.pipeline.json", p.profile));
    if !train_config.exists() || !pipeline_path.exists() {
        bail!(
            "unknown profile {:?}: expected {} and {}",
            p.profile,
            train_config.display(),
            pipeline_path.display()
        );
    }
    let pipeline = PipelineConfig::from_file(&pipeline_path)?;
    p.executor.check()?;
    let seeds = p.seeds.unwrap_or(pipeline.seeds);
    let jobs = p.jobs.unwrap_or(pipeline.jobs) as usize;
    if let Some(file) = &p.pretrained
        && !file.is_file()
    {
        bail!("pretrained weights not found: {}", file.display());
    }
    let real_photos = real_photos_dir(&root, p.real_photos.as_deref())?;
    Ok(Ctx {
        real_photos,
        out: p
            .out
            .clone()
            .unwrap_or_else(|| root.join("runs").join(&p.profile)),
        build: p.bin_dir.is_none(),
        bin: p.bin_dir.clone().unwrap_or_else(|| release_dir(&root)),
        root,
        profile: p.profile.clone(),
        train_config,
        pipeline,
        data: p.data.clone(),
        seeds,
        pretrained: p.pretrained.as_ref().map(|f| root_relative(f)),
        jobs,
        backend: p.backend.clone(),
        force: p.force,
        executor: p.executor.clone(),
    })
}

/// `path` made absolute against the current folder, since the binaries run in the root.
fn root_relative(path: &Path) -> PathBuf {
    if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    }
}

/// Builds the workspace binaries in release mode (unless a binary folder was given).
pub fn build_binaries(ctx: &Ctx) -> Result<()> {
    if !ctx.build {
        return Ok(());
    }
    cargo_build_bins(&ctx.root)
}

/// `cargo build --release --workspace --bins` in `root`.
pub fn cargo_build_bins(root: &Path) -> Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(root)
        .args(["build", "--release", "--workspace", "--bins"])
        .status()
        .context("cannot run cargo build")?;
    if !status.success() {
        bail!("cargo build of the workspace binaries failed");
    }
    Ok(())
}

fn fingerprint(parts: &[String]) -> String {
    let mut h = DefaultHasher::new();
    parts.hash(&mut h);
    format!("{:016x}", h.finish())
}

fn file_text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// Runs `stage` unless its stamp matches `inputs` and `output` exists.
fn staged(
    ctx: &Ctx,
    stage: &str,
    output: &Path,
    inputs: &[String],
    work: impl FnOnce() -> Result<()>,
) -> Result<()> {
    let stamps = ctx.out.join(".stamps");
    let stamp = stamps.join(format!("{stage}.stamp"));
    let fp = fingerprint(inputs);
    if !ctx.force && output.exists() && file_text(&stamp).trim() == fp {
        println!("== {stage}: up to date, skipped ({})", output.display());
        return Ok(());
    }
    println!("== {stage}");
    let t = Instant::now();
    work()?;
    std::fs::create_dir_all(&stamps)
        .with_context(|| format!("cannot create {}", stamps.display()))?;
    std::fs::write(&stamp, fp).with_context(|| format!("cannot write {}", stamp.display()))?;
    println!("== {stage}: done in {:.1} s", t.elapsed().as_secs_f64());
    Ok(())
}

fn exec(ctx: &Ctx, bin: &str, args: &[String]) -> Result<()> {
    let path = ctx.bin.join(bin);
    println!("$ {} {}", bin, args.join(" "));
    let status = Command::new(&path)
        .args(args)
        .current_dir(&ctx.root)
        .status()
        .with_context(|| format!("cannot run {}", path.display()))?;
    if !status.success() {
        bail!("{bin} failed ({status})");
    }
    Ok(())
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn ctu_dir(ctx: &Ctx) -> PathBuf {
    ctx.data
        .clone()
        .unwrap_or_else(|| ctx.out.join("data").join("ctu"))
}

fn bundle_dir(ctx: &Ctx) -> PathBuf {
    ctx.out.join("data").join("bundle")
}

fn augmented_dir(ctx: &Ctx) -> PathBuf {
    ctx.out.join("data").join("augmented")
}

/// Stage: the synthetic CTU dataset.
pub fn synth(ctx: &Ctx) -> Result<()> {
    let p = &ctx.pipeline;
    let args = vec![
        "synth".into(),
        "--out".into(),
        s(&ctu_dir(ctx)),
        "--count".into(),
        p.synth_count.to_string(),
        "--seed".into(),
        p.seed.to_string(),
        "--width".into(),
        p.synth_width_px.to_string(),
        "--height".into(),
        p.synth_height_px.to_string(),
        "--garments-per-class".into(),
        p.garments_per_class.to_string(),
        "--force".into(),
    ];
    let mut args = args;
    if let Some(share) = p.folded_share {
        args.extend(["--folded-share".into(), share.to_string()]);
    }
    staged(ctx, "synth", &ctu_dir(ctx), &args, || {
        exec(ctx, "garm-data", &args)
    })
}

/// Stage: CTU tree to bundle.
pub fn import(ctx: &Ctx) -> Result<()> {
    let args = vec![
        "import".into(),
        "--ctu".into(),
        s(&ctu_dir(ctx)),
        "--out".into(),
        s(&bundle_dir(ctx)),
        "--size".into(),
        ctx.pipeline.import_size_px.to_string(),
        "--force".into(),
    ];
    let mut inputs = args.clone();
    inputs.push(file_text(&ctx.out.join(".stamps/synth.stamp")));
    staged(ctx, "import", &bundle_dir(ctx), &inputs, || {
        exec(ctx, "garm-data", &args)
    })
}

/// Stage: train/validation split.
pub fn split(ctx: &Ctx) -> Result<()> {
    let bundle = bundle_dir(ctx);
    let args = vec![
        "split".into(),
        s(&bundle),
        "--val".into(),
        ctx.pipeline.val_count.to_string(),
        "--seed".into(),
        ctx.pipeline.seed.to_string(),
        "--stratify".into(),
        "--force".into(),
    ];
    let mut inputs = args.clone();
    inputs.push(file_text(&ctx.out.join(".stamps/import.stamp")));
    staged(ctx, "split", &bundle.join("split.parquet"), &inputs, || {
        exec(ctx, "garm-data", &args)
    })
}

/// Stage: the augmented bundle of `ad`.
pub fn augment(ctx: &Ctx) -> Result<()> {
    let mut args: Vec<String> = vec![
        "augment".into(),
        s(&bundle_dir(ctx)),
        "--out".into(),
        s(&augmented_dir(ctx)),
        "--seed".into(),
        ctx.pipeline.seed.to_string(),
        "--force".into(),
    ];
    args.extend(ctx.pipeline.augment_args.iter().cloned());
    let mut inputs = args.clone();
    inputs.push(file_text(&ctx.out.join(".stamps/split.stamp")));
    staged(ctx, "augment", &augmented_dir(ctx), &inputs, || {
        exec(ctx, "garm-data", &args)
    })
}

/// Stage: the four ablations x seeds, `--jobs` at a time here, or as a Slurm job array
/// (`--executor slurm`, without the report job).
pub fn train(ctx: &Ctx) -> Result<()> {
    let jobs = pending_train_jobs(ctx)?;
    match ctx.executor.executor {
        ExecutorKind::Local => executor::local::run_train_jobs(ctx, jobs),
        ExecutorKind::Slurm => {
            real::real_photos_except(ctx, &jobs)?;
            let submission = executor::slurm::submit(ctx, jobs, false)?;
            if ctx.executor.wait {
                executor::slurm::wait(ctx, &submission)?;
            }
            Ok(())
        }
    }
}

/// The runs of the grid still to do, with their stamps written: a finished run whose
/// inputs are unchanged is skipped, an interrupted one resumes (`--resume`), a stale one
/// is replaced.
fn pending_train_jobs(ctx: &Ctx) -> Result<Vec<TrainJob>> {
    let config_text = file_text(&ctx.train_config);
    let mut jobs = Vec::new();
    for seed in 0..ctx.seeds {
        for ablation in ABLATIONS {
            let run = ctx.out.join(format!("{ablation}-s{seed}"));
            let data = if ablation == "ad" {
                augmented_dir(ctx)
            } else {
                bundle_dir(ctx)
            };
            let upstream = if ablation == "ad" { "augment" } else { "split" };
            let pretrained = ctx.pretrained.as_ref().map(|p| s(p)).unwrap_or_default();
            let inputs = vec![
                config_text.clone(),
                ablation.to_string(),
                seed.to_string(),
                file_text(&ctx.out.join(format!(".stamps/{upstream}.stamp"))),
                pretrained.clone(),
            ];
            let stage = format!("train-{ablation}-s{seed}");
            let mut args = vec![
                "--backend".into(),
                ctx.backend.clone(),
                "train".into(),
                "--data".into(),
                s(&data),
                "--ablation".into(),
                ablation.into(),
                "--config".into(),
                s(&ctx.train_config),
                "--out".into(),
                s(&run),
                "--seed".into(),
                seed.to_string(),
            ];
            if !pretrained.is_empty() {
                args.extend(["--pretrained".into(), pretrained.clone()]);
            }
            let stamp = ctx.out.join(".stamps").join(format!("{stage}.stamp"));
            let stamp_matches = file_text(&stamp).trim() == fingerprint(&inputs);
            let finished = run.join("model.bpk").exists();
            if !ctx.force && finished && stamp_matches {
                println!("== {stage}: up to date, skipped ({})", run.display());
                continue;
            }
            if run.exists() {
                if !ctx.force
                    && run.join("checkpoint").exists()
                    && (stamp_matches || !stamp.exists())
                {
                    println!("== {stage}: resuming the interrupted run");
                    args.push("--resume".into());
                } else {
                    replace_run_folder(&run, &stage, ctx.force)?;
                }
            }
            // Record the stamp before training so that an interrupted run is recognised.
            std::fs::create_dir_all(stamp.parent().expect("stamp folder"))?;
            std::fs::write(&stamp, fingerprint(&inputs))?;
            jobs.push(TrainJob { stage, run, args });
        }
    }
    Ok(jobs)
}

/// What a training run writes into its folder (`garm train`: the saved config and
/// taxonomy, the log, the final weights, the checkpoint and its staging folders, and
/// `NAME.tmp` files of a write in progress), and the real-photo stage's `real/`.
const RUN_FOLDER_ENTRIES: [&str; 8] = [
    "config.json",
    "taxonomy.json",
    "run.mcap",
    "model.bpk",
    "checkpoint",
    "checkpoint.tmp",
    "checkpoint.old",
    real::REAL_DIR,
];

/// The first entry of `run` that a training run does not write, if any.
fn foreign_entry(run: &Path) -> Result<Option<String>> {
    let mut names: Vec<String> = std::fs::read_dir(run)
        .with_context(|| format!("cannot list {}", run.display()))?
        .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect::<std::io::Result<_>>()
        .with_context(|| format!("cannot list {}", run.display()))?;
    names.sort();
    Ok(names
        .into_iter()
        .find(|n| !RUN_FOLDER_ENTRIES.contains(&n.as_str()) && !n.ends_with(".tmp")))
}

/// Removes a stale run folder before it is trained again, saying so. A folder holding
/// anything a training run does not write (a person's notes, another tool's output) is
/// refused unless `force`, so that nothing but the stage's own output is deleted.
fn replace_run_folder(run: &Path, stage: &str, force: bool) -> Result<()> {
    let meta = run
        .symlink_metadata()
        .with_context(|| format!("cannot read {}", run.display()))?;
    if !meta.is_dir() {
        bail!(
            "refusing to replace {}: it is not a run folder (remove it, or choose another --out)",
            run.display()
        );
    }
    if let Some(name) = foreign_entry(run)?
        && !force
    {
        bail!(
            "refusing to replace the run folder of {stage}: it holds {name:?}, which a training \
             run does not write (move it away, or pass --force to delete it with the run) {}",
            run.display()
        );
    }
    println!(
        "== {stage}: replacing the stale run {} (its inputs changed, or --force)",
        run.display()
    );
    std::fs::remove_dir_all(run).with_context(|| format!("cannot clear {}", run.display()))
}

/// Stage: the detector's ceiling of this profile and of the paper's on the validation split,
/// written as `OUT/ceiling.json` for the report's appendix.
pub fn ceiling(ctx: &Ctx) -> Result<()> {
    let out = ctx.out.join("ceiling.json");
    let mut args = vec![
        "ceiling".into(),
        "--data".into(),
        s(&bundle_dir(ctx)),
        "--config".into(),
        s(&ctx.train_config),
    ];
    let paper = ctx.root.join("configs").join("paper.json");
    if ctx.train_config != paper {
        args.extend(["--config".into(), s(&paper)]);
    }
    args.extend(["--json".into(), s(&out), "--force".into()]);
    let mut inputs = args.clone();
    inputs.push(file_text(&ctx.train_config));
    inputs.push(file_text(&paper));
    inputs.push(file_text(&ctx.out.join(".stamps/split.stamp")));
    staged(ctx, "ceiling", &out, &inputs, || exec(ctx, "garm", &args))
}

/// Stage: the report from the run logs.
pub fn report(ctx: &Ctx) -> Result<()> {
    let out = ctx.out.join("report");
    let args = vec![
        "--runs".into(),
        s(&ctx.out),
        "--out".into(),
        s(&out),
        "--force".into(),
    ];
    println!("== report");
    exec(ctx, "garm-report", &args)
}

/// Every stage in order; returns the report's index.
pub fn reproduce(ctx: &Ctx) -> Result<PathBuf> {
    let started = Instant::now();
    if ctx.data.is_none() {
        synth(ctx)?;
    }
    import(ctx)?;
    split(ctx)?;
    augment(ctx)?;
    ceiling(ctx)?;
    let index = ctx.out.join("report").join("index.md");
    if ctx.executor.executor == ExecutorKind::Slurm {
        let jobs = pending_train_jobs(ctx)?;
        real::real_photos_except(ctx, &jobs)?;
        let submission = executor::slurm::submit(ctx, jobs, true)?;
        if !ctx.executor.wait {
            if !ctx.executor.dry_run {
                println!(
                    "submitted: follow with `squeue --me`; the report will be {}",
                    index.display()
                );
            }
            return Ok(index);
        }
        executor::slurm::wait(ctx, &submission)?;
        println!(
            "reproduce ({}) on slurm finished in {:.1} min: {}",
            ctx.profile,
            started.elapsed().as_secs_f64() / 60.0,
            index.display()
        );
        return Ok(index);
    }
    train(ctx)?;
    real::real_photos(ctx)?;
    report(ctx)?;
    println!(
        "reproduce ({}) finished in {:.0} s ({:.1} min): {}",
        ctx.profile,
        started.elapsed().as_secs_f64(),
        started.elapsed().as_secs_f64() / 60.0,
        index.display()
    );
    Ok(index)
}

impl Ctx {
    /// The output folder.
    pub fn out(&self) -> &Path {
        &self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_runtime_manifest_dir_wins_over_the_compiled_one() {
        let compiled = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let other = std::env::temp_dir().join(format!("xtask-root-{}", std::process::id()));
        let member = other.join("xtask");
        std::fs::create_dir_all(&member).unwrap();
        // Without a Cargo.toml the folder is not a checkout: the compiled path stands.
        assert_eq!(manifest_dir_parent(Some(member.clone())), compiled);
        std::fs::write(member.join("Cargo.toml"), "[package]\n").unwrap();
        assert_eq!(manifest_dir_parent(Some(member)), other);
        assert_eq!(manifest_dir_parent(None), compiled);
        std::fs::remove_dir_all(&other).unwrap();
    }

    /// A stale run folder is cleared only when it holds nothing but what `garm train`
    /// writes; a person's notes inside it stop the reproduction unless --force (issue 29).
    #[test]
    fn a_run_folder_with_foreign_files_is_kept_without_force() {
        let root = std::env::temp_dir().join(format!("xtask-run-{}", std::process::id()));
        let run = root.join("base-s0");
        std::fs::create_dir_all(run.join("checkpoint")).unwrap();
        for f in ["config.json", "taxonomy.json", "run.mcap", "model.bpk.tmp"] {
            std::fs::write(run.join(f), "x").unwrap();
        }
        assert_eq!(foreign_entry(&run).unwrap(), None);
        std::fs::write(run.join("notes.txt"), "mine").unwrap();
        assert_eq!(foreign_entry(&run).unwrap().as_deref(), Some("notes.txt"));
        let err = replace_run_folder(&run, "train-base-s0", false).unwrap_err();
        let err = format!("{err:#}");
        assert!(err.contains("it holds \"notes.txt\""), "{err}");
        assert!(err.ends_with("base-s0"), "{err}");
        assert!(run.join("notes.txt").is_file(), "nothing was deleted");
        replace_run_folder(&run, "train-base-s0", true).unwrap();
        assert!(!run.exists());
        // Without foreign files no --force is needed.
        std::fs::create_dir_all(run.join("checkpoint")).unwrap();
        replace_run_folder(&run, "train-base-s0", false).unwrap();
        assert!(!run.exists());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
