//! Training-time augmentation (the training config's `train_augment`): each training image
//! transformed on the host before its batch is built, never a validation image.
//!
//! Not to be confused with `garm-data augment`, which writes an augmented bundle once (its
//! `augment.json` travels in the run log of an `ad` run); this section draws a new
//! transform of every training sample in every epoch.
//!
//! A sample's transform, in this order:
//!
//! 1. **geometry** ([`geometry`]): one affine map about the image centre, a horizontal
//!    flip (probability `flip_probability`, left/right landmark twins swapped), a scale
//!    in `[scale_min, scale_max]`, a rotation in `±rotate_degrees` and a shift in
//!    `±translate_fraction` of each side; the image resampled bilinearly with its edge
//!    replicated (no black corners), the landmarks moved with it, those that leave the
//!    image dropped and the garment box recomputed as the min/max of the remaining points
//!    (the importer's definition). A transform that would leave no landmark is not
//!    applied (the sample keeps its geometry).
//! 2. **colour** ([`colour`]): brightness, contrast and saturation factors in `1 ± x`,
//!    greyscale with probability `greyscale_probability`, a box blur of radius
//!    `blur_radius_px` with probability `blur_probability`, and Gaussian sensor noise of
//!    `noise_sigma` (0-255 units); the result rounded to 8 bits.
//!
//! **Determinism.** Every draw of a sample comes from [`augment_rng`]`(seed, epoch,
//! position in the epoch)`, in a fixed order (the ten parameters of [`Draw::new`], then
//! the noise in raster order), and each sample is transformed on its own: the same seed
//! gives the same bytes whatever the number of threads, and a resumed run draws the same.
//! A disabled section leaves the run exactly as it was without it.

pub mod colour;
pub mod geometry;

use garm_taxonomy::Taxonomy;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::batch::InputSample;

/// The training config's `train_augment` section. Absent (or `null`) in a config file it is
/// [`TrainAugment::default`], which is off; present, every field must be given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, remote = "Self")]
pub struct TrainAugment {
    /// Transform the training images (off by default: the run is then exactly as without
    /// the section).
    pub enabled: bool,
    /// Seed of the transforms (independent of the run's `seed` and of `--seed`).
    pub seed: u64,
    /// Smallest scale factor (1 keeps the size).
    pub scale_min: f64,
    /// Largest scale factor.
    pub scale_max: f64,
    /// Largest shift along each axis, as a fraction of the image side.
    pub translate_fraction: f64,
    /// Largest rotation either way, in degrees (positive turns the image clockwise as
    /// displayed).
    pub rotate_degrees: f64,
    /// Probability of a horizontal flip.
    pub flip_probability: f64,
    /// Brightness factor drawn in `[1 - brightness, 1 + brightness]`.
    pub brightness: f64,
    /// Contrast factor drawn in `[1 - contrast, 1 + contrast]` (about the image's mean
    /// grey).
    pub contrast: f64,
    /// Saturation factor drawn in `[1 - saturation, 1 + saturation]` (about each pixel's
    /// grey).
    pub saturation: f64,
    /// Probability of turning the image grey ([`colour::LUMA`] weights).
    pub greyscale_probability: f64,
    /// Probability of a box blur.
    pub blur_probability: f64,
    /// Radius of the box blur in pixels (a `2r + 1` square).
    pub blur_radius_px: u32,
    /// Standard deviation of the additive Gaussian noise, in 0-255 units (0: none).
    pub noise_sigma: f64,
}

impl Default for TrainAugment {
    /// Off; the other values are moderate ones (configs/quick.json widens the photometric
    /// ranges: configs/README.md, "Training-time augmentation").
    fn default() -> Self {
        TrainAugment {
            enabled: false,
            seed: 0,
            scale_min: 0.9,
            scale_max: 1.1,
            translate_fraction: 0.1,
            rotate_degrees: 10.0,
            flip_probability: 0.5,
            brightness: 0.2,
            contrast: 0.2,
            saturation: 0.2,
            greyscale_probability: 0.05,
            blur_probability: 0.1,
            blur_radius_px: 1,
            noise_sigma: 3.0,
        }
    }
}

// Absent and `null` both give the default (serde asks an absent field's type for an
// option, hence `Option`); the derived, strict form reads a present section.
impl<'de> Deserialize<'de> for TrainAugment {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Strict(TrainAugment);
        impl<'de> Deserialize<'de> for Strict {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                TrainAugment::deserialize(deserializer).map(Strict)
            }
        }
        Ok(Option::<Strict>::deserialize(deserializer)?
            .map(|s| s.0)
            .unwrap_or_default())
    }
}

impl Serialize for TrainAugment {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        TrainAugment::serialize(self, serializer)
    }
}

/// The start of the departure line of an enabled section ([`TrainAugment::departure`]).
pub const DEPARTURE_PREFIX: &str = "training images transformed on the fly (`train_augment`";

impl TrainAugment {
    /// The sentence a run's `departures_from_paper` gets when the section is enabled, with
    /// every parameter; `None` when it is off.
    pub fn departure(&self) -> Option<String> {
        self.enabled.then(|| {
            format!(
                "{DEPARTURE_PREFIX}, seed {}; not in the paper): each epoch a new scale in \
                 [{}, {}], shift up to {} of the side, rotation up to {} degrees either way \
                 and horizontal flip with probability {} (left/right landmarks swapped, \
                 landmarks leaving the image dropped, box recomputed), brightness, contrast \
                 and saturation factors within 1 +/- {}, {}, {}, greyscale with probability \
                 {}, a {}-px box blur with probability {}, Gaussian noise sigma {} (0-255)",
                self.seed,
                self.scale_min,
                self.scale_max,
                self.translate_fraction,
                self.rotate_degrees,
                self.flip_probability,
                self.brightness,
                self.contrast,
                self.saturation,
                self.greyscale_probability,
                2 * self.blur_radius_px + 1,
                self.blur_probability,
                self.noise_sigma
            )
        })
    }
}

/// The generator of the transform of the sample at `position` of epoch `epoch`: a pure
/// function of the three. Its key is the seed beside a fixed tag, so it never repeats the
/// background-anchor generator ([`crate::batch::sample_rng`]) even for an equal seed.
pub fn augment_rng(seed: u64, epoch: u64, position: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..26].copy_from_slice(b"garm-train-augment");
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(epoch.wrapping_mul(1 << 32).wrapping_add(position));
    rng
}

/// The parameters drawn for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Draw {
    /// The geometric transform.
    pub placement: geometry::Placement,
    /// Brightness, contrast and saturation factors.
    pub jitter: colour::Jitter,
    /// Turn the image grey.
    pub greyscale: bool,
    /// Blur it.
    pub blur: bool,
}

impl Draw {
    /// Ten uniform draws from `rng`, always all ten and in this order: scale, rotation,
    /// shift x, shift y, flip, brightness, contrast, saturation, greyscale, blur.
    pub fn new(config: &TrainAugment, rng: &mut ChaCha8Rng) -> Draw {
        let mut u = [0f32; 10];
        for v in &mut u {
            *v = rng.random::<f32>();
        }
        // A uniform value in [-1, 1).
        let sym = |v: f32| 2.0 * v - 1.0;
        let c = config;
        // The config's values as the transforms use them (f32).
        let f = |v: f64| v as f32;
        Draw {
            placement: geometry::Placement {
                scale: f(c.scale_min) + (f(c.scale_max) - f(c.scale_min)) * u[0],
                rotate_degrees: f(c.rotate_degrees) * sym(u[1]),
                shift_fraction: [
                    f(c.translate_fraction) * sym(u[2]),
                    f(c.translate_fraction) * sym(u[3]),
                ],
                flip: u[4] < f(c.flip_probability),
            },
            jitter: colour::Jitter {
                brightness: 1.0 + f(c.brightness) * sym(u[5]),
                contrast: 1.0 + f(c.contrast) * sym(u[6]),
                saturation: 1.0 + f(c.saturation) * sym(u[7]),
            },
            greyscale: u[8] < f(c.greyscale_probability),
            blur: u[9] < f(c.blur_probability),
        }
    }
}

/// An enabled section ready to transform samples of one taxonomy.
#[derive(Debug, Clone)]
pub struct Augmenter {
    config: TrainAugment,
    /// Landmark id -> the id it becomes in a mirrored image (index 0: background).
    mirror: Vec<usize>,
}

impl Augmenter {
    /// `None` when the section is off.
    pub fn new(config: &TrainAugment, taxonomy: &Taxonomy) -> Option<Augmenter> {
        config.enabled.then(|| Augmenter {
            config: config.clone(),
            mirror: (0..=taxonomy.n_landmarks())
                .map(|id| taxonomy.mirrored_landmark_id(id))
                .collect(),
        })
    }

    /// The section.
    pub fn config(&self) -> &TrainAugment {
        &self.config
    }

    /// The sample at `position` of epoch `epoch`, transformed.
    pub fn sample(&self, sample: &InputSample, epoch: u64, position: u64) -> InputSample {
        let mut rng = augment_rng(self.config.seed, epoch, position);
        let draw = Draw::new(&self.config, &mut rng);
        self.apply(sample, &draw, &mut rng)
    }

    /// A batch whose first sample is at `first_position` of epoch `epoch`, each sample
    /// transformed on its own, in parallel.
    pub fn batch(
        &self,
        samples: &[&InputSample],
        epoch: u64,
        first_position: u64,
    ) -> Vec<InputSample> {
        samples
            .par_iter()
            .enumerate()
            .map(|(k, s)| self.sample(s, epoch, first_position + k as u64))
            .collect()
    }

    /// `sample` under `draw`; `rng` gives the noise (after the draw's own values).
    pub fn apply(&self, sample: &InputSample, draw: &Draw, rng: &mut ChaCha8Rng) -> InputSample {
        let (w, h) = sample.image.dimensions();
        let forward = geometry::Affine::of(&draw.placement, w, h);
        let moved = (!draw.placement.is_identity())
            .then(|| {
                geometry::move_landmarks(
                    &sample.landmarks,
                    &forward,
                    draw.placement.flip,
                    &self.mirror,
                    w,
                    h,
                )
            })
            .and_then(|l| geometry::box_of(&l).map(|b| (l, b)));
        let (mut pixels, landmarks, box_px) = match moved {
            Some((landmarks, box_px)) => {
                (geometry::warp(&sample.image, &forward), landmarks, box_px)
            }
            None => (
                colour::to_f32(&sample.image),
                sample.landmarks.clone(),
                sample.box_px,
            ),
        };
        colour::jitter(&mut pixels, &draw.jitter);
        if draw.greyscale {
            colour::greyscale(&mut pixels);
        }
        if draw.blur {
            colour::box_blur(&mut pixels, w, h, self.config.blur_radius_px);
        }
        colour::add_noise(&mut pixels, self.config.noise_sigma as f32, rng);
        InputSample {
            id: sample.id.clone(),
            image: colour::to_rgb8(&pixels, w, h),
            landmarks,
            garment_id: sample.garment_id,
            box_px,
        }
    }
}

/// `sample` transformed at `(epoch, position)` by `config`, or `sample` itself when the
/// section is off.
pub fn transformed(
    config: &TrainAugment,
    taxonomy: &Taxonomy,
    sample: &InputSample,
    epoch: u64,
    position: u64,
) -> InputSample {
    match Augmenter::new(config, taxonomy) {
        Some(a) => a.sample(sample, epoch, position),
        None => sample.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::targets::InputLandmark;
    use garm_taxonomy::landmark_id;
    use image::RgbImage;

    fn sample(size: u32) -> InputSample {
        let image = RgbImage::from_fn(size, size, |x, y| {
            image::Rgb([(x * 13 + y) as u8, (y * 7 + 3 * x) as u8, (x * y) as u8])
        });
        let lm = |name: &str, x_px: f32, y_px: f32| InputLandmark {
            class_id: landmark_id(name).unwrap(),
            x_px,
            y_px,
        };
        InputSample {
            id: "s".into(),
            image,
            landmarks: vec![
                lm("left-sleeve-outer", 3.5, 4.5),
                lm("right-sleeve-outer", 12.5, 4.5),
                lm("crotch", 8.0, 14.0),
            ],
            garment_id: 2,
            box_px: [3.5, 4.5, 12.5, 14.0],
        }
    }

    fn on() -> TrainAugment {
        TrainAugment {
            enabled: true,
            ..TrainAugment::default()
        }
    }

    /// A sample's pixels, its landmarks (class and coordinate bits) and its box bits.
    type Bytes = (Vec<u8>, Vec<(usize, u32, u32)>, [u32; 4]);

    fn bytes(s: &InputSample) -> Bytes {
        (
            s.image.as_raw().clone(),
            s.landmarks
                .iter()
                .map(|l| (l.class_id, l.x_px.to_bits(), l.y_px.to_bits()))
                .collect(),
            s.box_px.map(f32::to_bits),
        )
    }

    #[test]
    fn a_disabled_section_changes_nothing_and_parses_from_absence() {
        let s = sample(16);
        let ctu = Taxonomy::ctu();
        let off = TrainAugment::default();
        assert!(!off.enabled && off.departure().is_none());
        assert!(Augmenter::new(&off, &ctu).is_none());
        assert_eq!(bytes(&transformed(&off, &ctu, &s, 3, 7)), bytes(&s));
        // Enabled, the same sample does change (so the comparison above can fail).
        assert_ne!(bytes(&transformed(&on(), &ctu, &s, 3, 7)).0, bytes(&s).0);
        // Absent or null: the default; a present section must be complete and known.
        #[derive(Deserialize)]
        struct Holder {
            #[allow(dead_code)]
            other: u8,
            train_augment: TrainAugment,
        }
        let absent: Holder = serde_json::from_str(r#"{"other": 1}"#).unwrap();
        assert_eq!(absent.train_augment, off);
        let null: Holder = serde_json::from_str(r#"{"other": 1, "train_augment": null}"#).unwrap();
        assert_eq!(null.train_augment, off);
        let text = serde_json::to_string(&on()).unwrap();
        let full: Holder =
            serde_json::from_str(&format!(r#"{{"other": 1, "train_augment": {text}}}"#)).unwrap();
        assert_eq!(full.train_augment, on());
        let partial =
            serde_json::from_str::<Holder>(r#"{"other": 1, "train_augment": {"enabled": true}}"#)
                .err()
                .unwrap()
                .to_string();
        assert!(partial.contains("missing field `seed`"), "{partial}");
        let typo = text.replace("\"seed\"", "\"sed\"");
        let err =
            serde_json::from_str::<Holder>(&format!(r#"{{"other": 1, "train_augment": {typo}}}"#))
                .err()
                .unwrap()
                .to_string();
        assert!(err.contains("unknown field `sed`"), "{err}");
    }

    #[test]
    fn the_same_seed_gives_the_same_bytes_on_one_and_two_threads() {
        let ctu = Taxonomy::ctu();
        let a = Augmenter::new(&on(), &ctu).unwrap();
        let samples: Vec<InputSample> = (0..6).map(|_| sample(16)).collect();
        let refs: Vec<&InputSample> = samples.iter().collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| a.batch(&refs, 2, 10))
                .iter()
                .map(bytes)
                .collect::<Vec<_>>()
        };
        let one = run(1);
        assert_eq!(one, run(2));
        // Position k of the batch is the sample at position 10 + k, alone.
        assert_eq!(one[3], bytes(&a.sample(&samples[3], 2, 13)));
        // Different positions, epochs and seeds give different images.
        assert_ne!(one[0].0, one[1].0);
        assert_ne!(one[0].0, bytes(&a.sample(&samples[0], 3, 10)).0);
        let other = Augmenter::new(&TrainAugment { seed: 1, ..on() }, &ctu).unwrap();
        assert_ne!(one[0].0, bytes(&other.sample(&samples[0], 2, 10)).0);
    }

    #[test]
    fn the_generator_is_not_the_background_one() {
        let mut a = augment_rng(5, 1, 2);
        let mut b = crate::batch::sample_rng(5, 1, 2);
        assert_ne!(a.random::<u64>(), b.random::<u64>());
        assert_eq!(
            augment_rng(5, 1, 2).random::<u64>(),
            augment_rng(5, 1, 2).random::<u64>()
        );
    }

    #[test]
    fn a_flip_draw_mirrors_pixels_and_landmarks_and_swaps_twins() {
        let ctu = Taxonomy::ctu();
        let a = Augmenter::new(&on(), &ctu).unwrap();
        let s = sample(16);
        let draw = Draw {
            placement: geometry::Placement {
                flip: true,
                ..geometry::Placement::IDENTITY
            },
            jitter: colour::Jitter::NONE,
            greyscale: false,
            blur: false,
        };
        let quiet = Augmenter {
            config: TrainAugment {
                noise_sigma: 0.0,
                ..on()
            },
            ..a
        };
        let f = quiet.apply(&s, &draw, &mut augment_rng(0, 0, 0));
        // Pixel (x, y) goes to (15 - x, y) on a 16-wide image (centres at x + 0.5:
        // 16 - (x + 0.5) = (15 - x) + 0.5).
        for (x, y) in [(0, 0), (3, 9), (15, 2)] {
            assert_eq!(f.image.get_pixel(15 - x, y), s.image.get_pixel(x, y));
        }
        // x -> 16 - x; left-sleeve-outer at 3.5 becomes right-sleeve-outer at 12.5 and the
        // other way round; crotch (no twin) at 8 stays at 8.
        let got: Vec<(usize, f32, f32)> = f
            .landmarks
            .iter()
            .map(|l| (l.class_id, l.x_px, l.y_px))
            .collect();
        let id = |n| landmark_id(n).unwrap();
        assert_eq!(
            got,
            [
                (id("right-sleeve-outer"), 12.5, 4.5),
                (id("left-sleeve-outer"), 3.5, 4.5),
                (id("crotch"), 8.0, 14.0)
            ]
        );
        // The box: min/max of the points, x in [3.5, 12.5], y in [4.5, 14].
        assert_eq!(f.box_px, [3.5, 4.5, 12.5, 14.0]);
    }

    #[test]
    fn a_transform_that_would_drop_every_landmark_keeps_the_geometry() {
        let ctu = Taxonomy::ctu();
        let a = Augmenter::new(
            &TrainAugment {
                noise_sigma: 0.0,
                ..on()
            },
            &ctu,
        )
        .unwrap();
        let s = sample(16);
        // A shift of a whole side moves every point out of the image.
        let draw = Draw {
            placement: geometry::Placement {
                shift_fraction: [1.0, 0.0],
                ..geometry::Placement::IDENTITY
            },
            jitter: colour::Jitter::NONE,
            greyscale: false,
            blur: false,
        };
        let out = a.apply(&s, &draw, &mut augment_rng(0, 0, 0));
        assert_eq!(bytes(&out), bytes(&s));
        // A shift of 8 px (half the side) keeps the points whose x + 8 <= 16: the left
        // sleeve (11.5) and the crotch (16); the right sleeve at 20.5 is dropped.
        let half = Draw {
            placement: geometry::Placement {
                shift_fraction: [0.5, 0.0],
                ..geometry::Placement::IDENTITY
            },
            ..draw
        };
        let out = a.apply(&s, &half, &mut augment_rng(0, 0, 0));
        assert_eq!(out.landmarks.len(), 2);
        assert_eq!(out.box_px, [11.5, 4.5, 16.0, 14.0]);
        // The image's left half replicates its first column: output x = 2 reads x = -6,
        // clamped to the centre of column 0.
        assert_eq!(out.image.get_pixel(2, 5), s.image.get_pixel(0, 5));
        assert_eq!(out.image.get_pixel(12, 5), s.image.get_pixel(4, 5));
    }

    #[test]
    fn departures_name_every_parameter() {
        let d = on().departure().unwrap();
        assert!(d.starts_with(DEPARTURE_PREFIX), "{d}");
        for part in [
            "seed 0",
            "[0.9, 1.1]",
            "0.1 of the side",
            "10 degrees",
            "probability 0.5",
            "1 +/- 0.2, 0.2, 0.2",
            "probability 0.05",
            "a 3-px box blur with probability 0.1",
            "sigma 3 (0-255)",
        ] {
            assert!(d.contains(part), "{part}: {d}");
        }
    }
}
