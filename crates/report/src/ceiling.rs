//! The detector ceiling (`RUNS/ceiling.json`, written by the model side): the best scores any
//! model can reach with a given landmark grid and box, ground-truth targets decoded as
//! predictions; shown as a table in the appendix when the file exists.

use std::path::Path;

use serde::Deserialize;

use crate::error::ReportError;
use crate::stats::pct1;
use crate::table::{Align, TextTable};

/// The file name of the ceiling file inside the runs folder.
pub const CEILING_FILE: &str = "ceiling.json";

/// `ceiling.json`: `{"ceilings": [Ceiling, ...]}`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ceilings {
    /// One entry per profile (or grid) measured, in file order.
    pub ceilings: Vec<Ceiling>,
}

/// One measured ceiling.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ceiling {
    /// Profile name, e.g. `quick`.
    pub profile: String,
    /// Side of the network's input image, pixels.
    pub image_size_px: u32,
    /// Cells per side of the landmark grid.
    pub grid: u32,
    /// Distance between neighbouring anchors, pixels of the input image.
    pub stride_px: f64,
    /// Side of the square landmark box used for matching, pixels.
    pub box_px: f64,
    /// The feature map the detector reads, e.g. `conv3`.
    pub detector_map: String,
    /// Validation images scored.
    pub images: u32,
    /// Landmark mAP, 11-point, fraction in [0, 1].
    pub map_11pt: f64,
    /// Landmark mAP, all-point, fraction in [0, 1].
    pub map_all: f64,
    /// Classification error, fraction in [0, 1].
    pub classification_error: f64,
    /// Classification + localization error, fraction in [0, 1].
    pub cls_loc_error: f64,
    /// Duplicate landmarks per image (a second positive anchor of one landmark decodes to a
    /// second prediction of its class); absent in older files.
    #[serde(default)]
    pub duplicates_per_image: Option<f64>,
}

impl Ceilings {
    /// Parses and checks the text of a ceiling file; `path` names it in errors.
    pub fn from_json_str(text: &str, path: &Path) -> Result<Self, ReportError> {
        let bad = |reason: String| ReportError::Ceiling {
            reason,
            path: path.to_path_buf(),
        };
        let parsed: Ceilings = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        if parsed.ceilings.is_empty() {
            return Err(bad("the ceilings list is empty".to_owned()));
        }
        for (i, c) in parsed.ceilings.iter().enumerate() {
            let fractions = [
                ("map_11pt", c.map_11pt),
                ("map_all", c.map_all),
                ("classification_error", c.classification_error),
                ("cls_loc_error", c.cls_loc_error),
            ];
            if let Some((name, v)) = fractions
                .iter()
                .find(|(_, v)| !(v.is_finite() && (0.0..=1.0).contains(v)))
            {
                return Err(bad(format!(
                    "ceiling {i} ({}): {name} {v} is not a fraction in [0, 1]",
                    c.profile
                )));
            }
            if let Some(d) = c.duplicates_per_image
                && !(d.is_finite() && d >= 0.0)
            {
                return Err(bad(format!(
                    "ceiling {i} ({}): duplicates_per_image {d} is not a non-negative number",
                    c.profile
                )));
            }
            for (name, v) in [("stride_px", c.stride_px), ("box_px", c.box_px)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(bad(format!(
                        "ceiling {i} ({}): {name} {v} is not a positive number",
                        c.profile
                    )));
                }
            }
        }
        Ok(parsed)
    }

    /// Reads `RUNS/ceiling.json`: `None` when the file does not exist.
    pub fn load(runs_dir: &Path) -> Result<Option<Self>, ReportError> {
        let path = runs_dir.join(CEILING_FILE);
        match std::fs::read_to_string(&path) {
            Ok(text) => Self::from_json_str(&text, &path).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(ReportError::io("read", &path, e)),
        }
    }

    /// The table: one row per ceiling, rates and mAP in percent with one decimal.
    pub fn text_table(&self) -> TextTable {
        let header = [
            "profile",
            "image (px)",
            "grid",
            "stride (px)",
            "box (px)",
            "detector map",
            "val images",
            "mAP 11-pt (%)",
            "mAP all-point (%)",
            "classif. error (%)",
            "classif.+local. error (%)",
            "duplicates per image",
        ];
        let mut align = vec![Align::Right; header.len()];
        align[0] = Align::Left;
        align[5] = Align::Left;
        TextTable {
            header: header.map(String::from).to_vec(),
            align,
            rows: self
                .ceilings
                .iter()
                .map(|c| {
                    vec![
                        c.profile.clone(),
                        c.image_size_px.to_string(),
                        format!("{0} x {0}", c.grid),
                        format!("{:.2}", c.stride_px),
                        format!("{:.2}", c.box_px),
                        format!("`{}`", c.detector_map),
                        c.images.to_string(),
                        pct1(c.map_11pt),
                        pct1(c.map_all),
                        pct1(c.classification_error),
                        pct1(c.cls_loc_error),
                        c.duplicates_per_image
                            .map_or_else(|| "-".to_owned(), |d| format!("{d:.2}")),
                    ]
                })
                .collect(),
        }
    }
}

/// What the ceiling table is, printed under it.
pub const CEILING_NOTE: &str = "Detector ceiling (from `ceiling.json` in the runs folder): \
the scores of the ground-truth targets themselves, encoded on the landmark grid and decoded \
as predictions, so the best any model can reach with that grid, stride and landmark box. \
A ceiling below 100 % means some landmarks cannot be represented (their anchors all went to \
closer landmarks) or get a duplicate (a second anchor above the positive IoU), which counts \
as a false positive.";

#[cfg(test)]
mod tests {
    use super::*;

    const ONE: &str = r#"{"ceilings": [{"profile": "quick", "image_size_px": 128,
        "grid": 14, "stride_px": 8.65, "box_px": 14.86, "detector_map": "conv3",
        "images": 300, "map_11pt": 0.97, "map_all": 0.98, "classification_error": 0.0,
        "cls_loc_error": 0.0}]}"#;

    fn err(text: &str) -> String {
        Ceilings::from_json_str(text, Path::new("/r/ceiling.json"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn the_documented_example_parses_and_renders() {
        let c = Ceilings::from_json_str(ONE, Path::new("ceiling.json")).unwrap();
        assert_eq!(c.ceilings.len(), 1);
        assert_eq!(c.ceilings[0].grid, 14);
        let t = c.text_table();
        assert_eq!(
            t.rows[0],
            [
                "quick", "128", "14 x 14", "8.65", "14.86", "`conv3`", "300", "97.0", "98.0",
                "0.0", "0.0", "-"
            ]
        );
        // `garm ceiling` also writes the duplicates per image; negative is refused.
        let with = ONE.replace(
            "\"cls_loc_error\": 0.0",
            "\"cls_loc_error\": 0.0, \"duplicates_per_image\": 0.25",
        );
        let c = Ceilings::from_json_str(&with, Path::new("ceiling.json")).unwrap();
        assert_eq!(c.text_table().rows[0][11], "0.25");
        assert!(err(&with.replace("0.25", "-1.0")).contains("duplicates_per_image -1"));
    }

    #[test]
    fn malformed_files_are_errors_naming_the_file() {
        let e = err(r#"{"ceilings": [{"profile": "quick"}]}"#);
        assert!(
            e.starts_with("malformed detector ceiling file: missing field"),
            "{e}"
        );
        assert!(e.ends_with(" in /r/ceiling.json"), "{e}");
        assert!(err("not json").ends_with(" in /r/ceiling.json"));
        assert_eq!(
            err(r#"{"ceilings": []}"#),
            "malformed detector ceiling file: the ceilings list is empty in /r/ceiling.json"
        );
        // A percentage where a fraction belongs.
        assert_eq!(
            err(&ONE.replace("0.97", "97.0")),
            "malformed detector ceiling file: ceiling 0 (quick): map_11pt 97 is not a \
             fraction in [0, 1] in /r/ceiling.json"
        );
        // A misspelt key is not silently ignored.
        assert!(err(&ONE.replace("\"map_all\"", "\"map_al\"")).contains("unknown field"));
    }

    #[test]
    fn absent_file_is_none_and_present_file_is_read() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(Ceilings::load(dir.path()).unwrap(), None);
        std::fs::write(dir.path().join(CEILING_FILE), ONE).unwrap();
        let c = Ceilings::load(dir.path()).unwrap().unwrap();
        assert_eq!(c.ceilings[0].detector_map, "conv3");
        std::fs::write(dir.path().join(CEILING_FILE), "{").unwrap();
        let e = Ceilings::load(dir.path()).unwrap_err();
        assert!(matches!(e, ReportError::Ceiling { .. }), "{e}");
    }
}
