//! The depth image of a scene: a tilted floor plane about a metre below the camera,
//! the garment a few millimetres above it per fabric layer plus its wrinkle relief,
//! quantised like a structured-light sensor (coarser steps further away) and with
//! the invalid (0) border bands of the real `cloD` files.
//!
//! Size: 640 x 480 (the CTU depth size) whenever the colour image is at least that
//! large, otherwise the colour image's own size (small test images). The depth
//! pixel `(u, v)` looks at colour pixel `(u * W / dw, v * H / dh)`: an idealised
//! registration, enough for a dataset whose depth channel the model does not read.

use image::{ImageBuffer, Luma};
use rand::Rng;

use super::fastmath::hash3;
use super::raster::coverage_rows;
use super::scene::Scene;

/// A 16-bit grey depth image in millimetres.
pub type DepthImage = ImageBuffer<Luma<u16>, Vec<u16>>;

/// Depth image size for a colour image of `width x height`.
pub fn depth_size(width: u32, height: u32) -> (u32, u32) {
    (width.min(640), height.min(480))
}

/// Renders the depth image of `scene` (colour image `width x height`).
pub fn render_depth(scene: &Scene, width: u32, height: u32, rng: &mut impl Rng) -> DepthImage {
    let (dw, dh) = depth_size(width, height);
    let (dwu, dhu) = (dw as usize, dh as usize);
    let sx = dw as f32 / width as f32;
    let sy = dh as f32 / height as f32;
    // Plane: distance at the centre and slopes in mm per depth pixel (the real
    // files fall by ~0.35 mm per row and rise by ~0.13 mm per column).
    let d0 = 1000.0 + 250.0 * rng.random::<f32>();
    let gx = (rng.random::<f32>() - 0.5) * 0.4;
    let gy = -0.15 - 0.3 * rng.random::<f32>();
    let thickness = 3.0 + 6.0 * rng.random::<f32>();
    let mm_per_unit = 600.0 + 300.0 * rng.random::<f32>();
    let relief = if scene.shape == super::Shape::Wrinkled {
        1.0
    } else {
        0.3
    };
    let seed: u32 = rng.random();
    let border = [
        rng.random_range(8..11u32),  // left
        rng.random_range(8..12u32),  // right
        rng.random_range(20..30u32), // top
        rng.random_range(8..12u32),  // bottom
    ];
    // Layers over each depth pixel, and the topmost one.
    let mut count = vec![0u8; dwu * dhu];
    let mut top = vec![u8::MAX; dwu * dhu];
    for (k, layer) in scene.layers.iter().enumerate() {
        let poly: Vec<[f32; 2]> = layer
            .poly_px
            .iter()
            .map(|p| [p[0] * sx, p[1] * sy])
            .collect();
        coverage_rows(&poly, dwu, dhu, |y, x0, cov| {
            for (i, c) in cov.iter().enumerate() {
                if *c >= 0.5 {
                    let j = y * dwu + x0 + i;
                    count[j] = count[j].saturating_add(1);
                    top[j] = k.min(254) as u8;
                }
            }
        });
    }
    let scale_down = dw < 640 || dh < 480;
    let mut out = vec![0u16; dwu * dhu];
    for v in 0..dhu {
        for u in 0..dwu {
            let j = v * dwu + u;
            if !scale_down
                && ((u as u32) < border[0]
                    || u as u32 >= dw - border[1]
                    || (v as u32) < border[2]
                    || v as u32 >= dh - border[3])
            {
                continue;
            }
            if hash3(u as u32, v as u32, seed).is_multiple_of(400) {
                continue; // speckle dropout
            }
            let mut d = d0 + gx * (u as f32 - dw as f32 / 2.0) + gy * (v as f32 - dh as f32 / 2.0);
            if count[j] > 0 {
                let layer = &scene.layers[top[j] as usize];
                let xc = (u as f32 + 0.5) / sx;
                let yc = (v as f32 + 0.5) / sy;
                let m = &layer.px_to_garment.0;
                let g = [
                    m[0] as f32 * xc + m[1] as f32 * yc + m[2] as f32,
                    m[3] as f32 * xc + m[4] as f32 * yc + m[5] as f32,
                ];
                let hgt = scene.look.wrinkle_height(g);
                // Wrinkles only ever lift the fabric off the floor.
                d -= thickness * count[j] as f32 + relief * hgt.max(0.0) * mm_per_unit;
            }
            // Quantisation step of a structured-light sensor grows with d^2
            // (about 3 mm at 1 m).
            let step = 2.85e-6 * d * d;
            let q = ((d / step + 0.5) as i32) as f32 * step;
            out[j] = (q + 0.5).clamp(1.0, 65535.0) as u16;
        }
    }
    ImageBuffer::from_raw(dw, dh, out).expect("buffer has dw * dh values")
}

#[cfg(test)]
mod tests {
    use super::super::Shape;
    use super::super::scene::build;
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn depth_is_a_metre_away_with_the_garment_above_the_floor() {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let towel = super::super::wardrobe::Wardrobe::new(31, 1);
        let scene = build(towel.garment(6, 0), Shape::Flat, true, 1280, 1024, &mut rng);
        let with = render_depth(&scene, 1280, 1024, &mut ChaCha8Rng::seed_from_u64(7));
        // The same plane without the garment (same generator seed, same draws).
        let mut bare = scene.clone();
        bare.layers.clear();
        let floor = render_depth(&bare, 1280, 1024, &mut ChaCha8Rng::seed_from_u64(7));
        assert_eq!(with.dimensions(), (640, 480));
        // Border bands are invalid (0), like the real files.
        assert_eq!(with.get_pixel(0, 240).0[0], 0);
        assert_eq!(with.get_pixel(320, 0).0[0], 0);
        assert!(
            with.pixels()
                .map(|p| p.0[0])
                .filter(|&v| v > 0)
                .all(|v| (800..1500).contains(&v))
        );
        let poly: Vec<[f32; 2]> = scene.layers[0]
            .poly_px
            .iter()
            .map(|p| [p[0] / 2.0, p[1] * 480.0 / 1024.0])
            .collect();
        let mask = super::super::raster::coverage_mask(&poly, 640, 480);
        let (mut n, mut lift) = (0u32, 0.0f64);
        for (i, m) in mask.iter().enumerate() {
            let (a, b) = (with.as_raw()[i], floor.as_raw()[i]);
            if *m > 0.99 && a > 0 && b > 0 {
                assert!(
                    a <= b,
                    "garment pixel {i} at {a} mm is below the floor at {b} mm"
                );
                n += 1;
                lift += (b - a) as f64;
            } else if *m == 0.0 {
                assert_eq!(a, b, "floor pixel {i} changed");
            }
        }
        // The towel is at least 3 mm thick; quantisation (<= 5 mm steps) keeps the
        // mean lift above 2 mm.
        assert!(
            n > 1000 && lift / n as f64 > 2.0,
            "{n} pixels, mean lift {}",
            lift / n as f64
        );
    }
}
