//! [`Taxonomy`]: the garment and landmark classes of one dataset, as a value that a
//! bundle and a run carry (`taxonomy.json`), checked when it is built or read.
//!
//! Ids are positions: garment id `g` is `garments[g]` (0-based), landmark id `l` is
//! `landmarks[l - 1]` (1-based; 0 is background), so two taxonomies with the same class
//! names in the same order give the same ids ([`Taxonomy::mismatch`]).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The most garment classes, and the most landmark classes, a taxonomy may have.
pub const MAX_CLASSES: usize = 1000;

/// The version of `taxonomy.json` this build writes and reads.
pub const TAXONOMY_FORMAT_VERSION: u32 = 1;

/// The garment and landmark classes of a dataset (`taxonomy.json`).
///
/// ```json
/// {"format_version": 1, "name": "ctu",
///  "garments": [{"name": "towel", "landmarks": ["bottom-left", "bottom-right"]}],
///  "landmarks": [{"name": "bottom-left", "twin": "bottom-right"},
///                {"name": "bottom-right", "twin": "bottom-left"},
///                {"name": "fold_1", "per_garment": 2, "every_garment": true}]}
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Taxonomy {
    /// [`TAXONOMY_FORMAT_VERSION`].
    pub format_version: u32,
    /// A short name for messages (`ctu`; a COCO import names it after its file).
    pub name: String,
    /// Garment classes, indexed by garment id.
    pub garments: Vec<GarmentClass>,
    /// Landmark classes, indexed by landmark id - 1.
    pub landmarks: Vec<LandmarkClass>,
}

/// One garment class.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GarmentClass {
    /// The class name (`tshirt`).
    pub name: String,
    /// The landmark classes this garment can show, in its outline order; landmarks with
    /// [`LandmarkClass::every_garment`] need not be listed.
    pub landmarks: Vec<String>,
}

/// One landmark class.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkClass {
    /// The class name (`left-sleeve-outer`).
    pub name: String,
    /// The class this one becomes when the image is mirrored left-right
    /// (`right-sleeve-outer`); `None`: itself (`crotch`). Twins are mutual.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twin: Option<String>,
    /// The colour overlays draw it in, RGB; `None`: the one `garm-layout` gives its id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colour: Option<[u8; 3]>,
    /// The most points of this class one garment shows: 1, or 2 for each of CTU's fold
    /// lines (its two ends).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub per_garment: usize,
    /// Whether any garment can show it, listed or not (CTU's fold lines: any garment
    /// can be folded).
    #[serde(default, skip_serializing_if = "is_false")]
    pub every_garment: bool,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl LandmarkClass {
    /// A class without a twin, one point per garment, listed by its garments.
    pub fn new(name: impl Into<String>) -> LandmarkClass {
        LandmarkClass {
            name: name.into(),
            twin: None,
            colour: None,
            per_garment: 1,
            every_garment: false,
        }
    }
}

/// What is wrong with a taxonomy, or with reading one.
#[derive(Debug, thiserror::Error)]
pub enum TaxonomyError {
    /// `taxonomy.json` could not be read or written.
    #[error("cannot {action} {}", path.display())]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// `taxonomy.json` is not JSON of the taxonomy's shape.
    #[error("malformed taxonomy ({source}) in {}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The parse error, with its line and column.
        #[source]
        source: serde_json::Error,
    },
    /// The file was read but its content breaks a rule.
    #[error("{source} in {}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// The rule broken.
        #[source]
        source: Box<TaxonomyError>,
    },
    /// `format_version` is not the one this build reads.
    #[error("taxonomy format version {found} (this build reads {TAXONOMY_FORMAT_VERSION})")]
    Version {
        /// The version in the file.
        found: u32,
    },
    /// No classes of a kind, or too many.
    #[error("{count} {what} classes (a taxonomy needs 1 to {MAX_CLASSES})")]
    Count {
        /// `garment` or `landmark`.
        what: &'static str,
        /// How many there are.
        count: usize,
    },
    /// A name that is empty or has surrounding whitespace.
    #[error("{what} name {name:?} is empty or has surrounding whitespace")]
    BadName {
        /// `taxonomy`, `garment` or `landmark`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// Two classes of a kind with one name.
    #[error("two {what} classes are named {name:?}")]
    Duplicate {
        /// `garment` or `landmark`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A garment lists a landmark that is not a class.
    #[error("garment {garment:?} lists {landmark:?}, which is not a landmark class")]
    UnknownLandmark {
        /// The garment class.
        garment: String,
        /// The name it lists.
        landmark: String,
    },
    /// A garment lists a landmark twice.
    #[error("garment {garment:?} lists {landmark:?} twice")]
    RepeatedLandmark {
        /// The garment class.
        garment: String,
        /// The landmark.
        landmark: String,
    },
    /// A twin that is not a class, the class itself, or not mutual.
    #[error("landmark {landmark:?} has the twin {twin:?}, {reason}")]
    BadTwin {
        /// The landmark class.
        landmark: String,
        /// Its twin.
        twin: String,
        /// What is wrong with it.
        reason: String,
    },
    /// `per_garment` 0.
    #[error("landmark {landmark:?} has per_garment 0 (at least 1)")]
    ZeroPerGarment {
        /// The landmark class.
        landmark: String,
    },
}

impl Taxonomy {
    /// The CTU garment dataset's 9 garment and 27 landmark classes ([`crate::GARMENT_NAMES`],
    /// [`crate::LANDMARK_NAMES`]): what every CTU import and synthetic set carries, and
    /// what a bundle or run without `taxonomy.json` (written before it existed) means.
    pub fn ctu() -> Taxonomy {
        let garments = (0..crate::N_GARMENTS)
            .map(|g| GarmentClass {
                name: crate::GARMENT_NAMES[g].to_string(),
                landmarks: crate::garment_landmarks(g)
                    .iter()
                    .map(|s| s.to_string())
                    .collect(),
            })
            .collect();
        let landmarks = (1..=crate::N_LANDMARKS)
            .map(|id| {
                let name = crate::LANDMARK_NAMES[id - 1];
                let twin = crate::mirrored_landmark_id(id);
                let fold = name.starts_with("fold_");
                LandmarkClass {
                    twin: (twin != id).then(|| crate::LANDMARK_NAMES[twin - 1].to_string()),
                    per_garment: if fold { 2 } else { 1 },
                    every_garment: fold,
                    ..LandmarkClass::new(name)
                }
            })
            .collect();
        Taxonomy {
            format_version: TAXONOMY_FORMAT_VERSION,
            name: "ctu".to_string(),
            garments,
            landmarks,
        }
    }

    /// [`Taxonomy::ctu`], built once: for defaults that must not allocate each time.
    pub fn ctu_ref() -> &'static Taxonomy {
        static CTU: std::sync::OnceLock<Taxonomy> = std::sync::OnceLock::new();
        CTU.get_or_init(Taxonomy::ctu)
    }

    /// Whether this is CTU's taxonomy: the paper's tables and balance factors apply.
    pub fn is_ctu(&self) -> bool {
        self.mismatch(Taxonomy::ctu_ref()).is_none()
    }

    /// Number of garment classes.
    pub fn n_garments(&self) -> usize {
        self.garments.len()
    }

    /// Number of landmark classes, background excluded.
    pub fn n_landmarks(&self) -> usize {
        self.landmarks.len()
    }

    /// Garment class names in id order.
    pub fn garment_names(&self) -> Vec<&str> {
        self.garments.iter().map(|g| g.name.as_str()).collect()
    }

    /// Landmark class names in id order (index = id - 1).
    pub fn landmark_names(&self) -> Vec<&str> {
        self.landmarks.iter().map(|l| l.name.as_str()).collect()
    }

    /// Garment id of a class name (exact spelling).
    pub fn garment_id(&self, name: &str) -> Option<usize> {
        self.garments.iter().position(|g| g.name == name)
    }

    /// Name of garment id `id`.
    pub fn garment_name(&self, id: usize) -> Option<&str> {
        self.garments.get(id).map(|g| g.name.as_str())
    }

    /// Landmark id (1-based) of a class name (exact spelling).
    pub fn landmark_id(&self, name: &str) -> Option<usize> {
        self.landmarks
            .iter()
            .position(|l| l.name == name)
            .map(|i| i + 1)
    }

    /// Name of landmark id `id` (1-based); `None` for background and unknown ids.
    pub fn landmark_name(&self, id: usize) -> Option<&str> {
        id.checked_sub(1)
            .and_then(|i| self.landmarks.get(i))
            .map(|l| l.name.as_str())
    }

    /// The landmark id `id` becomes when the image is mirrored left-right: its twin's,
    /// or itself (also for background and unknown ids).
    pub fn mirrored_landmark_id(&self, id: usize) -> usize {
        id.checked_sub(1)
            .and_then(|i| self.landmarks.get(i))
            .and_then(|l| l.twin.as_deref())
            .and_then(|twin| self.landmark_id(twin))
            .unwrap_or(id)
    }

    /// The landmarks garment id `garment_id` lists, in outline order (empty for an
    /// unknown id).
    pub fn garment_landmarks(&self, garment_id: usize) -> &[String] {
        self.garments
            .get(garment_id)
            .map(|g| g.landmarks.as_slice())
            .unwrap_or(&[])
    }

    /// How many points of landmark `landmark_id` a garment of class `garment_id` can
    /// show: the landmark's `per_garment` when the garment lists it or it is on every
    /// garment, else 0 (and 0 for background and unknown ids).
    pub fn max_landmark_instances(&self, garment_id: usize, landmark_id: usize) -> usize {
        let Some(class) = landmark_id
            .checked_sub(1)
            .and_then(|i| self.landmarks.get(i))
        else {
            return 0;
        };
        let listed = self.garment_landmarks(garment_id).contains(&class.name);
        if garment_id < self.garments.len() && (listed || class.every_garment) {
            class.per_garment
        } else {
            0
        }
    }

    /// Checks every rule: format version; 1 to [`MAX_CLASSES`] classes of each kind;
    /// names non-empty without surrounding whitespace and unique within their kind; each
    /// garment lists known landmarks, each once; twins are other classes and mutual;
    /// `per_garment` at least 1.
    pub fn check(&self) -> Result<(), TaxonomyError> {
        if self.format_version != TAXONOMY_FORMAT_VERSION {
            return Err(TaxonomyError::Version {
                found: self.format_version,
            });
        }
        check_name("taxonomy", &self.name)?;
        check_names("garment", self.garment_names())?;
        check_names("landmark", self.landmark_names())?;
        for g in &self.garments {
            for (i, l) in g.landmarks.iter().enumerate() {
                if self.landmark_id(l).is_none() {
                    return Err(TaxonomyError::UnknownLandmark {
                        garment: g.name.clone(),
                        landmark: l.clone(),
                    });
                }
                if g.landmarks[..i].contains(l) {
                    return Err(TaxonomyError::RepeatedLandmark {
                        garment: g.name.clone(),
                        landmark: l.clone(),
                    });
                }
            }
        }
        for l in &self.landmarks {
            if l.per_garment == 0 {
                return Err(TaxonomyError::ZeroPerGarment {
                    landmark: l.name.clone(),
                });
            }
            let Some(twin) = &l.twin else { continue };
            let bad = |reason: String| TaxonomyError::BadTwin {
                landmark: l.name.clone(),
                twin: twin.clone(),
                reason,
            };
            if *twin == l.name {
                return Err(bad("itself (leave the twin out)".to_string()));
            }
            let Some(other) = self.landmarks.iter().find(|o| o.name == *twin) else {
                return Err(bad("which is not a landmark class".to_string()));
            };
            if other.twin.as_deref() != Some(l.name.as_str()) {
                return Err(bad(match &other.twin {
                    Some(back) => format!("whose twin is {back:?}"),
                    None => "which has no twin".to_string(),
                }));
            }
        }
        Ok(())
    }

    /// Why ids of `self` do not mean what they mean in `other`, or `None` when both name
    /// the same garment and landmark classes in the same order (twins, colours and
    /// garment lists may differ: they do not change what an id means). The reason names
    /// the first class that differs.
    pub fn mismatch(&self, other: &Taxonomy) -> Option<String> {
        let kinds = [
            ("garment", self.garment_names(), other.garment_names()),
            ("landmark", self.landmark_names(), other.landmark_names()),
        ];
        for (what, ours, theirs) in kinds {
            if ours == theirs {
                continue;
            }
            let at = ours.iter().zip(&theirs).position(|(a, b)| a != b);
            return Some(match at {
                Some(i) => format!(
                    "{what} class {} is {:?} in taxonomy {:?} and {:?} in taxonomy {:?}",
                    if what == "garment" { i } else { i + 1 },
                    ours[i],
                    self.name,
                    theirs[i],
                    other.name
                ),
                None => format!(
                    "taxonomy {:?} has {} {what} classes and taxonomy {:?} {}",
                    self.name,
                    ours.len(),
                    other.name,
                    theirs.len()
                ),
            });
        }
        None
    }

    /// Reads and checks a `taxonomy.json`.
    pub fn read(path: &Path) -> Result<Taxonomy, TaxonomyError> {
        let text = std::fs::read_to_string(path).map_err(|source| TaxonomyError::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        let taxonomy: Taxonomy =
            serde_json::from_str(&text).map_err(|source| TaxonomyError::Json {
                path: path.to_path_buf(),
                source,
            })?;
        taxonomy.check().map_err(|e| TaxonomyError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        Ok(taxonomy)
    }

    /// [`Taxonomy::read`] of `path` when it exists, else CTU's: a bundle or run written
    /// before they carried `taxonomy.json` is a CTU one.
    pub fn read_or_ctu(path: &Path) -> Result<Taxonomy, TaxonomyError> {
        if path.symlink_metadata().is_ok() {
            Taxonomy::read(path)
        } else {
            Ok(Taxonomy::ctu())
        }
    }

    /// The taxonomy as pretty JSON, one class a line for landmarks.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a taxonomy always serialises") + "\n"
    }

    /// Writes `taxonomy.json` (not atomically: callers write into a staged directory).
    pub fn write(&self, path: &Path) -> Result<(), TaxonomyError> {
        std::fs::write(path, self.to_json()).map_err(|source| TaxonomyError::Io {
            action: "write",
            path: path.to_path_buf(),
            source,
        })
    }
}

fn check_name(what: &'static str, name: &str) -> Result<(), TaxonomyError> {
    if name.is_empty() || name.trim() != name {
        return Err(TaxonomyError::BadName {
            what,
            name: name.to_string(),
        });
    }
    Ok(())
}

fn check_names(what: &'static str, names: Vec<&str>) -> Result<(), TaxonomyError> {
    if names.is_empty() || names.len() > MAX_CLASSES {
        return Err(TaxonomyError::Count {
            what,
            count: names.len(),
        });
    }
    for (i, name) in names.iter().enumerate() {
        check_name(what, name)?;
        if names[..i].contains(name) {
            return Err(TaxonomyError::Duplicate {
                what,
                name: name.to_string(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An aRTF-like taxonomy: a towel with four corners (twins across) and shorts with a
    /// waist pair and a crotch.
    fn small() -> Taxonomy {
        let twin = |name: &str, twin: &str| LandmarkClass {
            twin: Some(twin.to_string()),
            ..LandmarkClass::new(name)
        };
        Taxonomy {
            format_version: 1,
            name: "small".to_string(),
            garments: vec![
                GarmentClass {
                    name: "towel".to_string(),
                    landmarks: vec!["corner-left".to_string(), "corner-right".to_string()],
                },
                GarmentClass {
                    name: "shorts".to_string(),
                    landmarks: vec![
                        "waist-left".to_string(),
                        "waist-right".to_string(),
                        "crotch".to_string(),
                    ],
                },
            ],
            landmarks: vec![
                twin("corner-left", "corner-right"),
                twin("corner-right", "corner-left"),
                twin("waist-left", "waist-right"),
                twin("waist-right", "waist-left"),
                LandmarkClass::new("crotch"),
            ],
        }
    }

    /// The built-in CTU taxonomy agrees with the constants and the free functions for
    /// every id, background and one past the last landmark included.
    #[test]
    fn ctu_agrees_with_the_constants() {
        let ctu = Taxonomy::ctu();
        ctu.check().unwrap();
        assert!(ctu.is_ctu());
        assert_eq!(ctu.n_garments(), crate::N_GARMENTS);
        assert_eq!(ctu.n_landmarks(), crate::N_LANDMARKS);
        for l in 0..=crate::N_LANDMARKS + 1 {
            assert_eq!(ctu.landmark_name(l), crate::landmark_name(l), "{l}");
            assert_eq!(
                ctu.mirrored_landmark_id(l),
                crate::mirrored_landmark_id(l),
                "{l}"
            );
            // Unlike the free function, an unknown garment can show no fold line either.
            assert_eq!(ctu.max_landmark_instances(crate::N_GARMENTS, l), 0);
            for g in 0..crate::N_GARMENTS {
                assert_eq!(
                    ctu.max_landmark_instances(g, l),
                    crate::max_landmark_instances(g, l),
                    "garment {g} landmark {l}"
                );
            }
        }
        for g in 0..crate::N_GARMENTS {
            assert_eq!(ctu.garment_landmarks(g), crate::garment_landmarks(g));
        }
    }

    #[test]
    fn json_round_trips_and_leaves_defaults_out() {
        let ctu = Taxonomy::ctu();
        let json = ctu.to_json();
        assert_eq!(serde_json::from_str::<Taxonomy>(&json).unwrap(), ctu);
        // crotch has no twin and one point: only its name is written.
        assert!(
            json.contains("{\n      \"name\": \"crotch\"\n    }"),
            "{json}"
        );
        assert!(json.contains("\"per_garment\": 2"));
        let dir = std::env::temp_dir().join(format!("garm-taxonomy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("taxonomy.json");
        small().write(&path).unwrap();
        assert_eq!(Taxonomy::read(&path).unwrap(), small());
        // A rule broken in the file names the rule and the file.
        std::fs::write(&path, json.replace("\"polo\"", "\"pants\"")).unwrap();
        let err = Taxonomy::read(&path).unwrap_err().to_string();
        assert!(
            err.starts_with("two garment classes are named \"pants\" in "),
            "{err}"
        );
        assert!(err.ends_with("taxonomy.json"), "{err}");
        std::fs::write(&path, "{\"name\": \"x\"}").unwrap();
        let err = Taxonomy::read(&path).unwrap_err().to_string();
        assert!(
            err.starts_with("malformed taxonomy (missing field"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ids_and_instances_follow_the_lists() {
        let t = small();
        t.check().unwrap();
        assert_eq!(t.garment_id("shorts"), Some(1));
        assert_eq!(t.landmark_id("crotch"), Some(5));
        assert_eq!(t.landmark_name(0), None);
        assert_eq!(t.mirrored_landmark_id(1), 2);
        assert_eq!(t.mirrored_landmark_id(5), 5);
        assert_eq!(t.max_landmark_instances(0, 1), 1);
        assert_eq!(t.max_landmark_instances(0, 5), 0, "a towel has no crotch");
        assert_eq!(t.max_landmark_instances(1, 5), 1);
        assert_eq!(t.max_landmark_instances(2, 5), 0, "no garment 2");
        assert!(!t.is_ctu());
    }

    /// A change that breaks one rule of a taxonomy.
    type Breaker = Box<dyn Fn(&mut Taxonomy)>;

    /// Each broken rule is its own error, with the class named.
    #[test]
    fn broken_rules_are_refused_by_name() {
        let cases: Vec<(Breaker, &str)> = vec![
            (
                Box::new(|t| t.format_version = 2),
                "taxonomy format version 2",
            ),
            (Box::new(|t| t.garments.clear()), "0 garment classes"),
            (
                Box::new(|t| t.name = " small".into()),
                "taxonomy name \" small\"",
            ),
            (
                Box::new(|t| t.landmarks[4].name = "".into()),
                "landmark name \"\"",
            ),
            (
                Box::new(|t| t.garments[1].name = "towel".into()),
                "two garment classes are named \"towel\"",
            ),
            (
                Box::new(|t| t.garments[0].landmarks.push("hood".into())),
                "garment \"towel\" lists \"hood\", which is not a landmark class",
            ),
            (
                Box::new(|t| t.garments[0].landmarks.push("corner-left".into())),
                "garment \"towel\" lists \"corner-left\" twice",
            ),
            (
                Box::new(|t| t.landmarks[4].twin = Some("crotch".into())),
                "landmark \"crotch\" has the twin \"crotch\", itself",
            ),
            (
                Box::new(|t| t.landmarks[4].twin = Some("waist-left".into())),
                "landmark \"crotch\" has the twin \"waist-left\", whose twin is \"waist-right\"",
            ),
            (
                Box::new(|t| t.landmarks[1].twin = None),
                "landmark \"corner-left\" has the twin \"corner-right\", which has no twin",
            ),
            (
                Box::new(|t| t.landmarks[2].per_garment = 0),
                "landmark \"waist-left\" has per_garment 0",
            ),
        ];
        for (break_it, want) in cases {
            let mut t = small();
            break_it(&mut t);
            let err = t.check().unwrap_err().to_string();
            assert!(
                err.starts_with(want),
                "{err:?} does not start with {want:?}"
            );
        }
    }

    #[test]
    fn a_mismatch_names_the_first_differing_class() {
        let ctu = Taxonomy::ctu();
        assert_eq!(small().mismatch(&small()), None);
        let mut recoloured = small();
        recoloured.landmarks[0].colour = Some([1, 2, 3]);
        assert_eq!(small().mismatch(&recoloured), None, "colours keep the ids");
        assert_eq!(
            small().mismatch(&ctu).unwrap(),
            "garment class 0 is \"towel\" in taxonomy \"small\" and \"pants\" in taxonomy \"ctu\""
        );
        let mut fewer = small();
        fewer.landmarks.pop();
        fewer.garments[1].landmarks.pop();
        assert_eq!(
            small().mismatch(&fewer).unwrap(),
            "taxonomy \"small\" has 5 landmark classes and taxonomy \"small\" 4"
        );
    }
}
