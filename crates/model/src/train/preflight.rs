//! The checks a run passes before anything is written: the configuration, the data, the
//! run folder, and for `--resume` that the run continues with what it started with.

use std::path::Path;

use garm_data::bundle::Bundle;
use garm_data::sample::Split;

use super::checkpoint::{self, LoopState};
use super::config::TrainConfig;
use super::data::load_split;
use super::trainer::{TrainError, TrainOptions};
use crate::batch::InputSample;

/// The error for a request that cannot be carried out, naming `path`.
pub(super) fn refused(message: impl Into<String>, path: &Path) -> TrainError {
    TrainError::Refused {
        message: message.into(),
        path: path.to_path_buf(),
    }
}

/// Checks `config` (the ablation's switches applied), the bundle and the run folder, in
/// that order; returns the opened bundle and, for `--resume`, the loop state of the last
/// checkpoint.
pub(super) fn check_run(
    options: &TrainOptions,
    config: &TrainConfig,
) -> Result<(Bundle, Option<LoopState>), TrainError> {
    config
        .check()
        .map_err(|m| refused(format!("invalid config: {m}"), &options.out))?;
    super::memory::check_fits(
        &config.model,
        config.batch_size,
        super::memory::available_bytes(),
    )
    .map_err(|m| refused(format!("refusing to train: {m}"), &options.out))?;
    let bundle = Bundle::open(&options.data)?;
    if options.ablation.needs_augmented_data() && !bundle.is_augmented() {
        return Err(refused(
            "ablation `ad` trains on an augmented bundle (make one with `garm-data augment`), this bundle is not augmented",
            &options.data,
        ));
    }
    let out = &options.out;
    // A run folder inside the bundle (or the bundle inside it) would write into an input.
    let mut inputs = vec![options.data.as_path()];
    inputs.extend(config.pretrained.as_deref().map(Path::new));
    if let Err(garm_io::IoError::OverlapsInput { input, .. }) =
        garm_io::check_output(out, true, &inputs)
    {
        return Err(refused(
            format!(
                "run folder overlaps input {}; choose another --out",
                input.display()
            ),
            out,
        ));
    }
    let resume_state = if options.resume {
        let state = checkpoint::read_state(out)?.ok_or_else(|| {
            let checkpoint = checkpoint::dir(out);
            if checkpoint.join("model.bpk").exists() {
                refused(
                    "cannot resume: the checkpoint has weights but no state.json (it is \
                     damaged; remove the run folder and start it again)",
                    &checkpoint,
                )
            } else {
                refused(
                    "nothing to resume: the run has no checkpoint (it stopped before its \
                     first epoch ended; remove the folder and start it again)",
                    out,
                )
            }
        })?;
        check_resume(out, config, options, &bundle, state)?;
        Some(state)
    } else {
        if out.exists() {
            return Err(refused(
                "run folder already exists (pass --resume to continue it, or choose another --out)",
                out,
            ));
        }
        None
    };
    if config.model.image_size as u32 > bundle.image_size_px() {
        return Err(refused(
            format!(
                "model.image_size {} is larger than the bundle's images ({} px); import the \
                 data at that size or lower model.image_size",
                config.model.image_size,
                bundle.image_size_px()
            ),
            &options.data,
        ));
    }
    if let Some(path) = &config.pretrained
        && !Path::new(path).is_file()
    {
        return Err(refused("pretrained weights not found", Path::new(path)));
    }
    Ok((bundle, resume_state))
}

/// The training and validation samples at the model's input size, refused when there are
/// too few for a batch or for validation (`data` names the bundle in the error).
pub(super) fn load_samples(
    bundle: &Bundle,
    config: &TrainConfig,
    data: &Path,
) -> Result<(Vec<InputSample>, Vec<InputSample>), TrainError> {
    let size = config.model.image_size as u32;
    let train_samples = load_split(bundle, Split::Train, size)?;
    let val_samples = load_split(bundle, Split::Val, size)?;
    if train_samples.len() < 2 || val_samples.is_empty() {
        return Err(refused(
            format!(
                "need at least 2 training and 1 validation sample, found {} and {}",
                train_samples.len(),
                val_samples.len()
            ),
            data,
        ));
    }
    if config.batch_size > train_samples.len() {
        return Err(refused(
            format!(
                "batch_size {} is larger than the training split ({} samples)",
                config.batch_size,
                train_samples.len()
            ),
            data,
        ));
    }
    Ok((train_samples, val_samples))
}

/// `--resume` continues the run only with the configuration, ablation and data it was
/// started with: anything else would silently mix two experiments in one log.
fn check_resume(
    out: &Path,
    config: &TrainConfig,
    options: &TrainOptions,
    bundle: &Bundle,
    state: LoopState,
) -> Result<(), TrainError> {
    if state.epochs_done > config.epochs {
        return Err(refused(
            format!(
                "cannot resume: the checkpoint says {} epochs done, more than the config's {}",
                state.epochs_done, config.epochs
            ),
            &checkpoint::dir(out).join("state.json"),
        ));
    }
    let saved_path = out.join("config.json");
    let saved = TrainConfig::from_file(&saved_path).map_err(|e| {
        refused(
            format!("cannot resume: the run's config.json is unreadable ({e})"),
            &saved_path,
        )
    })?;
    let (was, now) = (saved.flatten(), config.flatten());
    let keys: std::collections::BTreeSet<&String> = was.keys().chain(now.keys()).collect();
    let differing: Vec<String> = keys
        .into_iter()
        .filter(|k| was.get(*k) != now.get(*k))
        .map(|k| {
            format!(
                "{k} (run: {}, given: {})",
                was.get(k).map_or("absent", String::as_str),
                now.get(k).map_or("absent", String::as_str)
            )
        })
        .collect();
    if !differing.is_empty() {
        return Err(refused(
            format!(
                "cannot resume with a different configuration; differing keys: {}",
                differing.join("; ")
            ),
            out,
        ));
    }
    let log_path = out.join("run.mcap");
    let log = garm_runlog::RunLog::read(&log_path)?;
    let meta = log.run_meta()?;
    let logged = log
        .val_metrics
        .iter()
        .map(|m| m.epoch as usize)
        .max()
        .unwrap_or(0);
    if logged < state.epochs_done {
        return Err(refused(
            format!(
                "cannot resume: the run log ends at epoch {logged} but the checkpoint is at \
                 epoch {}, so the log lost epochs (a cut copy?); start the run again",
                state.epochs_done
            ),
            &log_path,
        ));
    }
    if let Some(recorded) = meta.extra.get(DATA_TABLES_KEY) {
        let now = data_tables(bundle)?;
        if recorded != &now {
            return Err(refused(
                format!(
                    "cannot resume: the bundle's tables are not those the run trained on \
                     (re-imported or re-split since?); run: {recorded}; now: {now}"
                ),
                &options.data,
            ));
        }
    }
    if meta.ablation != options.ablation.id() {
        return Err(refused(
            format!(
                "cannot resume: the run trains ablation `{}`, not `{}`",
                meta.ablation,
                options.ablation.id()
            ),
            out,
        ));
    }
    if let Some(data) = meta.extra.get("data") {
        let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => a == b,
        };
        if !same(Path::new(data), &options.data) {
            return Err(refused(
                format!(
                    "cannot resume: the run trains on {data}, not on {}",
                    options.data.display()
                ),
                out,
            ));
        }
    }
    Ok(())
}

/// The run meta key of [`data_tables`].
pub(super) const DATA_TABLES_KEY: &str = "data_tables";

/// The bundle's tables as a run records them: `NAME:BYTES:FNV1A64` of the manifest, the
/// landmarks and the split, `,`-separated.
pub(super) fn data_tables(bundle: &Bundle) -> Result<String, TrainError> {
    use garm_data::bundle::{LANDMARKS_FILE, MANIFEST_FILE, SPLIT_FILE, file_check};
    let mut parts = Vec::new();
    for name in [MANIFEST_FILE, LANDMARKS_FILE, SPLIT_FILE] {
        let check = file_check(&bundle.dir.join(name))?;
        parts.push(format!("{name}:{}:{}", check.bytes, check.fnv1a64));
    }
    Ok(parts.join(","))
}
