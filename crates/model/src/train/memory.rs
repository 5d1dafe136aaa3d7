//! The memory a training run needs, estimated from its config before any tensor exists,
//! so that a config this machine cannot hold is refused with the estimate instead of
//! being killed by the kernel midway (issue 29).
//!
//! The estimate counts [`FLOATS_PER_PARAMETER`] `f32`s a parameter (its weight, gradient
//! and the optimizer's two running averages, and the further copies burn's autodiff and
//! the convolution kernels' packed weights hold) and [`FLOATS_PER_ACTIVATION`] a
//! layer-output element of each image of the batch. Both factors are measured against
//! the peak resident memory of training steps and rounded down (BENCHMARKS.md,
//! "Training memory"), so the estimate stays under what a run takes: a config it refuses
//! would be killed, and one it passes by a small margin may still be.

use crate::config::{BlockKind, GarmNetConfig};

/// `f32`s held per parameter while training: weight, gradient, two optimizer averages,
/// and four more copies (measured: 8.2-8.4).
pub const FLOATS_PER_PARAMETER: u64 = 8;

/// The parameters of `model`, counted from its shape: the number burn's `num_params`
/// gives for the built network (batch norms count their running mean and variance too).
pub fn parameter_count(model: &GarmNetConfig) -> u64 {
    let trunk = &model.trunk;
    let w = trunk.base_width as u64;
    let e = trunk.block.expansion() as u64;
    let conv = |c_in: u64, c_out: u64, k: u64| c_in * c_out * k * k;
    // Scale, shift and the two running statistics, which burn counts as parameters too.
    let bn = |c: u64| 4 * c;
    // Stem: 7x7 convolution without bias, its batch norm.
    let mut count = conv(3, w, 7) + bn(w);
    let mut c_in = w;
    for (stage, &blocks) in trunk.blocks.iter().enumerate() {
        let width = w << stage;
        let c_out = width * e;
        for i in 0..blocks {
            let stride = if i == 0 && stage > 0 { 2 } else { 1 };
            if stride != 1 || c_in != c_out {
                count += conv(c_in, c_out, 1) + bn(c_out);
            }
            count += match trunk.block {
                BlockKind::Basic => {
                    conv(c_in, width, 3) + bn(width) + conv(width, width, 3) + bn(width)
                }
                BlockKind::Bottleneck => {
                    conv(c_in, width, 1)
                        + bn(width)
                        + conv(width, width, 3)
                        + bn(width)
                        + conv(width, c_out, 1)
                        + bn(c_out)
                }
            };
            c_in = c_out;
        }
    }
    // Detector: 3x3 intermediate, then 1x1 class and offset convolutions, with biases.
    let filters = model.detector_filters as u64;
    let classes = model.n_landmarks as u64 + 1;
    count += conv(model.detector_channels() as u64, filters, 3) + filters;
    count += conv(filters, classes, 1) + classes + conv(filters, 2, 1) + 2;
    // Localizer: hidden layer with its batch norm, class and box layers, with biases.
    let hidden = model.localizer_hidden as u64;
    let garments = model.n_garments as u64;
    count += model.localizer_input_features() as u64 * hidden + hidden + bn(hidden);
    count += hidden * garments + garments + hidden * 4 + 4;
    count
}

/// `f32`s held per element of a layer's output of each image while training: the layer's
/// result, the normalised and activated one, and what the backward pass keeps besides
/// (measured: 3.6).
pub const FLOATS_PER_ACTIVATION: u64 = 3;

/// The elements of every layer's output for one image, counted from the shape: the stem
/// convolution and its max pool, every convolution of the trunk's blocks (shortcut
/// projections included) up to the last stage, the detector's intermediate, class and
/// offset maps, and the localizer's hidden, class and box outputs. The bridge's inputs are
/// left out (it reuses maps counted here).
pub fn activation_count(model: &GarmNetConfig) -> u64 {
    let trunk = &model.trunk;
    let w = trunk.base_width as u64;
    let e = trunk.block.expansion() as u64;
    // A padded convolution or pool of stride 2 gives ceil(n / 2) rows.
    let half = |n: u64| n.div_ceil(2);
    let mut side = half(model.image_size as u64);
    let mut count = side * side * w; // the stem's 7x7 convolution, stride 2
    side = half(side);
    count += side * side * w; // its 3x3 max pool, stride 2
    let mut c_in = w;
    for (stage, &blocks) in trunk.blocks.iter().enumerate() {
        let width = w << stage;
        let c_out = width * e;
        for i in 0..blocks {
            let stride = if i == 0 && stage > 0 { 2 } else { 1 };
            let side_in = side;
            if stride == 2 {
                side = half(side);
            }
            let cells = side * side;
            if stride != 1 || c_in != c_out {
                count += cells * c_out; // the shortcut's 1x1 projection
            }
            count += match trunk.block {
                // 3x3 then 3x3; the first at the block's stride.
                BlockKind::Basic => 2 * cells * width,
                // 1x1 (at the input's size), 3x3 at the stride, 1x1 expanding.
                BlockKind::Bottleneck => side_in * side_in * width + cells * width + cells * c_out,
            };
            c_in = c_out;
        }
    }
    let grid = model.grid_size() as u64;
    let classes = model.n_landmarks as u64 + 1;
    count += grid * grid * (model.detector_filters as u64 + classes + 2);
    count += model.localizer_hidden as u64 + model.n_garments as u64 + 4;
    count
}

/// The bytes training `model` at `batch` images a step is estimated to hold:
/// [`FLOATS_PER_PARAMETER`] `f32`s per parameter and [`FLOATS_PER_ACTIVATION`] per
/// activation of each image of the batch.
pub fn training_bytes(model: &GarmNetConfig, batch: usize) -> u64 {
    let parameters = parameter_count(model).saturating_mul(FLOATS_PER_PARAMETER);
    let activations = activation_count(model)
        .saturating_mul(FLOATS_PER_ACTIVATION)
        .saturating_mul(batch as u64);
    parameters.saturating_add(activations).saturating_mul(4)
}

/// The memory the system can still give (Linux's `MemAvailable`); `None` where it cannot
/// be read, and then nothing is refused.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses a model and batch whose [`training_bytes`] exceed `available`, with the
/// estimate split into parameters and activations.
pub fn check_fits(
    model: &GarmNetConfig,
    batch: usize,
    available: Option<u64>,
) -> Result<(), String> {
    let Some(available) = available else {
        return Ok(());
    };
    let needed = training_bytes(model, batch);
    if needed > available {
        let human = garm_io::error::human_bytes;
        let parameters = parameter_count(model);
        return Err(format!(
            "training needs about {} ({} parameters: {} for weights, gradients and \
             optimizer state; {} activations an image: {} for a batch of {batch}), more \
             than the {} this machine has available; lower batch_size, model.image_size, \
             model.trunk.base_width, detector_filters or localizer_hidden",
            human(needed),
            parameters,
            human(parameters * FLOATS_PER_PARAMETER * 4),
            activation_count(model),
            human(activation_count(model) * FLOATS_PER_ACTIVATION * 4 * batch as u64),
            human(available)
        ));
    }
    Ok(())
}

/// Copies of the weights a [`crate::predict::Predictor`] holds while loading: the built
/// network, the record read from the file, and the network with its batch norms folded.
pub const WEIGHT_COPIES_AT_LOAD: u64 = 3;

/// The bytes loading `model` for inference and predicting one image holds at the least:
/// [`WEIGHT_COPIES_AT_LOAD`] `f32`s a parameter and one a layer-output element.
pub fn min_inference_bytes(model: &GarmNetConfig) -> u64 {
    parameter_count(model)
        .saturating_mul(WEIGHT_COPIES_AT_LOAD)
        .saturating_add(activation_count(model))
        .saturating_mul(4)
}

/// Refuses a model whose [`min_inference_bytes`] exceed `available`, with both figures.
pub fn check_inference_fits(model: &GarmNetConfig, available: Option<u64>) -> Result<(), String> {
    let Some(available) = available else {
        return Ok(());
    };
    let needed = min_inference_bytes(model);
    if needed > available {
        return Err(format!(
            "the model has {} parameters, and loading them for inference needs at least {}, \
             more than the {} this machine has available",
            parameter_count(model),
            garm_io::error::human_bytes(needed),
            garm_io::error::human_bytes(available)
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use burn::prelude::Device;

    use super::*;
    use crate::TrunkConfig;

    fn tiny(block: BlockKind, stride: usize, bridge: bool) -> GarmNetConfig {
        GarmNetConfig::new(TrunkConfig::new(block, [1, 2, 1, 1]).with_base_width(4))
            .with_image_size(64)
            .with_detector_stride(stride)
            .with_detector_filters(8)
            .with_localizer_hidden(16)
            .with_bridge(bridge)
    }

    /// Independently computed: the count from the shape equals burn's count of the built
    /// network, for both blocks, both detector maps, with and without the bridge.
    #[test]
    fn the_count_from_the_shape_is_that_of_the_built_network() {
        for block in [BlockKind::Basic, BlockKind::Bottleneck] {
            for stride in [8, 16] {
                for bridge in [false, true] {
                    let config = tiny(block, stride, bridge);
                    let built = config.init(&Device::default()).num_params() as u64;
                    assert_eq!(
                        parameter_count(&config),
                        built,
                        "{block:?} {stride} {bridge}"
                    );
                }
            }
        }
    }

    /// By hand, the stem alone: a 7x7 convolution of 3 -> 4 channels is 3 * 4 * 49 = 588
    /// weights, its batch norm 2 * 4 = 8; doubling the width roughly quadruples the 3x3
    /// convolutions, so the count grows about 4x (more than 3x, less than 4.1x here).
    #[test]
    fn memory_grows_with_the_width_and_a_huge_one_is_refused() {
        let narrow = tiny(BlockKind::Basic, 8, false);
        let mut wide = narrow.clone();
        wide.trunk.base_width = 8;
        let ratio = parameter_count(&wide) as f64 / parameter_count(&narrow) as f64;
        assert!(ratio > 3.0 && ratio < 4.1, "{ratio}");
        assert_eq!(
            training_bytes(&narrow, 0),
            parameter_count(&narrow) * 32,
            "no batch, parameters only"
        );
        let mut huge = narrow.clone();
        huge.trunk.base_width = 1024;
        huge.trunk.blocks = [2, 2, 2, 2];
        let err = check_fits(&huge, 1, Some(24 << 30)).unwrap_err();
        assert!(
            err.contains("more than the 24.0 GiB this machine has available"),
            "{err}"
        );
        check_fits(&narrow, 16, Some(24 << 30)).unwrap();
        check_fits(&huge, 16, None).unwrap();
    }

    /// By hand, for the tiny config (64 px, width 4, blocks [1, 2, 1, 1], basic, detector
    /// on stride 8 with 8 filters, 27 + 1 landmark classes, 9 garments, 16 hidden):
    /// stem 32 x 32 x 4 = 4096; pool 16 x 16 x 4 = 1024; stage 1 (16 x 16, 4 channels, no
    /// projection) 2 x 1024 = 2048; stage 2 (8 x 8, 8 channels) block 1 with its
    /// projection 3 x 512, block 2 2 x 512: 2560; stage 3 (4 x 4, 16) 3 x 256 = 768;
    /// stage 4 (2 x 2, 32) 3 x 128 = 384; detector on the 6 x 6 grid (8 / 8 - 2)
    /// 36 x (8 + 28 + 2) = 1368; localizer 16 + 9 + 4 = 29. Sum 12277.
    #[test]
    fn activations_are_counted_layer_by_layer() {
        let config = tiny(BlockKind::Basic, 8, false);
        assert_eq!(activation_count(&config), 12277);
        // Bytes: 4 B an f32; 8 f32s a parameter, 3 an activation of each image.
        let p = parameter_count(&config);
        assert_eq!(training_bytes(&config, 3), 4 * (8 * p + 3 * 12277 * 3));
    }

    /// Inference holds three copies of the weights and one image's activations: for the
    /// tiny config, 4 B x (3 p + 12277) (the activation count of the test above).
    #[test]
    fn inference_needs_three_copies_of_the_weights() {
        let config = tiny(BlockKind::Basic, 8, false);
        let p = parameter_count(&config);
        assert_eq!(min_inference_bytes(&config), 4 * (3 * p + 12277));
        let needed = min_inference_bytes(&config);
        assert!(check_inference_fits(&config, Some(needed)).is_ok());
        let err = check_inference_fits(&config, Some(needed - 1)).unwrap_err();
        assert!(
            err.contains(&format!("the model has {p} parameters")),
            "{err}"
        );
    }

    /// A batch that cannot fit is refused with the activations named, though the
    /// parameters alone would fit: batch 4096 of 1024-px images at width 16 needs about
    /// 4096 x 3 x 4 B x (512 x 512 x 16 ...) > 1 TiB.
    #[test]
    fn a_batch_too_large_for_the_machine_is_refused() {
        let mut config = tiny(BlockKind::Basic, 8, false);
        config.image_size = 1024;
        config.trunk.base_width = 16;
        assert!(check_fits(&config, 1, Some(24 << 30)).is_ok());
        let err = check_fits(&config, 4096, Some(24 << 30)).unwrap_err();
        assert!(err.contains("for a batch of 4096"), "{err}");
        assert!(err.contains("lower batch_size"), "{err}");
    }
}
