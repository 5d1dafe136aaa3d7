//! Hue noise: an exact HSV hue rotation in integer arithmetic, the float HSV
//! conversions it is checked against, and the original code's per-channel offset.
//!
//! Why integers are exact: rotating the hue keeps V = max and S = (max - min) / max,
//! so max `M` and min `m` of the pixel stay. With chroma `C = M - m`, the hue of an
//! 8-bit pixel is an integer position `p` in `[0, 6C)` along the hue hexagon
//! (`h = 60 p / C` degrees). A rotation by `a` degrees moves it to `p + a C / 60`;
//! rounding the output channels is the same as rounding that position, so the
//! result is `p' = (p + round(a C / 60)) mod 6C`, decoded back with the usual
//! branch-free `M - C clamp(min(k, 4 - k), 0, 1)` formula in units of `C`. Rotating
//! by `a` then by `-a` gives back exactly the input (`round` is odd-symmetric), and
//! `M`, `m` (so V and S) never change.

use image::RgbImage;

/// `(r, g, b)` bytes to `(h, s, v)` with `h` in degrees `[0, 360)`, `s`, `v` in `[0, 1]`
/// (reference implementation, used by tests and tools).
pub fn rgb_to_hsv(rgb: [u8; 3]) -> [f32; 3] {
    let [r, g, b] = rgb.map(|c| c as f32 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let c = max - min;
    let h = if c == 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / c).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / c + 2.0)
    } else {
        60.0 * ((r - g) / c + 4.0)
    };
    let s = if max == 0.0 { 0.0 } else { c / max };
    [h.rem_euclid(360.0), s, max]
}

/// `(h, s, v)` (degrees, unit, unit) to rounded `(r, g, b)` bytes (reference
/// implementation).
pub fn hsv_to_rgb(hsv: [f32; 3]) -> [u8; 3] {
    let [h, s, v] = hsv;
    let c = v * s;
    let h6 = h.rem_euclid(360.0) / 60.0;
    let channel = |n: f32| {
        let k = (n + h6).rem_euclid(6.0);
        let x = v - c * k.min(4.0 - k).clamp(0.0, 1.0);
        (x * 255.0).round().clamp(0.0, 255.0) as u8
    };
    [channel(5.0), channel(3.0), channel(1.0)]
}

/// The rotation in 16.16 fixed point hexagon sides, `round(65536 * degrees / 60)`,
/// with `degrees` first reduced to `[-180, 180]`. Both steps are odd-symmetric, so
/// `-a` gives exactly the negated value and rotating back stays exact.
fn sixths_fixed(degrees: f32) -> i32 {
    let d = degrees as f64;
    let reduced = d - 360.0 * (d / 360.0).round();
    (reduced / 60.0 * 65536.0).round() as i32
}

/// Rotates the hue of `n` pixels given as planar channels (the kernel is
/// branch-free so that it vectorises).
#[inline(always)]
fn rotate_planar(r: &mut [i32], g: &mut [i32], b: &mut [i32], sixths: i32) {
    let neg = sixths < 0;
    let s_abs = sixths.abs();
    for ((r, g), b) in r.iter_mut().zip(g.iter_mut()).zip(b.iter_mut()) {
        let (rv, gv, bv) = (*r, *g, *b);
        let max = rv.max(gv).max(bv);
        let min = rv.min(gv).min(bv);
        let c = max - min;
        let six = 6 * c;
        // Hue position in [0, 6C) (0 for grey pixels, which then stay unchanged).
        let pr = gv - bv + if gv < bv { six } else { 0 };
        let pg = 2 * c + bv - rv;
        let pb = 4 * c + rv - gv;
        let p = if max == rv {
            pr
        } else if max == gv {
            pg
        } else {
            pb
        };
        // round(C * a / 60), halves away from zero (C * |a| / 60 < 3 * 256, so
        // `c * s_abs` < 2^26 fits).
        let t = (c * s_abs + 32768) >> 16;
        let shift = if neg { -t } else { t };
        let mut q = p + shift;
        q += if q < 0 { six } else { 0 };
        q -= if q >= six { six } else { 0 };
        let channel = |n: i32| {
            let mut k = n * c + q;
            k -= if k >= six { six } else { 0 };
            max - k.min(4 * c - k).max(0).min(c)
        };
        *r = channel(5);
        *g = channel(3);
        *b = channel(1);
    }
}

/// De-interleaves 64 pixels at a time into planar `i32` lanes, rotates, and
/// interleaves back.
#[inline(always)]
fn rotate_bytes_impl(bytes: &mut [u8], sixths: i32) {
    const N: usize = 64;
    let (mut r, mut g, mut b) = ([0i32; N], [0i32; N], [0i32; N]);
    for chunk in bytes.chunks_mut(3 * N) {
        let n = chunk.len() / 3;
        for (i, px) in chunk.chunks_exact(3).enumerate() {
            r[i] = px[0] as i32;
            g[i] = px[1] as i32;
            b[i] = px[2] as i32;
        }
        rotate_planar(&mut r[..n], &mut g[..n], &mut b[..n], sixths);
        for (i, px) in chunk.chunks_exact_mut(3).enumerate() {
            px[0] = r[i] as u8;
            px[1] = g[i] as u8;
            px[2] = b[i] as u8;
        }
    }
}

/// [`rotate_bytes_impl`] compiled for AVX2 (8 lanes of `i32`); integer operations
/// only, so the same bytes as the portable build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rotate_bytes_avx2(bytes: &mut [u8], sixths: i32) {
    rotate_bytes_impl(bytes, sixths);
}

/// Rotates the hue of every pixel by `degrees`, keeping saturation and value
/// exactly (see the module notes). Grey pixels are unchanged.
pub fn rotate_hue(img: &mut RgbImage, degrees: f32) {
    rotate_hue_bytes(img.as_mut(), degrees);
}

/// [`rotate_hue`] on an interleaved RGB byte buffer.
pub fn rotate_hue_bytes(bytes: &mut [u8], degrees: f32) {
    if !degrees.is_finite() {
        return;
    }
    let a = sixths_fixed(degrees);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { rotate_bytes_avx2(bytes, a) };
        return;
    }
    rotate_bytes_impl(bytes, a);
}

/// Adds `offsets[c]` to channel `c` of every pixel, rounding and clamping to 0-255
/// (the original GarmNet "hue" augmentation).
pub fn add_channel_offsets(img: &mut RgbImage, offsets: [f32; 3]) {
    let luts = offsets.map(|o| {
        let mut lut = [0u8; 256];
        for (v, slot) in lut.iter_mut().enumerate() {
            *slot = (v as f32 + o).round().clamp(0.0, 255.0) as u8;
        }
        lut
    });
    for px in img.as_mut().chunks_exact_mut(3) {
        px[0] = luts[0][px[0] as usize];
        px[1] = luts[1][px[1] as usize];
        px[2] = luts[2][px[2] as usize];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn one(rgb: [u8; 3], degrees: f32) -> [u8; 3] {
        let mut img = RgbImage::from_pixel(1, 1, image::Rgb(rgb));
        rotate_hue(&mut img, degrees);
        img.get_pixel(0, 0).0
    }

    fn random_image(seed: u64) -> RgbImage {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        RgbImage::from_fn(64, 64, |_, _| {
            image::Rgb([rng.random(), rng.random(), rng.random()])
        })
    }

    #[test]
    fn red_rotated_by_120_degrees_is_green() {
        assert_eq!(one([255, 0, 0], 120.0), [0, 255, 0]);
        assert_eq!(one([255, 0, 0], 240.0), [0, 0, 255]);
        assert_eq!(one([255, 0, 0], -120.0), [0, 0, 255]);
        // 60 degrees from red is yellow; grey stays grey.
        assert_eq!(one([255, 0, 0], 60.0), [255, 255, 0]);
        assert_eq!(one([90, 90, 90], 77.0), [90, 90, 90]);
    }

    #[test]
    fn rotating_back_returns_the_image() {
        // Exact, not only within rounding: the hexagon shift cancels exactly.
        for (seed, a) in [(1u64, 37.5f32), (2, -150.0), (3, 10.3), (4, 359.0)] {
            let orig = random_image(seed);
            let mut img = orig.clone();
            rotate_hue(&mut img, a);
            assert_ne!(img, orig);
            rotate_hue(&mut img, -a);
            let worst = img
                .as_raw()
                .iter()
                .zip(orig.as_raw())
                .map(|(x, y)| (*x as i32 - *y as i32).abs())
                .max()
                .unwrap();
            assert!(worst <= 1, "angle {a}: worst channel difference {worst}");
            assert_eq!(img, orig);
        }
    }

    #[test]
    fn saturation_and_value_are_preserved() {
        let orig = random_image(5);
        let mut img = orig.clone();
        rotate_hue(&mut img, 73.0);
        for (a, b) in orig.pixels().zip(img.pixels()) {
            let (ha, hb) = (rgb_to_hsv(a.0), rgb_to_hsv(b.0));
            // max and min channel are identical, so V and S are bit-identical.
            assert_eq!(ha[1], hb[1]);
            assert_eq!(ha[2], hb[2]);
        }
    }

    #[test]
    fn integer_rotation_matches_float_hsv_within_rounding() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..20_000 {
            let rgb = [rng.random(), rng.random(), rng.random()];
            let a = rng.random_range(-400.0f32..400.0);
            let [h, s, v] = rgb_to_hsv(rgb);
            let reference = hsv_to_rgb([h + a, s, v]);
            let fast = one(rgb, a);
            for c in 0..3 {
                let d = (reference[c] as i32 - fast[c] as i32).abs();
                assert!(
                    d <= 1,
                    "{rgb:?} by {a}: float {reference:?} integer {fast:?}"
                );
            }
            // And the hue moved by `a` (for saturated enough pixels).
            let hf = rgb_to_hsv(fast)[0];
            let chroma = rgb.iter().max().unwrap() - rgb.iter().min().unwrap();
            if chroma >= 60 {
                let diff = (hf - (h + a)).rem_euclid(360.0);
                let diff = diff.min(360.0 - diff);
                assert!(diff < 1.5, "{rgb:?} by {a}: hue {h} -> {hf}");
            }
        }
    }

    #[test]
    fn hsv_conversions_round_trip() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..5000 {
            let rgb = [rng.random(), rng.random(), rng.random()];
            assert_eq!(hsv_to_rgb(rgb_to_hsv(rgb)), rgb);
        }
        assert_eq!(rgb_to_hsv([0, 255, 0]), [120.0, 1.0, 1.0]);
    }

    #[test]
    fn channel_offsets_add_round_and_clamp() {
        let mut img = RgbImage::from_pixel(2, 1, image::Rgb([10, 250, 100]));
        add_channel_offsets(&mut img, [-12.4, 7.6, 0.5]);
        // 10 - 12.4 -> 0 (clamped), 250 + 7.6 -> 255 (clamped), 100.5 -> 101 (half up).
        assert_eq!(img.get_pixel(1, 0).0, [0, 255, 101]);
    }
}
