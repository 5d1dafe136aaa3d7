//! The geometric part of `train_augment`: one affine map (flip, scale, rotation, shift
//! about the image centre) applied to the pixels, bilinearly with the edge replicated, and
//! to the landmarks, which keep only the points still inside the image.
//!
//! **Coordinates** are continuous pixels, as everywhere in the crate: pixel `(i, j)` covers
//! `[i, i + 1) x [j, j + 1)` and its centre is `(i + 0.5, j + 0.5)`; the image centre of a
//! `W x H` image is `(W / 2, H / 2)`. A flip maps `x` to `W - x` (pixel column `i` to
//! `W - 1 - i`), as `garm-data augment`'s flip does. `y` points down, so a positive angle
//! turns the image clockwise as displayed.

use image::RgbImage;

use crate::targets::InputLandmark;

/// The parameters of one transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Scale factor about the centre.
    pub scale: f32,
    /// Rotation about the centre, degrees, clockwise as displayed.
    pub rotate_degrees: f32,
    /// Shift `[x, y]` as fractions of the width and height.
    pub shift_fraction: [f32; 2],
    /// Mirror left-right first.
    pub flip: bool,
}

impl Placement {
    /// The transform that moves nothing.
    pub const IDENTITY: Placement = Placement {
        scale: 1.0,
        rotate_degrees: 0.0,
        shift_fraction: [0.0, 0.0],
        flip: false,
    };

    /// Whether it moves nothing.
    pub fn is_identity(&self) -> bool {
        *self == Placement::IDENTITY
    }
}

/// An affine map of the plane: `(x, y) -> (a x + b y + c, d x + e y + f)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    /// `[[a, b, c], [d, e, f]]`.
    pub m: [[f64; 3]; 2],
}

impl Affine {
    /// The forward map of `p` on a `w x h` image: `p_out = c + t + s R (F p_in - c)`, with
    /// `c` the centre, `t` the shift in pixels, `R` the rotation, `F` the flip (`x -> w -
    /// x`).
    pub fn of(p: &Placement, w: u32, h: u32) -> Affine {
        let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
        let (sin, cos) = (p.rotate_degrees as f64).to_radians().sin_cos();
        let s = p.scale as f64;
        let f = if p.flip { -1.0 } else { 1.0 };
        // A = s R diag(f, 1); b = c + t - A c.
        let (a, b, d, e) = (s * cos * f, -s * sin, s * sin * f, s * cos);
        let tx = p.shift_fraction[0] as f64 * w as f64;
        let ty = p.shift_fraction[1] as f64 * h as f64;
        Affine {
            m: [
                [a, b, cx + tx - (a * cx + b * cy)],
                [d, e, cy + ty - (d * cx + e * cy)],
            ],
        }
    }

    /// The image of `(x, y)`.
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let [[a, b, c], [d, e, f]] = self.m;
        (a * x + b * y + c, d * x + e * y + f)
    }

    /// The inverse map (the transforms of [`Affine::of`] are never singular: scales are
    /// above 0).
    pub fn inverse(&self) -> Affine {
        let [[a, b, c], [d, e, f]] = self.m;
        let det = a * e - b * d;
        let (ia, ib, id, ie) = (e / det, -b / det, -d / det, a / det);
        Affine {
            m: [[ia, ib, -(ia * c + ib * f)], [id, ie, -(id * c + ie * f)]],
        }
    }
}

/// The pixels of `image` under `forward`, as interleaved RGB `f32` (0-255): each output
/// pixel centre mapped back into `image` and read bilinearly between pixel centres, a
/// position outside them clamped to the nearest edge pixel (the edge replicated). The
/// inverse map is evaluated in `f32` (exact for a flip; within 1e-4 px at 2048 px).
pub fn warp(image: &RgbImage, forward: &Affine) -> Vec<f32> {
    let (w, h) = image.dimensions();
    let (wu, hu) = (w as usize, h as usize);
    let src = super::colour::to_f32(image);
    let [[a, b, c], [d, e, f]] = forward.inverse().m;
    let mut out = vec![0f32; wu * hu * 3];
    let (max_u, max_v) = ((w - 1) as f32, (h - 1) as f32);
    let (a32, d32) = (a as f32, d as f32);
    for (j, row) in out.chunks_exact_mut(wu * 3).enumerate() {
        let yo = j as f64 + 0.5;
        // At output x = 0.5, in pixel-centre units (- 0.5); then `a`, `d` per pixel.
        let u0 = (a * 0.5 + b * yo + c - 0.5) as f32;
        let v0 = (d * 0.5 + e * yo + f - 0.5) as f32;
        for (i, px) in row.chunks_exact_mut(3).enumerate() {
            let u = (u0 + a32 * i as f32).max(0.0).min(max_u);
            let v = (v0 + d32 * i as f32).max(0.0).min(max_v);
            let (x0, y0) = (u as usize, v as usize);
            let (fx, fy) = (u - x0 as f32, v - y0 as f32);
            let dx = if x0 + 1 < wu { 3 } else { 0 };
            let dy = if y0 + 1 < hu { 3 * wu } else { 0 };
            let k = (y0 * wu + x0) * 3;
            let quad = |o: usize| -> [f32; 3] {
                let p = &src[k + o..k + o + 3];
                [p[0], p[1], p[2]]
            };
            let (p00, p10, p01, p11) = (quad(0), quad(dx), quad(dy), quad(dy + dx));
            for ch in 0..3 {
                let top = p00[ch] + fx * (p10[ch] - p00[ch]);
                let bottom = p01[ch] + fx * (p11[ch] - p01[ch]);
                px[ch] = top + fy * (bottom - top);
            }
        }
    }
    out
}

/// `landmarks` under `forward` on a `w x h` image: classes swapped to their mirror twins
/// when `flip` (`mirror[id]`), and only the points inside `[0, w] x [0, h]` kept, in their
/// order.
pub fn move_landmarks(
    landmarks: &[InputLandmark],
    forward: &Affine,
    flip: bool,
    mirror: &[usize],
    w: u32,
    h: u32,
) -> Vec<InputLandmark> {
    landmarks
        .iter()
        .filter_map(|l| {
            let (x, y) = forward.apply(l.x_px as f64, l.y_px as f64);
            let (x, y) = (x as f32, y as f32);
            let inside = (0.0..=w as f32).contains(&x) && (0.0..=h as f32).contains(&y);
            inside.then(|| InputLandmark {
                class_id: if flip {
                    mirror.get(l.class_id).copied().unwrap_or(l.class_id)
                } else {
                    l.class_id
                },
                x_px: x,
                y_px: y,
            })
        })
        .collect()
}

/// The garment box `[x1, y1, x2, y2]` of points: their min/max, as the importer defines it
/// (`garm_data::sample::box_of`); `None` for no points.
pub fn box_of(landmarks: &[InputLandmark]) -> Option<[f32; 4]> {
    let first = landmarks.first()?;
    let mut b = [first.x_px, first.y_px, first.x_px, first.y_px];
    for l in &landmarks[1..] {
        b[0] = b[0].min(l.x_px);
        b[1] = b[1].min(l.y_px);
        b[2] = b[2].max(l.x_px);
        b[3] = b[3].max(l.y_px);
    }
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lm(class_id: usize, x_px: f32, y_px: f32) -> InputLandmark {
        InputLandmark {
            class_id,
            x_px,
            y_px,
        }
    }

    fn numbered(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(10 * y + x) as u8, x as u8, y as u8])
        })
    }

    #[test]
    fn a_flip_maps_column_i_to_w_minus_1_minus_i_and_x_to_w_minus_x() {
        let img = numbered(5, 3);
        let flip = Affine::of(
            &Placement {
                flip: true,
                ..Placement::IDENTITY
            },
            5,
            3,
        );
        let out = warp(&img, &flip);
        // Output pixel (i, j) is input pixel (4 - i, j), exactly (the centres coincide).
        for j in 0..3 {
            for i in 0..5 {
                let k = ((j * 5 + i) * 3) as usize;
                let src = img.get_pixel(4 - i, j).0;
                assert_eq!(&out[k..k + 3], &src.map(f32::from)[..], "({i}, {j})");
            }
        }
        // x = 1.25 -> 5 - 1.25 = 3.75; the edges 0 and 5 swap and both stay inside. Class 1
        // becomes mirror[1] = 2; class 3 (its own mirror) stays.
        let mirror = [0, 2, 1, 3];
        let moved = move_landmarks(
            &[lm(1, 1.25, 2.0), lm(3, 0.0, 3.0), lm(3, 5.0, 0.0)],
            &flip,
            true,
            &mirror,
            5,
            3,
        );
        assert_eq!(moved, [lm(2, 3.75, 2.0), lm(3, 5.0, 3.0), lm(3, 0.0, 0.0)]);
    }

    #[test]
    fn a_quarter_turn_moves_a_pixel_and_a_landmark_where_arithmetic_says() {
        // 4 x 4, centre (2, 2). Clockwise as displayed with y down: (x, y) - c = (dx, dy)
        // -> (-dy, dx). The centre of pixel (3, 0), (3.5, 0.5), has d = (1.5, -1.5) ->
        // (1.5, 1.5), i.e. (3.5, 3.5): pixel (3, 3), the bottom-right corner.
        let mut img = RgbImage::new(4, 4);
        img.put_pixel(3, 0, image::Rgb([200, 100, 50]));
        let turn = Affine::of(
            &Placement {
                rotate_degrees: 90.0,
                ..Placement::IDENTITY
            },
            4,
            4,
        );
        let out = warp(&img, &turn);
        let at = |i: usize, j: usize| &out[(j * 4 + i) * 3..(j * 4 + i) * 3 + 3];
        // cos(90 deg) is 6e-17 in f64, not 0, and the map is evaluated in f32: the weights
        // are within 1e-6 of 0 and 1, so the values are 200, 100, 50 to within 1e-3.
        for (got, want) in at(3, 3).iter().zip([200.0, 100.0, 50.0]) {
            assert!((got - want).abs() < 1e-3, "{got}");
        }
        assert!(at(3, 0).iter().all(|v| v.abs() < 1e-3));
        let moved = move_landmarks(&[lm(1, 3.5, 0.5)], &turn, false, &[0, 1], 4, 4);
        assert!((moved[0].x_px - 3.5).abs() < 1e-5 && (moved[0].y_px - 3.5).abs() < 1e-5);
        // A point at (1, 0.5): d = (-1, -1.5) -> (1.5, -1) -> (3.5, 1).
        let (x, y) = turn.apply(1.0, 0.5);
        assert!((x - 3.5).abs() < 1e-12 && (y - 1.0).abs() < 1e-12);
    }

    #[test]
    fn scale_and_shift_compose_about_the_centre_and_invert() {
        // 8 x 8, centre (4, 4), scale 2, shift (1/8, -1/4) = (1, -2) px: (5, 4) -> 4 + 1 +
        // 2 * 1 = 7 in x, 4 - 2 + 0 = 2 in y.
        let p = Placement {
            scale: 2.0,
            shift_fraction: [0.125, -0.25],
            ..Placement::IDENTITY
        };
        let t = Affine::of(&p, 8, 8);
        assert_eq!(t.apply(5.0, 4.0), (7.0, 2.0));
        let back = t.inverse().apply(7.0, 2.0);
        assert!((back.0 - 5.0).abs() < 1e-12 && (back.1 - 4.0).abs() < 1e-12);
        // Doubled, the point at (7, 4) lands at 4 + 1 + 6 = 11 > 8: dropped.
        let kept = move_landmarks(
            &[lm(1, 5.0, 4.0), lm(1, 7.0, 4.0)],
            &t,
            false,
            &[0, 1],
            8,
            8,
        );
        assert_eq!(kept, [lm(1, 7.0, 2.0)]);
    }

    #[test]
    fn bilinear_reads_between_centres_and_replicates_the_edge() {
        // A 2 x 1 ramp 0, 100; scale 1/2 about x = 1: output centre 0.5 reads input x =
        // 1 + (0.5 - 1) * 2 = 0 -> pixel-centre units -0.5, clamped to 0: value 0; output
        // centre 1.5 reads 2 -> 1.5, clamped to 1: 100.
        let img = RgbImage::from_fn(2, 1, |x, _| image::Rgb([100 * x as u8; 3]));
        let half = Affine::of(
            &Placement {
                scale: 0.5,
                ..Placement::IDENTITY
            },
            2,
            1,
        );
        let out = warp(&img, &half);
        assert_eq!((out[0], out[3]), (0.0, 100.0));
        // Scale 2: output centre 0.5 reads 1 + (0.5 - 1) / 2 = 0.75 -> 0.25 between the
        // centres: 0.75 * 0 + 0.25 * 100 = 25; centre 1.5 reads 1.25 -> 0.75: 75.
        let double = Affine::of(
            &Placement {
                scale: 2.0,
                ..Placement::IDENTITY
            },
            2,
            1,
        );
        let out = warp(&img, &double);
        assert_eq!((out[0], out[3]), (25.0, 75.0));
    }

    #[test]
    fn the_box_is_the_min_max_of_the_points() {
        assert_eq!(box_of(&[]), None);
        let b = box_of(&[lm(1, 10.0, 5.0), lm(2, 2.0, 8.0), lm(3, 7.0, 1.0)]).unwrap();
        assert_eq!(b, [2.0, 1.0, 10.0, 8.0]);
    }
}
