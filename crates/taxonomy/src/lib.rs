//! Garment and landmark classes: [`Taxonomy`] (`taxonomy.rs`), the classes a bundle
//! and a run carry in `taxonomy.json`, with CTU's as the built-in default
//! ([`Taxonomy::ctu`]); CTU's names, ids, the landmarks each garment has, the
//! left/right mirror table and the paper's row order as constants; twins read off names
//! (`twins.rs`); and the paper's four ablations ([`Ablation`], `ablation.rs`).
//!
//! This crate depends only on serde so that every other crate (dataset, model, eval,
//! report) can share one definition of the classes.
//!
//! * Garment ids `0..9` follow the original GarmNet code:
//!   `pants, polo, hoody, tshirt, tshirt-long, polo-long, towel, skirt, bluse`.
//! * Landmark ids `1..=27` follow the original code; id `0` is background.
//! * Names are the canonical spelling (`right`, `sleeve`); [`normalise_landmark_name`]
//!   maps the dataset's typos (`rigth`, `sleave`) onto them.

#![deny(missing_docs)]

pub mod ablation;
mod taxonomy;
mod twins;

pub use ablation::Ablation;
pub use taxonomy::{
    GarmentClass, LandmarkClass, MAX_CLASSES, TAXONOMY_FORMAT_VERSION, Taxonomy, TaxonomyError,
};
pub use twins::twin_by_name;

/// Number of garment classes.
pub const N_GARMENTS: usize = 9;
/// Number of landmark classes, background excluded.
pub const N_LANDMARKS: usize = 27;

/// Garment class names, indexed by garment id.
pub const GARMENT_NAMES: [&str; N_GARMENTS] = [
    "pants",
    "polo",
    "hoody",
    "tshirt",
    "tshirt-long",
    "polo-long",
    "towel",
    "skirt",
    "bluse",
];

/// The class repeat factors of the original GarmNet code's augmented data (the paper's
/// A.D. run), indexed by garment id: pants 1, polo 2, hoody 5, tshirt 3, tshirt-long 3,
/// polo-long 5, towel 6, skirt 8, bluse 8.
pub const ORIGINAL_BALANCE_FACTORS: [u32; N_GARMENTS] = [1, 2, 5, 3, 3, 5, 6, 8, 8];

/// Landmark class names, indexed by `landmark_id - 1` (id 0 is background).
pub const LANDMARK_NAMES: [&str; N_LANDMARKS] = [
    "left-leg-outer",
    "left-leg-inner",
    "crotch",
    "right-leg-inner",
    "right-leg-outer",
    "top-right",
    "top-left",
    "right-sleeve-inner",
    "right-sleeve-outer",
    "left-sleeve-outer",
    "left-sleeve-inner",
    "hood-right",
    "hood-top",
    "hood-left",
    "bottom-left",
    "bottom-middle",
    "bottom-right",
    "right-armpit",
    "right-shoulder",
    "neckline-right",
    "collar-right",
    "collar-left",
    "neckline-left",
    "left-shoulder",
    "left-armpit",
    "fold_1",
    "fold_2",
];

/// Landmark names in the row order of the paper's appendix table (Table 2), with the
/// label the paper prints. The paper's labels carry typos (two rows read "Left leg
/// inner"; the fifth is right-leg-outer by position) which we correct here.
pub const PAPER_LANDMARK_ROWS: [(&str, &str); N_LANDMARKS] = [
    ("left-leg-outer", "Left leg outer"),
    ("left-leg-inner", "Left leg inner"),
    ("crotch", "Crotch"),
    ("right-leg-inner", "Right leg inner"),
    ("right-leg-outer", "Right leg outer"),
    ("top-right", "Top right"),
    ("top-left", "Top left"),
    ("right-sleeve-inner", "Right sleeve inner"),
    ("right-sleeve-outer", "Right sleeve outer"),
    ("left-sleeve-inner", "Left sleeve inner"),
    ("left-sleeve-outer", "Left sleeve outer"),
    ("hood-right", "Hood right"),
    ("hood-top", "Hood top"),
    ("hood-left", "Hood left"),
    ("bottom-left", "Bottom left"),
    ("bottom-middle", "Bottom middle"),
    ("bottom-right", "Bottom right"),
    ("right-armpit", "Right armpit"),
    ("right-shoulder", "Right shoulder"),
    ("neckline-right", "Neckline right"),
    ("collar-right", "Collar right"),
    ("collar-left", "Collar left"),
    ("neckline-left", "Neckline left"),
    ("left-shoulder", "Left shoulder"),
    ("left-armpit", "Left armpit"),
    ("fold_1", "Fold 1"),
    ("fold_2", "Fold 2"),
];

const TSHIRT: &[&str] = &[
    "bottom-left",
    "bottom-right",
    "right-armpit",
    "right-sleeve-inner",
    "right-sleeve-outer",
    "right-shoulder",
    "neckline-right",
    "neckline-left",
    "left-shoulder",
    "left-sleeve-outer",
    "left-sleeve-inner",
    "left-armpit",
];
const POLO: &[&str] = &[
    "bottom-left",
    "bottom-right",
    "right-armpit",
    "right-sleeve-inner",
    "right-sleeve-outer",
    "right-shoulder",
    "neckline-right",
    "collar-right",
    "collar-left",
    "neckline-left",
    "left-shoulder",
    "left-sleeve-outer",
    "left-sleeve-inner",
    "left-armpit",
];
const HOODY: &[&str] = &[
    "bottom-left",
    "bottom-right",
    "right-armpit",
    "right-sleeve-inner",
    "right-sleeve-outer",
    "right-shoulder",
    "hood-right",
    "hood-top",
    "hood-left",
    "left-shoulder",
    "left-sleeve-outer",
    "left-sleeve-inner",
    "left-armpit",
];
const PANTS: &[&str] = &[
    "left-leg-outer",
    "left-leg-inner",
    "crotch",
    "right-leg-inner",
    "right-leg-outer",
    "top-right",
    "top-left",
];
const BLUSE: &[&str] = &[
    "bottom-left",
    "bottom-middle",
    "bottom-right",
    "right-armpit",
    "right-shoulder",
    "neckline-right",
    "collar-right",
    "collar-left",
    "neckline-left",
    "left-shoulder",
    "left-armpit",
];
const RECTANGLE: &[&str] = &["bottom-left", "bottom-right", "top-right", "top-left"];

/// The landmarks of a garment class, in the dataset's polygon order (fold points excluded).
pub fn garment_landmarks(garment_id: usize) -> &'static [&'static str] {
    match GARMENT_NAMES.get(garment_id).copied() {
        Some("pants") => PANTS,
        Some("polo") | Some("polo-long") => POLO,
        Some("hoody") => HOODY,
        Some("tshirt") | Some("tshirt-long") => TSHIRT,
        Some("towel") | Some("skirt") => RECTANGLE,
        Some("bluse") => BLUSE,
        _ => &[],
    }
}

/// How many points of landmark `landmark_id` a garment of class `garment_id` can show:
/// 2 for each fold line (`fold_1`, `fold_2`: its two ends, on any garment, since any
/// garment can be folded), 1 for a landmark of the class's outline
/// ([`garment_landmarks`]), 0 otherwise (a crotch on a towel; background; unknown ids).
pub fn max_landmark_instances(garment_id: usize, landmark_id: usize) -> usize {
    match landmark_name(landmark_id) {
        Some("fold_1" | "fold_2") => 2,
        Some(name) if garment_landmarks(garment_id).contains(&name) => 1,
        _ => 0,
    }
}

/// Garment id of a class name (exact, canonical spelling).
pub fn garment_id(name: &str) -> Option<usize> {
    GARMENT_NAMES.iter().position(|n| *n == name)
}

/// Landmark id (1..=27) of a canonical landmark name.
pub fn landmark_id(name: &str) -> Option<usize> {
    LANDMARK_NAMES
        .iter()
        .position(|n| *n == name)
        .map(|i| i + 1)
}

/// Canonical name of a landmark id (1..=27); `None` for background or out of range.
pub fn landmark_name(id: usize) -> Option<&'static str> {
    id.checked_sub(1)
        .and_then(|i| LANDMARK_NAMES.get(i).copied())
}

/// The short key an overlay writes beside a landmark (`--labels short`): the initials of
/// the name's words, upper case, with number words kept whole: `left-sleeve-outer` ->
/// `LSO`, `crotch` -> `C`, `fold_2` -> `F2`. The 27 CTU landmarks get 27 distinct keys
/// (tested); a legend maps them back to names.
pub fn landmark_key(name: &str) -> String {
    name.split(['-', '_', ' '])
        .filter(|w| !w.is_empty())
        .map(|w| {
            if w.bytes().all(|b| b.is_ascii_digit()) {
                w.to_string()
            } else {
                w.chars()
                    .next()
                    .map(|c| c.to_ascii_uppercase())
                    .into_iter()
                    .collect()
            }
        })
        .collect()
}

/// Maps a landmark name as spelled in the CTU files onto its canonical name.
///
/// Known typos: `rigth` for `right` (`rigth-leg-outer`, `collar-rigth`), `sleave` for
/// `sleeve`, `selave` (the paper's table), surrounding whitespace, upper case and `_`
/// for `-` (except in `fold_1`/`fold_2`). Returns `None` for a name that is still
/// unknown afterwards: the caller must treat that as an error, not drop the point.
pub fn normalise_landmark_name(raw: &str) -> Option<&'static str> {
    let lower = raw.trim().to_ascii_lowercase();
    let fixed = lower
        .replace("rigth", "right")
        .replace("sleave", "sleeve")
        .replace("selave", "sleeve");
    if let Some(i) = LANDMARK_NAMES.iter().position(|n| *n == fixed) {
        return Some(LANDMARK_NAMES[i]);
    }
    let dashed = fixed.replace(['_', ' '], "-");
    let folded = dashed.replace("fold-", "fold_");
    LANDMARK_NAMES.iter().copied().find(|n| *n == folded)
}

/// The landmark id a landmark becomes when the image is mirrored left-right
/// (`left-*` <-> `right-*`, `top-left` <-> `top-right`, ...). Ids without a mirror
/// partner (crotch, hood-top, bottom-middle, fold points, background) map to themselves.
pub fn mirrored_landmark_id(id: usize) -> usize {
    let Some(name) = landmark_name(id) else {
        return id;
    };
    let swapped = if name.contains("left") {
        name.replace("left", "right")
    } else if name.contains("right") {
        name.replace("right", "left")
    } else {
        return id;
    };
    landmark_id(&swapped).unwrap_or(id)
}

#[cfg(test)]
mod tests {
    /// Every CTU landmark gets its own key, read off by hand for a few.
    #[test]
    fn landmark_keys_are_short_and_distinct() {
        let keys: Vec<String> = super::LANDMARK_NAMES
            .iter()
            .map(|n| super::landmark_key(n))
            .collect();
        let mut unique = keys.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), keys.len(), "{keys:?}");
        assert!(keys.iter().all(|k| (1..=3).contains(&k.len())), "{keys:?}");
        assert_eq!(super::landmark_key("left-sleeve-outer"), "LSO");
        assert_eq!(super::landmark_key("crotch"), "C");
        assert_eq!(super::landmark_key("fold_2"), "F2");
        assert_eq!(super::landmark_key("neckline-right"), "NR");
    }

    #[test]
    fn instances_per_garment_come_from_the_outline_and_the_fold_lines() {
        let pants = garment_id("pants").unwrap();
        let towel = garment_id("towel").unwrap();
        let crotch = landmark_id("crotch").unwrap();
        assert_eq!(max_landmark_instances(pants, crotch), 1);
        assert_eq!(max_landmark_instances(towel, crotch), 0);
        assert_eq!(
            max_landmark_instances(towel, landmark_id("fold_2").unwrap()),
            2
        );
        assert_eq!(max_landmark_instances(towel, 0), 0, "background");
        assert_eq!(max_landmark_instances(towel, 99), 0, "no such id");
        // Every garment's outline landmark counts once, and the outline lists each once.
        for (g, name) in GARMENT_NAMES.iter().enumerate() {
            let total: usize = (1..=N_LANDMARKS)
                .map(|l| max_landmark_instances(g, l))
                .sum();
            assert_eq!(total, garment_landmarks(g).len() + 4, "{name}");
        }
    }

    use super::*;

    #[test]
    fn typos_normalise_to_canonical_names() {
        assert_eq!(
            normalise_landmark_name("rigth-leg-outer"),
            Some("right-leg-outer")
        );
        assert_eq!(
            normalise_landmark_name("collar-rigth"),
            Some("collar-right")
        );
        assert_eq!(
            normalise_landmark_name("left-sleave-inner"),
            Some("left-sleeve-inner")
        );
        assert_eq!(normalise_landmark_name("fold_1"), Some("fold_1"));
        assert_eq!(normalise_landmark_name("Fold 2"), Some("fold_2"));
        assert_eq!(normalise_landmark_name("left-ear"), None);
    }

    #[test]
    fn ids_follow_the_original_order() {
        assert_eq!(landmark_id("left-leg-outer"), Some(1));
        assert_eq!(landmark_id("fold_2"), Some(27));
        assert_eq!(landmark_name(0), None);
        assert_eq!(landmark_name(3), Some("crotch"));
        assert_eq!(garment_id("bluse"), Some(8));
        assert_eq!(garment_id("blouse"), None);
    }

    #[test]
    fn landmark_counts_per_garment_match_the_dataset() {
        // DESIGN.md section 2: pants 7, polo 14, hoody 13, tshirt 12, tshirt-long 12,
        // polo-long 14, towel 4, skirt 4, bluse 11.
        let counts: Vec<usize> = (0..N_GARMENTS)
            .map(|g| garment_landmarks(g).len())
            .collect();
        assert_eq!(counts, vec![7, 14, 13, 12, 12, 14, 4, 4, 11]);
        for g in 0..N_GARMENTS {
            for name in garment_landmarks(g) {
                assert!(
                    landmark_id(name).is_some(),
                    "{name} is not a landmark class"
                );
            }
        }
    }

    #[test]
    fn mirroring_swaps_sides_and_is_an_involution() {
        let id = |n| landmark_id(n).unwrap();
        assert_eq!(
            mirrored_landmark_id(id("left-sleeve-outer")),
            id("right-sleeve-outer")
        );
        assert_eq!(mirrored_landmark_id(id("top-left")), id("top-right"));
        assert_eq!(mirrored_landmark_id(id("collar-right")), id("collar-left"));
        assert_eq!(mirrored_landmark_id(id("crotch")), id("crotch"));
        assert_eq!(mirrored_landmark_id(id("fold_1")), id("fold_1"));
        for i in 0..=N_LANDMARKS {
            assert_eq!(mirrored_landmark_id(mirrored_landmark_id(i)), i);
        }
        // Every landmark with a side has a partner, so the table is complete.
        for i in 1..=N_LANDMARKS {
            let name = landmark_name(i).unwrap();
            if name.contains("left") || name.contains("right") {
                assert_ne!(mirrored_landmark_id(i), i, "{name} has no mirror partner");
            }
        }
    }

    #[test]
    fn paper_rows_cover_every_landmark_once() {
        let mut names: Vec<&str> = PAPER_LANDMARK_ROWS.iter().map(|(n, _)| *n).collect();
        names.sort();
        let mut all = LANDMARK_NAMES.to_vec();
        all.sort();
        assert_eq!(names, all);
    }
}
