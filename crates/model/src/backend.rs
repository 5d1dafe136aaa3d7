//! The one place where the compute device is chosen.
//!
//! The CPU backend is burn's `flex` (pure Rust, SIMD, rayon). Building with
//! `--features cuda` (or `wgpu`) adds a GPU backend; [`select`] takes a name from the CLI.

use burn::prelude::*;

/// Names accepted by [`select`].
pub const BACKENDS: &[&str] = &["cpu", "cuda", "wgpu"];

/// Error of [`select`].
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// The name is not a known backend.
    #[error("unknown backend \"{0}\" (expected one of cpu, cuda, wgpu)")]
    Unknown(String),
    /// The backend exists but this binary was built without it.
    #[error("backend \"{0}\" is not compiled in: rebuild with `--features {0}`")]
    NotCompiled(String),
}

/// The inference device for a backend name.
pub fn select(name: &str) -> Result<Device, BackendError> {
    match name {
        "cpu" => Ok(Device::flex()),
        #[cfg(feature = "cuda")]
        "cuda" => Ok(Device::cuda(0)),
        #[cfg(feature = "wgpu")]
        "wgpu" => Ok(Device::wgpu(Default::default())),
        #[cfg(not(feature = "cuda"))]
        "cuda" => Err(BackendError::NotCompiled(name.to_string())),
        #[cfg(not(feature = "wgpu"))]
        "wgpu" => Err(BackendError::NotCompiled(name.to_string())),
        other => Err(BackendError::Unknown(other.to_string())),
    }
}

/// A short human-readable name of a device, for logs.
pub fn describe(device: &Device) -> String {
    format!("{device:?}")
}
