//! The memory a training run needs at the least, computed from its config before any
//! tensor exists, so that a config this machine cannot hold is refused with the estimate
//! instead of being killed by the kernel midway (issue 29).
//!
//! The bound counts the parameters only: each one's weight, gradient and the optimizer's
//! two running averages (Adam's moments, Adadelta's squared averages), four `f32`s. The
//! activations of a batch come on top, so a config that passes may still not fit; one
//! that fails cannot.

use crate::config::{BlockKind, GarmNetConfig};

/// `f32`s kept per parameter while training: weight, gradient, two optimizer averages.
pub const FLOATS_PER_PARAMETER: u64 = 4;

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

/// The bytes training `model` holds at the least ([`FLOATS_PER_PARAMETER`] `f32`s per
/// parameter).
pub fn min_training_bytes(model: &GarmNetConfig) -> u64 {
    parameter_count(model)
        .saturating_mul(FLOATS_PER_PARAMETER)
        .saturating_mul(4)
}

/// The memory the system can still give (Linux's `MemAvailable`); `None` where it cannot
/// be read, and then nothing is refused.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses a model whose [`min_training_bytes`] exceed `available`, with both figures.
pub fn check_fits(model: &GarmNetConfig, available: Option<u64>) -> Result<(), String> {
    let Some(available) = available else {
        return Ok(());
    };
    let needed = min_training_bytes(model);
    if needed > available {
        return Err(format!(
            "the model has {} parameters, and training them needs at least {} (weights, \
             gradients and optimizer state, before any activation), more than the {} this \
             machine has available; lower model.trunk.base_width, detector_filters or \
             localizer_hidden",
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
        assert_eq!(min_training_bytes(&narrow), parameter_count(&narrow) * 16);
        let mut huge = narrow.clone();
        huge.trunk.base_width = 1024;
        huge.trunk.blocks = [2, 2, 2, 2];
        let err = check_fits(&huge, Some(24 << 30)).unwrap_err();
        assert!(
            err.contains("more than the 24.0 GiB this machine has available"),
            "{err}"
        );
        check_fits(&narrow, Some(24 << 30)).unwrap();
        check_fits(&huge, None).unwrap();
    }
}
