//! `garm-data import --coco FILE --images DIR`: a COCO keypoints file (CVAT, Label Studio,
//! the aRTF clothes set, `garm-data export --format coco`) into a bundle whose taxonomy
//! is the file's categories and keypoints (`classes.rs`).
//!
//! One garment per image, as GarmNet sees it: an image with several annotations is refused
//! by name, or gives its largest (`--largest`). Keypoint visibility 0 is an absent point,
//! 1 and 2 present ones, and the flag is kept in the bundle. Each problem is an error that
//! names the file and the annotation; `--skip-invalid` leaves the sample out and lists it
//! in `import-report.json`.

pub mod classes;
pub mod format;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

use indicatif::ParallelProgressIterator;
use rayon::prelude::*;

use crate::bundle::{self, BundleKind, BundleWriter, OutputKind};
use crate::error::DataError;
use crate::import::{ImportReport, RESIZE_FILTER, SkippedFile, handle, progress_bar};
use crate::sample::{Facing, LandmarkPoint, SampleRecord, Shape, box_of};
use classes::{CocoClasses, classes_of};
use format::{CocoInput, CocoInputAnnotation, CocoInputImage};

/// The `group` of every sample a COCO import writes (CTU's are `FlatAndWrinkled` and
/// `Folded`).
pub const COCO_GROUP: &str = "coco";

/// What to do with an image that has several annotations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeveralGarments {
    /// Refuse it, naming the image and its annotations.
    #[default]
    Refuse,
    /// Take the annotation with the largest box (ties: the lowest annotation id).
    Largest,
}

/// Options of a COCO import.
#[derive(Debug, Clone)]
pub struct CocoImportConfig {
    /// The COCO keypoints file.
    pub coco_file: PathBuf,
    /// The folder `images[].file_name` is relative to.
    pub images_dir: PathBuf,
    /// The bundle to write.
    pub out_dir: PathBuf,
    /// Side of the square bundle images in pixels.
    pub size_px: u32,
    /// A JSON list of keypoint-name pairs (`[["l_wrist", "r_wrist"]]`) that swap when an
    /// image is mirrored; without it, twins come from the names.
    pub flip_pairs: Option<PathBuf>,
    /// Images with several annotations.
    pub several: SeveralGarments,
    /// Skip invalid samples (and list them) instead of failing.
    pub skip_invalid: bool,
    /// Replace an existing bundle.
    pub force: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

/// One image to import: its entry, the annotation taken and the sample made of it.
struct Planned<'a> {
    image: &'a CocoInputImage,
    annotation: &'a CocoInputAnnotation,
    sample: SampleRecord,
}

/// Imports a COCO keypoints file into a new bundle; returns the report also written to
/// `import-report.json`.
pub fn import_coco(config: &CocoImportConfig) -> Result<ImportReport, DataError> {
    if !(1..=bundle::MAX_SIZE_PX).contains(&config.size_px) {
        return Err(DataError::InvalidParameter {
            what: "size",
            reason: format!(
                "must be 1..={} pixels, got {}",
                bundle::MAX_SIZE_PX,
                config.size_px
            ),
        });
    }
    let inputs = [config.coco_file.as_path(), config.images_dir.as_path()];
    bundle::check_output(
        &config.out_dir,
        config.force,
        &inputs,
        OutputKind::ImportedBundle,
    )?;
    let file = &config.coco_file;
    let input: CocoInput = read_json_file(file)?;
    let pairs = match &config.flip_pairs {
        Some(path) => Some(read_json_file::<Vec<(String, String)>>(path)?),
        None => None,
    };
    let name = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.trim().is_empty() && s.trim() == s)
        .unwrap_or_else(|| "coco".to_string());
    let classes =
        classes_of(&input, &name, pairs.as_deref()).map_err(|reason| coco(reason, file))?;
    check_ids(&input, &classes, file)?;

    let mut skipped = Vec::new();
    let mut planned = Vec::new();
    for (image, annotations) in annotations_by_image(&input) {
        let plan = choose(image, &annotations, config.several)
            .and_then(|a| sample_of(image, a, &classes).map(|s| (a, s)));
        match plan {
            Ok((annotation, sample)) => planned.push(Planned {
                image,
                annotation,
                sample,
            }),
            Err(reason) => handle(coco(reason, file), file, config.skip_invalid, &mut skipped)?,
        }
    }
    unique_ids(&mut planned);

    let writer = BundleWriter::create(
        &config.out_dir,
        config.force,
        &inputs,
        OutputKind::ImportedBundle,
    )?;
    let images_dir = writer.images_dir();
    let bar = progress_bar(planned.len() as u64, config.progress, "import");
    let written: Vec<Result<(u32, u32), DataError>> = planned
        .par_iter()
        .progress_with(bar.clone())
        .map(|p| resize_into(p, config, &images_dir))
        .collect();
    bar.finish_and_clear();
    let mut samples = Vec::with_capacity(planned.len());
    for (p, result) in planned.into_iter().zip(written) {
        match result {
            Ok((w, h)) => samples.push(SampleRecord {
                source_width_px: w,
                source_height_px: h,
                ..p.sample
            }),
            Err(e) => handle(e, file, config.skip_invalid, &mut skipped)?,
        }
    }
    if samples.is_empty() {
        return Err(DataError::NoValidSamples {
            skipped: skipped.len(),
            path: file.clone(),
        });
    }
    samples.sort_by(|a, b| a.id.cmp(&b.id));
    bundle::write_samples(
        writer.dir(),
        &samples,
        BundleKind::Imported,
        config.size_px,
        &classes.taxonomy,
    )?;
    let report = report_of(config, &classes, input.images.len(), &samples, skipped);
    bundle::write_json(&writer.dir().join(bundle::IMPORT_REPORT_FILE), &report)?;
    writer.finish()?;
    Ok(report)
}

/// A COCO error naming the file.
fn coco(reason: String, path: &Path) -> DataError {
    DataError::InvalidCoco {
        reason,
        path: path.to_path_buf(),
    }
}

fn read_json_file<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, DataError> {
    // 4 GiB: far beyond any annotation file, short of an endless input.
    let text = garm_io::read::read_text_bounded(path, garm_io::read::METADATA_LIMIT_BYTES * 64)
        .map_err(|e| DataError::io("read", path, e))?;
    serde_json::from_str(&text).map_err(|e| coco(format!("not the expected json ({e})"), path))
}

/// Ids that must be unique are, and every annotation's image and category exist: the
/// errors that concern the whole file (no `--skip-invalid` for them).
fn check_ids(input: &CocoInput, classes: &CocoClasses, file: &Path) -> Result<(), DataError> {
    let mut images = HashSet::new();
    for image in &input.images {
        if !images.insert(image.id) {
            return Err(coco(format!("image id {} is listed twice", image.id), file));
        }
    }
    let mut annotations = HashSet::new();
    for a in &input.annotations {
        if !annotations.insert(a.id) {
            return Err(coco(
                format!("annotation id {} is listed twice", a.id),
                file,
            ));
        }
        if !images.contains(&a.image_id) {
            return Err(coco(
                format!(
                    "annotation {}: image_id {} is not in images",
                    a.id, a.image_id
                ),
                file,
            ));
        }
        if classes.category(a.category_id).is_none() {
            return Err(coco(
                format!(
                    "annotation {}: category_id {} is not in categories",
                    a.id, a.category_id
                ),
                file,
            ));
        }
    }
    Ok(())
}

/// Every image (file order) with its annotations (file order).
fn annotations_by_image(input: &CocoInput) -> Vec<(&CocoInputImage, Vec<&CocoInputAnnotation>)> {
    let mut by_image: HashMap<u64, Vec<&CocoInputAnnotation>> = HashMap::new();
    for a in &input.annotations {
        by_image.entry(a.image_id).or_default().push(a);
    }
    input
        .images
        .iter()
        .map(|im| (im, by_image.remove(&im.id).unwrap_or_default()))
        .collect()
}

/// The one annotation of `image`; with [`SeveralGarments::Largest`] the one of largest box.
fn choose<'a>(
    image: &CocoInputImage,
    annotations: &[&'a CocoInputAnnotation],
    several: SeveralGarments,
) -> Result<&'a CocoInputAnnotation, String> {
    match (annotations, several) {
        ([], _) => Err(format!(
            "image {} ({}) has no annotation",
            image.id, image.file_name
        )),
        ([one], _) => Ok(one),
        (many, SeveralGarments::Refuse) => Err(format!(
            "image {} ({}) has {} annotations (ids {}): GarmNet sees one garment per image; \
             pass --largest to take the largest",
            image.id,
            image.file_name,
            many.len(),
            many.iter()
                .map(|a| a.id.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )),
        (many, SeveralGarments::Largest) => {
            let area = |a: &CocoInputAnnotation| match a.bbox.as_deref() {
                Some([_, _, w, h]) if w.is_finite() && h.is_finite() => w * h,
                _ => 0.0,
            };
            Ok(many
                .iter()
                .copied()
                .max_by(|a, b| area(a).total_cmp(&area(b)).then(b.id.cmp(&a.id)))
                .expect("two or more"))
        }
    }
}

/// The sample of annotation `a` (source pixels; the image's size is filled in once
/// decoded). Errors name the annotation.
fn sample_of(
    image: &CocoInputImage,
    a: &CocoInputAnnotation,
    classes: &CocoClasses,
) -> Result<SampleRecord, String> {
    let bad = |what: String| format!("annotation {} (image {}): {what}", a.id, image.file_name);
    let (garment_id, slots) = classes
        .category(a.category_id)
        .expect("check_ids has checked the category");
    let keypoints = a.keypoints.as_deref().unwrap_or(&[]);
    if keypoints.len() != 3 * slots.len() {
        return Err(bad(format!(
            "keypoints has {} values, its category has {} keypoints ({} values)",
            keypoints.len(),
            slots.len(),
            3 * slots.len()
        )));
    }
    let mut landmarks = Vec::new();
    for (k, (triple, &landmark_id)) in keypoints.chunks(3).zip(slots).enumerate() {
        let [x, y, v] = [triple[0], triple[1], triple[2]];
        if v == 0.0 {
            continue;
        }
        if v != 1.0 && v != 2.0 {
            return Err(bad(format!(
                "keypoint {k} has visibility {v} (COCO's are 0, 1 and 2)"
            )));
        }
        if !(x.is_finite() && y.is_finite()) {
            return Err(bad(format!("keypoint {k} is at the non-finite ({x}, {y})")));
        }
        landmarks.push(LandmarkPoint {
            landmark_id,
            x_px: x as f32,
            y_px: y as f32,
            visibility: Some(v as u8),
        });
    }
    if landmarks.is_empty() {
        return Err(bad(
            "no keypoint is labelled (every visibility is 0)".to_string()
        ));
    }
    let box_px = match a.bbox.as_deref() {
        None => box_of(&landmarks).expect("at least one point"),
        Some(&[x, y, w, h])
            if [x, y, w, h].iter().all(|v| v.is_finite()) && w >= 0.0 && h >= 0.0 =>
        {
            [x as f32, y as f32, (x + w) as f32, (y + h) as f32]
        }
        Some(other) => {
            return Err(bad(format!(
                "bbox {other:?} is not [x, y, width, height] with finite values and sizes >= 0"
            )));
        }
    };
    let file = Path::new(&image.file_name);
    let relative = !image.file_name.is_empty()
        && file
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_)));
    if !relative {
        return Err(bad(format!(
            "file_name {:?} is not a relative path inside --images",
            image.file_name
        )));
    }
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(SampleRecord {
        id: sanitise(&stem),
        group: COCO_GROUP.to_string(),
        shape: Shape::Unknown,
        facing: Facing::Unknown,
        garment_id,
        image: String::new(),
        source_image: image.file_name.clone(),
        source_width_px: image.width.unwrap_or(0),
        source_height_px: image.height.unwrap_or(0),
        box_px,
        landmarks,
        source_id: None,
        copy: None,
        flipped: None,
        garment_instance: None,
    })
}

/// A sample id from a file stem: letters, digits, `-`, `_` and `.` kept, anything else
/// `_` (ids name the bundle's image files).
fn sanitise(stem: &str) -> String {
    let id: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if id.is_empty() || id.starts_with('.') {
        format!("img{id}")
    } else {
        id
    }
}

/// Makes the ids unique (stems can repeat across folders: `a/x.jpg`, `b/x.jpg`): a
/// repeated id gets `-` and the COCO image id; then sets each sample's bundle image path.
fn unique_ids(planned: &mut [Planned<'_>]) {
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    for p in planned.iter() {
        *count.entry(p.sample.id.clone()).or_default() += 1;
    }
    for p in planned.iter_mut() {
        if count[&p.sample.id] > 1 {
            p.sample.id = format!("{}-{}", p.sample.id, p.image.id);
        }
        p.sample.image = format!("{}/{}.png", bundle::IMAGES_DIR, p.sample.id);
    }
}

/// Decodes the image, checks its size against the file's `width`/`height` (where given)
/// and writes it resized; returns its size.
fn resize_into(
    p: &Planned<'_>,
    config: &CocoImportConfig,
    images_dir: &Path,
) -> Result<(u32, u32), DataError> {
    let path = config.images_dir.join(&p.image.file_name);
    let bad = |reason: String| {
        coco(
            format!(
                "annotation {} (image {}): {reason}",
                p.annotation.id, p.image.file_name
            ),
            &config.coco_file,
        )
    };
    if !path.is_file() {
        return Err(bad(format!("the image file {} is missing", path.display())));
    }
    let img = bundle::load_rgb(&path).map_err(|e| bad(e.to_string()))?;
    let (w, h) = img.dimensions();
    for (what, given, found) in [("width", p.image.width, w), ("height", p.image.height, h)] {
        if given.is_some_and(|g| g != found) {
            return Err(bad(format!(
                "the file gives {what} {} but {} has {found}",
                given.unwrap_or(0),
                path.display()
            )));
        }
    }
    let small = image::imageops::resize(&img, config.size_px, config.size_px, RESIZE_FILTER);
    bundle::save_png(&small, &images_dir.join(format!("{}.png", p.sample.id)))?;
    Ok((w, h))
}

fn report_of(
    config: &CocoImportConfig,
    classes: &CocoClasses,
    images_found: usize,
    samples: &[SampleRecord],
    skipped: Vec<SkippedFile>,
) -> ImportReport {
    let taxonomy = &classes.taxonomy;
    let mut per_class: BTreeMap<String, usize> = taxonomy
        .garment_names()
        .iter()
        .map(|n| (n.to_string(), 0))
        .collect();
    for s in samples {
        *per_class
            .entry(s.garment_name(taxonomy).to_string())
            .or_default() += 1;
    }
    ImportReport {
        source: config.coco_file.clone(),
        image_size_px: config.size_px,
        annotations_found: images_found,
        samples: samples.len(),
        per_class,
        per_shape: BTreeMap::from([(Shape::Unknown.as_str().to_string(), samples.len())]),
        per_group: BTreeMap::from([(COCO_GROUP.to_string(), samples.len())]),
        skipped,
        garment_instances: 0,
    }
}
