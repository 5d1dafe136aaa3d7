//! The GarmNet dataset crate: import of the CTU garment dataset and of COCO keypoints
//! files, the `synth` command (the generator itself is `garm-synth`), dataset bundles
//! (Parquet manifests + resized images + the taxonomy), splits, class balancing,
//! augmentation and exports to COCO and YOLO-pose.
//!
//! Data flow: `synth` (or the real CTU tree) -> `import` -> bundle -> `split` ->
//! `augment` -> training; `import --coco` makes a bundle of a lab's own classes.

pub mod augment;
pub mod augment_bundle;
pub mod bundle;
pub mod coco;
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

pub use error::DataError;
pub use sample::LandmarkPoint;
