//! The synthetic CTU generator: writes a dataset in exactly the on-disk layout of
//! the CTU garment dataset (`FlatAndWrinkled/` and `Folded/`, each sample a
//! `cloAnnnnn.yaml` annotation, a `cloCnnnnn.png` colour image and a
//! `cloDnnnnn.png` 16-bit depth image), so the whole pipeline runs without the
//! real data.
//!
//! * Classes: all nine, deliberately unbalanced like the real set (weights the
//!   inverse of the original repeat factors 1, 2, 5, 3, 3, 5, 6, 8, 8, every class at
//!   least once when `count >= 9`).
//! * Wardrobe: every class has `garments_per_class` physical garments (default 4),
//!   each with an identity kept across all its photos: colours, pattern, fabric
//!   grain, size, proportions and details (see [`wardrobe`]). The `k`-th sample of
//!   a class (in number order) shows its garment `k mod garments_per_class`. The
//!   tree's root gets `wardrobe.json` (sample id -> garment instance such as
//!   `polo-03`); the CTU files themselves keep exactly the CTU format.
//! * Shapes: `round(count * folded_share)` samples are folded (default
//!   1280/3330, the real set's share, so 3330 samples give 2050 flat and wrinkled
//!   and 1280 folded), shared among the classes in proportion to their sizes
//!   (largest remainders, ties to the lower class id); the rest of each class
//!   alternate flat and wrinkled. Folded samples carry `fold_1` and `fold_2`, each
//!   twice (the ends of the fold line), with the folded-over part drawn on top.
//! * Facing: 10 % of the garments lie face down (`facing: back`): the silhouette is
//!   mirrored, so left/right landmarks keep the wearer's sides, and the back's
//!   details (labels, back pockets) are drawn instead of the front's.
//! * Images: colour `width_px x height_px` RGB 8-bit; depth 640 x 480 16-bit mm
//!   (0 = missing), or the colour size when that is smaller (see [`depth`]).
//! * Numbering: `FlatAndWrinkled` takes numbers `1..=n`, `Folded` the rest (as in
//!   the real set, where folded numbers follow the flat and wrinkled ones).
//! * Determinism: a garment's identity comes from a generator seeded by
//!   `(seed, class, garment index)`, everything that changes between photos
//!   (facing, pose, wrinkles, folds, lighting, shadow, noise) from the sample's own
//!   generator seeded by `(seed, number)`, so the bytes do not depend on the
//!   thread count.

pub mod camera;
pub mod cloth;
pub mod depth;
pub mod floor;
pub mod fold;
pub mod geom;
pub mod look;
pub mod raster;
pub mod render;
pub mod scene;
pub mod shapes;
pub mod wardrobe;
pub mod yaml;

mod fastmath;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use image::RgbImage;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use indicatif::{ParallelProgressIterator, ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use depth::DepthImage;
use wardrobe::{Wardrobe, WardrobeFile};

/// Name of the group folder of flat and wrinkled samples.
pub const GROUP_FLAT_AND_WRINKLED: &str = "FlatAndWrinkled";
/// Name of the group folder of folded samples.
pub const GROUP_FOLDED: &str = "Folded";

/// The original code's class repeat factors (`garm_taxonomy::ORIGINAL_BALANCE_FACTORS`):
/// the class weights are their inverses.
const REPEAT_FACTORS: [u32; garm_taxonomy::N_GARMENTS] = garm_taxonomy::ORIGINAL_BALANCE_FACTORS;

/// Share of face-down (`facing: back`) samples.
const BACK_SHARE: f64 = 0.1;

/// Share of folded samples in the real CTU set (1280 of 3330).
pub const CTU_FOLDED_SHARE: f64 = 1280.0 / 3330.0;

/// Settings of one generator run.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// Number of samples (1..=99999).
    pub count: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Colour image width (CTU: 1280).
    pub width_px: u32,
    /// Colour image height (CTU: 1024).
    pub height_px: u32,
    /// Physical garments per class (1..=1000; default 4).
    pub garments_per_class: usize,
    /// Share of folded samples, in [0, 1] (default [`CTU_FOLDED_SHARE`]).
    pub folded_share: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            count: 600,
            seed: 0,
            width_px: 1280,
            height_px: 1024,
            garments_per_class: wardrobe::DEFAULT_GARMENTS_PER_CLASS,
            folded_share: CTU_FOLDED_SHARE,
        }
    }
}

/// Garment state, the CTU `shape` field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Shape {
    /// Spread flat.
    Flat,
    /// Spread with wrinkles.
    Wrinkled,
    /// Folded twice.
    Folded,
}

impl Shape {
    /// The spelling in the YAML files.
    pub fn as_str(self) -> &'static str {
        match self {
            Shape::Flat => "flat",
            Shape::Wrinkled => "wrinkled",
            Shape::Folded => "folded",
        }
    }

    /// The group folder holding samples of this shape.
    pub fn group(self) -> &'static str {
        match self {
            Shape::Folded => GROUP_FOLDED,
            _ => GROUP_FLAT_AND_WRINKLED,
        }
    }
}

/// What the generator decided for one sample before drawing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannedSample {
    /// The `nnnnn` of the file names, from 1.
    pub number: u32,
    /// Garment class id (0..9).
    pub garment_id: usize,
    /// Which garment of its class the photo shows (from 0).
    pub garment_index: usize,
    /// Flat, wrinkled or folded.
    pub shape: Shape,
}

impl PlannedSample {
    /// The garment instance name, e.g. `polo-03` ([`wardrobe::instance_name`]).
    pub fn garment_instance(&self) -> String {
        wardrobe::instance_name(self.garment_id, self.garment_index)
    }
}

/// One generated sample, in memory.
#[derive(Debug, Clone)]
pub struct SynthSample {
    /// The plan it was drawn from.
    pub plan: PlannedSample,
    /// `true` for `facing: front`.
    pub front: bool,
    /// Canonical landmark names and exact colour-image pixel positions, in the
    /// order written to `poly_c`.
    pub points: Vec<(&'static str, [f64; 2])>,
    /// The YAML text.
    pub yaml: String,
    /// Colour image.
    pub colour: RgbImage,
    /// Depth image (millimetres, 0 = missing).
    pub depth: DepthImage,
}

/// One landmark as written to a sample's `poly_c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawnLandmark {
    /// Landmark class id, 1-based into CTU's taxonomy (`garm_taxonomy::LANDMARK_NAMES`).
    pub landmark_id: usize,
    /// Horizontal position in colour-image pixels.
    pub x_px: f32,
    /// Vertical position in colour-image pixels.
    pub y_px: f32,
}

/// What one written sample holds, for summaries and round-trip tests.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthRecord {
    /// Sample id, e.g. `cloA00023` (the annotation file's stem).
    pub id: String,
    /// Group folder (`FlatAndWrinkled` or `Folded`).
    pub group: &'static str,
    /// Garment class id.
    pub garment_id: usize,
    /// The garment instance photographed (`polo-03`).
    pub garment_instance: String,
    /// Flat, wrinkled or folded.
    pub shape: Shape,
    /// `front` or `back`.
    pub facing: &'static str,
    /// Landmarks in polygon order: canonical ids, positions as `f32` of the exact
    /// `f64` values written to the YAML.
    pub landmarks: Vec<DrawnLandmark>,
}

/// Result of [`generate`].
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSummary {
    /// Samples per garment class id.
    pub per_class: [usize; 9],
    /// Physical garments per class.
    pub garments_per_class: usize,
    /// Samples per garment instance (instances with at least one photo).
    pub per_instance: BTreeMap<String, usize>,
    /// Samples per shape name (`flat`, `wrinkled`, `folded`).
    pub per_shape: BTreeMap<String, usize>,
    /// Samples per group folder.
    pub per_group: BTreeMap<String, usize>,
    /// Every sample written, in number order.
    pub samples: Vec<SynthRecord>,
    /// Wall time of the run.
    pub elapsed_secs: f64,
    /// Throughput (samples per second).
    pub samples_per_sec: f64,
}

impl std::fmt::Display for SynthSummary {
    /// A small table: samples per class, per shape and per group, and the timing.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{:<12} {:>7}", "class", "samples")?;
        for (name, n) in garm_taxonomy::GARMENT_NAMES.iter().zip(&self.per_class) {
            writeln!(f, "{name:<12} {n:>7}")?;
        }
        for (what, map) in [("shape", &self.per_shape), ("group", &self.per_group)] {
            let parts: Vec<String> = map.iter().map(|(k, v)| format!("{k} {v}")).collect();
            writeln!(f, "{what}: {}", parts.join(", "))?;
        }
        writeln!(
            f,
            "garments: {} per class, {} photographed",
            self.garments_per_class,
            self.per_instance.len()
        )?;
        write!(
            f,
            "generated {} samples in {:.1} s ({:.1} samples/s)",
            self.samples.len(),
            self.elapsed_secs,
            self.samples_per_sec
        )
    }
}

/// Errors of the generator.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The configuration cannot be generated.
    #[error("invalid synth configuration: {reason}")]
    InvalidConfig {
        /// What is wrong.
        reason: String,
    },
    /// The output folder already holds files.
    #[error("output folder is not empty (refusing to overwrite): {}", path.display())]
    OutputNotEmpty {
        /// The folder.
        path: PathBuf,
    },
    /// Creating or writing a file failed.
    #[error("cannot write {}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Encoding an image failed.
    #[error("cannot encode {}", path.display())]
    Encode {
        /// The image file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: image::ImageError,
    },
}

impl SynthConfig {
    /// Checks the limits: 1..=99999 samples (five-digit numbers), images from
    /// 32 x 32 to 8192 x 8192 pixels, 1..=1000 garments per class, a folded share
    /// in [0, 1].
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |reason: String| Err(SynthError::InvalidConfig { reason });
        if self.count == 0 || self.count > 99_999 {
            return bad(format!("count must be 1..=99999, got {}", self.count));
        }
        let max = wardrobe::MAX_GARMENTS_PER_CLASS;
        if !(1..=max).contains(&self.garments_per_class) {
            return bad(format!(
                "garments per class must be 1..={max}, got {}",
                self.garments_per_class
            ));
        }
        if !(0.0..=1.0).contains(&self.folded_share) {
            return bad(format!(
                "folded share must be in [0, 1], got {}",
                self.folded_share
            ));
        }
        for (what, v) in [("width", self.width_px), ("height", self.height_px)] {
            if !(32..=8192).contains(&v) {
                return bad(format!("{what} must be 32..=8192 px, got {v}"));
            }
        }
        Ok(())
    }
}

impl SynthConfig {
    /// The bytes [`generate`] writes, an upper bound: per sample the colour
    /// image and the depth image as incompressible PNGs
    /// ([`garm_io::space::png_size_bound`]) and 16 KiB for the annotation, plus
    /// 128 bytes per sample of `wardrobe.json`.
    pub fn estimated_bytes(&self) -> u64 {
        let (dw, dh) = depth::depth_size(self.width_px, self.height_px);
        let per_sample = garm_io::space::png_size_bound(self.width_px, self.height_px, 3)
            + garm_io::space::png_size_bound(dw, dh, 2)
            + (16 << 10)
            + 128;
        per_sample.saturating_mul(self.count as u64)
    }
}

/// Number of samples per class: one each (when `count >= 9`), the rest shared in
/// proportion to the inverse repeat factors by largest remainder (ties to the
/// lower class id).
pub fn class_quotas(count: usize) -> [usize; 9] {
    let mut q = [0usize; 9];
    let base = if count >= 9 { 1 } else { 0 };
    q.iter_mut().for_each(|v| *v = base);
    let rest = count - 9 * base;
    let w: Vec<f64> = REPEAT_FACTORS.iter().map(|&f| 1.0 / f64::from(f)).collect();
    let total: f64 = w.iter().sum();
    let exact: Vec<f64> = w.iter().map(|wi| rest as f64 * wi / total).collect();
    let mut given = 0;
    for (qi, e) in q.iter_mut().zip(&exact) {
        *qi += e.floor() as usize;
        given += e.floor() as usize;
    }
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&a, &b| {
        let ra = exact[a] - exact[a].floor();
        let rb = exact[b] - exact[b].floor();
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    for &c in order.iter().take(rest - given) {
        q[c] += 1;
    }
    q
}

/// Number of folded samples per class: `round(count * folded_share)` shared in
/// proportion to the class quotas by largest remainder (ties to the lower class
/// id); never more than a class's quota.
pub fn folded_quotas(quotas: &[usize; 9], folded_share: f64) -> [usize; 9] {
    let count: usize = quotas.iter().sum();
    let total = ((count as f64 * folded_share.clamp(0.0, 1.0)).round() as usize).min(count);
    let mut q = [0usize; 9];
    if count == 0 {
        return q;
    }
    let exact: Vec<f64> = quotas
        .iter()
        .map(|&n| total as f64 * n as f64 / count as f64)
        .collect();
    for (qi, e) in q.iter_mut().zip(&exact) {
        *qi = e.floor() as usize;
    }
    let given: usize = q.iter().sum();
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&a, &b| {
        let ra = exact[a] - exact[a].floor();
        let rb = exact[b] - exact[b].floor();
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    let mut missing = total.saturating_sub(given);
    for &c in order.iter().chain(order.iter()) {
        if missing == 0 {
            break;
        }
        if q[c] < quotas[c] {
            q[c] += 1;
            missing -= 1;
        }
    }
    q
}

/// The plan of a run: class, garment and shape of every sample, numbered.
pub fn plan(config: &SynthConfig) -> Vec<PlannedSample> {
    let quotas = class_quotas(config.count);
    let folded = folded_quotas(&quotas, config.folded_share);
    let mut items: Vec<(usize, Shape)> = Vec::with_capacity(config.count);
    for (g, &n) in quotas.iter().enumerate() {
        for k in 0..n {
            let shape = if k < folded[g] {
                Shape::Folded
            } else {
                [Shape::Flat, Shape::Wrinkled][(k - folded[g] + g) % 2]
            };
            items.push((g, shape));
        }
    }
    // Shuffle (Fisher-Yates) so classes are interleaved, then put the flat and
    // wrinkled samples first.
    let mut rng = ChaCha8Rng::from_seed(seed_bytes(config.seed, 0, b"garm-synth-plan\0"));
    for i in (1..items.len()).rev() {
        let j = rng.random_range(0..=i);
        items.swap(i, j);
    }
    items.sort_by_key(|(_, s)| *s == Shape::Folded);
    // The k-th sample of a class (number order) shows its garment k mod N.
    let n = config.garments_per_class.max(1);
    let mut seen = [0usize; 9];
    items
        .into_iter()
        .enumerate()
        .map(|(i, (garment_id, shape))| {
            let garment_index = seen[garment_id] % n;
            seen[garment_id] += 1;
            PlannedSample {
                number: i as u32 + 1,
                garment_id,
                garment_index,
                shape,
            }
        })
        .collect()
}

fn seed_bytes(seed: u64, number: u64, tag: &[u8; 16]) -> [u8; 32] {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&number.to_le_bytes());
    key[16..].copy_from_slice(tag);
    key
}

/// Draws one planned sample: a photo of the plan's garment of `wardrobe` (the
/// wardrobe of the config's seed, [`Wardrobe::new`]), everything else drawn from
/// the sample's own generator (a pure function of the config's seed and size,
/// the wardrobe and the plan).
pub fn render_sample(
    config: &SynthConfig,
    wardrobe: &Wardrobe,
    plan: &PlannedSample,
) -> SynthSample {
    let mut rng = ChaCha8Rng::from_seed(seed_bytes(
        config.seed,
        plan.number as u64,
        b"garm-synth-smpl\0",
    ));
    let front = rng.random::<f64>() >= BACK_SHARE;
    let scene = scene::build(
        wardrobe.garment(plan.garment_id, plan.garment_index),
        plan.shape,
        front,
        config.width_px,
        config.height_px,
        &mut rng,
    );
    let colour = render::render_colour(&scene, config.width_px, config.height_px, &mut rng);
    let depth = depth::render_depth(&scene, config.width_px, config.height_px, &mut rng);
    let points = scene.annotation();
    let type_first = rng.random::<f64>() < 0.4;
    let with_moves = plan.shape != Shape::Folded || rng.random::<f64>() < 0.5;
    let yaml = yaml::to_yaml(&yaml::Annotation {
        number: plan.number,
        facing: if front { "front" } else { "back" },
        shape: plan.shape.as_str(),
        garment: garm_taxonomy::GARMENT_NAMES[plan.garment_id],
        points: &points,
        type_first,
        with_moves,
    });
    SynthSample {
        plan: *plan,
        front,
        points,
        yaml,
        colour,
        depth,
    }
}

/// Encodes an image as PNG (deterministic: fixed compression and filter).
pub fn encode_png(
    bytes: &[u8],
    width: u32,
    height: u32,
    colour: ExtendedColorType,
    path: &Path,
) -> Result<Vec<u8>, SynthError> {
    let mut out = Vec::with_capacity(bytes.len() / 2);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(bytes, width, height, colour)
        .map_err(|source| SynthError::Encode {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(out)
}

/// Writes one file of the staged tree; none once Ctrl-C has arrived, so that the signal
/// thread's removal of the tree is not raced by new files.
fn write(path: &Path, bytes: &[u8]) -> Result<(), SynthError> {
    if garm_io::interrupt::interrupted() {
        return Err(SynthError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::Interrupted, "interrupted"),
        });
    }
    std::fs::write(path, bytes).map_err(|source| SynthError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn write_sample(s: &SynthSample, out_dir: &Path) -> Result<SynthRecord, SynthError> {
    let dir = out_dir.join(s.plan.shape.group());
    let (a, c, d) = yaml::file_names(s.plan.number);
    let c_path = dir.join(&c);
    let png = encode_png(
        s.colour.as_raw(),
        s.colour.width(),
        s.colour.height(),
        ExtendedColorType::Rgb8,
        &c_path,
    )?;
    write(&c_path, &png)?;
    let d_path = dir.join(&d);
    let mut ne = Vec::with_capacity(s.depth.as_raw().len() * 2);
    for v in s.depth.as_raw() {
        ne.extend_from_slice(&v.to_ne_bytes());
    }
    let png = encode_png(
        &ne,
        s.depth.width(),
        s.depth.height(),
        ExtendedColorType::L16,
        &d_path,
    )?;
    write(&d_path, &png)?;
    write(&dir.join(&a), s.yaml.as_bytes())?;
    Ok(SynthRecord {
        id: a.trim_end_matches(".yaml").to_string(),
        group: s.plan.shape.group(),
        garment_id: s.plan.garment_id,
        garment_instance: s.plan.garment_instance(),
        shape: s.plan.shape,
        facing: if s.front { "front" } else { "back" },
        landmarks: s
            .points
            .iter()
            .map(|(name, p)| DrawnLandmark {
                landmark_id: garm_taxonomy::landmark_id(name)
                    .expect("synthetic landmarks use canonical names"),
                x_px: p[0] as f32,
                y_px: p[1] as f32,
            })
            .collect(),
    })
}

fn write_wardrobe(path: &Path, file: &WardrobeFile) -> Result<(), SynthError> {
    let mut text = serde_json::to_string_pretty(file).map_err(|e| SynthError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    text.push('\n');
    let tmp = path.with_extension(format!("json.tmp-{}", std::process::id()));
    write(&tmp, text.as_bytes())?;
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        SynthError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// Generates `config.count` samples under `out_dir` (created if missing; refused
/// with [`SynthError::OutputNotEmpty`] if it already holds anything), in parallel
/// on the current rayon pool, with a progress bar on stderr if `progress`, and
/// writes `out_dir/wardrobe.json` ([`WardrobeFile`], through a temporary file
/// renamed into place).
pub fn generate(
    config: &SynthConfig,
    out_dir: &Path,
    progress: bool,
) -> Result<SynthSummary, SynthError> {
    config.validate()?;
    let start = Instant::now();
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SynthError::Io { path, source }
    };
    if out_dir.exists() {
        let mut entries = std::fs::read_dir(out_dir).map_err(io(out_dir))?;
        if entries.next().is_some() {
            return Err(SynthError::OutputNotEmpty {
                path: out_dir.to_path_buf(),
            });
        }
    }
    let planned = plan(config);
    let wardrobe = Wardrobe::new(config.seed, config.garments_per_class);
    for group in [GROUP_FLAT_AND_WRINKLED, GROUP_FOLDED] {
        let dir = out_dir.join(group);
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    }
    let bar = if progress {
        let bar = ProgressBar::new(planned.len() as u64);
        if let Ok(style) = ProgressStyle::with_template(
            "synth {bar:40} {pos}/{len} samples [{elapsed_precise} < {eta_precise}]",
        ) {
            bar.set_style(style);
        }
        bar
    } else {
        ProgressBar::hidden()
    };
    let records: Vec<SynthRecord> = planned
        .par_iter()
        .progress_with(bar.clone())
        .map(|p| write_sample(&render_sample(config, &wardrobe, p), out_dir))
        .collect::<Result<_, _>>()?;
    bar.finish_and_clear();

    let mut per_class = [0usize; 9];
    let mut per_shape = BTreeMap::new();
    let mut per_group = BTreeMap::new();
    let mut per_instance = BTreeMap::new();
    for r in &records {
        per_class[r.garment_id] += 1;
        *per_instance.entry(r.garment_instance.clone()).or_insert(0) += 1;
        *per_shape.entry(r.shape.as_str().to_string()).or_insert(0) += 1;
        *per_group.entry(r.group.to_string()).or_insert(0) += 1;
    }
    let file = WardrobeFile {
        garments_per_class: Some(config.garments_per_class),
        seed: Some(config.seed),
        photos: per_instance.clone(),
        samples: records
            .iter()
            .map(|r| (r.id.clone(), r.garment_instance.clone()))
            .collect(),
    };
    write_wardrobe(&out_dir.join(wardrobe::WARDROBE_FILE), &file)?;
    let elapsed_secs = start.elapsed().as_secs_f64();
    Ok(SynthSummary {
        per_class,
        garments_per_class: config.garments_per_class,
        per_instance,
        per_shape,
        per_group,
        samples_per_sec: records.len() as f64 / elapsed_secs.max(1e-9),
        samples: records,
        elapsed_secs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotas_follow_the_inverse_repeat_factors() {
        // 600 samples: 9 given one each, 591 shared by weights 1/f (sum 2.98333):
        // pants 591/2.98333 = 198.1 -> 198 + 1; bluse 591/8/2.98333 = 24.76 -> 24 or 25, + 1.
        let q = class_quotas(600);
        assert_eq!(q.iter().sum::<usize>(), 600);
        assert_eq!(q[0], 199);
        assert!(q[8] == 25 || q[8] == 26);
        assert!(q[0] > q[1] && q[1] > q[3] && q[3] > q[2] && q[6] > q[7]);
        // Nine samples: one of each class.
        assert_eq!(class_quotas(9), [1; 9]);
        assert_eq!(class_quotas(3).iter().sum::<usize>(), 3);
    }

    #[test]
    fn plan_numbers_flat_and_wrinkled_before_folded() {
        let cfg = SynthConfig {
            count: 40,
            ..SynthConfig::default()
        };
        let p = plan(&cfg);
        assert_eq!(p.len(), 40);
        let first_folded = p.iter().position(|s| s.shape == Shape::Folded).unwrap();
        assert!(p[first_folded..].iter().all(|s| s.shape == Shape::Folded));
        assert!(p.iter().enumerate().all(|(i, s)| s.number == i as u32 + 1));
        for shape in [Shape::Flat, Shape::Wrinkled, Shape::Folded] {
            assert!(p.iter().any(|s| s.shape == shape));
        }
        assert_eq!(plan(&cfg), p, "the plan is a pure function of the config");
    }

    #[test]
    fn invalid_configs_are_rejected() {
        let bad = SynthConfig {
            width_px: 8,
            ..SynthConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(SynthError::InvalidConfig { .. })
        ));
        let none = SynthConfig {
            count: 0,
            ..SynthConfig::default()
        };
        assert!(none.validate().is_err());
        for n in [0, wardrobe::MAX_GARMENTS_PER_CLASS + 1] {
            let cfg = SynthConfig {
                garments_per_class: n,
                ..SynthConfig::default()
            };
            let err = cfg.validate().unwrap_err().to_string();
            assert!(err.contains("garments per class must be 1..=1000"), "{err}");
        }
        for share in [-0.1, 1.5, f64::NAN] {
            let cfg = SynthConfig {
                folded_share: share,
                ..SynthConfig::default()
            };
            let err = cfg.validate().unwrap_err().to_string();
            assert!(err.contains("folded share must be in [0, 1]"), "{err}");
        }
        assert!(SynthConfig::default().validate().is_ok());
    }

    #[test]
    fn the_ctu_size_gets_the_ctu_shape_mix_and_unchanged_class_quotas() {
        let cfg = SynthConfig {
            count: 3330,
            ..SynthConfig::default()
        };
        let p = plan(&cfg);
        let folded = p.iter().filter(|s| s.shape == Shape::Folded).count();
        assert_eq!((p.len() - folded, folded), (2050, 1280));
        let mut per_class = [0usize; 9];
        let mut per_garment = BTreeMap::new();
        for s in &p {
            per_class[s.garment_id] += 1;
            assert!(s.garment_index < 4);
            *per_garment.entry(s.garment_instance()).or_insert(0usize) += 1;
        }
        assert_eq!(per_class, class_quotas(3330));
        // Every one of the 36 garments is photographed, about evenly within a class.
        assert_eq!(per_garment.len(), 36);
        for (c, name) in garm_taxonomy::GARMENT_NAMES.iter().enumerate() {
            for k in 1..=4 {
                let n = per_garment[&format!("{name}-{k:02}")];
                assert!(n.abs_diff(per_class[c] / 4) <= 1, "{name}-{k:02}: {n}");
            }
        }
        // Both extremes of the share.
        for (share, want) in [(0.0, 0), (1.0, 3330)] {
            let cfg = SynthConfig {
                count: 3330,
                folded_share: share,
                ..SynthConfig::default()
            };
            let got = plan(&cfg)
                .iter()
                .filter(|s| s.shape == Shape::Folded)
                .count();
            assert_eq!(got, want, "share {share}");
        }
    }

    /// Mean colour of the pixels inside `poly` shrunk by half towards its centroid.
    fn mean_inside(img: &RgbImage, poly: &[[f64; 2]]) -> [f64; 3] {
        let n = poly.len() as f64;
        let c = [
            poly.iter().map(|p| p[0]).sum::<f64>() / n,
            poly.iter().map(|p| p[1]).sum::<f64>() / n,
        ];
        let inner: Vec<[f64; 2]> = poly
            .iter()
            .map(|p| [c[0] + 0.5 * (p[0] - c[0]), c[1] + 0.5 * (p[1] - c[1])])
            .collect();
        let (mut sum, mut count) = ([0.0f64; 3], 0.0);
        for (x, y, px) in img.enumerate_pixels() {
            if shapes::point_in_polygon([x as f64 + 0.5, y as f64 + 0.5], &inner) {
                for (s, v) in sum.iter_mut().zip(px.0) {
                    *s += v as f64;
                }
                count += 1.0;
            }
        }
        assert!(count > 50.0, "only {count} pixels inside");
        sum.map(|v| v / count)
    }

    fn point(s: &SynthSample, name: &str) -> [f64; 2] {
        s.points.iter().find(|(n, _)| *n == name).unwrap().1
    }

    fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
        (a[0] - b[0]).hypot(a[1] - b[1])
    }

    #[test]
    fn a_garment_keeps_its_colour_and_proportions_across_its_photos() {
        let cfg = SynthConfig {
            count: 100,
            seed: 8,
            width_px: 160,
            height_px: 128,
            ..SynthConfig::default()
        };
        let wardrobe = Wardrobe::new(cfg.seed, 4);
        let photo = |garment_id: usize, garment_index: usize, number: u32| {
            let plan = PlannedSample {
                number,
                garment_id,
                garment_index,
                shape: Shape::Flat,
            };
            render_sample(&cfg, &wardrobe, &plan)
        };
        // Towels: four garments, three photos each, in different poses and light.
        let mut means: Vec<Vec<[f64; 3]>> = Vec::new();
        let mut aspects: Vec<Vec<f64>> = Vec::new();
        for k in 0..4 {
            let mut m = Vec::new();
            let mut a = Vec::new();
            for j in 0..3 {
                let s = photo(6, k, 1 + 10 * k as u32 + j);
                let corners: Vec<[f64; 2]> = s.points.iter().map(|(_, p)| *p).collect();
                m.push(mean_inside(&s.colour, &corners));
                a.push(
                    distance(point(&s, "bottom-left"), point(&s, "bottom-right"))
                        / distance(point(&s, "bottom-right"), point(&s, "top-right")),
                );
            }
            means.push(m);
            aspects.push(a);
        }
        let centre = |m: &[[f64; 3]]| -> [f64; 3] {
            let n = m.len() as f64;
            [0usize, 1, 2].map(|k| m.iter().map(|v| v[k]).sum::<f64>() / n)
        };
        let centres: Vec<[f64; 3]> = means.iter().map(|m| centre(m)).collect();
        let dist3 = |a: &[f64; 3], b: &[f64; 3]| -> f64 {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        for (k, m) in means.iter().enumerate() {
            for (j, v) in m.iter().enumerate() {
                // Each photo is nearest to its own garment's mean colour.
                let nearest = (0..4)
                    .min_by(|&a, &b| dist3(v, &centres[a]).total_cmp(&dist3(v, &centres[b])))
                    .unwrap();
                assert_eq!(nearest, k, "towel {k} photo {j}: {v:?} vs {centres:?}");
            }
            let (lo, hi) = aspects[k]
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(l, h), &a| (l.min(a), h.max(a)));
            assert!(hi / lo < 1.03, "towel {k} aspect ratios {:?}", aspects[k]);
        }
        // Pants: waist width over waist-to-crotch height, whatever the leg spread.
        for k in 0..2 {
            let ratios: Vec<f64> = (0..3)
                .map(|j| {
                    let s = photo(0, k, 50 + 10 * k as u32 + j);
                    let (tl, tr) = (point(&s, "top-left"), point(&s, "top-right"));
                    let mid = [(tl[0] + tr[0]) / 2.0, (tl[1] + tr[1]) / 2.0];
                    distance(tl, tr) / distance(mid, point(&s, "crotch"))
                })
                .collect();
            let (lo, hi) = ratios
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(l, h), &a| (l.min(a), h.max(a)));
            assert!(hi / lo < 1.05, "pants {k} ratios {ratios:?}");
        }
    }

    #[test]
    fn generate_writes_the_ctu_layout_deterministically() {
        let cfg = SynthConfig {
            count: 12,
            seed: 5,
            width_px: 96,
            height_px: 80,
            garments_per_class: 2,
            ..SynthConfig::default()
        };
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let in_pool = |threads: usize, dir: &Path| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| generate(&cfg, dir, false))
                .unwrap()
        };
        let sa = in_pool(2, a.path());
        let sb = in_pool(1, b.path());
        assert_eq!(sa.samples, sb.samples);
        let wa = std::fs::read(a.path().join(wardrobe::WARDROBE_FILE)).unwrap();
        let wb = std::fs::read(b.path().join(wardrobe::WARDROBE_FILE)).unwrap();
        assert!(wa == wb, "wardrobe.json differs between 1 and 2 threads");
        let file: WardrobeFile = serde_json::from_slice(&wa).unwrap();
        assert_eq!(file.garments_per_class, Some(2));
        assert_eq!(file.samples.len(), 12);
        for r in &sa.samples {
            assert_eq!(file.samples[&r.id], r.garment_instance);
            let class = garm_taxonomy::GARMENT_NAMES[r.garment_id];
            assert!(
                r.garment_instance == format!("{class}-01")
                    || r.garment_instance == format!("{class}-02"),
                "{} shows {}",
                r.id,
                r.garment_instance
            );
        }
        assert_eq!(sa.per_class.iter().sum::<usize>(), 12);
        assert!(sa.per_class.iter().all(|&n| n >= 1));
        for r in &sa.samples {
            let n = &r.id[4..];
            for f in [
                format!("cloA{n}.yaml"),
                format!("cloC{n}.png"),
                format!("cloD{n}.png"),
            ] {
                let x = std::fs::read(a.path().join(r.group).join(&f)).unwrap();
                let y = std::fs::read(b.path().join(r.group).join(&f)).unwrap();
                assert!(x == y, "{f} differs between 1 and 2 threads");
            }
            let img = image::open(a.path().join(r.group).join(format!("cloC{n}.png"))).unwrap();
            assert_eq!((img.width(), img.height()), (96, 80));
            assert!(matches!(img, image::DynamicImage::ImageRgb8(_)));
            let d = image::open(a.path().join(r.group).join(format!("cloD{n}.png"))).unwrap();
            assert!(matches!(d, image::DynamicImage::ImageLuma16(_)));
        }
        // A second run into a non-empty folder is refused.
        assert!(matches!(
            generate(&cfg, a.path(), false),
            Err(SynthError::OutputNotEmpty { .. })
        ));
    }

    #[test]
    fn yaml_parses_back_to_the_recorded_landmarks() {
        let cfg = SynthConfig {
            count: 9,
            seed: 1,
            width_px: 128,
            height_px: 96,
            ..SynthConfig::default()
        };
        let wardrobe = Wardrobe::new(cfg.seed, cfg.garments_per_class);
        for p in plan(&cfg) {
            let s = render_sample(&cfg, &wardrobe, &p);
            let v: serde_norway::Value = serde_norway::from_str(&s.yaml).unwrap();
            let names = v["node_names"].as_sequence().unwrap();
            let poly = v["poly_c"].as_sequence().unwrap();
            assert_eq!(names.len(), s.points.len());
            for ((name, p), (n, q)) in s.points.iter().zip(names.iter().zip(poly)) {
                let raw = n[0].as_str().unwrap();
                assert_eq!(garm_taxonomy::normalise_landmark_name(raw), Some(*name));
                assert_eq!(q[0].as_f64().unwrap(), p[0]);
                assert_eq!(q[1].as_f64().unwrap(), p[1]);
            }
            assert_eq!(
                v["type"].as_str().unwrap(),
                garm_taxonomy::GARMENT_NAMES[p.garment_id]
            );
        }
    }
}
