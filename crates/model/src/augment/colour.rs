//! The photometric part of `train_augment`, on interleaved RGB `f32` pixels in 0-255:
//! brightness, contrast and saturation factors, greyscale, a box blur, Gaussian sensor
//! noise, and the rounding back to 8 bits (values clamped to [0, 255] only there).

use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The grey of a pixel: ITU-R BT.601 luma weights of R, G, B (those of PIL's `L` mode
/// and torchvision's `rgb_to_grayscale`).
pub const LUMA: [f32; 3] = [0.299, 0.587, 0.114];

/// The three colour factors (1 changes nothing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jitter {
    /// Every value multiplied by it.
    pub brightness: f32,
    /// Distances to the image's mean grey multiplied by it.
    pub contrast: f32,
    /// Distances of each pixel to its own grey multiplied by it.
    pub saturation: f32,
}

impl Jitter {
    /// No change.
    pub const NONE: Jitter = Jitter {
        brightness: 1.0,
        contrast: 1.0,
        saturation: 1.0,
    };
}

/// The grey of one pixel.
fn luma(px: &[f32]) -> f32 {
    LUMA[0] * px[0] + LUMA[1] * px[1] + LUMA[2] * px[2]
}

/// The pixels of `image` as interleaved `f32`.
pub fn to_f32(image: &RgbImage) -> Vec<f32> {
    image.as_raw().iter().map(|&v| f32::from(v)).collect()
}

/// Every value times `factor`.
pub fn brightness(pixels: &mut [f32], factor: f32) {
    for v in pixels {
        *v *= factor;
    }
}

/// `m + factor (v - m)`, `m` the mean grey of the image.
pub fn contrast(pixels: &mut [f32], factor: f32) {
    let n = (pixels.len() / 3).max(1);
    let mean = pixels.chunks_exact(3).map(|p| luma(p) as f64).sum::<f64>() / n as f64;
    let mean = mean as f32;
    for v in pixels {
        *v = mean + factor * (*v - mean);
    }
}

/// `g + factor (v - g)`, `g` the pixel's own grey (0 turns it grey).
pub fn saturation(pixels: &mut [f32], factor: f32) {
    for px in pixels.chunks_exact_mut(3) {
        let g = luma(px);
        for v in px {
            *v = g + factor * (*v - g);
        }
    }
}

/// [`brightness`], then [`contrast`], then [`saturation`], in one pass after the mean
/// grey (grey is linear, so the brightened image's mean grey is `brightness` times the
/// mean); [`Jitter::NONE`] changes nothing and reads nothing.
pub fn jitter(pixels: &mut [f32], j: &Jitter) {
    if *j == Jitter::NONE {
        return;
    }
    let n = (pixels.len() / 3).max(1);
    let mean = if j.contrast != 1.0 {
        (pixels.chunks_exact(3).map(|p| luma(p) as f64).sum::<f64>() / n as f64) as f32
    } else {
        0.0
    };
    let (b, c, s) = (j.brightness, j.contrast, j.saturation);
    let m = b * mean;
    for px in pixels.chunks_exact_mut(3) {
        let v = [0, 1, 2].map(|k| m + c * (b * px[k] - m));
        let g = luma(&v);
        for k in 0..3 {
            px[k] = g + s * (v[k] - g);
        }
    }
}

/// Every channel set to the pixel's grey ([`LUMA`]).
pub fn greyscale(pixels: &mut [f32]) {
    for px in pixels.chunks_exact_mut(3) {
        let g = luma(px);
        px.fill(g);
    }
}

/// The mean over the `(2 radius + 1)`-pixel square around each pixel (rows, then
/// columns, each as a running sum along the line), the edge replicated beyond the image.
pub fn box_blur(pixels: &mut [f32], w: u32, h: u32, radius: u32) {
    let (w, h, r) = (w as usize, h as usize, radius as isize);
    let norm = 1.0 / (2 * r + 1) as f32;
    let mut line = Vec::new();
    // One pass along a line of `len` pixels starting at `start`, `step` values apart.
    let mut pass = |pixels: &mut [f32], start: usize, step: usize, len: usize| {
        line.clear();
        line.extend((0..len).map(|i| {
            let k = start + i * step;
            [pixels[k], pixels[k + 1], pixels[k + 2]]
        }));
        let at = |i: isize| line[i.clamp(0, len as isize - 1) as usize];
        let mut sum = [0f32; 3];
        for d in -r..=r {
            let p = at(d);
            for c in 0..3 {
                sum[c] += p[c];
            }
        }
        for i in 0..len {
            let k = start + i * step;
            for c in 0..3 {
                pixels[k + c] = sum[c] * norm;
            }
            // Slide the window: the pixel at i + r + 1 enters, the one at i - r leaves.
            let (enter, leave) = (at(i as isize + r + 1), at(i as isize - r));
            for c in 0..3 {
                sum[c] += enter[c] - leave[c];
            }
        }
    };
    for y in 0..h {
        pass(pixels, y * w * 3, 3, w);
    }
    for x in 0..w {
        pass(pixels, x * 3, w * 3, h);
    }
}

/// Entries of [`normal_table`].
pub const NORMAL_TABLE_LEN: usize = 4096;

/// 4096 standard normal values (ziggurat draws of a ChaCha8 generator seeded with 0),
/// shifted and scaled to mean exactly 0 and variance exactly 1; made once.
pub fn normal_table() -> &'static [f32; NORMAL_TABLE_LEN] {
    static TABLE: std::sync::OnceLock<[f32; NORMAL_TABLE_LEN]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let draws: Vec<f64> = (0..NORMAL_TABLE_LEN)
            .map(|_| rng.sample(StandardNormal))
            .collect();
        let n = NORMAL_TABLE_LEN as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let sd = (draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
        std::array::from_fn(|i| ((draws[i] - mean) / sd) as f32)
    })
}

/// Adds `sigma` times a standard normal value to every value, in raster order (R, G, B of
/// pixel 0, then pixel 1, ...); `sigma` 0 draws nothing. Each normal value is `(T[i] +
/// T[j]) / sqrt(2)`, `T` the [`normal_table`] and `i`, `j` 12 random bits each of a
/// [`SplitMix64`] stream seeded by one value of `rng`: normal with variance exactly 1 (a
/// sum of two independent draws of a unit-variance sample), on 4096^2 levels, at a
/// fraction of a ziggurat draw's cost (an image needs `3 S^2` of them).
pub fn add_noise(pixels: &mut [f32], sigma: f32, rng: &mut ChaCha8Rng) {
    if sigma == 0.0 {
        return;
    }
    let table = normal_table();
    let scale = sigma * std::f32::consts::FRAC_1_SQRT_2;
    let mut stream = SplitMix64(rng.random());
    let mask = (NORMAL_TABLE_LEN - 1) as u64;
    let index = |bits: u64, k: u32| (bits >> (16 * k) & mask) as usize;
    // One 64-bit word: four 16-bit fields, the low 12 bits of each an index; two values.
    let mut pairs = pixels.chunks_exact_mut(2);
    for pair in &mut pairs {
        let bits = rand::RngCore::next_u64(&mut stream);
        pair[0] += scale * (table[index(bits, 0)] + table[index(bits, 1)]);
        pair[1] += scale * (table[index(bits, 2)] + table[index(bits, 3)]);
    }
    for v in pairs.into_remainder() {
        let bits = rand::RngCore::next_u64(&mut stream);
        *v += scale * (table[index(bits, 0)] + table[index(bits, 1)]);
    }
}

/// SplitMix64 (Steele, Lea and Flood, 2014): a 64-bit counter stepped by the golden-ratio
/// constant, each step mixed by two multiply-xorshifts; fast and fixed forever, which a
/// sample's noise needs (a seed must give the same images in every version).
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl rand::RngCore for SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(8) {
            let bytes = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
    }
}

/// Rounds to the nearest integer (halves up) in [0, 255].
pub fn to_rgb8(pixels: &[f32], w: u32, h: u32) -> RgbImage {
    let raw = pixels
        .iter()
        .map(|&v| (v.clamp(0.0, 255.0) + 0.5) as u8)
        .collect();
    RgbImage::from_raw(w, h, raw).expect("3 values a pixel")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brightness_scales_a_known_pixel_and_clamps_at_255() {
        // Factor 1.5: (100, 50, 200) -> (150, 75, 300), 300 clamped to 255.
        let mut p = vec![100.0, 50.0, 200.0];
        brightness(&mut p, 1.5);
        assert_eq!(to_rgb8(&p, 1, 1).as_raw(), &[150, 75, 255]);
        // Factor 0.9 on 101: 90.9 rounds to 91.
        let mut q = vec![101.0, 0.0, 10.0];
        brightness(&mut q, 0.9);
        assert_eq!(to_rgb8(&q, 1, 1).as_raw(), &[91, 0, 9]);
    }

    #[test]
    fn greyscale_uses_the_documented_weights() {
        // (255, 0, 0) -> 0.299 * 255 = 76.2 -> 76; (0, 255, 0) -> 149.7 -> 150;
        // (10, 20, 30) -> 2.99 + 11.74 + 3.42 = 18.15 -> 18.
        let mut p = vec![255.0, 0.0, 0.0, 0.0, 255.0, 0.0, 10.0, 20.0, 30.0];
        greyscale(&mut p);
        assert_eq!(
            to_rgb8(&p, 3, 1).as_raw(),
            &[76, 76, 76, 150, 150, 150, 18, 18, 18]
        );
    }

    #[test]
    fn contrast_and_saturation_move_about_the_grey() {
        // Two grey pixels 50 and 150: mean grey 100 (the weights sum to 1). Contrast 0.5:
        // 100 + 0.5 * (50 - 100) = 75 and 125.
        let mut p = vec![50.0, 50.0, 50.0, 150.0, 150.0, 150.0];
        contrast(&mut p, 0.5);
        assert_eq!(to_rgb8(&p, 2, 1).as_raw(), &[75, 75, 75, 125, 125, 125]);
        // Saturation 0 is greyscale; 2 doubles each channel's distance to the grey:
        // (100, 50, 0): g = 29.9 + 29.35 + 0 = 59.25; 59.25 + 2 * 40.75 = 140.75 -> 141,
        // 59.25 - 18.5 = 40.75 -> 41, 59.25 - 118.5 < 0 -> 0.
        let mut q = vec![100.0, 50.0, 0.0];
        saturation(&mut q, 2.0);
        assert_eq!(to_rgb8(&q, 1, 1).as_raw(), &[141, 41, 0]);
        let mut r = vec![100.0, 50.0, 0.0];
        saturation(&mut r, 0.0);
        assert_eq!(to_rgb8(&r, 1, 1).as_raw(), &[59, 59, 59]);
    }

    #[test]
    fn the_one_pass_jitter_is_the_three_steps_in_order() {
        let img: Vec<f32> = (0..48).map(|i| ((i * 37) % 256) as f32).collect();
        let j = Jitter {
            brightness: 1.2,
            contrast: 0.7,
            saturation: 1.3,
        };
        let mut fused = img.clone();
        jitter(&mut fused, &j);
        let mut steps = img.clone();
        brightness(&mut steps, 1.2);
        contrast(&mut steps, 0.7);
        saturation(&mut steps, 1.3);
        for (a, b) in fused.iter().zip(&steps) {
            assert!((a - b).abs() < 1e-3, "{a} {b}");
        }
        assert!(fused.iter().zip(&img).any(|(a, b)| (a - b).abs() > 1.0));
        let mut none = img.clone();
        jitter(&mut none, &Jitter::NONE);
        assert_eq!(none, img);
    }

    #[test]
    fn a_box_blur_averages_a_square_and_replicates_the_edge() {
        // One bright pixel 90 in the middle of 3 x 3 zeros, radius 1: every pixel's square
        // holds it once (the corners' squares too), so all nine become 90 / 9 = 10.
        let mut p = vec![0f32; 27];
        p[12..15].fill(90.0);
        box_blur(&mut p, 3, 3, 1);
        assert!(p.iter().all(|v| (v - 10.0).abs() < 1e-5), "{p:?}");
        // A 3 x 1 row 0, 0, 90, radius 1: the last pixel's window is 0, 90, 90 (its edge
        // replicated): 60; the middle 0, 0, 90: 30; the first 0, 0, 0: 0.
        let mut row = vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 90.0, 90.0, 90.0];
        box_blur(&mut row, 3, 1, 1);
        let got: Vec<f32> = row.iter().step_by(3).copied().collect();
        assert!(
            got.iter()
                .zip([0.0, 30.0, 60.0])
                .all(|(g, w)| (g - w).abs() < 1e-4),
            "{got:?}"
        );
    }

    #[test]
    fn splitmix_gives_its_reference_values() {
        use rand::RngCore;
        // From state 0 the first output is 0xe220a8397b1dcdaf: 0 + 0x9e3779b97f4a7c15,
        // then the two multiply-xorshifts (the published reference sequence).
        let mut s = SplitMix64(0);
        assert_eq!(s.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(s.next_u64(), 0x6e78_9e6a_a1b9_65f4);
    }

    #[test]
    fn noise_has_its_sigma_and_zero_draws_nothing() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut p = vec![128f32; 30_000];
        add_noise(&mut p, 4.0, &mut rng);
        let n = p.len() as f64;
        let mean = p.iter().map(|&v| v as f64).sum::<f64>() / n;
        let sd = (p.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
        // 30 000 draws: the sd of the sample sd is about 4 / sqrt(60 000) = 0.016.
        assert!((sd - 4.0).abs() < 0.1, "{sd}");
        assert!((mean - 128.0).abs() < 0.1, "{mean}");
        // Normal in shape: 68.27 % within one sd (the sd of that share over 30 000 draws is
        // 0.0027) and a kurtosis of 3 (its sd here is about sqrt(24 / 30 000) = 0.03).
        let within = p.iter().filter(|&&v| (v - 128.0).abs() < 4.0).count() as f64 / n;
        assert!((within - 0.6827).abs() < 0.012, "{within}");
        let kurtosis = p.iter().map(|&v| (v as f64 - mean).powi(4)).sum::<f64>() / n / sd.powi(4);
        assert!((kurtosis - 3.0).abs() < 0.15, "{kurtosis}");
        // The table itself: mean 0, variance 1 (to f32 rounding).
        let t = normal_table();
        let tm = t.iter().map(|&v| v as f64).sum::<f64>() / t.len() as f64;
        let tv = t.iter().map(|&v| (v as f64 - tm).powi(2)).sum::<f64>() / t.len() as f64;
        assert!(tm.abs() < 1e-6 && (tv - 1.0).abs() < 1e-5, "{tm} {tv}");
        // The noise took one value of the sample's generator.
        let mut skipped = ChaCha8Rng::seed_from_u64(1);
        skipped.random::<u64>();
        assert_eq!(rng.clone().random::<u64>(), skipped.random::<u64>());
        let before = rng.clone().random::<u64>();
        let mut q = vec![1.0f32; 3];
        add_noise(&mut q, 0.0, &mut rng);
        assert_eq!(q, [1.0; 3]);
        assert_eq!(rng.random::<u64>(), before);
    }
}
