//! The real-photo stage: every trained run of the grid predicts the photos of a CTU tree
//! (`--real-photos`, by default the three real CTU photos of
//! `crates/dataset/tests/data/ctu`) with `garm predict --ctu DIR --decode per-class`, into
//! its own folder, so that the report reads them from the runs:
//!
//! ```text
//! RUN/real/predictions.json    garm-eval's prediction file, in each photo's pixels
//! RUN/real/ground_truth.json   the photos' ground truth, same format and frame
//! RUN/real/overlays/ID.png     the prediction drawn on the photo (`garm predict --overlay`)
//! RUN/real/overlays/ID.gt.png  the ground truth drawn on the photo
//! ```
//!
//! `garm predict` writes into `OUT/.real-tmp/RUN` (it writes nothing inside its inputs, the
//! run folder among them), which is renamed to `RUN/real` when complete. A run without
//! weights (`model.bpk`: not trained here, or not finished) is skipped with a message; a
//! run whose predictions are up to date (its stamp: the run's training stamp, the photos'
//! names, sizes and times, the predict arguments) is not predicted again. With `--executor
//! slurm` each training task predicts its run after training (`slurm::train_script`), and
//! the runs already finished are predicted here before the submission.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::executor::TrainJob;
use crate::{ABLATIONS, Ctx, exec, file_text, fingerprint, s, staged};

/// The photos predicted when `--real-photos` is not given, relative to the workspace root.
pub const DEFAULT_REAL_PHOTOS: &str = "crates/dataset/tests/data/ctu";

/// The folder of a run's real-photo predictions.
pub const REAL_DIR: &str = "real";

/// Where `garm predict` writes a run's predictions before they move into the run folder:
/// `OUT/.real-tmp/RUN`.
pub fn staging_dir(ctx: &Ctx, run: &Path) -> PathBuf {
    let name = run.file_name().map(PathBuf::from).unwrap_or_default();
    ctx.out.join(".real-tmp").join(name)
}

/// What a Slurm task needs to predict the real photos after training (`slurm_task_real`).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskReal {
    /// The stamp file of the run's real-photo stage.
    pub stamp: PathBuf,
    /// What the local stage writes into it for the same inputs.
    pub fingerprint: String,
    /// `garm predict`'s staging folder.
    pub staging: PathBuf,
    /// `garm`'s arguments.
    pub args: Vec<String>,
}

/// One run of the grid: its stage name (`real-base-s0`) and folder.
fn grid_runs(ctx: &Ctx) -> Vec<(String, String, PathBuf)> {
    let mut runs = Vec::new();
    for seed in 0..ctx.seeds {
        for ablation in ABLATIONS {
            let name = format!("{ablation}-s{seed}");
            runs.push((
                format!("real-{name}"),
                format!("train-{name}"),
                ctx.out.join(name),
            ));
        }
    }
    runs
}

/// `garm`'s arguments that predict `photos` with `run` into `staging`.
pub fn predict_args(ctx: &Ctx, run: &Path, photos: &Path, staging: &Path) -> Vec<String> {
    vec![
        "--backend".into(),
        ctx.backend.clone(),
        "predict".into(),
        "--run".into(),
        s(run),
        "--ctu".into(),
        s(photos),
        "--decode".into(),
        "per-class".into(),
        "--out".into(),
        s(&staging.join("predictions.json")),
        "--gt".into(),
        s(&staging.join("ground_truth.json")),
        "--overlay".into(),
        s(&staging.join("overlays")),
        "--quiet".into(),
    ]
}

/// Every file under `dir` (sorted by path) as `path size modified-ns`: what the stamp
/// knows of the photos without reading them.
fn tree_listing(dir: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(folder) = stack.pop() {
        let entries = std::fs::read_dir(&folder)
            .with_context(|| format!("cannot list {}", folder.display()))?;
        for entry in entries {
            let entry = entry.with_context(|| format!("cannot list {}", folder.display()))?;
            let path = entry.path();
            let meta = entry
                .metadata()
                .with_context(|| format!("cannot read {}", path.display()))?;
            if meta.is_dir() {
                stack.push(path);
                continue;
            }
            let modified = meta
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_nanos());
            let relative = path.strip_prefix(dir).unwrap_or(&path);
            out.push(format!("{} {} {modified}", relative.display(), meta.len()));
        }
    }
    out.sort();
    Ok(out)
}

/// The inputs of a run's real-photo stage, for its stamp: its training stamp (which names
/// its config, ablation, seed, data and weights), the photos and the predict arguments.
fn real_inputs(ctx: &Ctx, train_stage: &str, photos: &Path, run: &Path) -> Result<Vec<String>> {
    let mut inputs = vec![
        file_text(&ctx.out.join(".stamps").join(format!("{train_stage}.stamp"))),
        s(photos),
    ];
    inputs.extend(tree_listing(photos)?);
    inputs.extend(predict_args(ctx, run, photos, &staging_dir(ctx, run)));
    Ok(inputs)
}

/// What the Slurm task of `job` needs to predict the photos after training; `None` with
/// `--real-photos none`.
pub fn slurm_task_real(ctx: &Ctx, job: &TrainJob) -> Result<Option<TaskReal>> {
    let Some(photos) = &ctx.real_photos else {
        return Ok(None);
    };
    let name = job.stage.strip_prefix("train-").unwrap_or(&job.stage);
    let staging = staging_dir(ctx, &job.run);
    Ok(Some(TaskReal {
        stamp: ctx.out.join(".stamps").join(format!("real-{name}.stamp")),
        // What `staged` writes for the same inputs, so that the local stage finds it current.
        fingerprint: fingerprint(&real_inputs(ctx, &job.stage, photos, &job.run)?),
        args: predict_args(ctx, &job.run, photos, &staging),
        staging,
    }))
}

/// Stage: every trained run of the grid predicts the real photos (see the module doc).
pub fn real_photos(ctx: &Ctx) -> Result<()> {
    real_photos_except(ctx, &[])
}

/// [`real_photos`], leaving out `pending` (runs a Slurm task will train, then predict).
pub fn real_photos_except(ctx: &Ctx, pending: &[TrainJob]) -> Result<()> {
    let Some(photos) = &ctx.real_photos else {
        println!("== real photos: --real-photos none, skipped");
        return Ok(());
    };
    for (stage, train_stage, run) in grid_runs(ctx) {
        if pending.iter().any(|j| j.run == run) {
            println!("== {stage}: its slurm task predicts the real photos after training");
            continue;
        }
        let weights = run.join("model.bpk");
        if !weights.is_file() {
            println!(
                "== {stage}: no weights, skipped (a run trained here has {})",
                weights.display()
            );
            continue;
        }
        let inputs = real_inputs(ctx, &train_stage, photos, &run)?;
        let output = run.join(REAL_DIR).join("predictions.json");
        staged(ctx, &stage, &output, &inputs, || {
            predict_run(ctx, &run, photos)
        })?;
    }
    Ok(())
}

/// Predicts `photos` with `run` into its staging folder, then renames it to `RUN/real`.
fn predict_run(ctx: &Ctx, run: &Path, photos: &Path) -> Result<()> {
    let staging = staging_dir(ctx, run);
    let done = run.join(REAL_DIR);
    for dir in [&staging, &done] {
        if dir.symlink_metadata().is_ok() {
            std::fs::remove_dir_all(dir)
                .with_context(|| format!("cannot clear {}", dir.display()))?;
        }
    }
    std::fs::create_dir_all(&staging)
        .with_context(|| format!("cannot create {}", staging.display()))?;
    exec(ctx, "garm", &predict_args(ctx, run, photos, &staging))?;
    std::fs::rename(&staging, &done)
        .with_context(|| format!("cannot rename {} to {}", staging.display(), done.display()))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::Pipeline;

    /// A tiny-profile context writing into `out`, calling the binaries in `bin`.
    fn ctx(out: &Path, bin: &Path, real_photos: Option<&str>) -> Ctx {
        crate::context(&pipeline(out, bin, real_photos)).unwrap()
    }

    /// The tiny profile's pipeline writing into `out`, calling the binaries in `bin` (the
    /// Slurm executor's tests start from it too).
    pub(crate) fn pipeline(out: &Path, bin: &Path, real_photos: Option<&str>) -> Pipeline {
        Pipeline {
            profile: "tiny".into(),
            data: None,
            out: Some(out.to_path_buf()),
            seeds: Some(1),
            pretrained: None,
            jobs: None,
            backend: "cpu".into(),
            force: false,
            bin_dir: Some(bin.to_path_buf()),
            executor: Default::default(),
            real_photos: real_photos.map(PathBuf::from),
        }
    }

    /// Runs without weights are skipped, a run with weights predicts into `real/` through
    /// `OUT/.real-tmp/RUN` with the predict arguments of the stage, and a second pass predicts
    /// nothing; `--real-photos none` predicts nothing at all.
    #[test]
    fn trained_runs_predict_once_and_runs_without_weights_are_skipped() {
        let dir = std::env::temp_dir().join(format!("xtask-real-stage-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let bin = dir.join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        let log = dir.join("garm.log");
        let fake = bin.join("garm");
        std::fs::write(
            &fake,
            format!(
                "#!/usr/bin/env bash\n\
                 echo \"$*\" >> {}\n\
                 while [ $# -gt 0 ]; do\n\
                   case \"$1\" in\n\
                     --out|--gt) echo '{{}}' > \"$2\"; shift ;;\n\
                     --overlay) mkdir -p \"$2\"; shift ;;\n\
                   esac\n\
                   shift\n\
                 done\n",
                log.display()
            ),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
        let out = dir.join("out");
        // base-s0 is trained (weights), sc-s0 was interrupted (no weights), the others
        // never started.
        std::fs::create_dir_all(out.join("base-s0")).unwrap();
        std::fs::write(out.join("base-s0/model.bpk"), "weights").unwrap();
        std::fs::create_dir_all(out.join("sc-s0/checkpoint")).unwrap();
        let c = ctx(&out, &bin, None);
        real_photos(&c).unwrap();
        let calls = std::fs::read_to_string(&log).unwrap();
        assert_eq!(calls.lines().count(), 1, "{calls}");
        let photos = crate::workspace_root().join(DEFAULT_REAL_PHOTOS);
        let run = out.join("base-s0");
        assert_eq!(
            calls.trim_end(),
            predict_args(&c, &run, &photos, &out.join(".real-tmp/base-s0")).join(" ")
        );
        assert!(calls.contains(" --decode per-class ") && calls.contains(" --ctu "));
        for f in ["predictions.json", "ground_truth.json", "overlays"] {
            assert!(run.join("real").join(f).exists(), "{f}");
        }
        assert!(!out.join(".real-tmp/base-s0").exists());
        assert!(!out.join("sc-s0/real").exists() && !out.join("bridge-s0").exists());
        // Up to date: the second pass calls garm no more.
        real_photos(&c).unwrap();
        assert_eq!(std::fs::read_to_string(&log).unwrap(), calls);
        // Other photos make the stamp stale: predicted again.
        let other = dir.join("photos");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::write(other.join("cloA1.yaml"), "x").unwrap();
        let c2 = ctx(&out, &bin, Some(other.to_str().unwrap()));
        real_photos(&c2).unwrap();
        assert_eq!(std::fs::read_to_string(&log).unwrap().lines().count(), 2);
        // none: nothing runs.
        let none = ctx(&out, &bin, Some("none"));
        assert!(none.real_photos.is_none());
        real_photos(&none).unwrap();
        assert_eq!(std::fs::read_to_string(&log).unwrap().lines().count(), 2);
        // A missing tree is refused when the context is made, naming it.
        let nowhere = dir.join("nowhere");
        let err = crate::context(&pipeline(&out, &bin, nowhere.to_str()))
            .err()
            .unwrap()
            .to_string();
        assert!(err.starts_with("real photos not found"), "{err}");
        assert!(err.ends_with("nowhere"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_listing_names_every_file_with_its_size_sorted() {
        let dir = std::env::temp_dir().join(format!("xtask-real-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("Folded")).unwrap();
        std::fs::write(dir.join("Folded/cloA1.yaml"), "abc").unwrap();
        std::fs::write(dir.join("b.txt"), "12345").unwrap();
        let listing = tree_listing(&dir).unwrap();
        assert_eq!(listing.len(), 2);
        assert!(
            listing[0].starts_with("Folded/cloA1.yaml 3 "),
            "{listing:?}"
        );
        assert!(listing[1].starts_with("b.txt 5 "), "{listing:?}");
        // A changed photo changes the listing, so the stamp.
        std::fs::write(dir.join("b.txt"), "123456").unwrap();
        assert_ne!(tree_listing(&dir).unwrap(), listing);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
