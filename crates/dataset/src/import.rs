//! `garm-data import`: a CTU tree (real or synthetic) into a dataset bundle.
//!
//! Two parallel passes over the annotations, both reporting problems in the
//! sorted order of the files so that the error (or the skip list) does not
//! depend on the thread count: first parse and validate every YAML (cheap; the
//! image size comes from the PNG header), then decode, resize and encode the
//! colour images. Without `skip_invalid` the first problem aborts the import and
//! nothing is left on disk; with it the sample is skipped and listed in
//! `import-report.json`. The source tree is only read.
//!
//! A `wardrobe.json` at the root of the tree (written by `garm-data synth`; the
//! real CTU set has none) gives each sample its `garment_instance`; samples it
//! does not list, and every sample without the file, get null. A malformed file,
//! an id that is not in the tree or an empty instance name is an error naming
//! the file (never skipped).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use garm_taxonomy::Taxonomy;
use image::imageops::FilterType;
use indicatif::{ParallelProgressIterator, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::bundle::WARDROBE_FILE;
use crate::bundle::{self, BundleKind, BundleWriter, OutputKind};
use crate::ctu::{self, Annotation, AnnotationFile};
use crate::error::DataError;
use crate::sample::{SampleRecord, Shape, box_of};
use garm_synth::wardrobe::WardrobeFile;

/// The resampling filter of the bundle images: Catmull-Rom (bicubic), whose
/// support `image` widens with the scale factor so that downscaling averages
/// all source pixels instead of aliasing.
pub const RESIZE_FILTER: FilterType = FilterType::CatmullRom;

pub use crate::bundle::MAX_SIZE_PX;

/// Options of an import.
#[derive(Debug, Clone)]
pub struct ImportConfig {
    /// The CTU tree or flat folder of `cloA*.yaml` files.
    pub ctu_dir: PathBuf,
    /// The bundle to write.
    pub out_dir: PathBuf,
    /// Side of the square bundle images in pixels (the paper uses 224).
    pub size_px: u32,
    /// Skip invalid samples (and list them) instead of failing.
    pub skip_invalid: bool,
    /// Replace an existing bundle.
    pub force: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

/// A sample left out by `--skip-invalid`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkippedFile {
    /// The annotation file.
    pub file: PathBuf,
    /// The whole error chain.
    pub reason: String,
}

/// The content of `import-report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportReport {
    /// The CTU directory as given.
    pub source: PathBuf,
    /// Side of the bundle images in pixels.
    pub image_size_px: u32,
    /// Annotation files found.
    pub annotations_found: usize,
    /// Samples written.
    pub samples: usize,
    /// Samples per garment class (all nine, canonical names).
    pub per_class: BTreeMap<String, usize>,
    /// Samples per shape.
    pub per_shape: BTreeMap<String, usize>,
    /// Samples per CTU group.
    pub per_group: BTreeMap<String, usize>,
    /// Skipped files with their reasons, in path order.
    pub skipped: Vec<SkippedFile>,
    /// Distinct garment instances among the samples written (0 without
    /// `wardrobe.json`).
    #[serde(default)]
    pub garment_instances: usize,
}

/// Imports a CTU tree into a new bundle; returns the report also written to
/// `import-report.json`.
pub fn import_ctu(config: &ImportConfig) -> Result<ImportReport, DataError> {
    if !(1..=MAX_SIZE_PX).contains(&config.size_px) {
        return Err(DataError::InvalidParameter {
            what: "size",
            reason: format!("must be 1..={MAX_SIZE_PX} pixels, got {}", config.size_px),
        });
    }
    bundle::check_output(
        &config.out_dir,
        config.force,
        &[&config.ctu_dir],
        OutputKind::ImportedBundle,
    )?;
    let files = ctu::discover(&config.ctu_dir)?;
    let wardrobe = read_wardrobe(&config.ctu_dir, &files)?;
    let mut skipped = Vec::new();

    // Duplicate ids: the later file (in path order) is the invalid one.
    let duplicates = ctu::duplicate_ids(&files);
    let mut is_duplicate = vec![false; files.len()];
    for (index, first) in duplicates {
        let f = &files[index];
        let err = DataError::DuplicateId {
            id: f.id.clone(),
            first,
            path: f.path.clone(),
        };
        handle(err, &f.path, config.skip_invalid, &mut skipped)?;
        is_duplicate[index] = true;
    }
    let files: Vec<&AnnotationFile> = files
        .iter()
        .zip(&is_duplicate)
        .filter(|(_, dup)| !**dup)
        .map(|(f, _)| f)
        .collect();

    // Pass 1: parse and validate.
    let parsed: Vec<Result<Annotation, DataError>> =
        files.par_iter().map(|f| ctu::load_annotation(f)).collect();
    let mut annotations = Vec::with_capacity(parsed.len());
    for (f, result) in files.iter().zip(parsed) {
        match result {
            Ok(a) => annotations.push(a),
            Err(e) => handle(e, &f.path, config.skip_invalid, &mut skipped)?,
        }
    }

    // Pass 2: decode, resize, encode into the temporary bundle.
    let writer = BundleWriter::create(
        &config.out_dir,
        config.force,
        &[&config.ctu_dir],
        OutputKind::ImportedBundle,
    )?;
    let images_dir = writer.images_dir();
    let bar = progress_bar(annotations.len() as u64, config.progress, "import");
    let written: Vec<Result<(), DataError>> = annotations
        .par_iter()
        .progress_with(bar.clone())
        .map(|a| resize_into(a, config.size_px, &images_dir))
        .collect();
    bar.finish_and_clear();
    let mut samples = Vec::with_capacity(annotations.len());
    for (a, result) in annotations.iter().zip(written) {
        match result {
            Ok(()) => {
                let mut record = record_of(a, &config.ctu_dir);
                record.garment_instance = wardrobe.as_ref().and_then(|w| w.get(&a.id).cloned());
                samples.push(record);
            }
            Err(e) => handle(e, &a.path, config.skip_invalid, &mut skipped)?,
        }
    }
    if samples.is_empty() {
        return Err(DataError::NoValidSamples {
            skipped: skipped.len(),
            path: config.ctu_dir.clone(),
        });
    }
    samples.sort_by(|a, b| a.id.cmp(&b.id));
    check_instances(&samples, &config.ctu_dir.join(WARDROBE_FILE))?;
    skipped.sort_by(|a: &SkippedFile, b| a.file.cmp(&b.file));

    bundle::write_samples(
        writer.dir(),
        &samples,
        BundleKind::Imported,
        config.size_px,
        &Taxonomy::ctu(),
    )?;
    let report = report_of(
        config,
        files.len() + is_duplicate.iter().filter(|d| **d).count(),
        &samples,
        skipped,
    );
    bundle::write_json(&writer.dir().join(bundle::IMPORT_REPORT_FILE), &report)?;
    writer.finish()?;
    Ok(report)
}

/// The sample id -> garment instance map of `ctu_dir/wardrobe.json`, checked
/// against the tree's annotation files; `None` when the file does not exist.
pub fn read_wardrobe(
    ctu_dir: &Path,
    files: &[AnnotationFile],
) -> Result<Option<BTreeMap<String, String>>, DataError> {
    let path = ctu_dir.join(WARDROBE_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let file: WardrobeFile = bundle::read_json(&path)?;
    let ids: std::collections::BTreeSet<&str> = files.iter().map(|f| f.id.as_str()).collect();
    for (id, instance) in &file.samples {
        if !ids.contains(id.as_str()) {
            return Err(DataError::InvalidWardrobe {
                reason: format!("sample {id} is not in the tree"),
                path,
            });
        }
        if instance.trim().is_empty() {
            return Err(DataError::InvalidWardrobe {
                reason: format!("sample {id} has an empty garment instance"),
                path,
            });
        }
    }
    check_photo_counts(&file, &path)?;
    Ok(Some(file.samples))
}

/// `photos` (when the file has it, as synth writes it) must count, for every garment
/// instance, exactly the samples the file maps to it: a count that disagrees means the
/// tree and its wardrobe were edited apart.
fn check_photo_counts(file: &WardrobeFile, path: &Path) -> Result<(), DataError> {
    if file.photos.is_empty() {
        return Ok(());
    }
    let mut counted: BTreeMap<&str, usize> = BTreeMap::new();
    for instance in file.samples.values() {
        *counted.entry(instance.as_str()).or_insert(0) += 1;
    }
    let instances: std::collections::BTreeSet<&str> = counted
        .keys()
        .copied()
        .chain(file.photos.keys().map(String::as_str))
        .collect();
    for instance in instances {
        let listed = counted.get(instance).copied().unwrap_or(0);
        let promised = file.photos.get(instance).copied().unwrap_or(0);
        if listed != promised {
            return Err(DataError::InvalidWardrobe {
                reason: format!(
                    "garment instance {instance} has {promised} photos in `photos` but \
                     {listed} samples in `samples`"
                ),
                path: path.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Checks the wardrobe against what it describes: a garment instance is one physical
/// garment, so all its photos must be of one class (`path` names `wardrobe.json`).
fn check_instances(samples: &[SampleRecord], path: &Path) -> Result<(), DataError> {
    let mut first: BTreeMap<&str, &SampleRecord> = BTreeMap::new();
    for s in samples {
        let Some(instance) = s.garment_instance.as_deref() else {
            continue;
        };
        let seen = *first.entry(instance).or_insert(s);
        if seen.garment_id != s.garment_id {
            return Err(DataError::InvalidWardrobe {
                reason: format!(
                    "garment instance {instance} is a {} in {} and a {} in {}",
                    seen.garment_name(&Taxonomy::ctu()),
                    seen.id,
                    s.garment_name(&Taxonomy::ctu()),
                    s.id
                ),
                path: path.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// A progress bar on stderr (hidden when `visible` is false or stderr is not a terminal).
pub fn progress_bar(len: u64, visible: bool, label: &str) -> ProgressBar {
    if !visible {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template(
        "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, eta {eta})",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_prefix(label.to_string());
    bar
}

/// Fails with `err`, or records it as skipped.
pub(crate) fn handle(
    err: DataError,
    file: &Path,
    skip_invalid: bool,
    skipped: &mut Vec<SkippedFile>,
) -> Result<(), DataError> {
    if !skip_invalid {
        return Err(err);
    }
    skipped.push(SkippedFile {
        file: file.to_path_buf(),
        reason: error_chain(&err),
    });
    Ok(())
}

/// An error and all its sources, joined by `: `.
pub fn error_chain(err: &dyn std::error::Error) -> String {
    let mut out = err.to_string();
    let mut source = err.source();
    while let Some(s) = source {
        out.push_str(": ");
        out.push_str(&s.to_string());
        source = s.source();
    }
    out
}

fn resize_into(a: &Annotation, size_px: u32, images_dir: &Path) -> Result<(), DataError> {
    let img = bundle::load_rgb(&a.color_image)?;
    if img.dimensions() != (a.width_px, a.height_px) {
        return Err(DataError::InvalidBundle {
            reason: format!(
                "decoded size {:?} differs from the header's {:?}",
                img.dimensions(),
                (a.width_px, a.height_px)
            ),
            path: a.color_image.clone(),
        });
    }
    let small = image::imageops::resize(&img, size_px, size_px, RESIZE_FILTER);
    bundle::save_png(&small, &images_dir.join(format!("{}.png", a.id)))
}

fn record_of(a: &Annotation, ctu_dir: &Path) -> SampleRecord {
    let source_image = a
        .color_image
        .strip_prefix(ctu_dir)
        .unwrap_or(&a.color_image)
        .to_string_lossy()
        .replace('\\', "/");
    SampleRecord {
        id: a.id.clone(),
        group: a.group.clone(),
        shape: a.shape,
        facing: a.facing,
        garment_id: a.garment_id,
        image: format!("{}/{}.png", bundle::IMAGES_DIR, a.id),
        source_image,
        source_width_px: a.width_px,
        source_height_px: a.height_px,
        // load_annotation rejects annotations without points.
        box_px: box_of(&a.landmarks).unwrap_or([0.0; 4]),
        landmarks: a.landmarks.clone(),
        source_id: None,
        copy: None,
        flipped: None,
        garment_instance: None,
    }
}

fn report_of(
    config: &ImportConfig,
    annotations_found: usize,
    samples: &[SampleRecord],
    skipped: Vec<SkippedFile>,
) -> ImportReport {
    let mut per_class: BTreeMap<String, usize> = garm_taxonomy::GARMENT_NAMES
        .iter()
        .map(|n| (n.to_string(), 0))
        .collect();
    let mut per_shape: BTreeMap<String, usize> = Shape::ALL
        .iter()
        .map(|s| (s.as_str().to_string(), 0))
        .collect();
    let mut per_group: BTreeMap<String, usize> = BTreeMap::new();
    let ctu = Taxonomy::ctu();
    for s in samples {
        *per_class
            .entry(s.garment_name(&ctu).to_string())
            .or_default() += 1;
        *per_shape.entry(s.shape.as_str().to_string()).or_default() += 1;
        *per_group.entry(s.group.clone()).or_default() += 1;
    }
    let instances: std::collections::BTreeSet<&str> = samples
        .iter()
        .filter_map(|s| s.garment_instance.as_deref())
        .collect();
    ImportReport {
        garment_instances: instances.len(),
        source: config.ctu_dir.clone(),
        image_size_px: config.size_px,
        annotations_found,
        samples: samples.len(),
        per_class,
        per_shape,
        per_group,
        skipped,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::Bundle;

    const TREE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ctu");

    /// Copies the fixture tree into a temporary directory.
    fn fixture_copy() -> tempfile::TempDir {
        let tmp = tempfile::tempdir().unwrap();
        for group in ctu::GROUPS {
            let dst = tmp.path().join("ctu").join(group);
            std::fs::create_dir_all(&dst).unwrap();
            for e in std::fs::read_dir(Path::new(TREE).join(group)).unwrap() {
                let e = e.unwrap();
                std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
            }
        }
        tmp
    }

    fn config(ctu_dir: &Path, out_dir: &Path) -> ImportConfig {
        ImportConfig {
            ctu_dir: ctu_dir.to_path_buf(),
            out_dir: out_dir.to_path_buf(),
            size_px: 32,
            skip_invalid: false,
            force: false,
            progress: false,
        }
    }

    fn edit(path: &Path, from: &str, to: &str) {
        let text = std::fs::read_to_string(path).unwrap();
        assert!(text.contains(from), "{from:?} not in {}", path.display());
        std::fs::write(path, text.replace(from, to)).unwrap();
    }

    fn names(s: &SampleRecord) -> Vec<&'static str> {
        s.landmarks
            .iter()
            .map(|p| garm_taxonomy::landmark_name(p.landmark_id).unwrap())
            .collect()
    }

    #[test]
    fn real_samples_import_with_their_yaml_names_counts_boxes_and_classes() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("bundle");
        let report = import_ctu(&config(Path::new(TREE), &out)).unwrap();
        assert_eq!(report.samples, 3);
        assert!(report.skipped.is_empty());
        assert_eq!(report.per_class["pants"], 2);
        assert_eq!(report.per_class["polo"], 1);
        assert_eq!(report.per_class["towel"], 0);
        assert_eq!(report.per_group["FlatAndWrinkled"], 2);
        assert_eq!(report.per_shape["folded"], 1);

        let b = Bundle::open(&out).unwrap();
        assert_eq!(b.image_size_px(), 32);
        let ids: Vec<&str> = b.samples.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, vec!["cloA00023", "cloA01158", "cloA02321"]);

        let pants = &b.samples[0];
        assert_eq!(
            (pants.garment_name(&Taxonomy::ctu()), pants.shape),
            ("pants", Shape::Flat)
        );
        assert_eq!(pants.source_image, "FlatAndWrinkled/cloC00023.png");
        assert_eq!((pants.source_width_px, pants.source_height_px), (320, 256));
        assert_eq!(names(pants), garm_taxonomy::garment_landmarks(0));
        // Box from the fixture YAML (original / 4): x1 = 171.12438057482643 / 4
        // (top-left), y1 = 65.95887016848371 / 4 (left-leg-outer), x2 =
        // 1172.0361744301288 / 4 (rigth-leg-outer), y2 = 936.2066402378596 / 4 (top-right).
        let expected = [
            (171.12438057482643f64 / 4.0) as f32,
            (65.95887016848371f64 / 4.0) as f32,
            (1172.0361744301288f64 / 4.0) as f32,
            (936.2066402378596f64 / 4.0) as f32,
        ];
        assert_eq!(pants.box_px, expected);
        assert_eq!(
            pants.landmarks[4].x_px,
            (1172.0361744301288f64 / 4.0) as f32
        );

        let polo = &b.samples[1];
        assert_eq!(
            (polo.garment_name(&Taxonomy::ctu()), polo.shape),
            ("polo", Shape::Wrinkled)
        );
        assert_eq!(polo.landmarks.len(), 14);
        assert_eq!(names(polo), garm_taxonomy::garment_landmarks(1));

        let folded = &b.samples[2];
        assert_eq!(
            (folded.garment_name(&Taxonomy::ctu()), folded.group.as_str()),
            ("pants", "Folded")
        );
        let n = names(folded);
        assert_eq!(n.len(), 11);
        assert_eq!(
            n[..4],
            ["fold_1", "left-leg-outer", "left-leg-inner", "fold_1"]
        );
        assert_eq!(n.iter().filter(|s| **s == "fold_1").count(), 2);
        assert_eq!(n.iter().filter(|s| **s == "fold_2").count(), 2);
        // Box: x1 = 395.4301825993558 / 4 (second fold_1), y1 = 104.88011565673835 / 4
        // (top-right), x2 = 1093.6614204937193 / 4 (top-left), y2 = 975.4197452229299 / 4
        // (first fold_1): the fold points count for the box too.
        let expected = [
            (395.4301825993558f64 / 4.0) as f32,
            (104.88011565673835f64 / 4.0) as f32,
            (1093.6614204937193f64 / 4.0) as f32,
            (975.4197452229299f64 / 4.0) as f32,
        ];
        assert_eq!(folded.box_px, expected);

        let img = b.load_image(folded).unwrap();
        assert_eq!(img.dimensions(), (32, 32));
        // The real CTU set has no wardrobe.json: no garment instances.
        assert!(b.samples.iter().all(|s| s.garment_instance.is_none()));
        assert!(!b.has_garment_instances());
        assert_eq!(report.garment_instances, 0);
    }

    #[test]
    fn wardrobe_json_gives_garment_instances_and_nulls_for_unlisted_samples() {
        let tmp = fixture_copy();
        let ctu_dir = tmp.path().join("ctu");
        std::fs::write(
            ctu_dir.join(WARDROBE_FILE),
            r#"{"photos": {"pants-01": 1, "pants-02": 1},
                "samples": {"cloA00023": "pants-02", "cloA02321": "pants-01"}}"#,
        )
        .unwrap();
        let out = tmp.path().join("bundle");
        let report = import_ctu(&config(&ctu_dir, &out)).unwrap();
        assert_eq!(report.garment_instances, 2);
        let b = Bundle::open(&out).unwrap();
        let got: Vec<Option<&str>> = b
            .samples
            .iter()
            .map(|s| s.garment_instance.as_deref())
            .collect();
        assert_eq!(got, vec![Some("pants-02"), None, Some("pants-01")]);
    }

    #[test]
    fn a_bad_wardrobe_fails_naming_the_file() {
        let cases = [
            (
                r#"{"samples": {"cloA00023": "pants-01", "cloA99999": "pants-02"}}"#,
                "invalid wardrobe: sample cloA99999 is not in the tree",
            ),
            (
                r#"{"samples": {"cloA00023": " "}}"#,
                "sample cloA00023 has an empty garment instance",
            ),
            (
                r#"{"samples": {"cloA00023": "pants-01", "cloA01158": "pants-01"}}"#,
                "garment instance pants-01 is a pants in cloA00023 and a polo in cloA01158",
            ),
            (
                // Counts that disagree with the samples, either way.
                r#"{"photos": {"pants-01": 2}, "samples": {"cloA00023": "pants-01"}}"#,
                "garment instance pants-01 has 2 photos in `photos` but 1 samples in `samples`",
            ),
            (
                r#"{"photos": {"pants-01": 1, "pants-02": 1}, "samples": {"cloA00023": "pants-01"}}"#,
                "garment instance pants-02 has 1 photos in `photos` but 0 samples in `samples`",
            ),
            (r#"{"samples": {"cloA00023": "#, "cannot parse json"),
            (r#"{"garments_per_class": 4}"#, "missing field `samples`"),
        ];
        for (text, want) in cases {
            let (err, tmp) = broken(|d| std::fs::write(d.join(WARDROBE_FILE), text).unwrap());
            assert!(err.contains(want), "{text}: {err}");
            let file = tmp.path().join("ctu").join(WARDROBE_FILE);
            assert!(err.contains(file.to_str().unwrap()), "{err}");
        }
    }

    /// Runs an import of a broken copy of the fixture tree and returns the error.
    fn broken(break_it: impl Fn(&Path)) -> (String, tempfile::TempDir) {
        let tmp = fixture_copy();
        let ctu_dir = tmp.path().join("ctu");
        break_it(&ctu_dir);
        let out = tmp.path().join("bundle");
        let err = import_ctu(&config(&ctu_dir, &out)).unwrap_err();
        assert!(!out.exists(), "a failed import left {}", out.display());
        let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers, vec![std::ffi::OsString::from("ctu")]);
        (error_chain(&err), tmp)
    }

    #[test]
    fn every_bad_input_fails_naming_the_file() {
        let polo = "FlatAndWrinkled/cloA01158.yaml";
        type Breaker = Box<dyn Fn(&Path)>;
        let cases: Vec<(Breaker, &str, &str)> = vec![
            (
                Box::new(move |d| std::fs::write(d.join(polo), "path_c: [unclosed\n").unwrap()),
                "malformed annotation",
                polo,
            ),
            (
                Box::new(move |d| edit(&d.join(polo), "poly_c:", "poly:")),
                "missing field `poly_c`",
                polo,
            ),
            (
                Box::new(move |d| edit(&d.join(polo), "type: polo", "type: cardigan")),
                "unknown garment type \"cardigan\"",
                polo,
            ),
            (
                Box::new(move |d| edit(&d.join(polo), "[collar-rigth]", "[collar-middle]")),
                "unknown landmark name \"collar-middle\"",
                polo,
            ),
            (
                Box::new(move |d| edit(&d.join(polo), "- [left-armpit]\n", "")),
                "node_names has 13 entries but poly_c has 14 points",
                polo,
            ),
            (
                Box::new(move |d| edit(&d.join(polo), "200.0853567888999", ".inf")),
                "non-finite coordinate (inf, 218.82866699702674) at vertex 0",
                polo,
            ),
            (
                Box::new(move |d| edit(&d.join(polo), "302.52341427155596", "320.5")),
                "vertex 11 at (320.5, 157.302403369673) lies outside the 320x256 image",
                polo,
            ),
            (
                Box::new(move |d| {
                    std::fs::remove_file(d.join("FlatAndWrinkled/cloC01158.png")).unwrap()
                }),
                "missing colour image",
                polo,
            ),
            (
                Box::new(|d| std::fs::write(d.join("Folded/cloC02321.png"), b"not a png").unwrap()),
                "not a PNG or JPEG image (text)",
                "Folded/cloC02321.png",
            ),
            (
                Box::new(|d| {
                    // A valid header followed by truncated pixel data.
                    let p = d.join("Folded/cloC02321.png");
                    let bytes = std::fs::read(&p).unwrap();
                    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
                }),
                "cannot decode image",
                "Folded/cloC02321.png",
            ),
            (
                Box::new(|d| {
                    std::fs::copy(
                        d.join("FlatAndWrinkled/cloA00023.yaml"),
                        d.join("Folded/cloA00023.yaml"),
                    )
                    .unwrap();
                    std::fs::copy(
                        d.join("FlatAndWrinkled/cloC00023.png"),
                        d.join("Folded/cloC00023.png"),
                    )
                    .unwrap();
                }),
                "duplicate sample id cloA00023",
                "Folded/cloA00023.yaml",
            ),
        ];
        for (break_it, problem, file) in cases {
            let (msg, _tmp) = broken(break_it);
            assert!(msg.contains(problem), "{msg:?} lacks {problem:?}");
            assert!(msg.contains(file), "{msg:?} does not name {file}");
        }
    }

    #[test]
    fn skip_invalid_lists_what_it_skipped_and_imports_the_rest() {
        let tmp = fixture_copy();
        let ctu_dir = tmp.path().join("ctu");
        edit(
            &ctu_dir.join("FlatAndWrinkled/cloA01158.yaml"),
            "type: polo",
            "type: cardigan",
        );
        std::fs::write(ctu_dir.join("Folded/cloC02321.png"), b"garbage").unwrap();
        let before = std::fs::read(ctu_dir.join("FlatAndWrinkled/cloA01158.yaml")).unwrap();
        let out = tmp.path().join("bundle");
        let mut cfg = config(&ctu_dir, &out);
        cfg.skip_invalid = true;
        let report = import_ctu(&cfg).unwrap();
        assert_eq!((report.annotations_found, report.samples), (3, 1));
        let files: Vec<String> = report
            .skipped
            .iter()
            .map(|s| s.file.strip_prefix(&ctu_dir).unwrap().display().to_string())
            .collect();
        assert_eq!(
            files,
            vec!["FlatAndWrinkled/cloA01158.yaml", "Folded/cloA02321.yaml"]
        );
        assert!(
            report.skipped[0]
                .reason
                .contains("unknown garment type \"cardigan\"")
        );
        assert!(report.skipped[1].reason.contains("cloC02321.png"));
        let on_disk: ImportReport =
            bundle::read_json(&out.join(bundle::IMPORT_REPORT_FILE)).unwrap();
        assert_eq!(on_disk, report);
        assert_eq!(Bundle::open(&out).unwrap().samples.len(), 1);
        // The source tree is only read.
        assert_eq!(
            std::fs::read(ctu_dir.join("FlatAndWrinkled/cloA01158.yaml")).unwrap(),
            before
        );
    }

    #[test]
    fn existing_output_needs_force_and_never_the_source() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("bundle");
        import_ctu(&config(Path::new(TREE), &out)).unwrap();
        let err = import_ctu(&config(Path::new(TREE), &out)).unwrap_err();
        assert!(matches!(err, DataError::OutputExists { .. }), "{err}");
        let mut cfg = config(Path::new(TREE), &out);
        cfg.force = true;
        cfg.size_px = 16;
        import_ctu(&cfg).unwrap();
        assert_eq!(Bundle::open(&out).unwrap().image_size_px(), 16);

        let copy = fixture_copy();
        let ctu_dir = copy.path().join("ctu");
        let mut cfg = config(&ctu_dir, &ctu_dir.join("Folded"));
        cfg.force = true;
        let err = import_ctu(&cfg).unwrap_err();
        assert!(
            matches!(err, DataError::OutputOverlapsInput { .. }),
            "{err}"
        );
        assert!(ctu_dir.join("Folded/cloA02321.yaml").is_file());
    }
}
