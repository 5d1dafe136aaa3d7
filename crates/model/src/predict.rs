//! Inference with a trained run: `RUN/config.json` + `RUN/model.bpk` (or the last
//! checkpoint) to predictions in source-image pixels.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use garm_taxonomy::Taxonomy;
use image::RgbImage;

use crate::anchors::AnchorGrid;
use crate::decode::{DecodeOptions, Prediction, Selection, decode};
use crate::fuse::FusedGarmNet;
use crate::input::images_to_tensor;
use crate::model::GarmNet;
use crate::train::TrainConfig;
use crate::train::checkpoint;

/// Error of loading a run for inference.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// The run's config is missing or invalid.
    #[error(transparent)]
    Config(#[from] crate::train::config::ConfigError),
    /// No weights in the run.
    #[error("run has no weights (neither model.bpk nor checkpoint/model.bpk): {}", run.display())]
    NoWeights {
        /// The run folder.
        run: PathBuf,
    },
    /// Weights unreadable.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    /// An image could not be read or decoded.
    #[error(transparent)]
    Image(#[from] garm_data::DataError),
    /// The run's `taxonomy.json` cannot be read.
    #[error(transparent)]
    Taxonomy(#[from] garm_taxonomy::TaxonomyError),
    /// The run's taxonomy does not size its config's heads.
    #[error("the run's config has {config} but its taxonomy {taxonomy}: {}", run.display())]
    TaxonomyConfig {
        /// The config's class counts.
        config: String,
        /// The taxonomy's.
        taxonomy: String,
        /// The run folder.
        run: PathBuf,
    },
    /// The run's model cannot be held in this machine's memory.
    #[error("refusing to load the run: {message}: {}", run.display())]
    TooLarge {
        /// The estimate and what is available.
        message: String,
        /// The run folder.
        run: PathBuf,
    },
}

/// A trained model ready for inference.
#[derive(Debug)]
pub struct Predictor {
    /// The network in inference mode.
    pub model: GarmNet,
    /// The same network with its batch norms folded (what [`Predictor::predict`] runs).
    pub fused: FusedGarmNet,
    /// Its configuration.
    pub config: TrainConfig,
    /// The classes it was trained on (`RUN/taxonomy.json`; CTU's for a run without one).
    pub taxonomy: Taxonomy,
    /// The anchor grid.
    pub grid: AnchorGrid,
    /// The device.
    pub device: Device,
    /// Which decoded landmarks [`Predictor::predict`] keeps (in each image's pixels);
    /// every one by default.
    pub selection: Selection,
}

impl Predictor {
    /// Loads the run's final weights, or its last checkpoint when training is unfinished.
    pub fn load(run: &Path, device: &Device) -> Result<Self, PredictError> {
        let config = TrainConfig::from_file(&run.join("config.json"))?;
        let taxonomy = run_taxonomy(run)?;
        let counts = |l: usize, g: usize| format!("{l} landmark and {g} garment classes");
        let (l, g) = (config.model.n_landmarks, config.model.n_garments);
        if (l, g) != (taxonomy.n_landmarks(), taxonomy.n_garments()) {
            return Err(PredictError::TaxonomyConfig {
                config: counts(l, g),
                taxonomy: format!(
                    "{:?} {}",
                    taxonomy.name,
                    counts(taxonomy.n_landmarks(), taxonomy.n_garments())
                ),
                run: run.to_path_buf(),
            });
        }
        let weights = [
            run.join("model.bpk"),
            checkpoint::dir(run).join("model.bpk"),
        ]
        .into_iter()
        .find(|p| p.exists())
        .ok_or_else(|| PredictError::NoWeights {
            run: run.to_path_buf(),
        })?;
        crate::train::memory::check_inference_fits(
            &config.model,
            crate::train::memory::available_bytes(),
        )
        .map_err(|message| PredictError::TooLarge {
            message,
            run: run.to_path_buf(),
        })?;
        let mut model = config.model.init(device);
        checkpoint::load_model(&mut model, &weights)?;
        let grid = config
            .model
            .anchor_grid()
            .expect("a trained config has a valid grid");
        Ok(Self {
            fused: FusedGarmNet::new(model.clone()),
            model,
            config,
            taxonomy,
            grid,
            device: device.clone(),
            selection: Selection::default(),
        })
    }

    /// Decoding options of the run.
    pub fn decode_options(&self) -> DecodeOptions {
        DecodeOptions {
            spatial_constraint: self.config.model.spatial_constraint,
            score_threshold: self.config.score_threshold,
        }
    }

    /// Predicts on images of any size; coordinates come back in each image's own pixels.
    pub fn predict(&self, images: &[&RgbImage]) -> Vec<Prediction> {
        let size = self.config.model.image_size as u32;
        let output = self
            .fused
            .forward(images_to_tensor(images, size, &self.device));
        let mut predictions = decode(&output, &self.grid, self.decode_options());
        for (p, img) in predictions.iter_mut().zip(images) {
            let sx = img.width() as f32 / size as f32;
            let sy = img.height() as f32 / size as f32;
            p.box_px = [
                p.box_px[0] * sx,
                p.box_px[1] * sy,
                p.box_px[2] * sx,
                p.box_px[3] * sy,
            ];
            for l in &mut p.landmarks {
                l.x_px *= sx;
                l.y_px *= sy;
            }
            self.selection.apply(p, &self.taxonomy);
        }
        predictions
    }
}

/// The taxonomy a run was trained on: `RUN/taxonomy.json`, or CTU's for a run written
/// before runs recorded it.
pub fn run_taxonomy(run: &Path) -> Result<Taxonomy, garm_taxonomy::TaxonomyError> {
    Taxonomy::read_or_ctu(&run.join(crate::train::TAXONOMY_FILE))
}

/// Reads a PNG or JPEG file as RGB, recognised by its content (a PNG named `.jpg` is
/// read; a text file named `.png` is refused with what it looks like): garm-data's
/// reader, the one import and training use.
pub fn read_image(path: &Path) -> Result<RgbImage, PredictError> {
    Ok(garm_data::bundle::load_rgb(path)?)
}
