//! The training and validation samples of a bundle, decoded once into memory (in parallel)
//! and moved into the network input frame.

use garm_data::bundle::Bundle;
use garm_data::sample::{SampleRecord, Split};
use image::RgbImage;
use rayon::prelude::*;

use crate::batch::InputSample;
use crate::input::resize_to;
use crate::targets::InputLandmark;

/// Error while loading a bundle for training.
#[derive(Debug, thiserror::Error)]
pub enum DataLoadError {
    /// The bundle itself is unreadable.
    #[error(transparent)]
    Bundle(#[from] garm_data::DataError),
    /// The bundle has no split.
    #[error("bundle has no split (run `garm-data split`): {}", dir.display())]
    NoSplit {
        /// The bundle.
        dir: std::path::PathBuf,
    },
    /// A split has too few samples.
    #[error("the {split} split has {count} samples, at least {needed} are needed: {}", dir.display())]
    TooSmall {
        /// Split name.
        split: &'static str,
        /// Samples found.
        count: usize,
        /// Samples needed.
        needed: usize,
        /// The bundle.
        dir: std::path::PathBuf,
    },
    /// The model's input is larger than the bundle's images: they would be upscaled.
    #[error(
        "the model's {size} px input is larger than the bundle's {bundle_px} px images (import \
         the data at that size): {}",
        dir.display()
    )]
    Upscale {
        /// The model's input side.
        size: u32,
        /// The bundle's image side.
        bundle_px: u32,
        /// The bundle.
        dir: std::path::PathBuf,
    },
}

/// Converts one bundle sample into the `size x size` input frame.
pub fn to_input(
    bundle: &Bundle,
    record: &SampleRecord,
    size: u32,
) -> Result<InputSample, garm_data::DataError> {
    let image = bundle.load_image(record)?;
    let image: RgbImage = resize_to(&image, size).into_owned();
    Ok(with_image(record, size, image))
}

/// The sample of `record` in the `size x size` input frame with the given pixels (the
/// landmarks and box come from the record, the image is taken as it is).
pub fn with_image(record: &SampleRecord, size: u32, image: RgbImage) -> InputSample {
    let (points, box_px) = record.to_image_frame(size, size);
    InputSample {
        id: record.id.clone(),
        image,
        landmarks: points
            .iter()
            .map(|p| InputLandmark {
                class_id: p.landmark_id,
                x_px: p.x_px,
                y_px: p.y_px,
            })
            .collect(),
        garment_id: record.garment_id,
        box_px,
    }
}

/// Loads every sample of `split`, in bundle (id) order.
pub fn load_split(
    bundle: &Bundle,
    split: Split,
    size: u32,
) -> Result<Vec<InputSample>, DataLoadError> {
    if bundle.split.is_none() {
        return Err(DataLoadError::NoSplit {
            dir: bundle.dir.clone(),
        });
    }
    if size > bundle.image_size_px() {
        return Err(DataLoadError::Upscale {
            size,
            bundle_px: bundle.image_size_px(),
            dir: bundle.dir.clone(),
        });
    }
    let records = bundle.samples_in(split)?;
    let samples = records
        .par_iter()
        .map(|r| to_input(bundle, r, size))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(samples)
}
