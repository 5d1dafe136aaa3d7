//! Typed hyperparameters of the GarmNet model (`GarmNetConfig`, `TrunkConfig`) and the
//! ablation switches of the paper.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::anchors::AnchorGrid;

/// Residual block kind of the trunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BlockKind {
    /// Two 3x3 convolutions (ResNet-18/34), expansion 1.
    Basic,
    /// 1x1, 3x3, 1x1 convolutions (ResNet-50/101), expansion 4.
    Bottleneck,
}

impl BlockKind {
    /// Output channels of a block relative to its width.
    pub fn expansion(self) -> usize {
        match self {
            BlockKind::Basic => 1,
            BlockKind::Bottleneck => 4,
        }
    }
}

/// The ResNet trunk: block kind, blocks per stage and the base width (64 in torchvision).
#[derive(Config, Debug, PartialEq)]
pub struct TrunkConfig {
    /// Residual block kind.
    pub block: BlockKind,
    /// Number of blocks in `conv2_x`, `conv3_x`, `conv4_x`, `conv5_x`.
    pub blocks: [usize; 4],
    /// Width of the first stage; later stages double it (torchvision: 64).
    #[config(default = 64)]
    pub base_width: usize,
}

impl TrunkConfig {
    /// ResNet-50 as in the paper: bottleneck blocks `[3, 4, 6, 3]`, width 64.
    pub fn resnet50() -> Self {
        Self::new(BlockKind::Bottleneck, [3, 4, 6, 3])
    }
    /// ResNet-34: basic blocks `[3, 4, 6, 3]`, width 64.
    pub fn resnet34() -> Self {
        Self::new(BlockKind::Basic, [3, 4, 6, 3])
    }
    /// ResNet-18: basic blocks `[2, 2, 2, 2]`, width 64.
    pub fn resnet18() -> Self {
        Self::new(BlockKind::Basic, [2, 2, 2, 2])
    }
    /// Parses `resnet18`, `resnet34`, `resnet50`.
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "resnet18" => Some(Self::resnet18()),
            "resnet34" => Some(Self::resnet34()),
            "resnet50" => Some(Self::resnet50()),
            _ => None,
        }
    }
    /// Channels of the `conv3_x` map (stride 8), the finer detector input.
    pub fn conv3_channels(&self) -> usize {
        self.base_width * 2 * self.block.expansion()
    }
    /// Channels of the `conv4_x` map (stride 16) that feeds the paper's landmark detector.
    pub fn conv4_channels(&self) -> usize {
        self.base_width * 4 * self.block.expansion()
    }
    /// Channels of the pooled `conv5_x` feature that feeds the garment localizer.
    pub fn conv5_channels(&self) -> usize {
        self.base_width * 8 * self.block.expansion()
    }
}

/// The whole GarmNet: trunk, heads, anchor geometry and the two ablation switches.
#[derive(Config, Debug, PartialEq)]
pub struct GarmNetConfig {
    /// The ResNet trunk.
    pub trunk: TrunkConfig,
    /// Side of the square network input in pixels (the paper: 224). Must be a multiple of 16
    /// and at least 64.
    #[config(default = 224)]
    pub image_size: usize,
    /// Side of the square box around a landmark, in input pixels (the paper: 26).
    #[config(default = 26.0)]
    pub landmark_box_px: f32,
    /// Number of landmark classes, background excluded (the CTU set: 27).
    #[config(default = 27)]
    pub n_landmarks: usize,
    /// Number of garment classes (the CTU set: 9).
    #[config(default = 9)]
    pub n_garments: usize,
    /// Stride in input pixels of the trunk map the landmark detector reads: 16 is `conv4_x`
    /// (the paper), 8 is `conv3_x`, which doubles the anchor grid's density so that a small
    /// input keeps the paper's cells per landmark box.
    #[config(default = 16)]
    pub detector_stride: usize,
    /// Filters of the detector's 3x3 convolution (the paper: 256).
    #[config(default = 256)]
    pub detector_filters: usize,
    /// Width of the localizer's hidden layer (the paper: 512).
    #[config(default = 512)]
    pub localizer_hidden: usize,
    /// GarmNet-B: concatenate the landmark class probabilities to the localizer input.
    #[config(default = false)]
    pub bridge: bool,
    /// GarmNet (S.C.): the spatial one-landmark-per-class loss, and the averaged softmaxes
    /// at decoding.
    #[config(default = false)]
    pub spatial_constraint: bool,
    /// Standard deviation of the normal initialiser of the head kernels (Keras' `normal`: 0.05).
    #[config(default = 0.05)]
    pub head_init_std: f64,
    /// Initial value of the head biases (the paper: one).
    #[config(default = 1.0)]
    pub head_bias_init: f64,
}

/// The detector strides [`GarmNetConfig::detector_stride`] accepts.
pub const DETECTOR_STRIDES: [usize; 2] = [8, 16];

impl GarmNetConfig {
    /// Side of the anchor grid: `image_size / detector_stride - 2` (valid 3x3 convolution
    /// on the detector's map); 0 when the map is too small to have a grid.
    pub fn grid_size(&self) -> usize {
        (self.image_size / self.detector_stride.max(1)).saturating_sub(2)
    }

    /// The anchor grid of this configuration; `None` when the input is too small for it
    /// (see [`AnchorGrid::new`]).
    pub fn anchor_grid(&self) -> Option<AnchorGrid> {
        AnchorGrid::new(self.image_size, self.detector_stride, self.landmark_box_px)
    }

    /// Channels of the trunk map the detector reads (`conv3_x` or `conv4_x`).
    pub fn detector_channels(&self) -> usize {
        if self.detector_stride == 8 {
            self.trunk.conv3_channels()
        } else {
            self.trunk.conv4_channels()
        }
    }

    /// Name of the trunk map the detector reads, as the report prints it.
    pub fn detector_map(&self) -> &'static str {
        if self.detector_stride == 8 {
            "conv3_x"
        } else {
            "conv4_x"
        }
    }
}
