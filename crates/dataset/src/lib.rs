//! The GarmNet dataset crate: import of the CTU garment dataset, a synthetic
//! generator that writes the same on-disk format, dataset bundles (Parquet
//! manifests + resized images), splits, class balancing and augmentation.
//!
//! Data flow: `synth` (or the real CTU tree) -> `import` -> bundle -> `split` ->
//! `augment` -> training.

pub mod augment;
pub mod augment_bundle;
pub mod bundle;
pub mod ctu;
pub mod dev;
pub mod draw;
pub mod error;
pub mod export;
pub mod import;
pub mod overlay;
pub mod sample;
pub mod split;
pub mod stats;
pub mod synth;

pub use error::DataError;
pub use sample::LandmarkPoint;
