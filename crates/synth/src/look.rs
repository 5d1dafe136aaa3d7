//! Garment appearance: the fabric (colours, pattern, grain: part of a garment's
//! identity, see [`super::wardrobe`]) and the wrinkle field of one photo (shading
//! for the colour image, height for the depth map), all in garment coordinates.

use rand::Rng;

use super::cloth::Crumple;
use super::fastmath::{floor, sin_turns};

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
    /// Knit ribs along the garment's height (sweaters, cuffs), light and dark wales.
    Knit {
        /// Wale period.
        period: f32,
    },
    /// Plaid: two crossing stripe sets of the secondary colour, darker where they cross.
    Plaid {
        /// Period of both stripe sets.
        period: f32,
        /// Fraction of each period in the base colour.
        duty: f32,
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
    /// The crumples of this photo (the cloth's small-scale relief).
    pub crumple: Crumple,
    /// Per-pixel fabric grain amplitude.
    pub grain: f32,
    /// Strength of the specular sheen, a fraction of the light (0: matte).
    pub sheen: f32,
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
    /// Strength of the specular sheen (denim and cotton low, jersey and synthetics more).
    pub sheen: f32,
}

/// The colour families of a wardrobe and how common each is among garments of any
/// class: real wardrobes are mostly dark and neutral (black, charcoal, grey, navy,
/// denim, white, beige), with muted colours and a few bright ones. The same table
/// serves every class, so that colour alone does not tell a polo from a towel; pants
/// draw half of their colours from the trouser families (denim, black, navy, grey,
/// khaki) and the rest from the table, as real trousers do.
const FAMILIES: [(Family, f32); 8] = [
    (Family::Black, 0.20),
    (Family::Grey, 0.14),
    (Family::White, 0.10),
    (Family::Navy, 0.12),
    (Family::Denim, 0.08),
    (Family::Earth, 0.12),
    (Family::Muted, 0.15),
    (Family::Bright, 0.09),
];

/// One colour family of [`FAMILIES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Black and charcoal (value 0.06-0.22).
    Black,
    /// Greys (value 0.3-0.72, nearly no saturation).
    Grey,
    /// White, cream and ecru (value 0.82-0.95).
    White,
    /// Navy and dark blue.
    Navy,
    /// Washed denim blue.
    Denim,
    /// Beige, khaki, brown and olive.
    Earth,
    /// Any hue, moderately saturated, mid value.
    Muted,
    /// Any hue, saturated and light.
    Bright,
}

impl Family {
    /// A colour of the family (0-255 units).
    pub fn draw(self, rng: &mut impl Rng) -> [f32; 3] {
        let mut u = |lo: f32, hi: f32| lo + (hi - lo) * rng.random::<f32>();
        match self {
            Family::Black => {
                let h = u(0.0, 1.0);
                hsv(h, u(0.0, 0.15), u(0.06, 0.22))
            }
            Family::Grey => hsv(u(0.0, 1.0), u(0.0, 0.07), u(0.3, 0.72)),
            Family::White => hsv(u(0.07, 0.16), u(0.0, 0.12), u(0.82, 0.95)),
            Family::Navy => hsv(u(0.58, 0.67), u(0.35, 0.7), u(0.14, 0.34)),
            Family::Denim => hsv(u(0.56, 0.61), u(0.3, 0.55), u(0.35, 0.62)),
            Family::Earth => hsv(u(0.05, 0.18), u(0.2, 0.5), u(0.28, 0.75)),
            Family::Muted => hsv(u(0.0, 1.0), u(0.25, 0.55), u(0.3, 0.65)),
            Family::Bright => hsv(u(0.0, 1.0), u(0.55, 0.9), u(0.6, 0.92)),
        }
    }
}

/// A family drawn from [`FAMILIES`] by its share, or for pants, half the time, from
/// the trouser families.
pub fn random_family(garment_id: usize, rng: &mut impl Rng) -> Family {
    if garment_id == 0 && rng.random::<f32>() < 0.5 {
        const TROUSERS: [Family; 5] = [
            Family::Denim,
            Family::Black,
            Family::Navy,
            Family::Grey,
            Family::Earth,
        ];
        return TROUSERS[rng.random_range(0..TROUSERS.len())];
    }
    let total: f32 = FAMILIES.iter().map(|(_, w)| w).sum();
    let mut r = rng.random::<f32>() * total;
    for (family, w) in FAMILIES {
        if r < w {
            return family;
        }
        r -= w;
    }
    FAMILIES[FAMILIES.len() - 1].0
}

/// A random main colour for garment class `garment_id`: a family
/// ([`random_family`]), then a colour of it.
pub fn random_base(garment_id: usize, rng: &mut impl Rng) -> [f32; 3] {
    random_family(garment_id, rng).draw(rng)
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
        let pattern = random_pattern(garment_id, rng);
        let sheen = match pattern {
            Pattern::Twill { .. } => 0.02 + 0.04 * rng.random::<f32>(),
            _ => 0.03 + 0.12 * rng.random::<f32>(),
        };
        Fabric {
            base,
            second,
            stitch,
            pattern,
            grain: 0.02 + 0.05 * rng.random::<f32>(),
            sheen,
        }
    }
}

/// A pattern of the kinds garments are made of: pants are mostly denim twill (the rest
/// plain chinos or checks), towels mostly plain or striped, other garments plain
/// jersey, knit, stripes, plaid or checks, and now and then denim.
fn random_pattern(garment_id: usize, rng: &mut impl Rng) -> Pattern {
    let r: f32 = rng.random();
    // Cumulative shares of twill, plain, knit, stripes and plaid; checks take the rest.
    let shares: [f32; 5] = match garment_id {
        0 => [0.6, 0.9, 0.9, 0.93, 0.97],
        6 => [0.0, 0.55, 0.6, 0.9, 0.95],
        _ => [0.05, 0.5, 0.62, 0.84, 0.94],
    };
    if r < shares[0] {
        Pattern::Twill {
            period: 0.006 + 0.004 * rng.random::<f32>(),
        }
    } else if r < shares[1] {
        Pattern::Plain
    } else if r < shares[2] {
        Pattern::Knit {
            period: 0.008 + 0.008 * rng.random::<f32>(),
        }
    } else if r < shares[3] {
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
    } else if r < shares[4] {
        Pattern::Plaid {
            period: 0.05 + 0.06 * rng.random::<f32>(),
            duty: 0.55 + 0.25 * rng.random::<f32>(),
        }
    } else {
        Pattern::Checks {
            period: 0.03 + 0.05 * rng.random::<f32>(),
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
        // Crumples: a garment spread flat still shows soft unevenness; a crumpled one
        // is all small folds.
        let slope = if wrinkled {
            0.25 + 0.2 * rng.random::<f32>()
        } else {
            0.06 + 0.08 * rng.random::<f32>()
        };
        let crumple = Crumple::random(slope, rng);
        Look {
            base: fabric.base,
            second: fabric.second,
            stitch: fabric.stitch,
            pattern: fabric.pattern,
            waves,
            crumple,
            grain: fabric.grain,
            sheen: fabric.sheen,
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
            Pattern::Knit { period } => {
                let f = 1.0 + 0.07 * sin_turns(g[0] / period);
                [self.base[0] * f, self.base[1] * f, self.base[2] * f]
            }
            Pattern::Plaid { period, duty } => {
                let a = g[0] / period;
                let b = g[1] / period;
                let across = (a - floor(a) >= duty) as u8 + (b - floor(b) >= duty) as u8;
                match across {
                    0 => self.base,
                    1 => [
                        0.5 * (self.base[0] + self.second[0]),
                        0.5 * (self.base[1] + self.second[1]),
                        0.5 * (self.base[2] + self.second[2]),
                    ],
                    _ => [
                        0.8 * self.second[0],
                        0.8 * self.second[1],
                        0.8 * self.second[2],
                    ],
                }
            }
        }
    }

    /// Height of the wrinkle waves (garment units) at `g`: each wave adds
    /// `amp * env * sin(2 pi t) / |k|`, so its slope is about `2 pi amp` where the
    /// envelope is full (the shading comes from these slopes, [`super::cloth`]).
    #[inline]
    pub fn wrinkle_height(&self, g: [f32; 2]) -> f32 {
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
            let kn = (w.k[0] * w.k[0] + w.k[1] * w.k[1]).sqrt().max(1.0);
            height += w.amp * env * sin_turns(t) / kn;
        }
        height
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
    fn wrinkled_looks_are_steeper_than_flat_ones() {
        // Average |slope| of the wave heights over a grid (central differences): strong
        // folds for wrinkled, gentle for flat.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let spread = |look: &Look| {
            let mut acc = 0.0;
            for i in 0..40 {
                for j in 0..40 {
                    let g = [i as f32 / 40.0 - 0.5, j as f32 / 40.0 - 0.5];
                    let d = 1e-3;
                    let hx = look.wrinkle_height([g[0] + d, g[1]])
                        - look.wrinkle_height([g[0] - d, g[1]]);
                    acc += (hx / (2.0 * d)).abs();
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
