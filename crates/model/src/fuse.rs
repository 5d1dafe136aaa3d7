//! Inference-time fusion: every batch norm of the trunk folded into the convolution before
//! it, so a forward pass runs one operation instead of two per layer.
//!
//! For a convolution `W` (no bias) followed by batch norm with `gamma`, `beta`, running
//! mean `mu` and variance `var`: `s = gamma / sqrt(var + eps)`, `W' = W * s` (per output
//! channel) and `b' = beta - mu * s`. Exact in real arithmetic; the test bounds the float
//! difference. The heads are kept as they are (the localizer's batch norm sits on a
//! 1-D feature and costs nothing).

use burn::module::Param;
use burn::nn::BatchNorm;
use burn::nn::conv::Conv2d;
use burn::prelude::*;

use crate::model::{GarmNet, GarmNetOutput};
use crate::trunk::{ResNetTrunk, ResidualBlock, TrunkFeatures};
use garm_kernels::conv::{self, Activation};

/// A residual block with folded batch norms.
#[derive(Debug)]
pub struct FusedBlock {
    conv1: Conv2d,
    conv2: Conv2d,
    conv3: Option<Conv2d>,
    downsample: Option<Conv2d>,
}

/// The trunk with folded batch norms.
#[derive(Debug)]
pub struct FusedTrunk {
    conv1: Conv2d,
    maxpool: burn::nn::pool::MaxPool2d,
    /// `conv2_x` and `conv3_x`.
    blocks2: Vec<FusedBlock>,
    /// `conv4_x`.
    blocks3: Vec<FusedBlock>,
    /// `conv5_x`.
    blocks4: Vec<FusedBlock>,
}

/// GarmNet for inference with a fused trunk; same outputs as [`GarmNet::forward`] in
/// inference mode.
#[derive(Debug)]
pub struct FusedGarmNet {
    trunk: FusedTrunk,
    net: GarmNet,
}

/// `conv` followed by `bn`, as one convolution with a bias.
pub fn fold(conv: &Conv2d, bn: &BatchNorm) -> Conv2d {
    let [c] = bn.gamma.dims();
    let scale = bn.gamma.val() / bn.running_var.value().add_scalar(bn.epsilon).sqrt(); // [c]
    let shift = match &conv.bias {
        Some(b) => b.val() - bn.running_mean.value(),
        None => -bn.running_mean.value(),
    };
    let mut fused = conv.clone();
    fused.weight = Param::from_tensor(conv.weight.val() * scale.clone().reshape([c, 1, 1, 1]));
    fused.bias = Some(Param::from_tensor(shift * scale + bn.beta.val()));
    fused
}

fn fuse_block(b: &ResidualBlock) -> FusedBlock {
    FusedBlock {
        conv1: fold(&b.conv1, &b.bn1),
        conv2: fold(&b.conv2, &b.bn2),
        conv3: match (&b.conv3, &b.bn3) {
            (Some(c), Some(n)) => Some(fold(c, n)),
            _ => None,
        },
        downsample: b.downsample.as_ref().map(|d| fold(&d.conv, &d.bn)),
    }
}

impl FusedBlock {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = match &self.downsample {
            Some(d) => conv::forward(d, x.clone()),
            None => x.clone(),
        };
        // Bias, activation and the residual sum run inside each convolution's pass.
        let y = conv::forward_act(&self.conv1, x, Activation::Relu);
        match &self.conv3 {
            Some(c3) => {
                let y = conv::forward_act(&self.conv2, y, Activation::Relu);
                conv::forward_residual_relu(c3, y, identity)
            }
            None => conv::forward_residual_relu(&self.conv2, y, identity),
        }
    }
}

impl FusedTrunk {
    /// Folds every batch norm of `trunk` (running statistics, so inference semantics).
    pub fn new(trunk: &ResNetTrunk) -> Self {
        Self {
            conv1: fold(&trunk.conv1, &trunk.bn1),
            maxpool: trunk.maxpool.clone(),
            blocks2: trunk
                .layer1
                .iter()
                .chain(&trunk.layer2)
                .map(fuse_block)
                .collect(),
            blocks3: trunk.layer3.iter().map(fuse_block).collect(),
            blocks4: trunk.layer4.iter().map(fuse_block).collect(),
        }
    }

    /// Same as [`ResNetTrunk::forward`] in inference mode.
    pub fn forward(&self, x: Tensor<4>) -> TrunkFeatures {
        let stem = conv::forward_act(&self.conv1, x, Activation::Relu);
        let x = garm_kernels::pool::forward(&self.maxpool, stem);
        crate::trunk::stages_forward(
            x,
            &self.blocks2,
            &self.blocks3,
            &self.blocks4,
            FusedBlock::forward,
        )
    }
}

impl FusedGarmNet {
    /// Fuses a (non-autodiff) model.
    pub fn new(net: GarmNet) -> Self {
        Self {
            trunk: FusedTrunk::new(&net.trunk),
            net,
        }
    }

    /// Forward pass; the shapes of [`GarmNet::forward`].
    pub fn forward(&self, images: Tensor<4>) -> GarmNetOutput {
        self.net.forward_from_features(self.trunk.forward(images))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{BlockKind, GarmNetConfig, TrunkConfig};

    #[test]
    fn fused_outputs_equal_the_unfused_model_in_inference_mode() {
        let device = Device::default();
        device.seed(3);
        for block in [BlockKind::Basic, BlockKind::Bottleneck] {
            let config =
                GarmNetConfig::new(TrunkConfig::new(block, [1, 1, 1, 1]).with_base_width(4))
                    .with_image_size(64)
                    .with_detector_filters(8)
                    .with_localizer_hidden(8)
                    .with_bridge(true);
            let mut net = config.init(&device);
            // Non-trivial running statistics, so that folding has something to fold.
            let stats = |bn: &mut BatchNorm, k: f32| {
                let [c] = bn.gamma.dims();
                bn.running_mean =
                    burn::module::RunningState::new(Tensor::full([c], 0.1 * k, &device));
                bn.running_var =
                    burn::module::RunningState::new(Tensor::full([c], 1.0 + 0.5 * k, &device));
                bn.gamma = Param::from_tensor(Tensor::full([c], 0.9 + 0.05 * k, &device));
                bn.beta = Param::from_tensor(Tensor::full([c], -0.2 * k, &device));
            };
            stats(&mut net.trunk.bn1, 1.0);
            for (i, b) in net.trunk.layer2.iter_mut().enumerate() {
                stats(&mut b.bn1, 2.0 + i as f32);
                stats(&mut b.bn2, 3.0);
                if let Some(d) = b.downsample.as_mut() {
                    stats(&mut d.bn, 4.0);
                }
            }
            let x = Tensor::<4>::random(
                [2, 3, 64, 64],
                burn::tensor::Distribution::Normal(0.0, 1.0),
                &device,
            );
            let want = net.forward(x.clone());
            let fused = FusedGarmNet::new(net);
            let got = fused.forward(x);
            let diff = |a: Tensor<4>, b: Tensor<4>| (a - b).abs().max().into_scalar::<f32>();
            assert!(diff(want.landmark_logits, got.landmark_logits) < 1e-4);
            assert!(diff(want.landmark_offsets, got.landmark_offsets) < 1e-4);
            let d2 = (want.garment_box - got.garment_box)
                .abs()
                .max()
                .into_scalar::<f32>();
            assert!(d2 < 1e-4, "{d2}");
        }
    }
}
