//! Cheap, platform-independent per-pixel math for the renderer: a polynomial sine
//! and an integer hash (pure arithmetic, so the same seed gives the same bytes on
//! every machine and thread count).

/// `floor(x)` without a libm call (for |x| < 2^31).
#[inline]
pub fn floor(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

/// Rounds `v` to the nearest byte (halves up), clamping to 0-255, without a libm call.
#[inline]
pub fn to_byte(v: f32) -> u8 {
    (v.clamp(0.0, 255.0) + 0.5) as u8
}

/// `sin(2 pi x)` for `x` in turns, maximum absolute error about 1e-3.
#[inline]
pub fn sin_turns(x: f32) -> f32 {
    // Reduce to [-0.5, 0.5], then the parabola 8x(1 - 2|x|) refined once
    // (y <- y + 0.225 (y|y| - y)); see e.g. the classic "fast sine" derivation.
    let r = x - floor(x + 0.5);
    let y = 8.0 * r * (1.0 - 2.0 * r.abs());
    y + 0.225 * (y * y.abs() - y)
}

/// `cos(2 pi x)` for `x` in turns.
#[inline]
pub fn cos_turns(x: f32) -> f32 {
    sin_turns(x + 0.25)
}

/// A 32-bit integer hash of three words (xorshift-multiply mixing).
#[inline]
pub fn hash3(a: u32, b: u32, c: u32) -> u32 {
    let mut h =
        a.wrapping_mul(0x9E37_79B1) ^ b.wrapping_mul(0x85EB_CA77) ^ c.wrapping_mul(0xC2B2_AE3D);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297A_2D39);
    h ^= h >> 15;
    h
}

/// Maps a hash to a value uniform in `[-1, 1)`.
#[inline]
pub fn signed_unit(h: u32) -> f32 {
    (h >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_sine_is_close_to_the_real_one() {
        let mut worst = 0.0f32;
        for i in -2000..=2000 {
            let x = i as f32 / 700.0;
            let err = (sin_turns(x) - (x * std::f32::consts::TAU).sin()).abs();
            worst = worst.max(err);
        }
        assert!(worst < 2e-3, "max error {worst}");
    }

    #[test]
    fn fast_floor_and_byte_rounding_match_std() {
        for i in -3000..3000 {
            let x = i as f32 * 0.37;
            assert_eq!(floor(x), x.floor(), "{x}");
        }
        assert_eq!(to_byte(-3.0), 0);
        assert_eq!(to_byte(254.6), 255);
        assert_eq!(to_byte(300.0), 255);
        assert_eq!(to_byte(10.49), 10);
        assert_eq!(to_byte(10.5), 11);
    }

    #[test]
    fn hash_spreads_neighbouring_inputs() {
        // Neighbouring pixels must not get correlated noise: the mean of many
        // hashed values is near 0 and consecutive values differ.
        let n = 10_000;
        let mean: f32 = (0..n).map(|i| signed_unit(hash3(i, 7, 1))).sum::<f32>() / n as f32;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert_ne!(hash3(1, 2, 3), hash3(2, 2, 3));
    }
}
