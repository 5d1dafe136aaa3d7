//! Runs a loop compiled for the widest vector instructions the CPU has (AVX-512F, else
//! AVX2, else the baseline), chosen at run time.
//!
//! The crate is built for baseline x86-64, so its own loops (batch norm's f64 lane sums
//! and per-element passes) compile to 128-bit SSE2. [`widest`] compiles the closure it is
//! given, and everything inlined into it, a second and third time with AVX2 and AVX-512F
//! enabled. The operations stay the same IEEE operations in the same order (Rust never
//! contracts `a * b + c` into a fused multiply-add, and the lanes of a sum are the
//! program's, not the vector width's), so every copy gives the same bits
//! (`every_copy_gives_the_same_bits`).

/// Runs `f`, compiled for AVX-512F or AVX2 when the CPU has them. Mark the functions `f`
/// calls `#[inline(always)]`: only what is inlined into `f` gets the wider instructions.
#[inline(always)]
pub fn widest<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { avx512(f) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { avx2(f) };
        }
    }
    f()
}

/// # Safety
///
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// # Safety
///
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(test)]
mod tests {
    /// A lane sum in f64 of products and differences (what batch norm's backward sums),
    /// run in each copy the CPU can run: the same bits as the baseline loop.
    #[test]
    fn every_copy_gives_the_same_bits() {
        #[inline(always)]
        fn sum(a: &[f32], b: &[f32]) -> f64 {
            let mut acc = [0f64; 16];
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                acc[i % 16] += *x as f64 * (*y as f64 - 0.25);
            }
            acc.iter().sum()
        }
        let a: Vec<f32> = (0..1003)
            .map(|i| ((i * 7919) % 1000) as f32 / 997.0)
            .collect();
        let b: Vec<f32> = (0..1003)
            .map(|i| ((i * 104729) % 1000) as f32 / 991.0)
            .collect();
        let base = sum(&a, &b);
        assert_eq!(super::widest(|| sum(&a, &b)).to_bits(), base.to_bits());
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                let v = unsafe { super::avx512(|| sum(&a, &b)) };
                assert_eq!(v.to_bits(), base.to_bits());
            }
            if std::is_x86_feature_detected!("avx2") {
                let v = unsafe { super::avx2(|| sum(&a, &b)) };
                assert_eq!(v.to_bits(), base.to_bits());
            }
        }
        // Not a constant: the sum of 1003 products of values in [0, 1.01) is positive.
        assert!(base > 0.0);
    }
}
