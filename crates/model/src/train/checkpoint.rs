//! Checkpoints: model weights, optimizer state and the loop position, written after every
//! epoch into `RUN/checkpoint/` and replaced atomically.
//!
//! ```text
//! RUN/checkpoint/model.bpk       burnpack: every parameter and batch-norm statistic
//! RUN/checkpoint/optimizer.bpk   burnpack: Adadelta's running averages
//! RUN/checkpoint/state.json      {"epochs_done": E, "global_step": N}
//! ```
//!
//! No generator state needs saving: shuffling and background draws are pure functions of
//! `(seed, epoch, position)` (see [`crate::batch::sample_rng`]), so the epoch is the RNG
//! state.

use std::path::{Path, PathBuf};

use burn::optim::ModuleOptimizer;
use burn::store::{BurnpackStore, ModuleSnapshot};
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
    let mut store = BurnpackStore::from_file(path).auto_extension(false);
    let result = model.load_from(&mut store).map_err(|e| record(path, e))?;
    if !result.missing.is_empty() || !result.errors.is_empty() {
        return Err(record(
            path,
            format!(
                "{} tensors missing, {} errors",
                result.missing.len(),
                result.errors.len()
            ),
        ));
    }
    Ok(())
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
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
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
    load_model(model, &d.join("model.bpk"))?;
    let optim_path = d.join("optimizer.bpk");
    optim
        .load(&optim_path)
        .map_err(|e| record(&optim_path, format!("{e:?}")))
}
