//! Checkpoints: model weights, optimizer state and the loop position, written after every
//! epoch into `RUN/checkpoint/` and replaced atomically.
//!
//! ```text
//! RUN/checkpoint/model.bpk       burnpack: every parameter and batch-norm statistic
//! RUN/checkpoint/optimizer.bpk   burnpack: Adadelta's running averages
//! RUN/checkpoint/state.json      {"epochs_done": E, "global_step": N}
//! RUN/checkpoint/checks.json     size and FNV-1a hash of the three, checked on resume
//! ```
//!
//! No generator state needs saving: shuffling and background draws are pure functions of
//! `(seed, epoch, position)` (see [`crate::batch::sample_rng`]), so the epoch is the RNG
//! state.

use std::path::{Path, PathBuf};

use burn::optim::ModuleOptimizer;
use burn::store::{ApplyResult, BurnpackStore, ModuleSnapshot};
use serde::{Deserialize, Serialize};

use crate::model::GarmNet;

/// Where the loop stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoopState {
    /// Completed epochs.
    pub epochs_done: usize,
    /// Optimizer steps taken so far.
    pub global_step: u64,
}

/// Error of checkpoint I/O.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File system error.
    #[error("checkpoint i/o failed ({source}): {}", path.display())]
    Io {
        /// The cause.
        source: std::io::Error,
        /// The file.
        path: PathBuf,
    },
    /// The weights of a file are not those of the run's architecture: tensors the model
    /// does not have, tensors it lacks, or tensors of another shape or type.
    #[error("weights of another architecture ({reason}): {}", path.display())]
    Architecture {
        /// Every kind of mismatch, with the first tensors of each named.
        reason: String,
        /// The file.
        path: PathBuf,
    },
    /// A checkpoint file differs from what the checkpoint recorded (a cut or flipped copy).
    #[error("the checkpoint is damaged ({reason}); resume is refused: {}", path.display())]
    Damaged {
        /// What differs.
        reason: String,
        /// The file.
        path: PathBuf,
    },
    /// burn could not write or read a record.
    #[error("checkpoint record failed ({message}): {}", path.display())]
    Record {
        /// What burn reported.
        message: String,
        /// The file.
        path: PathBuf,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        source,
        path: path.to_path_buf(),
    }
}

fn record(path: &Path, message: impl ToString) -> CheckpointError {
    CheckpointError::Record {
        message: message.to_string(),
        path: path.to_path_buf(),
    }
}

/// The checkpoint folder of a run.
pub fn dir(run: &Path) -> PathBuf {
    run.join("checkpoint")
}

/// Saves model weights alone (what `garm predict` needs) to `path`: written beside it as
/// `NAME.tmp` and renamed into place, so a run killed mid-write never leaves a cut file
/// that [`load_model`] would be handed.
pub fn save_model(model: &GarmNet, path: &Path) -> Result<(), CheckpointError> {
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let mut store = BurnpackStore::from_file(&tmp)
        .overwrite(true)
        .auto_extension(false);
    model.save_into(&mut store).map_err(|e| record(path, e))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Loads weights saved by [`save_model`] into `model`.
pub fn load_model(model: &mut GarmNet, path: &Path) -> Result<(), CheckpointError> {
    // burn's own checks stop at the first kind of mismatch with a debug dump; the whole
    // result is judged below, every kind named.
    let mut store = BurnpackStore::from_file(path)
        .auto_extension(false)
        .validate(false)
        .allow_partial(true);
    let result = model.load_from(&mut store).map_err(|e| record(path, e))?;
    match architecture_mismatch(&result) {
        Some(reason) => Err(CheckpointError::Architecture {
            reason,
            path: path.to_path_buf(),
        }),
        None => Ok(()),
    }
}

/// What the load found that the model does not match, tensor by tensor: extras (in the
/// file, not in the model), missing ones, and shape or type mismatches; `None` when every
/// tensor of the file went into the model and every one of the model came from the file.
fn architecture_mismatch(result: &ApplyResult) -> Option<String> {
    let missing: Vec<&str> = result.missing.iter().map(|(p, _)| p.as_str()).collect();
    let unused: Vec<&str> = result.unused.iter().map(String::as_str).collect();
    let errors: Vec<String> = result.errors.iter().map(|e| e.to_string()).collect();
    let mut parts = Vec::new();
    if !unused.is_empty() {
        parts.push(format!(
            "{} the model does not have: {}",
            tensors(unused.len()),
            first_names(&unused)
        ));
    }
    if !missing.is_empty() {
        parts.push(format!(
            "{} missing: {}",
            tensors(missing.len()),
            first_names(&missing)
        ));
    }
    if !errors.is_empty() {
        let errors: Vec<&str> = errors.iter().map(String::as_str).collect();
        let verb = if errors.len() == 1 { "does" } else { "do" };
        parts.push(format!(
            "{} that {verb} not fit: {}",
            tensors(errors.len()),
            first_names(&errors)
        ));
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}

fn tensors(n: usize) -> String {
    if n == 1 {
        "1 tensor".to_string()
    } else {
        format!("{n} tensors")
    }
}

/// The first three names, then how many more.
fn first_names(names: &[&str]) -> String {
    let shown = names.iter().take(3).copied().collect::<Vec<_>>().join(", ");
    match names.len().saturating_sub(3) {
        0 => shown,
        more => format!("{shown} and {more} more"),
    }
}

/// The checkpoint's file checks (`{"model.bpk": {"bytes", "fnv1a64"}, ...}`), written
/// since resume verifies them; a checkpoint without it is restored unchecked.
pub const CHECKS_FILE: &str = "checks.json";

/// The files [`CHECKS_FILE`] covers.
const CHECKED_FILES: [&str; 3] = ["model.bpk", "optimizer.bpk", "state.json"];

/// Compares the checkpoint's files with its [`CHECKS_FILE`], if it has one.
fn verify_checkpoint(d: &Path) -> Result<(), CheckpointError> {
    let checks_path = d.join(CHECKS_FILE);
    if !checks_path.exists() {
        return Ok(());
    }
    let text = garm_io::read::read_metadata(&checks_path).map_err(io(&checks_path))?;
    let checks: std::collections::BTreeMap<String, garm_data::bundle::FileCheck> =
        serde_json::from_str(&text).map_err(|e| record(&checks_path, e))?;
    for name in CHECKED_FILES {
        let path = d.join(name);
        let want = checks
            .get(name)
            .ok_or_else(|| damaged(&path, "checks.json does not cover it".into()))?;
        let found = garm_data::bundle::file_check(&path).map_err(|e| record(&path, e))?;
        if let Some(mismatch) = want.mismatch(&found, "the checkpoint recorded") {
            return Err(damaged(&path, mismatch));
        }
    }
    Ok(())
}

fn damaged(path: &Path, reason: String) -> CheckpointError {
    CheckpointError::Damaged {
        reason,
        path: path.to_path_buf(),
    }
}

/// Writes a whole checkpoint into a fresh folder, then swaps it in.
pub fn save(
    run: &Path,
    model: &GarmNet,
    optim: &ModuleOptimizer,
    state: LoopState,
) -> Result<(), CheckpointError> {
    let final_dir = dir(run);
    let tmp = run.join("checkpoint.tmp");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    save_model(model, &tmp.join("model.bpk"))?;
    let optim_path = tmp.join("optimizer.bpk");
    optim
        .save(&optim_path)
        .map_err(|e| record(&optim_path, format!("{e:?}")))?;
    let state_path = tmp.join("state.json");
    let json = serde_json::to_string_pretty(&state).expect("loop state serialises");
    std::fs::write(&state_path, json).map_err(io(&state_path))?;
    // Size and hash of each file, so that a damaged checkpoint is refused on resume.
    let mut checks = std::collections::BTreeMap::new();
    for name in CHECKED_FILES {
        let path = tmp.join(name);
        let check = garm_data::bundle::file_check(&path).map_err(|e| record(&path, e))?;
        checks.insert(name.to_string(), check);
    }
    let checks_path = tmp.join(CHECKS_FILE);
    let json = serde_json::to_string_pretty(&checks).expect("checks serialise");
    std::fs::write(&checks_path, json).map_err(io(&checks_path))?;
    let old = run.join("checkpoint.old");
    if final_dir.exists() {
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        std::fs::rename(&final_dir, &old).map_err(io(&final_dir))?;
    }
    std::fs::rename(&tmp, &final_dir).map_err(io(&tmp))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io(&old))?;
    }
    Ok(())
}

/// Reads the loop state of a run's checkpoint, if there is one.
pub fn read_state(run: &Path) -> Result<Option<LoopState>, CheckpointError> {
    let path = dir(run).join("state.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = garm_io::read::read_metadata(&path).map_err(io(&path))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| record(&path, e))
}

/// Restores model and optimizer from a run's checkpoint.
pub fn restore(
    run: &Path,
    model: &mut GarmNet,
    optim: ModuleOptimizer,
) -> Result<ModuleOptimizer, CheckpointError> {
    let d = dir(run);
    verify_checkpoint(&d)?;
    load_model(model, &d.join("model.bpk"))?;
    let optim_path = d.join("optimizer.bpk");
    optim
        .load(&optim_path)
        .map_err(|e| record(&optim_path, format!("{e:?}")))
}

#[cfg(test)]
mod tests {
    use burn::prelude::Device;

    use super::*;
    use crate::{BlockKind, GarmNetConfig, TrunkConfig};

    fn tiny(width: usize, bridge: bool) -> GarmNetConfig {
        GarmNetConfig::new(TrunkConfig::new(BlockKind::Basic, [1, 1, 1, 1]).with_base_width(width))
            .with_image_size(64)
            .with_detector_filters(8)
            .with_localizer_hidden(16)
            .with_bridge(bridge)
    }

    fn saved(config: &GarmNetConfig, dir: &Path, name: &str) -> PathBuf {
        let path = dir.join(name);
        save_model(&config.init(&Device::default()), &path).unwrap();
        path
    }

    fn load_into(config: &GarmNetConfig, path: &Path) -> Result<(), CheckpointError> {
        load_model(&mut config.init(&Device::default()), path)
    }

    #[test]
    fn weights_of_the_same_architecture_load() {
        let tmp = tempfile::tempdir().unwrap();
        let path = saved(&tiny(4, false), tmp.path(), "same.bpk");
        load_into(&tiny(4, false), &path).unwrap();
    }

    /// The bridge adds the localizer inputs from the detector, so a GarmNet-B file holds
    /// tensors a GarmNet lacks, and the other way round; a wider trunk has the same names
    /// with other shapes. Each is refused by name, never loaded in part.
    #[test]
    fn weights_of_another_architecture_are_refused_by_name() {
        let tmp = tempfile::tempdir().unwrap();
        let plain = saved(&tiny(4, false), tmp.path(), "plain.bpk");
        let bridged = saved(&tiny(4, true), tmp.path(), "bridged.bpk");
        let wide = saved(&tiny(8, false), tmp.path(), "wide.bpk");

        let into_plain = load_into(&tiny(4, false), &bridged)
            .unwrap_err()
            .to_string();
        let into_bridged = load_into(&tiny(4, true), &plain).unwrap_err().to_string();
        let into_narrow = load_into(&tiny(4, false), &wide).unwrap_err().to_string();
        for (err, file) in [
            (&into_plain, "bridged.bpk"),
            (&into_bridged, "plain.bpk"),
            (&into_narrow, "wide.bpk"),
        ] {
            assert!(
                err.starts_with("weights of another architecture ("),
                "{err}"
            );
            assert!(err.ends_with(file), "{err}");
        }
        assert!(
            into_plain.contains("the model does not have") || into_plain.contains("not fit"),
            "{into_plain}"
        );
        assert!(
            into_bridged.contains("missing") || into_bridged.contains("not fit"),
            "{into_bridged}"
        );
        assert!(into_narrow.contains("not fit"), "{into_narrow}");
        assert!(!into_narrow.contains("missing"), "{into_narrow}");
    }

    #[test]
    fn mismatch_lists_name_three_tensors_then_count_the_rest() {
        assert_eq!(first_names(&["a", "b"]), "a, b");
        assert_eq!(
            first_names(&["a", "b", "c", "d", "e"]),
            "a, b, c and 2 more"
        );
        assert_eq!(tensors(1), "1 tensor");
        assert_eq!(tensors(4), "4 tensors");
        let mut result = ApplyResult {
            applied: vec!["kept".into()],
            skipped: Vec::new(),
            missing: Vec::new(),
            unused: Vec::new(),
            errors: Vec::new(),
        };
        assert_eq!(architecture_mismatch(&result), None);
        result.unused = vec!["head.extra.weight".into()];
        result.missing = vec![("trunk.a".into(), "Struct:GarmNet".into())];
        assert_eq!(
            architecture_mismatch(&result).unwrap(),
            "1 tensor the model does not have: head.extra.weight; 1 tensor missing: trunk.a"
        );
    }
}
