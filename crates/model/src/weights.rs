//! Loading ImageNet ResNet weights from a torchvision state dict into the trunk.
//!
//! The trunk's field names follow torchvision, so the mapping is short and lives here:
//!
//! | torchvision key | trunk path |
//! |-----------------|------------|
//! | `conv1.weight`, `bn1.*` | `conv1.weight`, `bn1.*` |
//! | `layerN.i.convK.weight`, `layerN.i.bnK.*` | the same |
//! | `layerN.i.downsample.0.weight` | `layerN.i.downsample.conv.weight` |
//! | `layerN.i.downsample.1.*` | `layerN.i.downsample.bn.*` |
//! | `fc.*`, `*.num_batches_tracked` | ignored |
//!
//! burn's PyTorch adapter renames batch-norm `weight`/`bias` to `gamma`/`beta`. The heads
//! are never loaded: they keep their fresh initialisation. Weights are never downloaded:
//! the caller passes a path (`.pth`/`.pt` or `.safetensors`).

use std::path::{Path, PathBuf};

use burn::store::{ModuleSnapshot, PytorchStore, SafetensorsStore};

use crate::trunk::ResNetTrunk;

/// Error of [`load_torchvision_trunk`].
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// The file does not exist.
    #[error("weights file not found: {}", path.display())]
    NotFound {
        /// The path given.
        path: PathBuf,
    },
    /// The file could not be read as a state dict.
    #[error("cannot read weights ({message}) from {}", path.display())]
    Read {
        /// What the store reported.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// Some trunk tensors had no counterpart in the file, or shapes disagreed.
    #[error("weights do not fit the trunk: {} missing (first: {first_missing}), {n_errors} shape errors, in {}", missing.len(), path.display())]
    Mismatch {
        /// Trunk tensors without a value in the file.
        missing: Vec<String>,
        /// First missing tensor, for the message.
        first_missing: String,
        /// Number of shape or dtype errors.
        n_errors: usize,
        /// The file.
        path: PathBuf,
    },
}

/// What was loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadReport {
    /// Trunk tensors that received a value.
    pub applied: usize,
    /// File tensors that matched nothing in the trunk (`fc.*`, `num_batches_tracked`).
    pub unused: Vec<String>,
}

const REMAP: [(&str, &str); 2] = [
    (r"\.downsample\.0\.", ".downsample.conv."),
    (r"\.downsample\.1\.", ".downsample.bn."),
];

/// Loads a torchvision ResNet state dict into `trunk`. Every trunk tensor must be present
/// with the right shape; extra file tensors (the classifier) are ignored.
pub fn load_torchvision_trunk(
    trunk: &mut ResNetTrunk,
    path: &Path,
) -> Result<LoadReport, WeightsError> {
    if !path.exists() {
        return Err(WeightsError::NotFound {
            path: path.to_path_buf(),
        });
    }
    let read_err = |message: String| WeightsError::Read {
        message,
        path: path.to_path_buf(),
    };
    let is_safetensors = path.extension().is_some_and(|e| e == "safetensors");
    let result = if is_safetensors {
        let mut store = SafetensorsStore::from_file(path)
            .with_from_adapter(burn::store::PyTorchToBurnAdapter)
            .allow_partial(true);
        for (from, to) in REMAP {
            store = store.with_key_remapping(from, to);
        }
        trunk
            .load_from(&mut store)
            .map_err(|e| read_err(e.to_string()))?
    } else {
        let mut store = PytorchStore::from_file(path).allow_partial(true);
        for (from, to) in REMAP {
            store = store.with_key_remapping(from, to);
        }
        trunk
            .load_from(&mut store)
            .map_err(|e| read_err(e.to_string()))?
    };
    if !result.missing.is_empty() || !result.errors.is_empty() {
        let missing: Vec<String> = result.missing.iter().map(|(k, _)| k.clone()).collect();
        return Err(WeightsError::Mismatch {
            first_missing: missing.first().cloned().unwrap_or_default(),
            missing,
            n_errors: result.errors.len(),
            path: path.to_path_buf(),
        });
    }
    Ok(LoadReport {
        applied: result.applied.len(),
        unused: result.unused,
    })
}
