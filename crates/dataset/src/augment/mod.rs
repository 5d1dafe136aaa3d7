//! Per-image augmentation of the paper's ablation "GarmNet-B A.D.": optional
//! horizontal flip, hue noise and Gaussian pixel noise, each image drawing from its
//! own generator seeded by `(seed, source id, copy index)`, so the output does not
//! depend on thread count or processing order. Class balancing lives in [`balance`].

pub mod balance;
pub mod flip;
pub mod hue;
pub mod noise;

use std::cell::RefCell;
use std::sync::Arc;

use garm_taxonomy::Taxonomy;
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::sample::LandmarkPoint;
use noise::GaussianNoise;

/// How hue noise is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, clap::ValueEnum)]
pub enum HueMode {
    /// Rotate the hue in HSV space by an angle drawn per image from N(0, sigma)
    /// degrees, keeping saturation and value exactly.
    #[default]
    Hsv,
    /// The original GarmNet code: add a per-image N(0, sigma) offset (0-255 units)
    /// to each RGB channel, then round and clamp.
    ChannelOffset,
}

/// Settings of the per-image augmentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AugmentConfig {
    /// Standard deviation of the Gaussian pixel noise, 0-255 units (0 = off).
    pub noise_sigma: f32,
    /// How hue noise is applied.
    pub hue_mode: HueMode,
    /// Standard deviation of the hue noise: degrees for `hsv`, 0-255 units for
    /// `channel-offset` (0 = off).
    pub hue_sigma: f32,
    /// Probability of a horizontal flip (0 = never).
    pub flip_prob: f32,
    /// Seed of all augmentation randomness.
    pub seed: u64,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig {
            noise_sigma: 10.0,
            hue_mode: HueMode::Hsv,
            hue_sigma: 10.0,
            flip_prob: 0.0,
            seed: 0,
        }
    }
}

pub use crate::bundle::fnv1a64;

/// The generator of one augmented image: ChaCha8 keyed by the seed, the FNV-1a
/// hash of the source sample id and the copy index.
pub fn sample_rng(seed: u64, source_id: &str, copy: u32) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&fnv1a64(source_id.as_bytes()).to_le_bytes());
    key[16..20].copy_from_slice(&copy.to_le_bytes());
    key[20..].copy_from_slice(b"garm-augment");
    ChaCha8Rng::from_seed(key)
}

thread_local! {
    static NOISE: RefCell<Option<Arc<GaussianNoise>>> = const { RefCell::new(None) };
}

/// The noise sampler for `sigma`, cached per thread (building one costs ~0.2 ms).
fn noise_sampler(sigma: f32) -> Arc<GaussianNoise> {
    NOISE.with(|cell| {
        let mut slot = cell.borrow_mut();
        match slot.as_ref() {
            Some(n) if n.sigma() == sigma => n.clone(),
            _ => {
                let n = Arc::new(GaussianNoise::new(sigma));
                *slot = Some(n.clone());
                n
            }
        }
    })
}

/// Augments one image and its landmarks (in the image's own pixel frame).
///
/// Draw order from [`sample_rng`]`(config.seed, source_id, copy)`: one uniform for the
/// flip decision, the hue draw(s) (one angle for `hsv`, three offsets for
/// `channel-offset`), then the pixel noise. Applied in the order flip, hue, noise.
/// A flip swaps each landmark to its twin in `taxonomy`. Returns the new image, the new
/// landmarks and whether the image was flipped.
pub fn augment_sample(
    image: &RgbImage,
    landmarks: &[LandmarkPoint],
    taxonomy: &Taxonomy,
    config: &AugmentConfig,
    source_id: &str,
    copy: u32,
) -> (RgbImage, Vec<LandmarkPoint>, bool) {
    let mut rng = sample_rng(config.seed, source_id, copy);
    let flipped = rng.random::<f32>() < config.flip_prob;
    let (mut out, points) = if flipped {
        (
            flip::flip_horizontal(image),
            flip::flip_landmarks(landmarks, image.width(), taxonomy),
        )
    } else {
        (image.clone(), landmarks.to_vec())
    };
    match config.hue_mode {
        HueMode::Hsv => {
            let z: f32 = rng.sample(StandardNormal);
            if config.hue_sigma != 0.0 {
                hue::rotate_hue(&mut out, z * config.hue_sigma);
            }
        }
        HueMode::ChannelOffset => {
            let z: [f32; 3] = std::array::from_fn(|_| rng.sample(StandardNormal));
            if config.hue_sigma != 0.0 {
                hue::add_channel_offsets(&mut out, z.map(|v| v * config.hue_sigma));
            }
        }
    }
    if config.noise_sigma != 0.0 {
        noise_sampler(config.noise_sigma).apply(&mut out, &mut rng);
    }
    (out, points, flipped)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_image() -> RgbImage {
        RgbImage::from_fn(40, 30, |x, y| {
            image::Rgb([(x * 6) as u8, (y * 8) as u8, 200])
        })
    }

    #[test]
    fn the_same_key_gives_the_same_image_and_other_keys_differ() {
        let img = test_image();
        let cfg = AugmentConfig::default();
        let (a, _, _) = augment_sample(&img, &[], &Taxonomy::ctu(), &cfg, "cloA00001", 0);
        let (b, _, _) = augment_sample(&img, &[], &Taxonomy::ctu(), &cfg, "cloA00001", 0);
        let (c, _, _) = augment_sample(&img, &[], &Taxonomy::ctu(), &cfg, "cloA00001", 1);
        let (d, _, _) = augment_sample(&img, &[], &Taxonomy::ctu(), &cfg, "cloA00002", 0);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert_ne!(a, img);
    }

    #[test]
    fn all_off_is_the_identity() {
        let img = test_image();
        let pts = [LandmarkPoint {
            landmark_id: 10,
            x_px: 3.0,
            y_px: 4.0,
            visibility: None,
        }];
        let cfg = AugmentConfig {
            noise_sigma: 0.0,
            hue_sigma: 0.0,
            flip_prob: 0.0,
            ..AugmentConfig::default()
        };
        let (out, p, flipped) = augment_sample(&img, &pts, &Taxonomy::ctu(), &cfg, "x", 0);
        assert_eq!(out, img);
        assert_eq!(p, pts);
        assert!(!flipped);
    }

    #[test]
    fn flip_probability_one_always_flips_landmarks_and_image() {
        let img = test_image();
        let pts = [LandmarkPoint {
            landmark_id: garm_taxonomy::landmark_id("left-armpit").unwrap(),
            x_px: 3.0,
            y_px: 4.0,
            visibility: None,
        }];
        let cfg = AugmentConfig {
            noise_sigma: 0.0,
            hue_sigma: 0.0,
            flip_prob: 1.0,
            ..AugmentConfig::default()
        };
        let (out, p, flipped) = augment_sample(&img, &pts, &Taxonomy::ctu(), &cfg, "x", 3);
        assert!(flipped);
        assert_eq!(out, flip::flip_horizontal(&img));
        assert_eq!(p[0].x_px, 37.0);
        assert_eq!(
            p[0].landmark_id,
            garm_taxonomy::landmark_id("right-armpit").unwrap()
        );
    }

    #[test]
    fn channel_offset_mode_shifts_whole_channels() {
        // Without pixel noise, every pixel of a channel moves by the same offset
        // (where nothing clamps): compare two unclamped pixels.
        let img = RgbImage::from_fn(8, 8, |x, _| image::Rgb([100 + x as u8, 120, 140]));
        let cfg = AugmentConfig {
            noise_sigma: 0.0,
            hue_mode: HueMode::ChannelOffset,
            hue_sigma: 10.0,
            ..AugmentConfig::default()
        };
        let (out, _, _) = augment_sample(&img, &[], &Taxonomy::ctu(), &cfg, "id", 0);
        let d0 = out.get_pixel(0, 0).0[0] as i32 - 100;
        let d7 = out.get_pixel(7, 0).0[0] as i32 - 107;
        assert_eq!(d0, d7);
        assert_ne!(out, img);
    }
}
