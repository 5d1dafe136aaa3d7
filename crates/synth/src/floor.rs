//! The wooden-plank floor of the CTU photos: horizontal planks in staggered rows,
//! per-plank tone, cathedral grain lines, fine streaks and dark joints.

use rand::Rng;

use super::fastmath::{floor, hash3, signed_unit, sin_turns};

struct Plank {
    x0: f32,
    x1: f32,
    colour: [f32; 3],
    xc: f32,
    inv_len: f32,
    lines: f32,
    bow: f32,
    warp: f32,
    warp_freq: f32,
    warp_phase: f32,
    tone_freq: f32,
    tone_phase: f32,
    id: u32,
}

/// Paints the floor into `buf` (RGB, `f32` in 0-255 units, row-major `width x height`).
pub fn render_floor(buf: &mut [f32], width: usize, height: usize, rng: &mut impl Rng) {
    let (w, h) = (width as f32, height as f32);
    let plank_h = h * (0.065 + 0.025 * rng.random::<f32>());
    let y_off = -plank_h * rng.random::<f32>();
    // Light, warm wood (the real floor is a pale beige laminate).
    let warm = rng.random::<f32>();
    let wood = [
        212.0 + 22.0 * rng.random::<f32>(),
        188.0 + 16.0 * rng.random::<f32>() - 6.0 * warm,
        160.0 + 16.0 * rng.random::<f32>() - 14.0 * warm,
    ];
    let grain_dark = 0.05 + 0.06 * rng.random::<f32>();
    let gap = 1.0 + (w / 1280.0).max(0.2) * 1.2;
    let n_rows = ((h - y_off) / plank_h).ceil() as usize + 1;
    let mut rows: Vec<Vec<Plank>> = Vec::with_capacity(n_rows);
    let mut id = 0u32;
    for _ in 0..n_rows {
        let mut planks = Vec::new();
        let mut x = -w * 0.7 * rng.random::<f32>();
        while x < w {
            let len = w * (0.3 + 0.45 * rng.random::<f32>());
            let bright = 0.9 + 0.17 * rng.random::<f32>();
            let tint = 0.985 + 0.03 * rng.random::<f32>();
            planks.push(Plank {
                x0: x,
                x1: x + len,
                colour: [
                    wood[0] * bright,
                    wood[1] * bright * tint,
                    wood[2] * bright * (2.0 - tint),
                ],
                xc: x + len * (0.2 + 0.6 * rng.random::<f32>()),
                inv_len: 1.0 / len,
                lines: 1.5 + 3.0 * rng.random::<f32>(),
                bow: (rng.random::<f32>() - 0.5) * 10.0,
                warp: 0.12 * rng.random::<f32>(),
                warp_freq: 0.5 + 1.5 * rng.random::<f32>(),
                warp_phase: rng.random::<f32>(),
                tone_freq: 0.5 + rng.random::<f32>(),
                tone_phase: rng.random::<f32>(),
                id,
            });
            id += 1;
            x += len;
        }
        rows.push(planks);
    }
    // Everything that depends only on the column is tabulated once per plank row:
    // plank index, grain offset (bow and warp), tone and end joints.
    let mut plank_of = vec![0u16; width];
    let mut offset = vec![0.0f32; width];
    let mut col_factor = vec![0.0f32; width];
    let mut streak = Vec::new();
    let mut current_row = usize::MAX;
    for y in 0..height {
        let yc = y as f32 + 0.5;
        let r = ((yc - y_off) / plank_h).floor();
        let ri = (r as usize).min(rows.len() - 1);
        let row = &rows[ri];
        if ri != current_row {
            current_row = ri;
            let mut k = 0;
            for x in 0..width {
                let xc = x as f32 + 0.5;
                while k + 1 < row.len() && xc >= row[k].x1 {
                    k += 1;
                }
                let p = &row[k];
                let uu = (xc - p.xc) * p.inv_len;
                plank_of[x] = k as u16;
                offset[x] = p.bow * uu * uu * 0.25
                    + p.warp * sin_turns(p.warp_freq * uu + p.warp_phase)
                    + p.id as f32 * 0.37 / p.lines;
                let tone = 1.0 + 0.045 * sin_turns(p.tone_freq * uu + p.tone_phase);
                let end_dist = (xc - p.x0).min(p.x1 - xc);
                let h_joint = if end_dist < gap {
                    0.72 + 0.28 * end_dist / gap
                } else {
                    1.0
                };
                col_factor[x] = tone * h_joint;
            }
        }
        let top = y_off + r * plank_h;
        let t = (yc - top) / plank_h - 0.5;
        // Joint between rows: darken within `gap` pixels of the row boundary.
        let edge_dist = (yc - top).min(top + plank_h - yc);
        let v_joint = if edge_dist < gap {
            0.72 + 0.28 * edge_dist / gap
        } else {
            1.0
        };
        // Fine streaks along the planks: one value per plank and pixel row.
        streak.clear();
        streak.extend(
            row.iter()
                .map(|p| 1.0 + signed_unit(hash3(p.id, y as u32, 17)) * 0.02),
        );
        let line = &mut buf[y * width * 3..(y + 1) * width * 3];
        for x in 0..width {
            let k = plank_of[x] as usize;
            let p = &row[k];
            let g = p.lines * (t + offset[x]);
            let v = g - floor(g);
            let d = 2.0 * v - 1.0;
            let d2 = d * d;
            let ring = d2 * d2;
            let f = (streak[k] - grain_dark * ring) * col_factor[x] * v_joint;
            let o = x * 3;
            line[o] = p.colour[0] * f;
            line[o + 1] = p.colour[1] * f;
            line[o + 2] = p.colour[2] * f;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn floor_is_light_wood_with_visible_plank_joints() {
        let (w, h) = (320, 256);
        let mut buf = vec![0.0f32; w * h * 3];
        render_floor(&mut buf, w, h, &mut ChaCha8Rng::seed_from_u64(1));
        let px = |x: usize, y: usize| {
            [
                buf[(y * w + x) * 3],
                buf[(y * w + x) * 3 + 1],
                buf[(y * w + x) * 3 + 2],
            ]
        };
        // Mean colour: light and warm (red >= green >= blue), as on the real photos.
        let mut mean = [0.0f32; 3];
        for y in 0..h {
            for x in 0..w {
                let p = px(x, y);
                for c in 0..3 {
                    mean[c] += p[c] / (w * h) as f32;
                }
            }
        }
        assert!(
            mean[0] > 150.0 && mean[0] >= mean[1] && mean[1] >= mean[2] * 0.95,
            "{mean:?}"
        );
        // Row joints: some image rows are clearly darker than the median row.
        let mut row_means: Vec<f32> = (0..h)
            .map(|y| (0..w).map(|x| px(x, y)[1]).sum::<f32>() / w as f32)
            .collect();
        let darkest = row_means.iter().cloned().fold(f32::INFINITY, f32::min);
        row_means.sort_by(|a, b| a.total_cmp(b));
        let median = row_means[h / 2];
        assert!(darkest < median * 0.85, "darkest {darkest} median {median}");
    }
}
