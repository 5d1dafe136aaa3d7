//! `garm-data augment`: a balanced, augmented copy of a bundle's training split,
//! with its validation split carried through unchanged.
//!
//! For every training sample (id order) and every copy `0..factor[class]`, the
//! pure per-image function [`crate::augment::augment_sample`] draws its noise from
//! a generator seeded by `(seed, source id, copy)`, so the output bytes do not
//! depend on the thread count or the order of work. Copy 0 is augmented too (all
//! training copies get noise). Copy ids are `<source id>-c<copy>`.
//!
//! Frames: the bundle stores source-pixel coordinates; the image is
//! `image_size_px` square. Landmarks are scaled to the image frame for
//! `augment_sample`; the stored coordinates of a flipped copy are mirrored in
//! source pixels (`x_src' = source_width_px - x_src`), exact, and its landmark
//! classes are the swapped ones `augment_sample` returns.

use std::path::{Path, PathBuf};

use indicatif::ParallelProgressIterator;
use rayon::prelude::*;
use serde::Serialize;

use crate::augment::{AugmentConfig, HueMode, augment_sample, balance};
use crate::bundle::{self, Bundle, BundleKind, BundleWriter, OutputKind};
use crate::error::DataError;
use crate::import::progress_bar;
use crate::sample::{LandmarkPoint, SampleRecord, Split, box_of};

/// How training samples are repeated per class.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Balance {
    /// One copy of every sample.
    None,
    /// [`balance::auto_factors`] of the training class counts.
    Auto,
    /// [`balance::sqrt_factors`] of the training class counts: halfway to even.
    Sqrt,
    /// Explicit factors by class name; classes not named get 1 (names are checked
    /// against the bundle's taxonomy when it is read).
    Factors(Vec<(String, u32)>),
}

impl Balance {
    /// Parses `auto`, `sqrt`, `none` or explicit factors (`pants=1,polo=2,...`, see
    /// [`balance::parse_factors`]).
    pub fn parse(s: &str) -> Result<Balance, DataError> {
        match s.trim() {
            "auto" => Ok(Balance::Auto),
            "sqrt" => Ok(Balance::Sqrt),
            "none" => Ok(Balance::None),
            other => balance::parse_factors(other)
                .map(Balance::Factors)
                .map_err(|e| DataError::InvalidParameter {
                    what: "balance factors",
                    reason: e.to_string(),
                }),
        }
    }

    /// The repeat factor per class for the given training class counts, both in the
    /// class-id order of `classes` (the bundle's garment names).
    pub fn factors(&self, counts: &[usize], classes: &[&str]) -> Result<Vec<u32>, DataError> {
        Ok(match self {
            Balance::None => vec![1; counts.len()],
            Balance::Auto => balance::auto_factors(counts),
            Balance::Sqrt => balance::sqrt_factors(counts),
            Balance::Factors(named) => balance::resolve_factors(named, classes).map_err(|e| {
                DataError::InvalidParameter {
                    what: "balance factors",
                    reason: e.to_string(),
                }
            })?,
        })
    }

    fn describe(&self) -> String {
        match self {
            Balance::None => "none".into(),
            Balance::Auto => "auto".into(),
            Balance::Sqrt => "sqrt".into(),
            Balance::Factors(_) => "factors".into(),
        }
    }
}

/// Options of a bundle augmentation.
#[derive(Debug, Clone)]
pub struct AugmentBundleConfig {
    /// The bundle to read (must have a split; never written).
    pub bundle_dir: PathBuf,
    /// The augmented bundle to write.
    pub out_dir: PathBuf,
    /// Class balancing.
    pub balance: Balance,
    /// The per-image augmentation.
    pub augment: AugmentConfig,
    /// Replace an existing output bundle.
    pub force: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

/// Class counts per class id, before and after balancing.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct AugmentSummary {
    /// The garment classes, in id order (the bundle's taxonomy).
    pub classes: Vec<String>,
    /// Training samples per class in the input.
    pub train_before: Vec<usize>,
    /// Repeat factor per class.
    pub factors: Vec<u32>,
    /// Training samples per class in the output.
    pub train_after: Vec<usize>,
    /// Validation samples carried through.
    pub val_samples: usize,
    /// Training copies that were flipped.
    pub flipped: usize,
}

/// The content of `augment.json`: everything needed to redo the augmentation.
#[derive(Debug, Clone, Serialize)]
struct AugmentRecord<'a> {
    source_bundle: &'a Path,
    balance: String,
    factors: Vec<(&'a str, u32)>,
    noise_sigma: f32,
    hue_mode: &'static str,
    hue_sigma: f32,
    flip_prob: f32,
    seed: u64,
    summary: &'a AugmentSummary,
}

/// The name of a hue mode as the CLI spells it.
pub fn hue_mode_name(mode: HueMode) -> &'static str {
    match mode {
        HueMode::Hsv => "hsv",
        HueMode::ChannelOffset => "channel-offset",
    }
}

/// Augments the training split of a bundle into a new bundle.
pub fn augment_bundle(config: &AugmentBundleConfig) -> Result<AugmentSummary, DataError> {
    check_parameters(&config.augment)?;
    let src = Bundle::open(&config.bundle_dir)?;
    if src.is_augmented() {
        return Err(DataError::InvalidParameter {
            what: "input bundle",
            reason: format!(
                "{} is already augmented; augment the imported bundle",
                src.dir.display()
            ),
        });
    }
    let train = src.samples_in(Split::Train)?;
    let val = src.samples_in(Split::Val)?;
    let classes = src.taxonomy.garment_names();
    let mut train_before = vec![0usize; classes.len()];
    for s in &train {
        train_before[s.garment_id] += 1;
    }
    let factors = config.balance.factors(&train_before, &classes)?;
    check_factors(&factors, &train_before, &config.balance, &classes)?;
    let train_after = balance::balanced_counts(&train_before, &factors);
    let jobs: Vec<(&SampleRecord, u32)> = train
        .iter()
        .flat_map(|s| (0..factors[s.garment_id]).map(move |copy| (*s, copy)))
        .collect();

    bundle::check_output(
        &config.out_dir,
        config.force,
        &[&config.bundle_dir],
        OutputKind::AugmentedBundle,
    )?;
    garm_io::space::ensure_free(
        &config.out_dir,
        estimated_bytes(src.image_size_px(), jobs.len(), val.len()),
    )?;
    let writer = BundleWriter::create(
        &config.out_dir,
        config.force,
        &[&config.bundle_dir],
        OutputKind::AugmentedBundle,
    )?;
    let images_dir = writer.images_dir();
    let bar = progress_bar(jobs.len() as u64, config.progress, "augment");
    let made: Vec<Result<SampleRecord, DataError>> = jobs
        .par_iter()
        .progress_with(bar.clone())
        .map(|(s, copy)| augment_one(&src, s, *copy, &config.augment, &images_dir))
        .collect();
    bar.finish_and_clear();
    let mut samples = made.into_iter().collect::<Result<Vec<_>, _>>()?;
    let flipped = samples.iter().filter(|s| s.flipped == Some(true)).count();

    let mut split = std::collections::BTreeMap::new();
    for s in &samples {
        split.insert(s.id.clone(), Split::Train);
    }
    for s in &val {
        let from = src.image_path(s);
        let to = images_dir.join(format!("{}.png", s.id));
        std::fs::copy(&from, &to)
            .map_err(|e| DataError::io(format!("copy {} to", from.display()), &to, e))?;
        let mut carried = (*s).clone();
        carried.image = format!("{}/{}.png", bundle::IMAGES_DIR, s.id);
        carried.source_id = Some(s.id.clone());
        carried.copy = None;
        carried.flipped = Some(false);
        if split.insert(s.id.clone(), Split::Val).is_some() {
            return Err(DataError::InvalidBundle {
                reason: format!("validation id {} collides with a training copy", s.id),
                path: src.dir.clone(),
            });
        }
        samples.push(carried);
    }
    samples.sort_by(|a, b| a.id.cmp(&b.id));

    bundle::write_samples(
        writer.dir(),
        &samples,
        BundleKind::Augmented,
        src.image_size_px(),
        &src.taxonomy,
    )?;
    match &src.split_info {
        // The split's description travels with it (same validation samples).
        Some(info) => {
            bundle::write_split_files(writer.dir(), &split, info.clone())?;
        }
        None => bundle::write_split(&writer.dir().join(bundle::SPLIT_FILE), &split)?,
    }
    let summary = AugmentSummary {
        classes: classes.iter().map(|c| c.to_string()).collect(),
        train_before,
        factors,
        train_after,
        val_samples: val.len(),
        flipped,
    };
    let record = AugmentRecord {
        source_bundle: &config.bundle_dir,
        balance: config.balance.describe(),
        factors: classes
            .iter()
            .copied()
            .zip(summary.factors.clone())
            .collect(),
        noise_sigma: config.augment.noise_sigma,
        hue_mode: hue_mode_name(config.augment.hue_mode),
        hue_sigma: config.augment.hue_sigma,
        flip_prob: config.augment.flip_prob,
        seed: config.augment.seed,
        summary: &summary,
    };
    bundle::write_json(&writer.dir().join(bundle::AUGMENT_FILE), &record)?;
    writer.finish()?;
    Ok(summary)
}

/// Largest noise sigma (0-255 units): beyond it every pixel is clamped noise.
pub const MAX_NOISE_SIGMA: f32 = 255.0;
/// Largest hue sigma of `hsv` (degrees; one full turn).
pub const MAX_HUE_SIGMA_DEGREES: f32 = 360.0;
/// Largest hue sigma of `channel-offset` (0-255 units).
pub const MAX_HUE_SIGMA_OFFSET: f32 = 255.0;

/// Checks the per-image options against their documented ranges: noise sigma
/// in `[0, 255]`, hue sigma in `[0, 360]` degrees (`hsv`) or `[0, 255]`
/// (`channel-offset`), flip probability in `[0, 1]`; NaN and infinities are
/// refused.
pub fn check_parameters(a: &AugmentConfig) -> Result<(), DataError> {
    let hue_max = match a.hue_mode {
        HueMode::Hsv => MAX_HUE_SIGMA_DEGREES,
        HueMode::ChannelOffset => MAX_HUE_SIGMA_OFFSET,
    };
    for (what, sigma, max) in [
        ("noise sigma", a.noise_sigma, MAX_NOISE_SIGMA),
        ("hue sigma", a.hue_sigma, hue_max),
    ] {
        if !(sigma.is_finite() && (0.0..=max).contains(&sigma)) {
            return Err(DataError::InvalidParameter {
                what,
                reason: format!("must be in [0, {max}], got {sigma}"),
            });
        }
    }
    if !(0.0..=1.0).contains(&a.flip_prob) {
        return Err(DataError::InvalidParameter {
            what: "flip probability",
            reason: format!("must be in [0, 1], got {}", a.flip_prob),
        });
    }
    Ok(())
}

/// Checks the repeat factors (explicit or `auto`) against
/// [`balance::MAX_FACTOR`] and that they leave at least one training copy.
fn check_factors(
    factors: &[u32],
    counts: &[usize],
    balance: &Balance,
    classes: &[&str],
) -> Result<(), DataError> {
    for (c, &f) in factors.iter().enumerate() {
        if f > balance::MAX_FACTOR {
            return Err(DataError::InvalidParameter {
                what: "balance factors",
                reason: format!(
                    "{} balancing gives class {} ({} training samples) the repeat factor {f}, above the maximum {} (allowed 0..={}); pass explicit factors",
                    balance.describe(),
                    classes[c],
                    counts[c],
                    balance::MAX_FACTOR,
                    balance::MAX_FACTOR
                ),
            });
        }
    }
    let copies: usize = balance::balanced_counts(counts, factors).iter().sum();
    if copies == 0 {
        return Err(DataError::InvalidParameter {
            what: "balance factors",
            reason: "they leave no training copy (every class with samples has factor 0)".into(),
        });
    }
    Ok(())
}

/// The bytes an augmentation will write, an upper bound: every training copy
/// and carried validation image as an incompressible PNG of the bundle's
/// image size ([`bundle::png_size_bound`]; noise makes the copies compress
/// worse than their sources, so the sources' sizes are no bound), plus 64 KiB
/// per sample for the tables and JSON files.
pub fn estimated_bytes(image_size_px: u32, copies: usize, val_samples: usize) -> u64 {
    let per_image = bundle::png_size_bound(image_size_px, image_size_px, 3) + (64 << 10);
    per_image.saturating_mul((copies + val_samples) as u64)
}

fn augment_one(
    src: &Bundle,
    s: &SampleRecord,
    copy: u32,
    config: &AugmentConfig,
    images_dir: &Path,
) -> Result<SampleRecord, DataError> {
    let image = src.load_image(s)?;
    let (w, h) = image.dimensions();
    let (landmarks_img, _) = s.to_image_frame(w, h);
    let (out_image, out_landmarks, flipped) =
        augment_sample(&image, &landmarks_img, &src.taxonomy, config, &s.id, copy);
    if out_landmarks.len() != s.landmarks.len() {
        return Err(DataError::InvalidBundle {
            reason: format!(
                "augmentation returned {} landmarks for {} of {}",
                out_landmarks.len(),
                s.landmarks.len(),
                s.id
            ),
            path: src.dir.clone(),
        });
    }
    let width = s.source_width_px as f32;
    let landmarks: Vec<LandmarkPoint> = s
        .landmarks
        .iter()
        .zip(&out_landmarks)
        .map(|(p, q)| LandmarkPoint {
            landmark_id: q.landmark_id,
            x_px: if flipped { width - p.x_px } else { p.x_px },
            y_px: p.y_px,
            visibility: p.visibility,
        })
        .collect();
    let id = format!("{}-c{copy}", s.id);
    bundle::save_png(&out_image, &images_dir.join(format!("{id}.png")))?;
    Ok(SampleRecord {
        image: format!("{}/{id}.png", bundle::IMAGES_DIR),
        box_px: box_of(&landmarks).unwrap_or(s.box_px),
        landmarks,
        source_id: Some(s.id.clone()),
        copy: Some(copy),
        flipped: Some(flipped),
        id,
        ..s.clone()
    })
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::import::{ImportConfig, import_ctu};

    const TREE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ctu");

    /// The three fixture samples imported at 32 px with one validation sample.
    fn split_bundle(root: &Path) -> PathBuf {
        let dir = root.join("bundle");
        import_ctu(&ImportConfig {
            ctu_dir: TREE.into(),
            out_dir: dir.clone(),
            size_px: 32,
            skip_invalid: false,
            force: false,
            progress: false,
        })
        .unwrap();
        crate::split::split_bundle(&dir, 1, 0, false, false).unwrap();
        dir
    }

    fn config(bundle_dir: &Path, out_dir: &Path, flip_prob: f32) -> AugmentBundleConfig {
        let factors = vec![("pants".to_string(), 3), ("polo".to_string(), 2)];
        AugmentBundleConfig {
            bundle_dir: bundle_dir.to_path_buf(),
            out_dir: out_dir.to_path_buf(),
            balance: Balance::Factors(factors),
            augment: AugmentConfig {
                noise_sigma: 10.0,
                hue_mode: HueMode::Hsv,
                hue_sigma: 10.0,
                flip_prob,
                seed: 5,
            },
            force: false,
            progress: false,
        }
    }

    /// Every file under `dir`, by relative path.
    fn files_of(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
        let mut out = BTreeMap::new();
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    out.insert(
                        p.strip_prefix(dir).unwrap().to_path_buf(),
                        std::fs::read(&p).unwrap(),
                    );
                }
            }
        }
        out
    }

    fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(f)
    }

    #[test]
    fn one_and_two_threads_write_identical_bytes() {
        let tmp = tempfile::tempdir().unwrap();
        let src = split_bundle(tmp.path());
        let one = tmp.path().join("one");
        let two = tmp.path().join("two");
        in_pool(1, || augment_bundle(&config(&src, &one, 0.5)).unwrap());
        in_pool(2, || augment_bundle(&config(&src, &two, 0.5)).unwrap());
        let a = files_of(&one);
        let b = files_of(&two);
        assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
        for (path, bytes) in &a {
            assert!(bytes == &b[path], "{} differs", path.display());
        }
    }

    #[test]
    fn balancing_repeats_train_samples_and_val_is_carried_through_untouched() {
        let tmp = tempfile::tempdir().unwrap();
        let src_dir = split_bundle(tmp.path());
        let before = files_of(&src_dir);
        let out = tmp.path().join("aug");
        let summary = augment_bundle(&config(&src_dir, &out, 0.0)).unwrap();
        assert_eq!(files_of(&src_dir), before, "the input bundle was modified");

        let src = Bundle::open(&src_dir).unwrap();
        let aug = Bundle::open(&out).unwrap();
        assert!(aug.is_augmented());
        let train = src.samples_in(Split::Train).unwrap();
        let val = src.samples_in(Split::Val).unwrap();
        assert_eq!(val.len(), 1);
        assert_eq!(summary.val_samples, 1);
        // Factors pants 3, polo 2: each train sample appears factor times.
        let mut expected_copies = 0;
        for s in &train {
            let factor = [3, 2][s.garment_id] as u32;
            expected_copies += factor as usize;
            for copy in 0..factor {
                let id = format!("{}-c{copy}", s.id);
                let c = aug.sample(&id).unwrap_or_else(|| panic!("{id} missing"));
                assert_eq!(aug.split_of(&id), Some(Split::Train));
                assert_eq!(c.source_id.as_deref(), Some(s.id.as_str()));
                assert_eq!((c.copy, c.flipped), (Some(copy), Some(false)));
                assert_eq!(
                    c.landmarks, s.landmarks,
                    "no flip: same source-pixel landmarks"
                );
                assert_eq!(c.box_px, s.box_px);
                assert_eq!(aug.load_image(c).unwrap().dimensions(), (32, 32));
            }
        }
        assert_eq!(summary.train_after.iter().sum::<usize>(), expected_copies);
        assert_eq!(aug.samples.len(), expected_copies + 1);

        let v = val[0];
        let carried = aug.sample(&v.id).unwrap();
        assert_eq!(aug.split_of(&v.id), Some(Split::Val));
        let mut expected = v.clone();
        expected.source_id = Some(v.id.clone());
        expected.flipped = Some(false);
        assert_eq!(carried, &expected);
        assert_eq!(
            std::fs::read(aug.image_path(carried)).unwrap(),
            std::fs::read(src.image_path(v)).unwrap()
        );
        // Copy 0 is augmented too: its image differs from the source image.
        let t = train[0];
        let c0 = aug.sample(&format!("{}-c0", t.id)).unwrap();
        assert_ne!(aug.load_image(c0).unwrap(), src.load_image(t).unwrap());
    }

    #[test]
    fn copies_keep_their_source_garment_and_the_split_kind_travels() {
        let tmp = tempfile::tempdir().unwrap();
        let ctu = tmp.path().join("ctu");
        for group in crate::ctu::GROUPS {
            let dst = ctu.join(group);
            std::fs::create_dir_all(&dst).unwrap();
            for e in std::fs::read_dir(Path::new(TREE).join(group)).unwrap() {
                let e = e.unwrap();
                std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
            }
        }
        std::fs::write(
            ctu.join(crate::bundle::WARDROBE_FILE),
            r#"{"samples": {"cloA00023": "pants-01", "cloA02321": "pants-02", "cloA01158": "polo-01"}}"#,
        )
        .unwrap();
        let dir = tmp.path().join("bundle");
        import_ctu(&ImportConfig {
            ctu_dir: ctu,
            out_dir: dir.clone(),
            size_px: 16,
            skip_invalid: false,
            force: false,
            progress: false,
        })
        .unwrap();
        let kind = crate::split::SplitKind::UnseenGarments;
        crate::split::split_bundle_as(&dir, 1, 3, kind, false).unwrap();
        let out = tmp.path().join("aug");
        augment_bundle(&config(&dir, &out, 0.5)).unwrap();
        let src = Bundle::open(&dir).unwrap();
        let aug = Bundle::open(&out).unwrap();
        assert_eq!(aug.split_kind(), Some(kind));
        let (a, s) = (
            aug.split_info.clone().unwrap(),
            src.split_info.clone().unwrap(),
        );
        assert_eq!((a.kind, a.seed, a.val_count), (s.kind, s.seed, s.val_count));
        // Each split.json checks its own bundle's split.parquet.
        assert_ne!(a.table, s.table);
        assert!(a.table.is_some() && s.table.is_some());
        for c in &aug.samples {
            let source = src.sample(c.source_id.as_deref().unwrap()).unwrap();
            assert!(source.garment_instance.is_some());
            assert_eq!(c.garment_instance, source.garment_instance, "{}", c.id);
        }
        // The polo is its class's only garment: it stays in training.
        assert_eq!(src.split_of("cloA01158"), Some(Split::Train));
    }

    #[test]
    fn flipped_copies_mirror_in_source_pixels_and_swap_sides() {
        let tmp = tempfile::tempdir().unwrap();
        let src_dir = split_bundle(tmp.path());
        let out = tmp.path().join("aug");
        let summary = augment_bundle(&config(&src_dir, &out, 1.0)).unwrap();
        assert_eq!(summary.flipped, summary.train_after.iter().sum::<usize>());
        let src = Bundle::open(&src_dir).unwrap();
        let aug = Bundle::open(&out).unwrap();
        for s in src.samples_in(Split::Train).unwrap() {
            let c = aug.sample(&format!("{}-c0", s.id)).unwrap();
            assert_eq!(c.flipped, Some(true));
            let w = s.source_width_px as f32;
            for (p, q) in s.landmarks.iter().zip(&c.landmarks) {
                assert_eq!(q.x_px, w - p.x_px);
                assert_eq!(q.y_px, p.y_px);
                assert_eq!(
                    q.landmark_id,
                    src.taxonomy.mirrored_landmark_id(p.landmark_id)
                );
            }
            let [x1, y1, x2, y2] = s.box_px;
            assert_eq!(c.box_px, [w - x2, y1, w - x1, y2]);
        }
    }

    #[test]
    fn the_disk_estimate_bounds_every_image_and_table() {
        // 32 x 32 x 3 = 3072 raw bytes + 32 filter bytes + 3 (0.1 %) + 1024 = 4131 per
        // PNG, + 64 KiB of tables = 69667 per sample; 10 copies + 2 val = 836004.
        assert_eq!(estimated_bytes(32, 10, 2), 836_004);
        let tmp = tempfile::tempdir().unwrap();
        let src = split_bundle(tmp.path());
        let out = tmp.path().join("aug");
        let summary = augment_bundle(&config(&src, &out, 0.0)).unwrap();
        let copies: usize = summary.train_after.iter().sum();
        let written: u64 = files_of(&out).values().map(|b| b.len() as u64).sum();
        assert!(
            written <= estimated_bytes(32, copies, summary.val_samples),
            "{written}"
        );
    }

    #[test]
    fn refuses_bundles_without_split_and_augmented_bundles() {
        let tmp = tempfile::tempdir().unwrap();
        let src_dir = split_bundle(tmp.path());
        let out = tmp.path().join("aug");
        augment_bundle(&config(&src_dir, &out, 0.0)).unwrap();
        let err = augment_bundle(&config(&src_dir, &out, 0.0)).unwrap_err();
        assert!(matches!(err, DataError::OutputExists { .. }), "{err}");
        let err = augment_bundle(&config(&out, &tmp.path().join("aug2"), 0.0)).unwrap_err();
        assert!(err.to_string().contains("already augmented"), "{err}");
        std::fs::remove_file(src_dir.join(bundle::SPLIT_FILE)).unwrap();
        let err = augment_bundle(&config(&src_dir, &tmp.path().join("aug3"), 0.0)).unwrap_err();
        assert!(matches!(err, DataError::NoSplit { .. }), "{err}");
        assert!(!tmp.path().join("aug3").exists());
        let mut bad = config(&src_dir, &tmp.path().join("aug4"), 1.5);
        let err = augment_bundle(&bad).unwrap_err().to_string();
        assert_eq!(err, "invalid flip probability: must be in [0, 1], got 1.5");
        bad.augment.flip_prob = 0.0;
        bad.augment.noise_sigma = -1.0;
        let err = augment_bundle(&bad).unwrap_err().to_string();
        assert_eq!(err, "invalid noise sigma: must be in [0, 255], got -1");
        bad.augment.noise_sigma = f32::NAN;
        let err = augment_bundle(&bad).unwrap_err().to_string();
        assert_eq!(err, "invalid noise sigma: must be in [0, 255], got NaN");
        bad.augment.noise_sigma = 0.0;
        bad.augment.hue_sigma = 400.0;
        let err = augment_bundle(&bad).unwrap_err().to_string();
        assert_eq!(err, "invalid hue sigma: must be in [0, 360], got 400");
        bad.augment.hue_mode = HueMode::ChannelOffset;
        bad.augment.hue_sigma = 300.0;
        let err = augment_bundle(&bad).unwrap_err().to_string();
        assert_eq!(err, "invalid hue sigma: must be in [0, 255], got 300");
        bad.augment.hue_sigma = 0.0;
        crate::split::split_bundle(&src_dir, 1, 0, false, false).unwrap();
        bad.balance = Balance::Factors(
            garm_taxonomy::GARMENT_NAMES
                .iter()
                .map(|n| (n.to_string(), 0))
                .collect(),
        );
        let err = augment_bundle(&bad).unwrap_err().to_string();
        assert!(err.contains("leave no training copy"), "{err}");
        assert!(!tmp.path().join("aug4").exists());
    }
}
