//! `GarmNet`: the trunk, the landmark detector, the garment localizer and the bridge.
//!
//! # Shapes (input side `S`, detector stride `r` (16 or 8), grid `G = S/r - 2`, `L` landmark
//! classes, `K` garments)
//!
//! - input: `[batch, 3, S, S]`, RGB scaled to `[0, 1]` then normalised with the ImageNet
//!   mean and standard deviation (see [`crate::input`])
//! - [`GarmNetOutput::landmark_logits`]: `[batch, L + 1, G, G]` (channel 0 background)
//! - [`GarmNetOutput::landmark_offsets`]: `[batch, 2, G, G]` in landmark-box units
//! - [`GarmNetOutput::garment_logits`]: `[batch, K]`
//! - [`GarmNetOutput::garment_box`]: `[batch, 4]`, `[x1, y1, w, h]` divided by `S`

use burn::prelude::*;
use burn::tensor::activation::softmax;

use crate::config::GarmNetConfig;
use crate::head::landmarks::{HeadInit, LandmarkDetector};
use crate::head::localizer::GarmentLocalizer;
use crate::trunk::ResNetTrunk;

/// The network.
#[derive(Module, Debug)]
pub struct GarmNet {
    /// ResNet trunk.
    pub trunk: ResNetTrunk,
    /// Landmark detector on `conv4_x` (the paper) or `conv3_x` (detector stride 8).
    pub landmarks: LandmarkDetector,
    /// Garment localizer on pooled `conv5_x` (and the bridge).
    pub localizer: GarmentLocalizer,
    /// Whether the landmark class probabilities feed the localizer.
    pub bridge: bool,
    /// Stride of the map the detector reads: 16 (`conv4_x`) or 8 (`conv3_x`).
    pub detector_stride: usize,
}

/// Raw network outputs of one batch.
#[derive(Debug, Clone)]
pub struct GarmNetOutput {
    /// `[batch, L + 1, G, G]` landmark class logits.
    pub landmark_logits: Tensor<4>,
    /// `[batch, 2, G, G]` landmark offsets in box units.
    pub landmark_offsets: Tensor<4>,
    /// `[batch, K]` garment class logits.
    pub garment_logits: Tensor<2>,
    /// `[batch, 4]` normalised garment box `[x1, y1, w, h]`.
    pub garment_box: Tensor<2>,
}

impl GarmNetConfig {
    /// Features entering the localizer: `c5`, plus `(L + 1) * G * G` with the bridge.
    pub fn localizer_input_features(&self) -> usize {
        let g = self.grid_size();
        self.trunk.conv5_channels()
            + if self.bridge {
                (self.n_landmarks + 1) * g * g
            } else {
                0
            }
    }

    /// Builds the network with weights from seed 0 (see [`GarmNetConfig::init_seeded`]).
    pub fn init(&self, device: &Device) -> GarmNet {
        self.init_seeded(0, device)
    }

    /// Builds the network with weights drawn on the host from `seed` (independent of
    /// burn's global generator, so reproducible whatever else runs in the process).
    pub fn init_seeded(&self, seed: u64, device: &Device) -> GarmNet {
        let mut rng = crate::init::InitRng::new(seed);
        let init = HeadInit {
            std: self.head_init_std,
            bias: self.head_bias_init,
        };
        GarmNet {
            trunk: self.trunk.init_with(&mut rng, device),
            landmarks: LandmarkDetector::new(
                self.detector_channels(),
                self.detector_filters,
                self.n_landmarks,
                init,
                &mut rng,
                device,
            ),
            localizer: GarmentLocalizer::new(
                self.localizer_input_features(),
                self.localizer_hidden,
                self.n_garments,
                init,
                &mut rng,
                device,
            ),
            bridge: self.bridge,
            detector_stride: self.detector_stride,
        }
    }
}

impl GarmNet {
    /// Forward pass; see the module docs for the shapes.
    pub fn forward(&self, images: Tensor<4>) -> GarmNetOutput {
        self.forward_from_features(self.trunk.forward(images))
    }

    /// The heads and the bridge on given trunk features (used by [`crate::fuse`]).
    pub fn forward_from_features(&self, features: crate::trunk::TrunkFeatures) -> GarmNetOutput {
        let map = if self.detector_stride == 8 {
            features.conv3
        } else {
            features.conv4
        };
        let (landmark_logits, landmark_offsets) = self.landmarks.forward(map);
        let global = if self.bridge {
            let [b, c, g, _] = landmark_logits.dims();
            let probs = softmax(landmark_logits.clone(), 1).reshape([b, c * g * g]);
            Tensor::cat(vec![features.pooled5, probs], 1)
        } else {
            features.pooled5
        };
        let (garment_logits, garment_box) = self.localizer.forward(global);
        GarmNetOutput {
            landmark_logits,
            landmark_offsets,
            garment_logits,
            garment_box,
        }
    }
}
