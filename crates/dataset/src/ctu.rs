//! Reading the CTU garment dataset on disk: discovery of `cloA*.yaml` annotations
//! and their parsing and validation into [`Annotation`]s.
//!
//! Layout (DESIGN.md section 2): one sample is `cloAnnnnn.yaml` (annotation),
//! `cloCnnnnn.png` (colour) and `cloDnnnnn.png` (depth) in the same folder. A tree
//! has the groups `FlatAndWrinkled/` and `Folded/` (searched recursively; the
//! group is the folder name); a flat folder of `cloA*.yaml` files is accepted too,
//! and its samples get the group of their shape (`Folded` for folded samples,
//! `FlatAndWrinkled` otherwise). The sample id is the annotation's file stem.
//!
//! The YAML keys `path_c`, `path_d`, `facing`, `shape`, `type`, `node_names`
//! and `poly_c` are required, in any order; `moves`, `poly_d` and any other key
//! are accepted and ignored. Landmark names go through
//! [`garm_taxonomy::normalise_landmark_name`] (`rigth` -> `right`, `sleave` ->
//! `sleeve`); a name that is still unknown is an error, never a silent drop.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::DataError;
use crate::sample::{Facing, LandmarkPoint, Shape};

pub use crate::bundle::GROUPS;

/// One annotation file found by [`discover`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AnnotationFile {
    /// Path of the `cloA*.yaml` file.
    pub path: PathBuf,
    /// Sample id: the file stem (`cloA00023`).
    pub id: String,
    /// The group folder it was found in; `None` in a flat folder (the group then
    /// follows from the shape).
    pub group: Option<String>,
}

/// A parsed and validated CTU annotation.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    /// Sample id (the annotation's file stem).
    pub id: String,
    /// The annotation file.
    pub path: PathBuf,
    /// CTU group (`FlatAndWrinkled` or `Folded`).
    pub group: String,
    /// The colour image (`path_c`, resolved against the annotation's folder).
    pub color_image: PathBuf,
    /// The depth image (`path_d`, resolved likewise; not required to exist).
    pub depth_image: PathBuf,
    /// Front or back.
    pub facing: Facing,
    /// Flat, wrinkled or folded.
    pub shape: Shape,
    /// Garment class id (0..9).
    pub garment_id: usize,
    /// Landmark names as written in the file, in vertex order.
    pub raw_names: Vec<String>,
    /// Landmark points in vertex order, colour-image pixels. `x_px`/`y_px` are the
    /// YAML values rounded to `f32`.
    pub landmarks: Vec<LandmarkPoint>,
    /// Width of the colour image in pixels (from its header).
    pub width_px: u32,
    /// Height of the colour image in pixels (from its header).
    pub height_px: u32,
}

/// The YAML as written; the field set of DESIGN.md section 2.
#[derive(Debug, Deserialize)]
struct RawAnnotation {
    path_c: String,
    path_d: String,
    facing: String,
    shape: String,
    #[serde(rename = "type")]
    garment: String,
    node_names: Vec<Vec<String>>,
    poly_c: Vec<[f64; 2]>,
}

/// The content of one annotation before the image is looked at.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedAnnotation {
    /// `path_c` as written.
    pub path_c: String,
    /// `path_d` as written.
    pub path_d: String,
    /// Front or back.
    pub facing: Facing,
    /// Flat, wrinkled or folded.
    pub shape: Shape,
    /// Garment class id (0..9).
    pub garment_id: usize,
    /// Landmark names as written.
    pub raw_names: Vec<String>,
    /// Canonical landmark ids (1..=27), vertex order.
    pub landmark_ids: Vec<usize>,
    /// The `poly_c` points exactly as read (`f64`).
    pub points_px: Vec<[f64; 2]>,
}

/// Parses an annotation's text. `path` is only used in error messages.
///
/// Checks: valid YAML with the required keys, one name per `node_names` entry,
/// known garment type, shape, facing and landmark names, as many names as points,
/// at least one point, finite coordinates. The image bounds are checked by
/// [`load_annotation`], which knows the image size.
pub fn parse_annotation(text: &str, path: &Path) -> Result<ParsedAnnotation, DataError> {
    let raw: RawAnnotation = serde_norway::from_str(text).map_err(|source| DataError::Yaml {
        path: path.to_path_buf(),
        source,
    })?;
    let garment_id =
        garm_taxonomy::garment_id(raw.garment.trim()).ok_or_else(|| DataError::UnknownGarment {
            name: raw.garment.clone(),
            path: path.to_path_buf(),
        })?;
    let shape = Shape::parse(&raw.shape).ok_or_else(|| DataError::InvalidValue {
        field: "shape",
        value: raw.shape.clone(),
        path: path.to_path_buf(),
    })?;
    let facing = Facing::parse(&raw.facing).ok_or_else(|| DataError::InvalidValue {
        field: "facing",
        value: raw.facing.clone(),
        path: path.to_path_buf(),
    })?;
    let mut raw_names = Vec::with_capacity(raw.node_names.len());
    let mut landmark_ids = Vec::with_capacity(raw.node_names.len());
    for (index, entry) in raw.node_names.iter().enumerate() {
        let [name] = entry.as_slice() else {
            return Err(DataError::BadNodeName {
                index,
                len: entry.len(),
                path: path.to_path_buf(),
            });
        };
        let id = garm_taxonomy::normalise_landmark_name(name)
            .and_then(garm_taxonomy::landmark_id)
            .ok_or_else(|| DataError::UnknownLandmark {
                name: name.clone(),
                path: path.to_path_buf(),
            })?;
        raw_names.push(name.clone());
        landmark_ids.push(id);
    }
    if raw.node_names.len() != raw.poly_c.len() {
        return Err(DataError::LengthMismatch {
            names: raw.node_names.len(),
            points: raw.poly_c.len(),
            path: path.to_path_buf(),
        });
    }
    if raw.poly_c.is_empty() {
        return Err(DataError::NoPoints {
            path: path.to_path_buf(),
        });
    }
    for (index, &[x_px, y_px]) in raw.poly_c.iter().enumerate() {
        if !x_px.is_finite() || !y_px.is_finite() {
            return Err(DataError::NonFinite {
                index,
                x_px,
                y_px,
                path: path.to_path_buf(),
            });
        }
    }
    Ok(ParsedAnnotation {
        path_c: raw.path_c,
        path_d: raw.path_d,
        facing,
        shape,
        garment_id,
        raw_names,
        landmark_ids,
        points_px: raw.poly_c,
    })
}

/// Reads, parses and validates one annotation, including the bounds check of its
/// points against the colour image's size (read from the image header only).
pub fn load_annotation(file: &AnnotationFile) -> Result<Annotation, DataError> {
    let path = &file.path;
    let text = garm_io::read::read_metadata(path).map_err(|e| DataError::io("read", path, e))?;
    let parsed = parse_annotation(&text, path)?;
    let folder = path.parent().unwrap_or(Path::new("."));
    // The images belong beside their annotation: a path that leaves its folder (`..`, an
    // absolute path) is refused before anything is read from it.
    for (field, value) in [("path_c", &parsed.path_c), ("path_d", &parsed.path_d)] {
        let relative = Path::new(value.trim());
        let inside = relative.components().all(|c| {
            matches!(
                c,
                std::path::Component::Normal(_) | std::path::Component::CurDir
            )
        });
        if !inside {
            return Err(DataError::InvalidValue {
                field,
                value: value.clone(),
                path: path.clone(),
            });
        }
    }
    let color_image = folder.join(parsed.path_c.trim());
    let depth_image = folder.join(parsed.path_d.trim());
    if !color_image.is_file() {
        return Err(DataError::MissingImage {
            image: color_image,
            path: path.clone(),
        });
    }
    let (width_px, height_px) = image_size(&color_image)?;
    for (index, &[x_px, y_px]) in parsed.points_px.iter().enumerate() {
        let inside = (0.0..=f64::from(width_px)).contains(&x_px)
            && (0.0..=f64::from(height_px)).contains(&y_px);
        if !inside {
            return Err(DataError::OutOfImage {
                index,
                x_px,
                y_px,
                width_px,
                height_px,
                path: path.clone(),
            });
        }
    }
    let landmarks = parsed
        .landmark_ids
        .iter()
        .zip(&parsed.points_px)
        .map(|(&landmark_id, &[x, y])| LandmarkPoint {
            landmark_id,
            x_px: x as f32,
            y_px: y as f32,
            visibility: None,
        })
        .collect();
    let group = file
        .group
        .clone()
        .unwrap_or_else(|| parsed.shape.ctu_group().to_string());
    Ok(Annotation {
        id: file.id.clone(),
        path: path.clone(),
        group,
        color_image,
        depth_image,
        facing: parsed.facing,
        shape: parsed.shape,
        garment_id: parsed.garment_id,
        raw_names: parsed.raw_names,
        landmarks,
        width_px,
        height_px,
    })
}

/// Width and height of a PNG or JPEG image from its header (the pixels are not
/// decoded; the format comes from the content, [`crate::bundle::open_image`]).
pub fn image_size(path: &Path) -> Result<(u32, u32), DataError> {
    let header_error = |source| DataError::Image {
        action: "read the header of",
        path: path.to_path_buf(),
        source,
    };
    crate::bundle::open_image(path)?
        .into_dimensions()
        .map_err(header_error)
}

/// Finds the annotations of a CTU tree or flat folder, sorted by path.
///
/// Duplicate ids are not rejected here (see [`duplicate_ids`]).
pub fn discover(dir: &Path) -> Result<Vec<AnnotationFile>, DataError> {
    let group_dirs: Vec<(&str, PathBuf)> = GROUPS
        .iter()
        .map(|g| (*g, dir.join(g)))
        .filter(|(_, p)| p.is_dir())
        .collect();
    let mut files = Vec::new();
    if group_dirs.is_empty() {
        for path in annotation_files_in(dir, false)? {
            files.push(annotation_file(path, None));
        }
    } else {
        for (group, group_dir) in group_dirs {
            for path in annotation_files_in(&group_dir, true)? {
                files.push(annotation_file(path, Some(group.to_string())));
            }
        }
    }
    if files.is_empty() {
        return Err(DataError::NoAnnotations {
            path: dir.to_path_buf(),
        });
    }
    files.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(files)
}

/// The files among `files` whose id was already used by an earlier file, with
/// that earlier file: `(index of the repeat, path of the first)`.
pub fn duplicate_ids(files: &[AnnotationFile]) -> Vec<(usize, PathBuf)> {
    let mut first: BTreeMap<&str, &Path> = BTreeMap::new();
    let mut repeats = Vec::new();
    for (i, f) in files.iter().enumerate() {
        match first.get(f.id.as_str()) {
            Some(p) => repeats.push((i, p.to_path_buf())),
            None => {
                first.insert(&f.id, &f.path);
            }
        }
    }
    repeats
}

fn annotation_file(path: PathBuf, group: Option<String>) -> AnnotationFile {
    let id = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    AnnotationFile { path, id, group }
}

fn is_annotation_name(name: &str) -> bool {
    name.starts_with("cloA") && name.ends_with(".yaml")
}

fn annotation_files_in(dir: &Path, recursive: bool) -> Result<Vec<PathBuf>, DataError> {
    let mut out = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|e| DataError::io("list", dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| DataError::io("list", dir, e))?;
        let path = entry.path();
        let file_type = entry
            .file_type()
            .map_err(|e| DataError::io("stat", &path, e))?;
        if file_type.is_dir() {
            if recursive {
                out.extend(annotation_files_in(&path, true)?);
            }
        } else if is_annotation_name(&entry.file_name().to_string_lossy()) && path.is_file() {
            // Regular files only (or links to them): reading a FIFO or a device
            // named cloA*.yaml would block or never end.
            out.push(path);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORIGINAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ctu-original");
    const TREE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ctu");

    fn parse_original(id: &str) -> ParsedAnnotation {
        let path = Path::new(ORIGINAL).join(format!("{id}.yaml"));
        parse_annotation(&std::fs::read_to_string(&path).unwrap(), &path).unwrap()
    }

    fn names(p: &ParsedAnnotation) -> Vec<&'static str> {
        p.landmark_ids
            .iter()
            .map(|&i| garm_taxonomy::landmark_name(i).unwrap())
            .collect()
    }

    #[test]
    fn real_flat_pants_parse_with_normalised_names() {
        let p = parse_original("cloA00023");
        assert_eq!(p.garment_id, garm_taxonomy::garment_id("pants").unwrap());
        assert_eq!((p.shape, p.facing), (Shape::Flat, Facing::Front));
        assert_eq!(p.path_c, "cloC00023.png");
        assert_eq!(p.path_d, "cloD00023.png");
        // The file writes "rigth-leg-outer" for vertex 4.
        assert_eq!(p.raw_names[4], "rigth-leg-outer");
        assert_eq!(names(&p), garm_taxonomy::garment_landmarks(0));
        assert_eq!(p.points_px[0], [788.9241823587711, 65.95887016848371]);
        assert_eq!(p.points_px[6], [171.12438057482643, 668.5356788899902]);
    }

    #[test]
    fn real_wrinkled_polo_has_fourteen_landmarks_with_key_typos_fixed() {
        let p = parse_original("cloA01158");
        assert_eq!(p.garment_id, garm_taxonomy::garment_id("polo").unwrap());
        assert_eq!(p.shape, Shape::Wrinkled);
        assert_eq!(p.points_px.len(), 14);
        assert_eq!(p.raw_names[3], "right-sleave-inner");
        assert_eq!(p.raw_names[7], "collar-rigth");
        assert_eq!(names(&p), garm_taxonomy::garment_landmarks(1));
    }

    #[test]
    fn real_folded_pants_keep_both_ends_of_both_fold_lines() {
        // The keys come in a different order here (`type` before `shape`).
        let p = parse_original("cloA02321");
        assert_eq!(p.shape, Shape::Folded);
        let n = names(&p);
        assert_eq!(n.len(), 11);
        assert_eq!(n.iter().filter(|s| **s == "fold_1").count(), 2);
        assert_eq!(n.iter().filter(|s| **s == "fold_2").count(), 2);
        let garment: Vec<&str> = n
            .iter()
            .copied()
            .filter(|s| !s.starts_with("fold"))
            .collect();
        assert_eq!(garment, garm_taxonomy::garment_landmarks(0));
    }

    #[test]
    fn fixture_yaml_is_the_original_scaled_by_a_quarter_exactly() {
        // tests/data/README.md: the fixture images are 4x smaller, so the fixture
        // YAML holds poly_c / 4 (exact in binary floating point).
        for (group, id) in [
            ("FlatAndWrinkled", "cloA00023"),
            ("FlatAndWrinkled", "cloA01158"),
            ("Folded", "cloA02321"),
        ] {
            let original = parse_original(id);
            let path = Path::new(TREE).join(group).join(format!("{id}.yaml"));
            let scaled = parse_annotation(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
            assert_eq!(scaled.raw_names, original.raw_names);
            assert_eq!(scaled.landmark_ids, original.landmark_ids);
            let quartered: Vec<[f64; 2]> = original
                .points_px
                .iter()
                .map(|[x, y]| [x / 4.0, y / 4.0])
                .collect();
            assert_eq!(scaled.points_px, quartered, "{id}");
        }
    }

    #[test]
    fn discovery_lists_groups_in_path_order() {
        let files = discover(Path::new(TREE)).unwrap();
        let got: Vec<(&str, Option<&str>)> = files
            .iter()
            .map(|f| (f.id.as_str(), f.group.as_deref()))
            .collect();
        assert_eq!(
            got,
            vec![
                ("cloA00023", Some("FlatAndWrinkled")),
                ("cloA01158", Some("FlatAndWrinkled")),
                ("cloA02321", Some("Folded")),
            ]
        );
        assert!(duplicate_ids(&files).is_empty());
    }

    #[test]
    fn flat_folder_infers_the_group_from_the_shape() {
        let files = discover(&Path::new(TREE).join("Folded")).unwrap();
        assert_eq!(files.len(), 1);
        assert_eq!(files[0].group, None);
        let a = load_annotation(&files[0]).unwrap();
        assert_eq!(a.group, "Folded");
        assert_eq!((a.width_px, a.height_px), (320, 256));
    }

    /// Issue 29: `path_c` or `path_d` leaving the annotation's folder is refused by name,
    /// even when the file it names exists (it is never opened).
    #[test]
    fn image_paths_outside_the_annotations_folder_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let tree = dir.path().join("tree");
        std::fs::create_dir_all(&tree).unwrap();
        std::fs::copy(
            Path::new(TREE).join("FlatAndWrinkled/cloC00023.png"),
            dir.path().join("secret.png"),
        )
        .unwrap();
        let good = std::fs::read_to_string(Path::new(ORIGINAL).join("cloA00023.yaml")).unwrap();
        let outside = dir.path().join("secret.png").display().to_string();
        for (field, bad) in [
            ("path_c", "../secret.png".to_string()),
            ("path_c", outside),
            ("path_d", "../../etc/passwd".to_string()),
        ] {
            let key = format!("{field}: ");
            let text: String = good
                .lines()
                .map(|l| {
                    if l.trim_start().starts_with(&key) {
                        format!("{key}{bad}")
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n");
            assert_ne!(text, good, "{field} is in the fixture");
            let yaml = tree.join("cloA00023.yaml");
            std::fs::write(&yaml, text).unwrap();
            let err = load_annotation(&annotation_file(yaml, None)).unwrap_err();
            assert!(
                matches!(&err, DataError::InvalidValue { field: f, .. } if *f == field),
                "{bad}: {err}"
            );
            assert!(err.to_string().ends_with("cloA00023.yaml"), "{err}");
        }
    }

    #[test]
    fn duplicate_ids_point_at_the_first_file() {
        let f = |p: &str| annotation_file(PathBuf::from(p), None);
        let files = vec![f("/a/cloA1.yaml"), f("/a/cloA2.yaml"), f("/b/cloA1.yaml")];
        assert_eq!(
            duplicate_ids(&files),
            vec![(2, PathBuf::from("/a/cloA1.yaml"))]
        );
    }

    #[test]
    fn every_parse_problem_names_the_file() {
        let path = Path::new("/data/cloA00099.yaml");
        let good = std::fs::read_to_string(Path::new(ORIGINAL).join("cloA00023.yaml")).unwrap();
        let cases: Vec<(String, &str)> = vec![
            ("path_c: [unclosed\n".to_string(), "malformed annotation"),
            (good.replace("poly_c:", "polygon:"), "malformed annotation"),
            (
                good.replace("type: pants", "type: coat"),
                "unknown garment type \"coat\"",
            ),
            (
                good.replace("[crotch]", "[left-ear]"),
                "unknown landmark name \"left-ear\"",
            ),
            (
                good.replace("[crotch]", "[crotch, x]"),
                "node_names entry 2 has 2 elements",
            ),
            (
                good.replace("shape: flat", "shape: crumpled"),
                "invalid shape \"crumpled\"",
            ),
            (
                good.replace("facing: front", "facing: up"),
                "invalid facing \"up\"",
            ),
            (
                good.replace("- [top-left]\n", ""),
                "node_names has 6 entries but poly_c has 7 points",
            ),
            (
                good.replace("497.15014866204154", ".nan"),
                "non-finite coordinate (NaN, 627.9410307234888) at vertex 2",
            ),
        ];
        for (text, expected) in cases {
            let err = parse_annotation(&text, path).unwrap_err();
            let msg = err.to_string();
            assert!(msg.contains(expected), "{msg:?} lacks {expected:?}");
            assert!(
                msg.ends_with("/data/cloA00099.yaml"),
                "{msg:?} does not name the file"
            );
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_named_like_an_annotation_is_not_read() {
        let tmp = tempfile::tempdir().unwrap();
        let yaml = Path::new(TREE).join("FlatAndWrinkled/cloA00023.yaml");
        std::fs::copy(&yaml, tmp.path().join("cloA00023.yaml")).unwrap();
        let fifo =
            std::ffi::CString::new(tmp.path().join("cloA00099.yaml").to_str().unwrap()).unwrap();
        // SAFETY: mkfifo(3) with a NUL-terminated path we own.
        assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o600) }, 0);
        let found: Vec<String> = discover(tmp.path())
            .unwrap()
            .into_iter()
            .map(|f| f.id)
            .collect();
        assert_eq!(found, ["cloA00023"]);
    }

    /// Seeded truncations and byte flips of a valid annotation: each one loads
    /// (a flip inside a number can still be valid YAML) or fails with an error
    /// naming the file, never a panic.
    #[test]
    fn damaged_annotations_give_clean_errors_never_panics() {
        use rand::{Rng, SeedableRng};
        let tmp = tempfile::tempdir().unwrap();
        let group = tmp.path().join("FlatAndWrinkled");
        std::fs::create_dir_all(&group).unwrap();
        let source = Path::new(TREE).join("FlatAndWrinkled");
        for name in ["cloC00023.png", "cloD00023.png"] {
            std::fs::copy(source.join(name), group.join(name)).unwrap();
        }
        let valid = std::fs::read(source.join("cloA00023.yaml")).unwrap();
        let path = group.join("cloA00023.yaml");
        let file = AnnotationFile {
            path: path.clone(),
            id: "cloA00023".into(),
            group: Some("FlatAndWrinkled".into()),
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x9a3d);
        let mut errors = 0;
        for case in 0..48 {
            let mut bytes = valid.clone();
            let what = if case % 2 == 0 {
                let cut = rng.random_range(0..bytes.len());
                bytes.truncate(cut);
                format!("cut at {cut}")
            } else {
                let at = rng.random_range(0..bytes.len());
                let mask = rng.random_range(1..=255u8);
                bytes[at] ^= mask;
                format!("byte {at} xor {mask:#04x}")
            };
            std::fs::write(&path, &bytes).unwrap();
            let result = std::panic::catch_unwind(|| load_annotation(&file));
            match result {
                Err(_) => panic!("case {case} ({what}): the CTU reader panicked"),
                Ok(Ok(_)) => {}
                Ok(Err(e)) => {
                    errors += 1;
                    let msg = e.to_string();
                    assert!(
                        msg.contains("cloA00023") || msg.contains("cloC00023"),
                        "case {case} ({what}): {msg:?} does not name the file"
                    );
                }
            }
        }
        assert!(errors > 0, "no damaged file was refused");
    }
}
