//! Additive Gaussian pixel noise, i.i.d. per pixel and channel, sigma in 0-255
//! units, result rounded and clamped to 0-255.
//!
//! Speed trick, exact up to a documented quantisation: for an integer pixel value
//! `b`, `clamp(round(b + sigma z))` equals `clamp(b + round(sigma z))`, so only the
//! integer `k = round(sigma z)` has to be sampled, and its distribution does not
//! depend on `b`. `k` is drawn by inverse CDF from one 16-bit uniform: a 65 536-entry
//! table maps `u` to the smallest `k` with `P(round(sigma z) <= k) > (u + 0.5) / 65536`.
//! Every probability `P(k)` is thus exact to within `2^-16`, and `|z|` is truncated
//! at about 4.3 (the 1/131072 quantile). One ChaCha8 block gives 32 samples.

use image::RgbImage;
use rand::RngCore;

/// Table-driven sampler of `round(sigma * z)`, `z ~ N(0, 1)`.
#[derive(Clone)]
pub struct GaussianNoise {
    sigma: f32,
    table: Vec<i16>,
}

impl std::fmt::Debug for GaussianNoise {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GaussianNoise")
            .field("sigma", &self.sigma)
            .finish()
    }
}

/// `erf(x)` to within 1.5e-7 (Abramowitz & Stegun 7.1.26).
fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    s * (1.0 - poly * (-x * x).exp())
}

/// Standard normal CDF.
fn phi(x: f64) -> f64 {
    0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2))
}

impl GaussianNoise {
    /// Builds the sampler for `sigma` (0-255 units; clamped to 0..=2000).
    pub fn new(sigma: f32) -> GaussianNoise {
        let sigma = if sigma.is_finite() {
            sigma.clamp(0.0, 2000.0)
        } else {
            0.0
        };
        let mut table = vec![0i16; 1 << 16];
        if sigma > 0.0 {
            let s = sigma as f64;
            let mut k = -(6.0 * s).ceil() as i32 - 1;
            for (i, slot) in table.iter_mut().enumerate() {
                let u = (i as f64 + 0.5) / 65536.0;
                while phi((k as f64 + 0.5) / s) <= u {
                    k += 1;
                }
                *slot = k as i16;
            }
        }
        GaussianNoise { sigma, table }
    }

    /// The sigma the sampler was built for.
    pub fn sigma(&self) -> f32 {
        self.sigma
    }

    /// Adds noise to every channel of every pixel of `img`.
    pub fn apply(&self, img: &mut RgbImage, rng: &mut impl RngCore) {
        self.apply_bytes(img.as_mut(), rng);
    }

    /// Adds noise to every byte of `bytes` (an interleaved 8-bit image).
    pub fn apply_bytes(&self, bytes: &mut [u8], rng: &mut impl RngCore) {
        if self.sigma == 0.0 {
            return;
        }
        const CHUNK: usize = 2048;
        let mut random = [0u8; CHUNK * 2];
        let table = &self.table[..];
        for chunk in bytes.chunks_mut(CHUNK) {
            let r = &mut random[..chunk.len() * 2];
            rng.fill_bytes(r);
            for (b, u) in chunk.iter_mut().zip(r.chunks_exact(2)) {
                let idx = u16::from_le_bytes([u[0], u[1]]) as usize;
                let v = *b as i32 + table[idx] as i32;
                *b = v.clamp(0, 255) as u8;
            }
        }
    }
}

/// Adds i.i.d. Gaussian noise of standard deviation `sigma` (0-255 units) to each
/// channel of each pixel, rounding and clamping to 0-255. `sigma = 0` leaves the
/// image unchanged (and draws nothing).
pub fn add_gaussian_noise(img: &mut RgbImage, sigma: f32, rng: &mut impl RngCore) {
    if sigma == 0.0 {
        return;
    }
    GaussianNoise::new(sigma).apply(img, rng);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sigma_zero_leaves_the_image_unchanged() {
        let mut img = RgbImage::from_fn(17, 9, |x, y| image::Rgb([x as u8 * 9, y as u8 * 20, 77]));
        let before = img.clone();
        add_gaussian_noise(&mut img, 0.0, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(img, before);
    }

    #[test]
    fn noise_on_flat_grey_has_the_requested_spread() {
        // On grey 128 nothing clamps for sigma 10 (|k| <= 44 < 127), so the sample
        // std of (out - 128) estimates sqrt(sigma^2 + 1/12) (rounding adds a uniform
        // error of variance 1/12): 10.004. 3 * 256 * 256 = 196608 samples give a
        // relative standard error of 1/sqrt(2n) = 0.16 %, so 2 % is a safe bound.
        for sigma in [3.0f32, 10.0, 25.0] {
            let mut img = RgbImage::from_pixel(256, 256, image::Rgb([128, 128, 128]));
            add_gaussian_noise(&mut img, sigma, &mut ChaCha8Rng::seed_from_u64(2));
            let n = img.as_raw().len() as f64;
            let mean = img.as_raw().iter().map(|&v| v as f64 - 128.0).sum::<f64>() / n;
            let var = img
                .as_raw()
                .iter()
                .map(|&v| (v as f64 - 128.0 - mean).powi(2))
                .sum::<f64>()
                / n;
            let expected = ((sigma as f64).powi(2) + 1.0 / 12.0).sqrt();
            assert!(mean.abs() < 0.1, "sigma {sigma}: mean {mean}");
            assert!(
                (var.sqrt() / expected - 1.0).abs() < 0.02,
                "sigma {sigma}: std {} expected {expected}",
                var.sqrt()
            );
        }
    }

    #[test]
    fn the_table_matches_the_rounded_normal_probabilities() {
        // P(round(10 z) = 0) = P(|z| < 0.05) = 2 * Phi(0.05) - 1 = 0.039878.
        let noise = GaussianNoise::new(10.0);
        let zeros = noise.table.iter().filter(|&&k| k == 0).count() as f64 / 65536.0;
        assert!((zeros - 0.039_878).abs() < 2.0 / 65536.0, "{zeros}");
        // Symmetric: as many -k as +k (up to one table slot).
        for k in 1..30 {
            let pos = noise.table.iter().filter(|&&v| v == k).count() as i64;
            let neg = noise.table.iter().filter(|&&v| v == -k).count() as i64;
            assert!((pos - neg).abs() <= 1, "k {k}: {pos} vs {neg}");
        }
    }

    #[test]
    fn output_is_clamped() {
        let mut img = RgbImage::from_pixel(64, 64, image::Rgb([0, 255, 3]));
        add_gaussian_noise(&mut img, 50.0, &mut ChaCha8Rng::seed_from_u64(3));
        // Clamping piles mass on 0 and 255: about half of the first two channels.
        let raw = img.as_raw();
        let at_zero = raw.iter().step_by(3).filter(|&&v| v == 0).count() as f64 / 4096.0;
        let at_max = raw.iter().skip(1).step_by(3).filter(|&&v| v == 255).count() as f64 / 4096.0;
        assert!((at_zero - 0.5).abs() < 0.05 && (at_max - 0.5).abs() < 0.05);
    }
}
