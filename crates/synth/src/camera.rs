//! The room and the camera, from the scene's radiance to the 8-bit photo: exposure, a
//! lighting gradient across the floor with vignetting, colour temperature, saturation
//! and contrast, defocus blur and sensor noise (stronger in the shadows, as a small
//! sensor's is).

use rand::Rng;

use super::fastmath::{hash3, to_byte};

/// One photo's camera and room light.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Exposure: a factor on the whole image.
    pub gain: f32,
    /// Lighting gradient across the image, per image width/height.
    pub gradient: [f32; 2],
    /// Vignetting: the darkening at the image's half-diagonal from `centre`.
    pub vignette: f32,
    /// Centre of the vignetting, as a fraction of width and height.
    pub centre: [f32; 2],
    /// White balance: a factor per channel (red, green, blue).
    pub tint: [f32; 3],
    /// Saturation: 1 keeps the colours, 0 gives grey.
    pub saturation: f32,
    /// Contrast about mid-grey: 1 keeps it.
    pub contrast: f32,
    /// Defocus: the box blur's radius in pixels (0: sharp).
    pub blur_px: usize,
    /// Sensor noise amplitude (0-255 units) at mid-grey.
    pub noise: f32,
}

impl Camera {
    /// A random camera for a photo `width_px` wide. Exposure 0.8-1.1, white balance
    /// from cool (the CTU photos lean blue) to warm, saturation 0.7-1.05, contrast
    /// 0.85-1.1, a blur of up to 2 px at CTU's 1280 px (scaled with the width), noise
    /// 1.5-5.
    pub fn random(width_px: usize, rng: &mut impl Rng) -> Camera {
        let mut u = |lo: f32, hi: f32| lo + (hi - lo) * rng.random::<f32>();
        let gain = u(0.8, 1.1);
        let gradient = [u(-0.12, 0.12), u(-0.12, 0.12)];
        let vignette = u(0.15, 0.45);
        let centre = [0.5 + u(-0.2, 0.2), 0.5 + u(-0.2, 0.2)];
        // Colour temperature: -1 cool (bluish), +1 warm, skewed towards cool.
        let temperature = u(-1.0, 0.6);
        let tint = [
            1.0 + 0.07 * temperature,
            0.99 + u(0.0, 0.02),
            1.0 - 0.08 * temperature,
        ];
        let saturation = u(0.7, 1.05);
        let contrast = u(0.85, 1.1);
        let blur_max = (2.0 * width_px as f32 / 1280.0).round() as usize;
        let blur_px = (u(0.0, 1.0) * (blur_max + 1) as f32) as usize;
        let noise = u(1.5, 5.0);
        Camera {
            gain,
            gradient,
            vignette,
            centre,
            tint,
            saturation,
            contrast,
            blur_px: blur_px.min(blur_max),
            noise,
        }
    }

    /// The photo of the radiance `buf` (RGB `f32`, 0-255 units, row-major
    /// `width x height`; blurred in place), with noise drawn from `noise_seed`.
    pub fn develop(
        &self,
        buf: &mut [f32],
        width: usize,
        height: usize,
        noise_seed: u32,
    ) -> Vec<u8> {
        box_blur(buf, width, height, self.blur_px);
        let (w, h) = (width, height);
        let (gx, gy) = (self.gradient[0], self.gradient[1]);
        let [cx, cy] = self.centre;
        // Per-column part of the lighting, then one hash per pixel split into three
        // 10-bit noise values.
        let col: Vec<(f32, f32)> = (0..w)
            .map(|x| {
                let fx = x as f32 / w as f32 - cx;
                (gx * fx, fx * fx)
            })
            .collect();
        let k = self.noise / 512.0;
        let mut out = vec![0u8; w * h * 3];
        for y in 0..h {
            let fy = y as f32 / h as f32 - cy;
            let row = &buf[y * w * 3..(y + 1) * w * 3];
            let dst = &mut out[y * w * 3..(y + 1) * w * 3];
            for (x, &(lx, fx2)) in col.iter().enumerate() {
                let light =
                    self.gain * (1.0 + lx + gy * fy) * (1.0 - self.vignette * (fx2 + fy * fy));
                let i = x * 3;
                let rgb = [row[i] * light, row[i + 1] * light, row[i + 2] * light];
                let grey = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2];
                // Shot noise: relatively stronger in the dark (1.6x at black, 0.8x at
                // white, 1x at mid-grey).
                let amp = k * (1.6 - 0.8 * (grey / 255.0).clamp(0.0, 1.0)) / 1.2;
                let hsh = hash3(x as u32, y as u32, noise_seed);
                for c in 0..3 {
                    let v = grey + self.saturation * (rgb[c] - grey);
                    let v = 128.0 + self.contrast * (v * self.tint[c] - 128.0);
                    let n = ((hsh >> (10 * c)) & 1023) as f32 - 511.5;
                    dst[i + c] = to_byte(v + n * amp);
                }
            }
        }
        out
    }
}

/// A box blur of radius `r` (a `2r + 1` square, edges clamped), in place: each row by a
/// running sum along it (the three channels together), then the columns by a running sum
/// of whole rows, so that both passes read memory in order.
pub fn box_blur(buf: &mut [f32], width: usize, height: usize, r: usize) {
    if r == 0 || width == 0 || height == 0 {
        return;
    }
    let norm = 1.0 / (2 * r + 1) as f32;
    let stride = width * 3;
    let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    let mut line = vec![0.0f32; stride];
    for y in 0..height {
        let row = &mut buf[y * stride..(y + 1) * stride];
        line.copy_from_slice(row);
        let mut sum = [0.0f32; 3];
        for k in -(r as isize)..=r as isize {
            let x = clamp(k, width);
            for c in 0..3 {
                sum[c] += line[x * 3 + c];
            }
        }
        for x in 0..width {
            let (add, sub) = (
                clamp((x + r + 1) as isize, width),
                clamp(x as isize - r as isize, width),
            );
            for c in 0..3 {
                row[x * 3 + c] = sum[c] * norm;
                sum[c] += line[add * 3 + c] - line[sub * 3 + c];
            }
        }
    }
    let source = buf.to_vec();
    let at = |y: isize| &source[clamp(y, height) * stride..(clamp(y, height) + 1) * stride];
    let mut sum = vec![0.0f32; stride];
    for k in -(r as isize)..=r as isize {
        for (s, v) in sum.iter_mut().zip(at(k)) {
            *s += v;
        }
    }
    for y in 0..height {
        let (add, sub) = (at((y + r + 1) as isize), at(y as isize - r as isize));
        let row = &mut buf[y * stride..(y + 1) * stride];
        for i in 0..stride {
            row[i] = sum[i] * norm;
            sum[i] += add[i] - sub[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn neutral() -> Camera {
        Camera {
            gain: 1.0,
            gradient: [0.0, 0.0],
            vignette: 0.0,
            centre: [0.5, 0.5],
            tint: [1.0; 3],
            saturation: 1.0,
            contrast: 1.0,
            blur_px: 0,
            noise: 0.0,
        }
    }

    #[test]
    fn a_neutral_camera_rounds_the_radiance() {
        let mut buf = vec![10.4, 100.7, 254.6, -3.0, 300.0, 127.3];
        let out = neutral().develop(&mut buf, 2, 1, 7);
        assert_eq!(out, vec![10, 101, 255, 0, 255, 127]);
    }

    #[test]
    fn saturation_zero_gives_the_luma_and_contrast_scales_about_mid_grey() {
        // (200, 100, 50): luma 0.299 * 200 + 0.587 * 100 + 0.114 * 50 = 124.2, so grey
        // 124 in every channel; contrast 0.5 then gives 128 + 0.5 * (124.2 - 128) = 126.1.
        let mut cam = neutral();
        cam.saturation = 0.0;
        let out = cam.develop(&mut [200.0, 100.0, 50.0], 1, 1, 0);
        assert_eq!(out, vec![124, 124, 124]);
        cam.contrast = 0.5;
        let out = cam.develop(&mut [200.0, 100.0, 50.0], 1, 1, 0);
        assert_eq!(out, vec![126, 126, 126]);
    }

    #[test]
    fn box_blur_averages_a_square_with_clamped_edges() {
        // One bright pixel (90) in a 5 x 5 black image, radius 1: every pixel of the 3 x 3
        // square around it gets 90 / 9 = 10, the rest 0. At a corner, clamping repeats
        // the edge: a bright corner pixel counts 2 x 2 times in its own window, 40.
        let (w, h) = (5, 5);
        let mut buf = vec![0.0f32; w * h * 3];
        buf[(2 * w + 2) * 3] = 90.0;
        box_blur(&mut buf, w, h, 1);
        for y in 0..h {
            for x in 0..w {
                let want = if x.abs_diff(2) <= 1 && y.abs_diff(2) <= 1 {
                    10.0
                } else {
                    0.0
                };
                assert!((buf[(y * w + x) * 3] - want).abs() < 1e-4, "({x}, {y})");
            }
        }
        let mut corner = vec![0.0f32; w * h * 3];
        corner[0] = 90.0;
        box_blur(&mut corner, w, h, 1);
        assert!((corner[0] - 40.0).abs() < 1e-4, "{}", corner[0]);
    }

    #[test]
    fn random_cameras_stay_in_their_ranges_and_blur_scales_with_the_width() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..200 {
            let c = Camera::random(1280, &mut rng);
            assert!((0.8..=1.1).contains(&c.gain) && c.blur_px <= 2, "{c:?}");
            assert!(c.tint[2] > 0.9 && c.tint[2] < 1.09, "{c:?}");
            assert_eq!(Camera::random(128, &mut rng).blur_px, 0);
        }
    }
}
