//! Flush-to-zero around the matrix products: subnormal floats cost x86 FMA units a
//! microcode assist of ~100 cycles each.
//!
//! Measured on a ResNet-50 training step (batch 30 at 224, 2 threads): with IEEE subnormals
//! the input-gradient products ran at 69 GFLOP/s and the weight-gradient products at 95,
//! against ~200 for the forward products; setting FTZ (results) alone brought the input
//! gradient back, DAZ (inputs) helped the weight gradient. The tensors going in held no
//! subnormal and no value below 1e-20, so the subnormals arise inside the products (in
//! underflowing partial results, or in the padding lanes of gemm's edge tiles, which hold
//! whatever the reused memory held). [`flushing_subnormals`] sets FTZ and DAZ for the
//! duration of one product on the calling thread and restores the previous mode, so the
//! rest of the program keeps IEEE arithmetic. Values below 1.18e-38 become zero inside the
//! products, the same on every thread, so results stay deterministic.

/// Runs `f` with subnormal results and inputs flushed to zero on this thread (x86-64 SSE
/// control register; elsewhere `f` runs unchanged).
pub fn flushing_subnormals<T>(f: impl FnOnce() -> T) -> T {
    let _guard = mode::Guard::enter();
    f()
}

#[cfg(target_arch = "x86_64")]
mod mode {
    use std::arch::asm;

    /// MXCSR bits: FTZ (15) flushes subnormal results, DAZ (6) reads subnormal inputs as 0.
    const FTZ_DAZ: u32 = (1 << 15) | (1 << 6);

    /// Restores the saved MXCSR when dropped (also on unwinding).
    pub struct Guard(u32);

    fn read() -> u32 {
        let mut csr = 0u32;
        // SAFETY: stores the 32-bit MXCSR into a local.
        unsafe { asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags)) };
        csr
    }

    fn write(csr: u32) {
        // SAFETY: loads a 32-bit value into MXCSR; only mode bits change (the exception
        // masks and rounding mode are carried over from a value read from MXCSR itself).
        unsafe { asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly, preserves_flags)) };
    }

    impl Guard {
        pub fn enter() -> Self {
            let saved = read();
            write(saved | FTZ_DAZ);
            Guard(saved)
        }
    }

    impl Drop for Guard {
        fn drop(&mut self) {
            write(self.0);
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod mode {
    pub struct Guard;

    impl Guard {
        pub fn enter() -> Self {
            Guard
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn subnormal_results_are_zero_inside_and_kept_outside() {
        // 1e-30 · 1e-10 = 1e-40 lies below f32::MIN_POSITIVE (1.18e-38): a subnormal under
        // IEEE rules, zero with FTZ.
        let product = || black_box(1e-30f32) * black_box(1e-10f32);
        let before = product();
        let inside = flushing_subnormals(product);
        let after = product();
        assert!(before.is_subnormal(), "{before:e}");
        assert_eq!(inside, 0.0);
        assert_eq!(after.to_bits(), before.to_bits(), "the mode is restored");
        // DAZ: a subnormal input reads as zero, so adding it to 1e-38 changes nothing.
        let sub = black_box(f32::from_bits(1));
        let sum = || black_box(f32::MIN_POSITIVE) + sub;
        assert_eq!(flushing_subnormals(sum), f32::MIN_POSITIVE);
        assert!(sum() > f32::MIN_POSITIVE);
    }

    #[test]
    fn the_mode_is_restored_when_the_closure_panics() {
        let r = std::panic::catch_unwind(|| flushing_subnormals(|| panic!("inside")));
        assert!(r.is_err());
        let product = black_box(1e-30f32) * black_box(1e-10f32);
        #[cfg(target_arch = "x86_64")]
        assert!(product.is_subnormal(), "{product:e}");
        #[cfg(not(target_arch = "x86_64"))]
        let _ = product;
    }
}
