//! Output shapes and the bridge's effect on the localizer input.

use burn::prelude::*;
use garm_model::{BlockKind, GarmNetConfig, TrunkConfig};

fn tiny(bridge: bool) -> GarmNetConfig {
    GarmNetConfig::new(TrunkConfig::new(BlockKind::Basic, [1, 1, 1, 1]).with_base_width(4))
        .with_image_size(224)
        .with_detector_filters(8)
        .with_localizer_hidden(16)
        .with_bridge(bridge)
}

#[test]
fn outputs_at_224_have_the_papers_shapes() {
    let device = Device::default();
    let model = tiny(false).init(&device);
    let out = model.forward(Tensor::zeros([2, 3, 224, 224], &device));
    // 224/16 - 2 = 12 cells, 27 landmarks + background, 9 garments, 4 box values.
    assert_eq!(out.landmark_logits.dims(), [2, 28, 12, 12]);
    assert_eq!(out.landmark_offsets.dims(), [2, 2, 12, 12]);
    assert_eq!(out.garment_logits.dims(), [2, 9]);
    assert_eq!(out.garment_box.dims(), [2, 4]);
}

#[test]
fn the_stride_8_detector_reads_conv3_and_doubles_the_grid() {
    let device = Device::default();
    // At 128 px: conv3_x is 128/8 = 16 wide, the valid 3x3 leaves 14 cells (conv4_x would
    // give 128/16 - 2 = 6). The detector's input channels are conv3_x's: 2 * 4 * 1 = 8.
    let config = tiny(true).with_image_size(128).with_detector_stride(8);
    assert_eq!(config.grid_size(), 14);
    assert_eq!(config.detector_channels(), 8);
    let model = config.init(&device);
    let out = model.forward(Tensor::zeros([2, 3, 128, 128], &device));
    assert_eq!(out.landmark_logits.dims(), [2, 28, 14, 14]);
    assert_eq!(out.landmark_offsets.dims(), [2, 2, 14, 14]);
    // The bridge flattens the finer grid: 32 + 28 * 14 * 14 = 5520.
    assert_eq!(model.localizer.input_features(), 32 + 28 * 196);
    assert_eq!(out.garment_box.dims(), [2, 4]);
}

#[test]
fn bridge_widens_the_localizer_input() {
    let device = Device::default();
    // Without the bridge: conv5 channels = 8 * width 4 * expansion 1 = 32.
    // With it: 32 + 28 * 12 * 12 = 4064.
    let plain = tiny(false).init(&device);
    let bridged = tiny(true).init(&device);
    assert_eq!(plain.localizer.input_features(), 32);
    assert_eq!(bridged.localizer.input_features(), 32 + 28 * 144);
    let out = bridged.forward(Tensor::zeros([2, 3, 224, 224], &device));
    assert_eq!(out.garment_box.dims(), [2, 4]);
}

#[test]
fn bottleneck_channels_follow_resnet50() {
    // ResNet-50: conv4_x has 4 * 64 * 4 = 1024 channels, conv5_x 2048 (DESIGN.md).
    let r50 = TrunkConfig::resnet50();
    assert_eq!(r50.conv4_channels(), 1024);
    assert_eq!(r50.conv5_channels(), 2048);
    let device = Device::default();
    let trunk = TrunkConfig::new(BlockKind::Bottleneck, [1, 1, 1, 1])
        .with_base_width(2)
        .init(&device);
    let f = trunk.forward(Tensor::zeros([2, 3, 64, 64], &device));
    // conv3_x: 2 * 2 * 4 = 16 channels at 64/8 = 8; conv4_x: 32 channels at 64/16 = 4.
    assert_eq!(f.conv3.dims(), [2, 16, 8, 8]);
    assert_eq!(f.conv4.dims(), [2, 32, 4, 4]);
    assert_eq!(f.pooled5.dims(), [2, 64]);
}

#[test]
fn head_biases_start_at_one_and_are_trained() {
    // Regression: biases set by mapping the initial parameter lost `require_grad` and
    // stayed frozen at 1 (and made resumed runs differ from uninterrupted ones).
    let device = Device::default().autodiff();
    let model = tiny(false).init(&device);
    let bias = model.landmarks.cls.bias.as_ref().unwrap().val();
    assert_eq!(
        bias.clone().into_data().try_to_vec::<f32>().unwrap(),
        vec![1.0; 28]
    );
    assert!(bias.is_require_grad());
    assert!(
        model
            .localizer
            .reg
            .bias
            .as_ref()
            .unwrap()
            .val()
            .is_require_grad()
    );
}
