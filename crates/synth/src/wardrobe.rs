//! The wardrobe: the few physical garments of every class that the synthetic
//! photos show (CTU photographed "few, often differently colored, garments per
//! class"), each with an identity that persists across all its photos.
//!
//! A garment's identity is its [`Fabric`] (colours, pattern, grain) and its cut
//! (a seed of the template's size, proportions and details). Garment `k` of class
//! `c` draws it from a generator seeded by `(seed, c, k)`; its main colour is the
//! first of up to [`COLOUR_CANDIDATES`] candidates that lies at least
//! [`MIN_COLOUR_DISTANCE`] (RGB, 0-255 units) from the main colours of garments
//! `0..k` of the class (the farthest candidate when none does), so the garments of
//! one class differ visibly. Everything else (pose, wrinkles, folds, lighting,
//! shadow, noise) is drawn per photo.
//!
//! Instance names are `<class>-<kk>`: the canonical class name and the garment's
//! 1-based index, zero-padded to two digits (`polo-03`; `polo-100` past 99).

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::look::{Fabric, random_base};
use super::shapes::cut_is_drawable;

/// Default number of garments per class.
pub const DEFAULT_GARMENTS_PER_CLASS: usize = 4;
/// Largest accepted number of garments per class.
pub const MAX_GARMENTS_PER_CLASS: usize = 1000;
/// The file, at the root of a generated tree, naming each sample's garment
/// instance ([`WardrobeFile`]); the CTU files themselves keep exactly CTU's format.
pub const WARDROBE_FILE: &str = "wardrobe.json";
/// Main-colour candidates drawn per garment.
pub const COLOUR_CANDIDATES: usize = 24;
/// Wanted RGB distance between the main colours of two garments of a class.
pub const MIN_COLOUR_DISTANCE: f32 = 60.0;

/// One physical garment.
#[derive(Debug, Clone, PartialEq)]
pub struct Garment {
    /// Garment class id (0..9).
    pub class_id: usize,
    /// Index within the class, from 0.
    pub index: usize,
    /// Colours, pattern and grain.
    pub fabric: Fabric,
    /// Seed of the cut: the template's sizes, proportions and details.
    pub cut_key: [u8; 32],
    /// Physical size: the garment's height in units of the image's shorter side
    /// (less margins), kept in every photo unless the pose needs it smaller to fit.
    pub size_norm: f64,
}

impl Garment {
    /// The instance name, e.g. `polo-03` (see [`instance_name`]).
    pub fn name(&self) -> String {
        instance_name(self.class_id, self.index)
    }
}

/// The instance name of garment `index` (from 0) of class `class_id`: the class
/// name and the 1-based index with at least two digits (`polo-03`).
pub fn instance_name(class_id: usize, index: usize) -> String {
    let class = garm_taxonomy::GARMENT_NAMES
        .get(class_id)
        .copied()
        .unwrap_or("unknown");
    format!("{class}-{:02}", index + 1)
}

/// Every garment of a run: `garments_per_class` of each of the nine classes.
#[derive(Debug, Clone, PartialEq)]
pub struct Wardrobe {
    garments_per_class: usize,
    /// Class-major: garment `k` of class `c` at `c * garments_per_class + k`.
    garments: Vec<Garment>,
}

fn garment_rng(seed: u64, class_id: usize, index: usize) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..12].copy_from_slice(&(class_id as u32).to_le_bytes());
    key[12..16].copy_from_slice(&(index as u32).to_le_bytes());
    key[16..].copy_from_slice(b"garm-synth-wdrb\0");
    ChaCha8Rng::from_seed(key)
}

fn colour_distance(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let d: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    d.sqrt()
}

impl Wardrobe {
    /// The wardrobe of a run with this seed (a pure function of both arguments;
    /// `garments_per_class` is assumed to be `1..=MAX_GARMENTS_PER_CLASS`).
    pub fn new(seed: u64, garments_per_class: usize) -> Wardrobe {
        let n = garments_per_class.max(1);
        let mut garments = Vec::with_capacity(n * garm_taxonomy::N_GARMENTS);
        for class_id in 0..garm_taxonomy::N_GARMENTS {
            let start = garments.len();
            for index in 0..n {
                let mut rng = garment_rng(seed, class_id, index);
                let others = &garments[start..];
                let mut best = ([0.0f32; 3], f32::NEG_INFINITY);
                for _ in 0..COLOUR_CANDIDATES {
                    let candidate = random_base(class_id, &mut rng);
                    let nearest = others
                        .iter()
                        .map(|g: &Garment| colour_distance(&g.fabric.base, &candidate))
                        .fold(f32::INFINITY, f32::min);
                    if nearest > best.1 {
                        best = (candidate, nearest);
                    }
                    if nearest >= MIN_COLOUR_DISTANCE {
                        break;
                    }
                }
                let fabric = Fabric::random(class_id, best.0, &mut rng);
                let cut_key = loop {
                    let key: [u8; 32] = rng.random();
                    if cut_is_drawable(class_id, &key) {
                        break key;
                    }
                };
                let size_norm = 0.62 + 0.3 * rng.random::<f64>();
                garments.push(Garment {
                    class_id,
                    index,
                    fabric,
                    cut_key,
                    size_norm,
                });
            }
        }
        Wardrobe {
            garments_per_class: n,
            garments,
        }
    }

    /// Garments per class.
    pub fn garments_per_class(&self) -> usize {
        self.garments_per_class
    }

    /// Garment `index` of class `class_id` (panics outside the wardrobe).
    pub fn garment(&self, class_id: usize, index: usize) -> &Garment {
        assert!(index < self.garments_per_class, "garment index {index}");
        &self.garments[class_id * self.garments_per_class + index]
    }

    /// Every garment, class-major.
    pub fn garments(&self) -> &[Garment] {
        &self.garments
    }
}

/// The content of `wardrobe.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WardrobeFile {
    /// Garments per class of the run (absent in hand-written files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub garments_per_class: Option<usize>,
    /// Seed of the run (absent in hand-written files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Photos per garment instance (absent in hand-written files).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub photos: BTreeMap<String, usize>,
    /// Sample id (`cloA00023`) to garment instance (`polo-03`).
    pub samples: BTreeMap<String, String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wardrobe_is_a_pure_function_of_seed_and_size() {
        let a = Wardrobe::new(3, 4);
        assert_eq!(a, Wardrobe::new(3, 4));
        assert_ne!(a, Wardrobe::new(4, 4));
        assert_eq!(a.garments().len(), 36);
        // Garment k depends only on (seed, class, k) and garments 0..k: a larger
        // wardrobe starts with the same garments.
        let b = Wardrobe::new(3, 6);
        for c in 0..garm_taxonomy::N_GARMENTS {
            for k in 0..4 {
                assert_eq!(a.garment(c, k), b.garment(c, k));
            }
        }
        assert_eq!(a.garment(1, 2).name(), "polo-03");
        assert_eq!(instance_name(8, 99), "bluse-100");
    }

    #[test]
    fn garments_of_a_class_have_well_separated_main_colours() {
        for seed in 0..4 {
            let w = Wardrobe::new(seed, 4);
            for c in 0..garm_taxonomy::N_GARMENTS {
                for i in 0..4 {
                    for j in 0..i {
                        let d = colour_distance(
                            &w.garment(c, i).fabric.base,
                            &w.garment(c, j).fabric.base,
                        );
                        assert!(
                            d >= MIN_COLOUR_DISTANCE,
                            "seed {seed} class {c}: garments {i} and {j} are {d} apart"
                        );
                    }
                }
            }
        }
    }
}
