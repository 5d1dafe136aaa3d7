//! Which training convolutions keep their im2col matrices from the forward pass for the
//! weight gradient, instead of building them a second time: the memory limit.
//!
//! A kept matrix, `[n, K, P]` floats, lives from the forward pass until the layer's
//! backward step. For the thin, wide early layers of a small model it is a few megabytes
//! per image, and building it is a real share of the step (the quick model's 7x7 stem
//! spends about as long in im2col as in its product); for ResNet-50's first stages at
//! batch 30 it is hundreds of megabytes per layer, so those build it again instead. The
//! results are the same bits either way: the product reads the same matrix.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use super::kernels::ConvShape;

/// The default limit per convolution call: 64 MiB (the quick model's stem at batch 16
/// needs 37 MiB; ResNet-18's and ResNet-50's first stages at 224 px and batch 30 need
/// more than 200 MiB and build theirs again).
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

/// Whether a training convolution of shape `s` keeps its im2col matrices: it builds
/// some, and they fit the limit.
pub fn keeps(s: &ConvShape) -> bool {
    keeps_under(s, limit_bytes())
}

/// [`keeps`] under the limit `limit_bytes`.
pub fn keeps_under(s: &ConvShape, limit_bytes: usize) -> bool {
    let bytes = cols_bytes(s);
    bytes > 0 && bytes <= limit_bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quick model's stem: 7x7 stride 2 on 3 channels at 128 px gives a 64x64 output,
    /// so K = 3·49 = 147 and P = 4096; at batch 16 that is 16·147·4096·4 B = 38,535,168 B
    /// (36.75 MiB), under the 64 MiB default. ResNet-18's at 224 px and batch 30: P =
    /// 112² = 12,544, 30·147·12,544·4 B = 221,276,160 B, over it.
    #[test]
    fn the_default_keeps_the_quick_stem_and_not_resnet_stems_at_224() {
        let quick = ConvShape::square(16, 3, 128, 16, 7, 2);
        assert_eq!(cols_bytes(&quick), 38_535_168);
        let r18 = ConvShape::square(30, 3, 224, 64, 7, 2);
        assert_eq!(cols_bytes(&r18), 221_276_160);
        assert!(keeps_under(&quick, DEFAULT_LIMIT_BYTES));
        assert!(!keeps_under(&r18, DEFAULT_LIMIT_BYTES));
        assert!(
            keeps_under(&quick, 38_535_168),
            "a matrix of exactly the limit is kept"
        );
        assert!(!keeps_under(&quick, 38_535_167));
        assert!(!keeps_under(&quick, 0));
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
