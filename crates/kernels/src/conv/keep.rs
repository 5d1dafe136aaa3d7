//! Which training convolutions keep their im2col matrices from the forward pass for the
//! weight gradient, instead of building them a second time: those whose matrix is small
//! against their input, under a memory limit.
//!
//! A kept matrix, `[n, K, P]` floats, lives from the forward pass until the layer's
//! backward step: it is written out of the cache once and read back once. Building it
//! again reads the input instead, in cache-sized pieces. Which costs less depends on how
//! much larger than its input the matrix is, about `kh·kw / (sh·sw)`:
//! - a strided 1x1 (a downsample, `1/4`) or 3x3 (`9/4`) convolution gathers a matrix no
//!   larger than a few inputs, and the gather costs more than the copy: keeping pays
//!   (`cargo bench --workspace --bench conv_layers -- quick`, forward + weight gradient:
//!   1.12-1.50x on the quick model's; 0.99-1.26x on ResNet-50's);
//! - a stride-1 3x3 convolution's matrix is 9 inputs and the stem's (7x7, stride 2) 12:
//!   building them again is cheaper (0.72-0.74x for the quick model's when kept, 0.66x for
//!   its stem; 0.75-0.98x on ResNet-50's), and they were 105 of the quick model's 109 MB
//!   of kept matrices per step (measured on an Intel Xeon with AVX-512; on an AMD EPYC
//!   keeping all of them had gained 2-3 % of the step).
//!
//! So a convolution keeps its matrices when they are at most [`MAX_EXPANSION`] times its
//! input and the batch's fit the limit. The results are the same bits either way: the
//! product reads the same matrix.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use super::shape::ConvShape;

/// The default limit per convolution call: 64 MiB (the quick model's strided 3x3 at batch
/// 16 needs 2.25 MiB; ResNet-50's stage-2 one at 224 px and batch 30 needs 103 MiB and
/// builds its matrices again).
pub const DEFAULT_LIMIT_BYTES: usize = 64 << 20;

static LIMIT_BYTES: AtomicUsize = AtomicUsize::new(DEFAULT_LIMIT_BYTES);

static KEPT_CALLS: AtomicU64 = AtomicU64::new(0);

/// Forward calls that kept their matrices since the process started (for `garm bench`
/// and the tests).
pub fn kept_calls() -> u64 {
    KEPT_CALLS.load(Ordering::Relaxed)
}

pub(crate) fn count_kept_call() {
    KEPT_CALLS.fetch_add(1, Ordering::Relaxed);
}

/// Sets the largest im2col matrix, in bytes, that one training convolution keeps for its
/// weight gradient (0 keeps none). For the whole process.
pub fn set_limit_bytes(bytes: usize) {
    LIMIT_BYTES.store(bytes, Ordering::Relaxed);
}

/// The limit in use, in bytes.
pub fn limit_bytes() -> usize {
    LIMIT_BYTES.load(Ordering::Relaxed)
}

/// Bytes of the im2col matrices of a whole batch of `s` (0 for a 1x1 stride-1
/// convolution, which multiplies its input itself).
pub fn cols_bytes(s: &ConvShape) -> usize {
    s.n.saturating_mul(s.col_len())
        .saturating_mul(std::mem::size_of::<f32>())
}

/// The largest ratio of an image's im2col matrix to its input that is kept: 3 (a strided
/// 3x3 convolution's is `9/4`, a stride-1 3x3's 9).
pub const MAX_EXPANSION: usize = 3;

/// Whether a training convolution of shape `s` keeps its im2col matrices: it builds
/// some, at most [`MAX_EXPANSION`] times its input, and they fit the limit.
pub fn keeps(s: &ConvShape) -> bool {
    keeps_under(s, limit_bytes())
}

/// [`keeps`] under the limit `limit_bytes`.
pub fn keeps_under(s: &ConvShape, limit_bytes: usize) -> bool {
    let bytes = cols_bytes(s);
    let input = s.ci * s.h * s.w;
    bytes > 0 && bytes <= limit_bytes && s.col_len() <= MAX_EXPANSION.saturating_mul(input)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quick model's convolutions at batch 16 (ResNet-18 shape, width 16, 128 px):
    /// - the stem, 7x7 stride 2 on 3 channels: K = 3·49 = 147, P = 64² = 4096, so its
    ///   matrix is 147·4096 = 602,112 floats against an input of 3·128² = 49,152, 12.25
    ///   times: built again (its 38,535,168 B at batch 16 would fit the limit);
    /// - layer1's 3x3 stride 1 at 32 px: K·P = 144·1024 = 147,456 against 16·1024, 9
    ///   times: built again;
    /// - layer2's 3x3 stride 2 from 32 px: K·P = 144·256 = 36,864 against 16,384, 2.25
    ///   times, 16·36,864·4 B = 2,359,296 B: kept, while that fits the limit;
    /// - the downsample 1x1 stride 2: K·P = 16·256 = 4096 against 16,384: kept.
    ///
    /// ResNet-50's stage-2 first 3x3 stride 2 at 224 px and batch 30 (128 channels at 56
    /// px): K·P = 1152·784 per image, 30·1152·784·4 B = 108,380,160 B, over the limit.
    #[test]
    fn strided_gathers_are_kept_and_expanding_copies_built_again() {
        let quick = |ci, side, co, k, stride| ConvShape::square(16, ci, side, co, k, stride);
        let stem = quick(3, 128, 16, 7, 2);
        assert_eq!(cols_bytes(&stem), 38_535_168);
        assert!(!keeps_under(&stem, DEFAULT_LIMIT_BYTES));
        assert!(!keeps_under(&quick(16, 32, 16, 3, 1), usize::MAX));
        let layer2 = quick(16, 32, 32, 3, 2);
        assert_eq!(cols_bytes(&layer2), 2_359_296);
        assert!(keeps_under(&layer2, DEFAULT_LIMIT_BYTES));
        assert!(
            keeps_under(&layer2, 2_359_296),
            "a matrix of exactly the limit is kept"
        );
        assert!(!keeps_under(&layer2, 2_359_295));
        assert!(!keeps_under(&layer2, 0));
        assert!(keeps_under(&quick(16, 32, 32, 1, 2), DEFAULT_LIMIT_BYTES));
        let r50 = ConvShape::square(30, 128, 56, 128, 3, 2);
        assert_eq!(cols_bytes(&r50), 108_380_160);
        assert!(!keeps_under(&r50, DEFAULT_LIMIT_BYTES));
        assert!(keeps_under(&r50, usize::MAX));
    }

    /// A 1x1 stride-1 convolution reads its input as the matrix, so it has nothing to keep
    /// whatever the limit; a 1x1 stride-2 one (a downsample) builds a gather.
    #[test]
    fn pointwise_convolutions_keep_nothing() {
        let pointwise = ConvShape::square(16, 64, 8, 128, 1, 1);
        assert_eq!(cols_bytes(&pointwise), 0);
        assert!(!keeps_under(&pointwise, usize::MAX));
        // 1x1 stride 2 on 8x8: P = 16, K = 64, so 16·64·16·4 B = 65,536 B.
        assert_eq!(cols_bytes(&ConvShape::square(16, 64, 8, 128, 1, 2)), 65_536);
    }
}
