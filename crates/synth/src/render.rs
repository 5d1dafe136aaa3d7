//! Rendering a scene into the colour image: floor, soft cast shadows, fabric layers
//! (pattern, details, the cloth's relief shaded under the photo's light, creases,
//! fabric grain), then the camera ([`super::camera`]).

use image::RgbImage;
use rand::Rng;

use super::camera::Camera;
use super::cloth::{Light, ShadeMap, relief};
use super::fastmath::{hash3, signed_unit};
use super::floor::render_floor;
use super::geom::{Affine, Pt};
use super::raster::coverage_rows;
use super::scene::{PosedLayer, Scene};
use super::shapes::{Paint, Side};

/// Darkens `buf` under the polygons shifted by `offset` (two offsets, averaged, for
/// a soft edge); `strength` is the darkening at full coverage. Works on the
/// bounding box of the shifted polygons only.
fn cast_shadow(
    buf: &mut [f32],
    width: usize,
    height: usize,
    polys: &[&[[f32; 2]]],
    offset: [f64; 2],
    strength: f32,
) {
    let (ox, oy) = (offset[0] as f32, offset[1] as f32);
    let mut b = [
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    ];
    for p in polys.iter().flat_map(|p| p.iter()) {
        for f in [0.5f32, 1.0] {
            b[0] = b[0].min(p[0] + ox * f);
            b[1] = b[1].min(p[1] + oy * f);
            b[2] = b[2].max(p[0] + ox * f);
            b[3] = b[3].max(p[1] + oy * f);
        }
    }
    let x0 = b[0].max(0.0).floor() as usize;
    let y0 = b[1].max(0.0).floor() as usize;
    let x1 = (b[2].max(0.0).ceil() as usize + 1).min(width);
    let y1 = (b[3].max(0.0).ceil() as usize + 1).min(height);
    if x0 >= x1 || y0 >= y1 {
        return;
    }
    let bw = x1 - x0;
    let mut mask = vec![0.0f32; bw * (y1 - y0)];
    let mut part = vec![0.0f32; bw * (y1 - y0)];
    for f in [0.5f32, 1.0] {
        part.iter_mut().for_each(|m| *m = 0.0);
        for poly in polys {
            let shifted: Vec<[f32; 2]> = poly
                .iter()
                .map(|p| [p[0] + ox * f, p[1] + oy * f])
                .collect();
            coverage_rows(&shifted, width, height, |y, xs, cov| {
                let start = (y - y0) * bw + (xs - x0);
                for (m, c) in part[start..start + cov.len()].iter_mut().zip(cov) {
                    *m = m.max(*c);
                }
            });
        }
        for (m, p) in mask.iter_mut().zip(&part) {
            *m += 0.5 * p;
        }
    }
    for y in y0..y1 {
        let row = &mask[(y - y0) * bw..(y - y0 + 1) * bw];
        for (k, m) in row.iter().enumerate() {
            if *m > 0.0 {
                let f = 1.0 - strength * m;
                let i = (y * width + x0 + k) * 3;
                buf[i] *= f;
                buf[i + 1] *= f;
                buf[i + 2] *= f;
            }
        }
    }
}

struct DetailBox {
    b: [f32; 4],
    index: usize,
}

fn apply_f32(a: &Affine, x: f32, y: f32) -> [f32; 2] {
    let m = &a.0;
    [
        m[0] as f32 * x + m[1] as f32 * y + m[2] as f32,
        m[3] as f32 * x + m[4] as f32 * y + m[5] as f32,
    ]
}

/// Renders the colour image of `scene`.
pub fn render_colour(scene: &Scene, width: u32, height: u32, rng: &mut impl Rng) -> RgbImage {
    let (w, h) = (width as usize, height as usize);
    let mut buf = vec![0.0f32; w * h * 3];
    render_floor(&mut buf, w, h, rng);
    let noise_seed: u32 = rng.random();
    let light = Light::random(rng);

    let all: Vec<&[[f32; 2]]> = scene.layers.iter().map(|l| l.poly_px.as_slice()).collect();
    cast_shadow(&mut buf, w, h, &all, scene.shadow_px, 0.32);

    let boxes: Vec<DetailBox> = scene
        .details
        .iter()
        .enumerate()
        .map(|(index, d)| {
            let b = d.bounds();
            DetailBox {
                b: [b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32],
                index,
            }
        })
        .collect();
    let crease_w = 0.03f32;
    for (k, layer) in scene.layers.iter().enumerate() {
        if k > 0 {
            let half = [scene.shadow_px[0] * 0.6, scene.shadow_px[1] * 0.6];
            cast_shadow(&mut buf, w, h, &[layer.poly_px.as_slice()], half, 0.35);
        }
        let visible = if scene.front != layer.flipped {
            Side::Front
        } else {
            Side::Back
        };
        let layer_boxes: Vec<&DetailBox> = boxes
            .iter()
            .filter(|b| scene.details[b.index].side == visible)
            .collect();
        draw_layer(
            &mut buf,
            w,
            h,
            scene,
            layer,
            &light,
            &layer_boxes,
            crease_w,
            noise_seed,
        );
    }

    let out = Camera::random(w, rng).develop(&mut buf, w, h, noise_seed);
    RgbImage::from_raw(width, height, out).expect("buffer has width * height * 3 bytes")
}

#[allow(clippy::too_many_arguments)]
fn draw_layer(
    buf: &mut [f32],
    w: usize,
    h: usize,
    scene: &Scene,
    layer: &PosedLayer,
    light: &Light,
    boxes: &[&DetailBox],
    crease_w: f32,
    noise_seed: u32,
) {
    let look = &scene.look;
    let creases: Vec<([f32; 2], [f32; 2])> = layer
        .creases
        .iter()
        .map(|(p, n)| ([p[0] as f32, p[1] as f32], [n[0] as f32, n[1] as f32]))
        .collect();
    let flip_shade = if layer.flipped { 0.95 } else { 1.0 };
    let seed = noise_seed ^ 0x5bd1_e995;
    let b = super::geom::bounds(layer.poly_px.iter().map(|p| [p[0] as f64, p[1] as f64]));
    let shading = ShadeMap::build(
        |g| relief(look, &look.crumple, g),
        &layer.px_to_garment,
        [b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32],
        scene.px_per_unit as f32,
        ShadeMap::step_for(w),
        light,
        look.sheen,
    );
    coverage_rows(&layer.poly_px, w, h, |y, x0, cov| {
        let yc = y as f32 + 0.5;
        for (k, &c) in cov.iter().enumerate() {
            if c <= 0.0 {
                continue;
            }
            let x = x0 + k;
            let xc = x as f32 + 0.5;
            let g = apply_f32(&layer.px_to_garment, xc, yc);
            let mut col = look.pattern_colour(g);
            for b in boxes {
                if g[0] < b.b[0] || g[0] > b.b[2] || g[1] < b.b[1] || g[1] > b.b[3] {
                    continue;
                }
                let d = &scene.details[b.index];
                let gp: Pt = [g[0] as f64, g[1] as f64];
                if d.contains(gp) {
                    match d.paint {
                        Paint::Shade(f) => col = [col[0] * f, col[1] * f, col[2] * f],
                        Paint::Secondary => col = look.second,
                        Paint::Stitch => col = look.stitch,
                    }
                }
            }
            let [mut f, sheen] = shading.sample(xc, yc);
            if !creases.is_empty() {
                let s = apply_f32(&layer.px_to_sheet, xc, yc);
                for (p, n) in &creases {
                    let d = -((s[0] - p[0]) * n[0] + (s[1] - p[1]) * n[1]);
                    if d >= 0.0 && d < crease_w {
                        let t = d / crease_w;
                        f *= 0.7 + 0.3 * t.sqrt();
                    }
                }
            }
            let grain = 1.0 + look.grain * signed_unit(hash3(x as u32, y as u32, seed));
            let f = f * grain * flip_shade;
            let i = (y * w + x) * 3;
            for ch in 0..3 {
                let v = (col[ch] * f + sheen).clamp(0.0, 255.0);
                buf[i + ch] += c * (v - buf[i + ch]);
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::super::Shape;
    use super::super::raster::coverage_mask;
    use super::super::scene::build;
    use super::super::wardrobe::Wardrobe;
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn every_landmark_lies_inside_the_image_and_on_a_drawn_edge() {
        // A landmark is "on the silhouette" when, within 3 px of it, the coverage of
        // some fabric layer is both above and below one half. Flat and wrinkled
        // garments are one layer (their outline); folded ones may hide landmarks
        // under a flap, but every landmark still lies on the edge of some layer.
        let (w, h) = (320usize, 256usize);
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let wardrobe = Wardrobe::new(21, 3);
        for g in 0..garm_taxonomy::N_GARMENTS {
            for (k, shape) in [Shape::Flat, Shape::Wrinkled, Shape::Folded]
                .into_iter()
                .enumerate()
            {
                let garment = wardrobe.garment(g, k);
                let scene = build(garment, shape, true, w as u32, h as u32, &mut rng);
                let masks: Vec<Vec<f32>> = scene
                    .layers
                    .iter()
                    .map(|l| coverage_mask(&l.poly_px, w, h))
                    .collect();
                for (name, p) in scene.annotation() {
                    assert!(p[0] >= 0.0 && p[0] < w as f64 && p[1] >= 0.0 && p[1] < h as f64);
                    let on_edge = masks.iter().any(|m| {
                        let (mut lo, mut hi) = (false, false);
                        for dy in -3i64..=3 {
                            for dx in -3i64..=3 {
                                let x = (p[0] as i64 + dx).clamp(0, w as i64 - 1) as usize;
                                let y = (p[1] as i64 + dy).clamp(0, h as i64 - 1) as usize;
                                let c = m[y * w + x];
                                lo |= c < 0.5;
                                hi |= c > 0.5;
                            }
                        }
                        lo && hi
                    });
                    assert!(
                        on_edge,
                        "garment {g} {shape:?}: {name} at {p:?} is not on an edge"
                    );
                }
            }
        }
    }

    #[test]
    fn the_garment_is_drawn_in_its_colour_over_the_floor() {
        // A plain blue towel (no pattern, details, wrinkles or grain): pixels fully
        // inside it are blue, pixels well away from it are the warm floor.
        let (w, h) = (160u32, 128u32);
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let mut scene = build(
            Wardrobe::new(22, 1).garment(6, 0),
            Shape::Flat,
            true,
            w,
            h,
            &mut rng,
        );
        scene.look.base = [20.0, 30.0, 200.0];
        scene.look.pattern = super::super::look::Pattern::Plain;
        scene.look.waves.clear();
        scene.look.grain = 0.0;
        scene.details.clear();
        let mask = coverage_mask(&scene.layers[0].poly_px, w as usize, h as usize);
        let img = render_colour(&scene, w, h, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(img.dimensions(), (w, h));
        let (mut inside, mut outside) = (0, 0);
        for (i, p) in img.pixels().enumerate() {
            let [r, _, b] = p.0;
            if mask[i] > 0.99 {
                inside += 1;
                assert!(b as u32 > 3 * r as u32, "pixel {i} inside is {:?}", p.0);
            } else if mask[i] == 0.0 {
                outside += 1;
            }
        }
        assert!(inside > (w * h / 20) as usize && outside > (w * h / 4) as usize);
        // Far from the towel (no shadow either): the floor is warm (red > blue).
        let corner_far = img
            .enumerate_pixels()
            .filter(|(x, y, _)| {
                let (x, y) = (*x as usize, *y as usize);
                let near = (0..9).any(|k| {
                    let xx = (x + k % 3 * 4).saturating_sub(4).min(w as usize - 1);
                    let yy = (y + k / 3 * 4).saturating_sub(4).min(h as usize - 1);
                    mask[yy * w as usize + xx] > 0.0
                });
                !near
            })
            .filter(|(_, _, p)| p.0[0] > p.0[2])
            .count();
        assert!(corner_far > (w * h / 4) as usize);
    }
}
