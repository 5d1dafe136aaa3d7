//! The photometric part of `train_augment`, on interleaved RGB `f32` pixels in 0-255:
//! brightness, contrast and saturation factors, greyscale, a box blur, Gaussian sensor
//! noise, and the rounding back to 8 bits (values clamped to [0, 255] only there).

use image::RgbImage;
use rand::Rng;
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

/// Brightness, then contrast, then saturation; a factor of exactly 1 is skipped.
pub fn jitter(pixels: &mut [f32], j: &Jitter) {
    if j.brightness != 1.0 {
        brightness(pixels, j.brightness);
    }
    if j.contrast != 1.0 {
        contrast(pixels, j.contrast);
    }
    if j.saturation != 1.0 {
        saturation(pixels, j.saturation);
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
/// columns), the edge replicated beyond the image.
pub fn box_blur(pixels: &mut [f32], w: u32, h: u32, radius: u32) {
    let (w, h, r) = (w as usize, h as usize, radius as isize);
    let norm = 1.0 / (2 * r + 1) as f32;
    let mut line = Vec::new();
    // One pass along a line of `len` pixels starting at `start`, `step` values apart.
    let mut pass = |pixels: &mut [f32], start: usize, step: usize, len: usize| {
        line.clear();
        line.extend((0..len).flat_map(|i| {
            let k = start + i * step;
            [pixels[k], pixels[k + 1], pixels[k + 2]]
        }));
        for i in 0..len {
            let mut sum = [0f32; 3];
            for d in -r..=r {
                let s = (i as isize + d).clamp(0, len as isize - 1) as usize;
                for c in 0..3 {
                    sum[c] += line[s * 3 + c];
                }
            }
            let k = start + i * step;
            for c in 0..3 {
                pixels[k + c] = sum[c] * norm;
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

/// Adds `sigma` times a standard normal draw of `rng` to every value, in raster order
/// (R, G, B of pixel 0, then pixel 1, ...); `sigma` 0 draws nothing.
pub fn add_noise(pixels: &mut [f32], sigma: f32, rng: &mut ChaCha8Rng) {
    if sigma == 0.0 {
        return;
    }
    for v in pixels {
        let z: f32 = rng.sample(StandardNormal);
        *v += sigma * z;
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
    use rand::SeedableRng;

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
        let before = rng.clone().random::<u64>();
        let mut q = vec![1.0f32; 3];
        add_noise(&mut q, 0.0, &mut rng);
        assert_eq!(q, [1.0; 3]);
        assert_eq!(rng.random::<u64>(), before);
    }
}
