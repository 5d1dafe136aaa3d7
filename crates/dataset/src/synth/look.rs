//! Garment appearance: the fabric (colours, pattern, grain: part of a garment's
//! identity, see [`super::wardrobe`]) and the wrinkle field of one photo (shading
//! for the colour image, height for the depth map), all in garment coordinates.

use rand::Rng;

use super::fastmath::{cos_turns, floor, sin_turns};

/// Fabric pattern, evaluated in garment coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// One colour.
    Plain,
    /// Stripes of the secondary colour across direction `dir`, `period` garment units.
    Stripes {
        /// Unit direction across the stripes.
        dir: [f32; 2],
        /// Stripe period.
        period: f32,
        /// Fraction of each period in the base colour.
        duty: f32,
    },
    /// Checks of the two colours.
    Checks {
        /// Check size.
        period: f32,
    },
    /// Diagonal twill ribs (denim).
    Twill {
        /// Rib period.
        period: f32,
    },
}

/// One localised wrinkle wave: `amp * env(|g - centre|) * cos(k . g + phase)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wave {
    /// Wave vector in turns per garment unit.
    pub k: [f32; 2],
    /// Phase in turns.
    pub phase: f32,
    /// Shading amplitude (fraction of the colour).
    pub amp: f32,
    /// Centre of the envelope.
    pub centre: [f32; 2],
    /// `1 / radius^2` of the envelope.
    pub inv_r2: f32,
}

/// Everything needed to colour the fabric.
#[derive(Debug, Clone, PartialEq)]
pub struct Look {
    /// Main fabric colour (0-255 units).
    pub base: [f32; 3],
    /// Secondary colour (stripes, bands, buttons, prints).
    pub second: [f32; 3],
    /// Thread colour of seams.
    pub stitch: [f32; 3],
    /// Fabric pattern.
    pub pattern: Pattern,
    /// Wrinkle waves.
    pub waves: Vec<Wave>,
    /// Per-pixel fabric grain amplitude.
    pub grain: f32,
}

pub(crate) use garm_layout::hsv;

/// The fabric of one physical garment: the same in every photo of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Fabric {
    /// Main fabric colour (0-255 units).
    pub base: [f32; 3],
    /// Secondary colour (stripes, bands, buttons, prints).
    pub second: [f32; 3],
    /// Thread colour of seams.
    pub stitch: [f32; 3],
    /// Fabric pattern.
    pub pattern: Pattern,
    /// Per-pixel fabric grain amplitude.
    pub grain: f32,
}

/// A random main colour for garment class `garment_id` (jeans colours for most
/// pants, some near-neutral garments, the rest any hue).
pub fn random_base(garment_id: usize, rng: &mut impl Rng) -> [f32; 3] {
    if garment_id == 0 && rng.random::<f32>() < 0.8 {
        // Jeans and trousers: navy, black, grey, khaki, washed blue.
        let palette = [
            [32.0, 36.0, 58.0],
            [26.0, 26.0, 30.0],
            [92.0, 92.0, 98.0],
            [168.0, 148.0, 108.0],
            [64.0, 84.0, 124.0],
        ];
        let p = palette[rng.random_range(0..palette.len())];
        let f = 0.85 + 0.3 * rng.random::<f32>();
        [p[0] * f, p[1] * f, p[2] * f]
    } else if rng.random::<f32>() < 0.2 {
        let v = 0.2 + 0.7 * rng.random::<f32>();
        hsv(rng.random(), 0.05 * rng.random::<f32>(), v)
    } else {
        hsv(
            rng.random(),
            0.15 + 0.55 * rng.random::<f32>(),
            0.2 + 0.65 * rng.random::<f32>(),
        )
    }
}

impl Fabric {
    /// A random fabric for garment class `garment_id` with main colour `base`
    /// (see [`random_base`]).
    pub fn random(garment_id: usize, base: [f32; 3], rng: &mut impl Rng) -> Fabric {
        let pants = garment_id == 0;
        let second = if rng.random::<f32>() < 0.5 {
            let l = if base.iter().sum::<f32>() > 380.0 {
                0.35
            } else {
                1.9
            };
            [
                (base[0] * l).min(250.0),
                (base[1] * l).min(250.0),
                (base[2] * l).min(250.0),
            ]
        } else {
            hsv(
                rng.random(),
                0.2 + 0.7 * rng.random::<f32>(),
                0.3 + 0.65 * rng.random::<f32>(),
            )
        };
        let stitch = if pants {
            [196.0, 146.0, 78.0]
        } else {
            [
                (base[0] * 1.3 + 20.0).min(255.0),
                (base[1] * 1.3 + 20.0).min(255.0),
                (base[2] * 1.3 + 20.0).min(255.0),
            ]
        };
        let r: f32 = rng.random();
        let pattern = if pants {
            Pattern::Twill {
                period: 0.006 + 0.004 * rng.random::<f32>(),
            }
        } else if r < 0.55 || garment_id == 6 && r < 0.7 {
            Pattern::Plain
        } else if r < 0.85 {
            let a = if rng.random::<f32>() < 0.7 {
                std::f32::consts::FRAC_PI_2
            } else {
                0.0
            };
            Pattern::Stripes {
                dir: [a.cos(), a.sin()],
                period: 0.025 + 0.05 * rng.random::<f32>(),
                duty: 0.4 + 0.4 * rng.random::<f32>(),
            }
        } else {
            Pattern::Checks {
                period: 0.03 + 0.05 * rng.random::<f32>(),
            }
        };
        Fabric {
            base,
            second,
            stitch,
            pattern,
            grain: 0.02 + 0.05 * rng.random::<f32>(),
        }
    }
}

impl Look {
    /// The look of one photo of a garment made of `fabric`: its colours and
    /// pattern, with random wrinkle waves (`wrinkled` selects strong folds).
    pub fn new(fabric: &Fabric, wrinkled: bool, rng: &mut impl Rng) -> Look {
        let (n, amp) = if wrinkled {
            (rng.random_range(8..14), 0.14 + 0.12 * rng.random::<f32>())
        } else {
            (rng.random_range(2..5), 0.02 + 0.04 * rng.random::<f32>())
        };
        let waves = (0..n)
            .map(|_| {
                let ang = rng.random::<f32>() * std::f32::consts::TAU;
                let freq = if wrinkled {
                    3.0 + 9.0 * rng.random::<f32>()
                } else {
                    1.5 + 3.0 * rng.random::<f32>()
                };
                let radius = 0.12 + 0.3 * rng.random::<f32>();
                Wave {
                    k: [ang.cos() * freq, ang.sin() * freq],
                    phase: rng.random(),
                    amp: amp * (0.5 + rng.random::<f32>()),
                    centre: [
                        (rng.random::<f32>() - 0.5) * 0.8,
                        (rng.random::<f32>() - 0.5) * 1.0,
                    ],
                    inv_r2: 1.0 / (radius * radius),
                }
            })
            .collect();
        Look {
            base: fabric.base,
            second: fabric.second,
            stitch: fabric.stitch,
            pattern: fabric.pattern,
            waves,
            grain: fabric.grain,
        }
    }

    /// Pattern colour at garment point `g`.
    #[inline]
    pub fn pattern_colour(&self, g: [f32; 2]) -> [f32; 3] {
        match self.pattern {
            Pattern::Plain => self.base,
            Pattern::Stripes { dir, period, duty } => {
                let s = (g[0] * dir[0] + g[1] * dir[1]) / period;
                if s - floor(s) < duty {
                    self.base
                } else {
                    self.second
                }
            }
            Pattern::Checks { period } => {
                let a = floor(g[0] / period) as i32 + floor(g[1] / period) as i32;
                if a & 1 == 0 { self.base } else { self.second }
            }
            Pattern::Twill { period } => {
                let f = 1.0 + 0.06 * sin_turns((g[0] + g[1]) / period);
                [self.base[0] * f, self.base[1] * f, self.base[2] * f]
            }
        }
    }

    /// Wrinkle shading factor (about 1) and height (garment units) at `g`.
    #[inline]
    pub fn wrinkle(&self, g: [f32; 2]) -> (f32, f32) {
        let mut shade = 1.0;
        let mut height = 0.0;
        for w in &self.waves {
            let dx = g[0] - w.centre[0];
            let dy = g[1] - w.centre[1];
            let q = 1.0 - (dx * dx + dy * dy) * w.inv_r2;
            if q <= 0.0 {
                continue;
            }
            let env = q * q;
            let t = w.k[0] * g[0] + w.k[1] * g[1] + w.phase;
            shade += w.amp * env * cos_turns(t);
            let kn = (w.k[0] * w.k[0] + w.k[1] * w.k[1]).sqrt().max(1.0);
            height += w.amp * env * sin_turns(t) / kn;
        }
        (shade, height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn hsv_primaries() {
        assert_eq!(hsv(0.0, 1.0, 1.0), [255.0, 0.0, 0.0]);
        let g = hsv(1.0 / 3.0, 1.0, 1.0);
        assert!(g[0].abs() < 1e-3 && (g[1] - 255.0).abs() < 1e-3 && g[2].abs() < 1e-3);
    }

    #[test]
    fn wrinkled_looks_shade_more_than_flat_ones() {
        // Average |shade - 1| over a grid: strong folds for wrinkled, gentle for flat.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let spread = |look: &Look| {
            let mut acc = 0.0;
            for i in 0..40 {
                for j in 0..40 {
                    let g = [i as f32 / 40.0 - 0.5, j as f32 / 40.0 - 0.5];
                    acc += (look.wrinkle(g).0 - 1.0).abs();
                }
            }
            acc / 1600.0
        };
        let mut flat = 0.0;
        let mut wrinkled = 0.0;
        for _ in 0..20 {
            let base = random_base(3, &mut rng);
            let fabric = Fabric::random(3, base, &mut rng);
            flat += spread(&Look::new(&fabric, false, &mut rng));
            wrinkled += spread(&Look::new(&fabric, true, &mut rng));
        }
        assert!(wrinkled > 2.0 * flat, "wrinkled {wrinkled} flat {flat}");
    }
}
