//! The ResNet trunk (basic-block ResNet-18/34, bottleneck ResNet-50, any width and depth).
//!
//! Field names follow torchvision (`conv1`, `bn1`, `layer1.0.conv1`, `downsample`), so that
//! [`crate::weights`] maps a torchvision state dict with few rules.
//!
//! # Shapes
//!
//! - input: `[batch, 3, S, S]`
//! - `conv3_x` (the finer landmark-branch input): `[batch, 2*w*e, S/8, S/8]`
//! - `conv4_x` (the paper's landmark-branch input): `[batch, 4*w*e, S/16, S/16]`
//! - pooled `conv5_x` (the garment branch's input): `[batch, 8*w*e]`
//!
//! with `w` the base width and `e` the block expansion (1 basic, 4 bottleneck).

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, PaddingConfig2d};
use burn::prelude::*;

use crate::config::{BlockKind, TrunkConfig};
use crate::init::InitRng;
use garm_kernels::{conv, norm, pool};

fn conv(
    c_in: usize,
    c_out: usize,
    k: usize,
    stride: usize,
    rng: &mut InitRng,
    device: &Device,
) -> Conv2d {
    let pad = k / 2;
    let mut conv = Conv2dConfig::new([c_in, c_out], [k, k])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
        .with_bias(false)
        .with_initializer(Initializer::Zeros)
        .init(device);
    // torchvision: kaiming_normal_(mode="fan_out", nonlinearity="relu"):
    // std = sqrt(2) / sqrt(c_out * k * k).
    let std = 2f64.sqrt() / ((c_out * k * k) as f64).sqrt();
    conv.weight = rng.normal([c_out, c_in, k, k], std, device);
    conv
}

fn bn(c: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(c).init(device)
}

/// The 1x1 projection of a block whose shape changes.
#[derive(Module, Debug)]
pub struct Downsample {
    /// 1x1 strided convolution (torchvision `downsample.0`).
    pub conv: Conv2d,
    /// Its batch norm (torchvision `downsample.1`).
    pub bn: BatchNorm,
}

/// A residual block: basic (conv1, conv2) or bottleneck (conv1, conv2, conv3).
#[derive(Module, Debug)]
pub struct ResidualBlock {
    /// First convolution (3x3 basic, 1x1 bottleneck).
    pub conv1: Conv2d,
    /// Batch norm after `conv1`.
    pub bn1: BatchNorm,
    /// Second convolution (3x3, carries the stride).
    pub conv2: Conv2d,
    /// Batch norm after `conv2`.
    pub bn2: BatchNorm,
    /// Bottleneck only: the expanding 1x1 convolution.
    pub conv3: Option<Conv2d>,
    /// Bottleneck only: batch norm after `conv3`.
    pub bn3: Option<BatchNorm>,
    /// Projection of the identity when the shape changes.
    pub downsample: Option<Downsample>,
}

impl ResidualBlock {
    fn new(
        kind: BlockKind,
        c_in: usize,
        width: usize,
        stride: usize,
        rng: &mut InitRng,
        device: &Device,
    ) -> Self {
        let c_out = width * kind.expansion();
        let downsample = (stride != 1 || c_in != c_out).then(|| Downsample {
            conv: conv(c_in, c_out, 1, stride, rng, device),
            bn: bn(c_out, device),
        });
        match kind {
            BlockKind::Basic => Self {
                conv1: conv(c_in, width, 3, stride, rng, device),
                bn1: bn(width, device),
                conv2: conv(width, width, 3, 1, rng, device),
                bn2: bn(width, device),
                conv3: None,
                bn3: None,
                downsample,
            },
            BlockKind::Bottleneck => Self {
                conv1: conv(c_in, width, 1, 1, rng, device),
                bn1: bn(width, device),
                conv2: conv(width, width, 3, stride, rng, device),
                bn2: bn(width, device),
                conv3: Some(conv(width, c_out, 1, 1, rng, device)),
                bn3: Some(bn(c_out, device)),
                downsample,
            },
        }
    }

    /// `[batch, c_in, h, w]` -> `[batch, c_out, h/stride, w/stride]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = match &self.downsample {
            Some(d) => norm::forward(&d.bn, conv::forward(&d.conv, x.clone())),
            None => x.clone(),
        };
        // The ReLUs and the residual sum run inside the batch norms (one pass each).
        let y = norm::forward_relu(&self.bn1, conv::forward(&self.conv1, x));
        match (&self.conv3, &self.bn3) {
            (Some(c3), Some(b3)) => {
                let y = norm::forward_relu(&self.bn2, conv::forward(&self.conv2, y));
                norm::forward_add_relu(b3, conv::forward(c3, y), identity)
            }
            _ => norm::forward_add_relu(&self.bn2, conv::forward(&self.conv2, y), identity),
        }
    }
}

/// The trunk's two outputs.
#[derive(Debug, Clone)]
pub struct TrunkFeatures {
    /// `conv3_x` map, `[batch, c3, S/8, S/8]`.
    pub conv3: Tensor<4>,
    /// `conv4_x` map, `[batch, c4, S/16, S/16]`.
    pub conv4: Tensor<4>,
    /// Global-average-pooled `conv5_x`, `[batch, c5]`.
    pub pooled5: Tensor<2>,
}

/// ResNet without its classifier.
#[derive(Module, Debug)]
pub struct ResNetTrunk {
    /// Stem 7x7 stride-2 convolution.
    pub conv1: Conv2d,
    /// Stem batch norm.
    pub bn1: BatchNorm,
    /// Stem 3x3 stride-2 max pool.
    pub maxpool: MaxPool2d,
    /// `conv2_x`.
    pub layer1: Vec<ResidualBlock>,
    /// `conv3_x`.
    pub layer2: Vec<ResidualBlock>,
    /// `conv4_x`.
    pub layer3: Vec<ResidualBlock>,
    /// `conv5_x`.
    pub layer4: Vec<ResidualBlock>,
}

impl TrunkConfig {
    /// Builds the trunk with weights drawn from `rng`.
    pub fn init_with(&self, rng: &mut InitRng, device: &Device) -> ResNetTrunk {
        let w = self.base_width;
        let mut c_in = w;
        let mut stage = |blocks: usize, width: usize, stride: usize| {
            (0..blocks)
                .map(|i| {
                    let block = ResidualBlock::new(
                        self.block,
                        c_in,
                        width,
                        if i == 0 { stride } else { 1 },
                        rng,
                        device,
                    );
                    c_in = width * self.block.expansion();
                    block
                })
                .collect::<Vec<_>>()
        };
        let layer1 = stage(self.blocks[0], w, 1);
        let layer2 = stage(self.blocks[1], 2 * w, 2);
        let layer3 = stage(self.blocks[2], 4 * w, 2);
        let layer4 = stage(self.blocks[3], 8 * w, 2);
        ResNetTrunk {
            conv1: conv(3, w, 7, 2, rng, device),
            bn1: bn(w, device),
            maxpool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            layer1,
            layer2,
            layer3,
            layer4,
        }
    }
}

impl TrunkConfig {
    /// Builds the trunk with weights from seed 0.
    pub fn init(&self, device: &Device) -> ResNetTrunk {
        self.init_with(&mut InitRng::new(0), device)
    }
}

impl ResNetTrunk {
    /// `[batch, 3, S, S]` -> `conv3_x` and `conv4_x` maps and pooled `conv5_x` feature.
    pub fn forward(&self, x: Tensor<4>) -> TrunkFeatures {
        let stem = norm::forward_relu(&self.bn1, conv::forward(&self.conv1, x));
        let x = pool::forward(&self.maxpool, stem);
        stages_forward(
            x,
            self.layer1.iter().chain(&self.layer2),
            &self.layer3,
            &self.layer4,
            ResidualBlock::forward,
        )
    }
}

/// The trunk after its stem and pool, for any kind of block (the training blocks here, the
/// fused ones of `fuse.rs`): the `conv2_x` and `conv3_x` blocks (`to_conv3`), then
/// `conv4_x`, then `conv5_x` and its global average pool. `[batch, c, S/4, S/4]` in.
pub(crate) fn stages_forward<'a, B: 'a>(
    mut x: Tensor<4>,
    to_conv3: impl IntoIterator<Item = &'a B>,
    conv4_blocks: &'a [B],
    conv5_blocks: &'a [B],
    block: impl Fn(&B, Tensor<4>) -> Tensor<4>,
) -> TrunkFeatures {
    for b in to_conv3 {
        x = block(b, x);
    }
    let conv3 = x.clone();
    for b in conv4_blocks {
        x = block(b, x);
    }
    let conv4 = x.clone();
    for b in conv5_blocks {
        x = block(b, x);
    }
    // Global average pool: mean over the two spatial dims.
    let [b, c, _, _] = x.dims();
    let pooled5 = x.mean_dim(3).mean_dim(2).reshape([b, c]);
    TrunkFeatures {
        conv3,
        conv4,
        pooled5,
    }
}
