//! The taxonomy of a COCO file: categories become garment classes, keypoint names become
//! landmark classes (merged across categories by name), and each category's keypoint
//! slots map to landmark ids.
//!
//! Slots `NAME-a`, `NAME-b`, ... (a run of one-letter suffixes from `a`) are the points of
//! one class `NAME` that a garment shows more than once, as `garm-data export` writes the
//! two ends of CTU's fold lines; every other keypoint name is a class of its own.

use garm_taxonomy::{GarmentClass, LandmarkClass, TAXONOMY_FORMAT_VERSION, Taxonomy};

use super::format::CocoInput;

/// The file's classes and, per category (in file order), the landmark id of each slot.
#[derive(Debug, Clone, PartialEq)]
pub struct CocoClasses {
    /// The taxonomy the import writes into the bundle.
    pub taxonomy: Taxonomy,
    /// `(category id, landmark id of each keypoint slot)`, in category order (= garment id).
    pub categories: Vec<(u64, Vec<usize>)>,
}

impl CocoClasses {
    /// The garment id and slot landmark ids of category `category_id`.
    pub fn category(&self, category_id: u64) -> Option<(usize, &[usize])> {
        self.categories
            .iter()
            .position(|(id, _)| *id == category_id)
            .map(|g| (g, self.categories[g].1.as_slice()))
    }
}

/// The classes of `input`, named `name`. Twins come from `flip_pairs` when given (each
/// pair both ways; a name in no pair has none), else from the names
/// ([`garm_taxonomy::twin_by_name`]). A file that records its taxonomy
/// (`garmnet_taxonomy`, written by `garm-data export`) keeps it when its categories and
/// keypoints agree with it. Errors say what is wrong, naming the category or keypoint.
pub fn classes_of(
    input: &CocoInput,
    name: &str,
    flip_pairs: Option<&[(String, String)]>,
) -> Result<CocoClasses, String> {
    if input.categories.is_empty() {
        return Err("no categories".to_string());
    }
    for (i, c) in input.categories.iter().enumerate() {
        if let Some(first) = input.categories[..i]
            .iter()
            .find(|o| o.id == c.id || o.name == c.name)
        {
            return Err(format!(
                "categories {} ({:?}) and {} ({:?}) share an id or a name",
                first.id, first.name, c.id, c.name
            ));
        }
    }
    // Per category: its classes in slot order, as (class name, point index within it).
    let slots: Vec<Vec<(String, usize)>> = input
        .categories
        .iter()
        .map(|c| collapse_slots(&c.keypoints))
        .collect();
    let recorded = input
        .garmnet_taxonomy
        .as_ref()
        .filter(|t| t.check().is_ok() && agrees(t, input, &slots));
    let taxonomy = match recorded {
        Some(t) if flip_pairs.is_none() => t.clone(),
        _ => derive(input, name, &slots, flip_pairs)?,
    };
    taxonomy.check().map_err(|e| e.to_string())?;
    let categories = input
        .categories
        .iter()
        .zip(&slots)
        .map(|(c, s)| {
            let ids = s
                .iter()
                .map(|(class, _)| {
                    taxonomy
                        .landmark_id(class)
                        .expect("every slot's class is one")
                })
                .collect();
            (c.id, ids)
        })
        .collect();
    Ok(CocoClasses {
        taxonomy,
        categories,
    })
}

/// Whether the recorded taxonomy `t` has the file's categories, in order, and every
/// keypoint's class with room for its points.
fn agrees(t: &Taxonomy, input: &CocoInput, slots: &[Vec<(String, usize)>]) -> bool {
    let names: Vec<&str> = input.categories.iter().map(|c| c.name.as_str()).collect();
    names == t.garment_names()
        && slots.iter().flatten().all(|(class, end)| {
            t.landmark_id(class)
                .is_some_and(|id| *end < t.landmarks[id - 1].per_garment)
        })
}

/// A taxonomy built from the categories: landmark classes in first-seen order.
fn derive(
    input: &CocoInput,
    name: &str,
    slots: &[Vec<(String, usize)>],
    flip_pairs: Option<&[(String, String)]>,
) -> Result<Taxonomy, String> {
    let mut landmarks: Vec<LandmarkClass> = Vec::new();
    for (class, end) in slots.iter().flatten() {
        match landmarks.iter_mut().find(|l| l.name == *class) {
            Some(l) => l.per_garment = l.per_garment.max(end + 1),
            None => landmarks.push(LandmarkClass {
                per_garment: end + 1,
                ..LandmarkClass::new(class.clone())
            }),
        }
    }
    let names: Vec<String> = landmarks.iter().map(|l| l.name.clone()).collect();
    match flip_pairs {
        Some(pairs) => {
            for (a, b) in pairs {
                for (from, to) in [(a, b), (b, a)] {
                    let Some(l) = landmarks.iter_mut().find(|l| l.name == *from) else {
                        return Err(format!(
                            "flip pair ({a}, {b}) names {from:?}, which no category has as a keypoint"
                        ));
                    };
                    if l.twin.as_ref().is_some_and(|t| t != to) {
                        return Err(format!("keypoint {from:?} is in two flip pairs"));
                    }
                    l.twin = Some(to.clone());
                }
            }
        }
        None => {
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            for l in &mut landmarks {
                l.twin = garm_taxonomy::twin_by_name(&l.name, &refs).map(str::to_string);
            }
        }
    }
    let garments = input
        .categories
        .iter()
        .zip(slots)
        .map(|(c, s)| {
            let mut listed: Vec<String> = Vec::new();
            for (class, _) in s {
                if !listed.contains(class) {
                    listed.push(class.clone());
                }
            }
            GarmentClass {
                name: c.name.clone(),
                landmarks: listed,
            }
        })
        .collect();
    Ok(Taxonomy {
        format_version: TAXONOMY_FORMAT_VERSION,
        name: name.to_string(),
        garments,
        landmarks,
    })
}

/// The class and point index of each keypoint name: `NAME-a`, `NAME-b`, ... become
/// `(NAME, 0)`, `(NAME, 1)`, ... when the category has the whole run from `-a`; any other
/// name is `(name, 0)`.
pub fn collapse_slots(keypoints: &[String]) -> Vec<(String, usize)> {
    let split = |k: &str| -> Option<(String, usize)> {
        let (base, suffix) = k.rsplit_once('-')?;
        let b = suffix.as_bytes();
        (b.len() == 1 && b[0].is_ascii_lowercase() && !base.is_empty())
            .then(|| (base.to_string(), usize::from(b[0] - b'a')))
    };
    keypoints
        .iter()
        .map(|k| match split(k) {
            // Collapsed only when every earlier point of the run is there too.
            Some((base, end))
                if (0..=end.max(1)).all(|e| {
                    let want = format!("{base}-{}", char::from(b'a' + e as u8));
                    keypoints.contains(&want)
                }) =>
            {
                (base, end)
            }
            _ => (k.clone(), 0),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coco::format::CocoInputCategory;

    fn input(categories: &[(&str, &[&str])]) -> CocoInput {
        CocoInput {
            images: Vec::new(),
            annotations: Vec::new(),
            categories: categories
                .iter()
                .enumerate()
                .map(|(i, (name, kps))| CocoInputCategory {
                    id: i as u64 + 1,
                    name: name.to_string(),
                    keypoints: kps.iter().map(|k| k.to_string()).collect(),
                })
                .collect(),
            garmnet_taxonomy: None,
        }
    }

    #[test]
    fn runs_of_suffixes_collapse_and_lone_ones_do_not() {
        let names: Vec<String> = ["fold-a", "fold-b", "seam-b", "sleeve-l", "x-a"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let got = collapse_slots(&names);
        // fold-a, fold-b: a run; seam-b without seam-a and x-a without x-b: their own
        // classes; sleeve-l is not a run from -a.
        assert_eq!(
            got,
            [
                ("fold".into(), 0),
                ("fold".into(), 1),
                ("seam-b".into(), 0),
                ("sleeve-l".into(), 0),
                ("x-a".into(), 0)
            ]
        );
    }

    #[test]
    fn categories_merge_keypoints_by_name_and_twins_come_from_names() {
        let file = input(&[
            ("towel", &["corner_left", "corner_right"]),
            (
                "shorts",
                &["waist_left", "waist_right", "corner_left", "crotch"],
            ),
        ]);
        let c = classes_of(&file, "mine", None).unwrap();
        let t = &c.taxonomy;
        assert_eq!(
            t.landmark_names(),
            [
                "corner_left",
                "corner_right",
                "waist_left",
                "waist_right",
                "crotch"
            ]
        );
        assert_eq!(t.garment_names(), ["towel", "shorts"]);
        assert_eq!(t.garments[1].landmarks.len(), 4);
        assert_eq!(t.mirrored_landmark_id(1), 2);
        assert_eq!(t.mirrored_landmark_id(5), 5);
        assert_eq!(c.category(2), Some((1, &[3, 4, 1, 5][..])));
        assert_eq!(c.category(9), None);
    }

    #[test]
    fn flip_pairs_replace_the_names_and_are_checked() {
        let file = input(&[("tee", &["a", "b", "neck"])]);
        let pairs = [("a".to_string(), "b".to_string())];
        let t = classes_of(&file, "tee", Some(&pairs)).unwrap().taxonomy;
        assert_eq!(t.mirrored_landmark_id(1), 2);
        let bad = [("a".to_string(), "hood".to_string())];
        let err = classes_of(&file, "tee", Some(&bad)).unwrap_err();
        assert!(err.contains("\"hood\", which no category has"), "{err}");
        let twice = [
            ("a".to_string(), "b".to_string()),
            ("a".to_string(), "neck".to_string()),
        ];
        let err = classes_of(&file, "tee", Some(&twice)).unwrap_err();
        assert!(err.contains("\"a\" is in two flip pairs"), "{err}");
    }

    #[test]
    fn duplicate_categories_are_refused() {
        let mut file = input(&[("tee", &["a"]), ("towel", &["a"])]);
        file.categories[1].name = "tee".into();
        assert!(
            classes_of(&file, "x", None)
                .unwrap_err()
                .contains("share an id or a name")
        );
    }
}
