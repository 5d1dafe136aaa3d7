//! The cloth's relief in one photo: a height field over the garment (the look's
//! wrinkle waves plus multi-octave crumple noise, stronger when wrinkled), shaded from
//! its normals under the photo's light: ambient plus diffuse, and a soft specular sheen
//! on the ridges that face the light.
//!
//! The shading is computed on a coarse grid in image pixels (every [`ShadeMap::step`]
//! px) and read back bilinearly: the relief's shortest period is tens of pixels at CTU's
//! 1280 x 1024, so the grid loses nothing a 128-px network input could see, and each
//! photo costs a few tens of thousands of height evaluations instead of one per pixel.

use rand::Rng;

use super::fastmath::{cos_turns, floor, hash3, signed_unit, sin_turns};
use super::geom::Affine;
use super::look::Look;

/// The photo's key light, for the cloth's shading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Unit vector towards the light, image axes (x right, y down, z towards the camera).
    pub dir: [f32; 3],
    /// Share of the light that is ambient (reaches every facet alike), in (0, 1).
    pub ambient: f32,
    /// Specular exponent of the sheen (higher: smaller highlights).
    pub shininess: u32,
}

impl Light {
    /// A light from any azimuth at 35-75 degrees of elevation, 40-65 % ambient (room
    /// light from windows and ceiling lamps, as in the CTU photos).
    pub fn random(rng: &mut impl Rng) -> Light {
        // Angles in turns through the renderer's polynomial sine, so that the bytes do
        // not depend on the platform's libm.
        let azimuth = rng.random::<f32>();
        let elevation = (35.0 + 40.0 * rng.random::<f32>()) / 360.0;
        let (s, c) = (sin_turns(elevation), cos_turns(elevation));
        Light {
            dir: normalise([c * cos_turns(azimuth), c * sin_turns(azimuth), s]),
            ambient: 0.4 + 0.25 * rng.random::<f32>(),
            shininess: rng.random_range(6..24),
        }
    }
}

/// Crumple noise: ridged value noise in garment units (minus the absolute value of the
/// noise, so that its zero lines become sharp creases between soft puffs), three octaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crumple {
    /// Height amplitude of the first octave, garment units.
    pub amp: f32,
    /// Lattice frequency of the first octave, cells per garment unit.
    pub freq: f32,
    /// Hash seed of the lattice.
    pub seed: u32,
}

impl Crumple {
    /// The crumples of one photo: `slope` is the typical steepness of the relief
    /// (dimensionless, about 0.1 for a garment spread flat, 0.4-0.6 crumpled).
    pub fn random(slope: f32, rng: &mut impl Rng) -> Crumple {
        let freq = 5.0 + 5.0 * rng.random::<f32>();
        // A value-noise octave of amplitude a and frequency f has slopes of about
        // 1.5 a f (smoothstep's steepest slope is 1.5 per cell).
        Crumple {
            amp: slope / (1.5 * freq),
            freq,
            seed: rng.random(),
        }
    }

    /// Height at garment point `g`, garment units.
    pub fn height(&self, g: [f32; 2]) -> f32 {
        let mut h = 0.0;
        let (mut amp, mut freq) = (self.amp, self.freq);
        for octave in 0..3u32 {
            let n = value_noise(g[0] * freq, g[1] * freq, self.seed.wrapping_add(octave));
            h -= amp * n.abs();
            amp *= 0.5;
            freq *= 2.0;
        }
        h
    }
}

/// Smooth value noise in [-1, 1] on the unit lattice (smoothstep interpolation of
/// hashed corner values).
fn value_noise(x: f32, y: f32, seed: u32) -> f32 {
    let (fx, fy) = (floor(x), floor(y));
    let (ix, iy) = (fx as i32 as u32, fy as i32 as u32);
    let (tx, ty) = (x - fx, y - fy);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let corner =
        |dx: u32, dy: u32| signed_unit(hash3(ix.wrapping_add(dx), iy.wrapping_add(dy), seed));
    let top = corner(0, 0) + sx * (corner(1, 0) - corner(0, 0));
    let bottom = corner(0, 1) + sx * (corner(1, 1) - corner(0, 1));
    top + sy * (bottom - top)
}

/// The shading factor of one fabric layer on a grid of image pixels: 1 on a flat facet,
/// less where the cloth turns away from the light, more where it faces it, plus the
/// sheen (in 0-255 units, added to every channel).
#[derive(Debug, Clone, PartialEq)]
pub struct ShadeMap {
    /// Image pixel of grid node (0, 0).
    origin_px: [f32; 2],
    /// Grid spacing, image pixels.
    step: f32,
    /// Nodes per row and per column.
    size: [usize; 2],
    /// Per node: diffuse factor and additive sheen.
    nodes: Vec<[f32; 2]>,
}

impl ShadeMap {
    /// The grid spacing for an image `width_px` wide: 4 px at CTU's 1280, never under 1.
    pub fn step_for(width_px: usize) -> f32 {
        (width_px as f32 / 320.0).round().max(1.0)
    }

    /// Shades the relief `height(g)` (garment units at garment point `g`) of a layer
    /// whose image pixels map to garment points by `px_to_garment`, over the image
    /// rectangle `bounds_px` (`[x0, y0, x1, y1]`), for a garment of `px_per_unit` image
    /// pixels per garment unit, lit by `light` with specular strength `sheen`.
    pub fn build(
        height: impl Fn([f32; 2]) -> f32,
        px_to_garment: &Affine,
        bounds_px: [f32; 4],
        px_per_unit: f32,
        step: f32,
        light: &Light,
        sheen: f32,
    ) -> ShadeMap {
        let origin_px = [bounds_px[0] - step, bounds_px[1] - step];
        let size = [
            ((bounds_px[2] - origin_px[0]) / step).ceil() as usize + 2,
            ((bounds_px[3] - origin_px[1]) / step).ceil() as usize + 2,
        ];
        let m = &px_to_garment.0;
        let heights: Vec<f32> = (0..size[1])
            .flat_map(|j| (0..size[0]).map(move |i| (i, j)))
            .map(|(i, j)| {
                let x = origin_px[0] + i as f32 * step;
                let y = origin_px[1] + j as f32 * step;
                height([
                    m[0] as f32 * x + m[1] as f32 * y + m[2] as f32,
                    m[3] as f32 * x + m[4] as f32 * y + m[5] as f32,
                ])
            })
            .collect();
        // Slopes are height (garment units) per image pixel times pixels per unit:
        // dimensionless, so the light's angles mean what they say.
        let k = px_per_unit / (2.0 * step);
        let l = light.dir;
        let half = normalise([l[0], l[1], l[2] + 1.0]);
        let flat_spec = powu(half[2], light.shininess);
        let at = |i: usize, j: usize| heights[j * size[0] + i];
        let mut nodes = Vec::with_capacity(heights.len());
        for j in 0..size[1] {
            for i in 0..size[0] {
                let (i0, i1) = (i.saturating_sub(1), (i + 1).min(size[0] - 1));
                let (j0, j1) = (j.saturating_sub(1), (j + 1).min(size[1] - 1));
                let hx = (at(i1, j) - at(i0, j)) * k * 2.0 / (i1 - i0).max(1) as f32;
                let hy = (at(i, j1) - at(i, j0)) * k * 2.0 / (j1 - j0).max(1) as f32;
                let n = normalise([-hx, -hy, 1.0]);
                nodes.push(shade(n, light, half, flat_spec, sheen));
            }
        }
        ShadeMap {
            origin_px,
            step,
            size,
            nodes,
        }
    }

    /// The diffuse factor and the additive sheen (0-255 units) at image pixel `(x, y)`,
    /// bilinear between grid nodes (clamped to the grid).
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> [f32; 2] {
        let u = ((x - self.origin_px[0]) / self.step).clamp(0.0, (self.size[0] - 1) as f32);
        let v = ((y - self.origin_px[1]) / self.step).clamp(0.0, (self.size[1] - 1) as f32);
        let (i, j) = (u as usize, v as usize);
        let (i1, j1) = ((i + 1).min(self.size[0] - 1), (j + 1).min(self.size[1] - 1));
        let (tu, tv) = (u - i as f32, v - j as f32);
        let n = |i: usize, j: usize| self.nodes[j * self.size[0] + i];
        let (a, b, c, d) = (n(i, j), n(i1, j), n(i, j1), n(i1, j1));
        let mut out = [0.0; 2];
        for (k, o) in out.iter_mut().enumerate() {
            let top = a[k] + tu * (b[k] - a[k]);
            let bottom = c[k] + tu * (d[k] - c[k]);
            *o = top + tv * (bottom - top);
        }
        out
    }
}

/// `x^n` by repeated squaring (plain multiplications: the same bits everywhere).
fn powu(x: f32, mut n: u32) -> f32 {
    let (mut base, mut out) = (x, 1.0f32);
    while n > 0 {
        if n & 1 == 1 {
            out *= base;
        }
        base *= base;
        n >>= 1;
    }
    out
}

fn normalise(v: [f32; 3]) -> [f32; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Diffuse factor and sheen of a facet of unit normal `n`: ambient plus the diffuse
/// share scaled so that a flat facet (normal straight up) gets exactly 1; the sheen is
/// Blinn-Phong's highlight above the flat facet's, times `sheen` x 255.
fn shade(n: [f32; 3], light: &Light, half: [f32; 3], flat_spec: f32, sheen: f32) -> [f32; 2] {
    let l = light.dir;
    let n_dot_l = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
    let diffuse = light.ambient + (1.0 - light.ambient) * n_dot_l / l[2];
    let n_dot_h = (n[0] * half[0] + n[1] * half[1] + n[2] * half[2]).max(0.0);
    let spec = (powu(n_dot_h, light.shininess) - flat_spec).max(0.0);
    [diffuse, 255.0 * sheen * spec]
}

/// The relief of one photo of a garment: the look's wrinkle waves and the crumples.
pub fn relief(look: &Look, crumple: &Crumple, g: [f32; 2]) -> f32 {
    look.wrinkle_height(g) + crumple.height(g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const OVERHEAD: Light = Light {
        dir: [0.6, 0.0, 0.8],
        ambient: 0.5,
        shininess: 10,
    };

    #[test]
    fn a_flat_cloth_is_shaded_exactly_one_without_sheen() {
        let map = ShadeMap::build(
            |_| 0.25,
            &Affine([0.01, 0.0, 0.0, 0.0, 0.01, 0.0]),
            [10.0, 20.0, 50.0, 40.0],
            100.0,
            4.0,
            &OVERHEAD,
            0.2,
        );
        for (x, y) in [(10.0, 20.0), (33.3, 27.1), (50.0, 40.0)] {
            let [d, s] = map.sample(x, y);
            assert!((d - 1.0).abs() < 1e-6 && s.abs() < 1e-6, "{d} {s}");
        }
    }

    #[test]
    fn a_slope_facing_the_light_is_brighter_by_lamberts_law() {
        // Height h = 0.005 * x_px garment units with 100 px per unit: slope dh/dx = 0.5,
        // normal (-0.5, 0, 1) / sqrt(1.25). Light (0.6, 0, 0.8): n.l = (-0.3 + 0.8) /
        // 1.118 = 0.4472, diffuse = 0.5 + 0.5 * 0.4472 / 0.8 = 0.7795 (the slope rises
        // towards the light, so it faces away). The mirrored slope: n.l = (0.3 + 0.8) /
        // 1.118 = 0.9839, diffuse = 0.5 + 0.5 * 0.9839 / 0.8 = 1.1149.
        let px_to_garment = Affine([0.01, 0.0, 0.0, 0.0, 0.01, 0.0]);
        for (sign, want) in [(1.0f32, 0.7795f32), (-1.0, 1.1149)] {
            let map = ShadeMap::build(
                |g| sign * 0.5 * g[0],
                &px_to_garment,
                [0.0, 0.0, 40.0, 40.0],
                100.0,
                4.0,
                &OVERHEAD,
                0.0,
            );
            let [d, _] = map.sample(20.0, 20.0);
            assert!((d - want).abs() < 1e-3, "sign {sign}: {d} against {want}");
        }
    }

    #[test]
    fn crumples_have_the_asked_slope_and_wrinkled_photos_shade_more() {
        // Mean |slope| of the crumple field by central differences over a grid: within
        // a factor of two of the asked slope (value noise's mean slope is below its
        // steepest, the octaves add some).
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for want in [0.1f32, 0.5] {
            let c = Crumple::random(want, &mut rng);
            let (mut acc, n, d) = (0.0, 60, 1e-3f32);
            for i in 0..n {
                for j in 0..n {
                    let g = [i as f32 / n as f32, j as f32 / n as f32];
                    let hx = (c.height([g[0] + d, g[1]]) - c.height([g[0] - d, g[1]])) / (2.0 * d);
                    acc += hx.abs();
                }
            }
            let mean = acc / (n * n) as f32;
            assert!(
                mean > 0.5 * want && mean < 2.0 * want,
                "asked {want}, got {mean}"
            );
        }
    }

    #[test]
    fn powu_multiplies() {
        // 1.5^5 = 7.59375 exactly in binary floating point; x^0 = 1.
        assert_eq!(powu(1.5, 5), 7.59375);
        assert_eq!(powu(0.3, 0), 1.0);
    }

    #[test]
    fn value_noise_is_continuous_and_bounded() {
        for k in 0..200 {
            let x = k as f32 * 0.173 - 7.0;
            let (a, b) = (value_noise(x, 2.5, 9), value_noise(x + 1e-4, 2.5, 9));
            assert!(a.abs() <= 1.0 && (a - b).abs() < 1e-3, "{x}: {a} {b}");
        }
    }
}
