//! What an existing output folder is, told from the files its writer leaves, so that
//! `--force` replaces only an output of the kind the command writes and nothing a person
//! put inside it.

use std::path::Path;

use super::files::read_json;
use super::format::{
    AUGMENT_FILE, BundleKind, BundleMeta, EXPORT_FILE, ExportFormat, ExportRecord, FORMAT_VERSION,
    GROUPS, IMAGES_DIR, IMPORT_REPORT_FILE, LANDMARKS_FILE, MANIFEST_FILE, META_FILE, SPLIT_FILE,
    SPLIT_INFO_FILE, TAXONOMY_FILE, WARDROBE_FILE,
};

/// The record `garm-data dev` writes beside a development bundle's tables.
pub const DEV_FILE: &str = "dev.json";

/// The kinds of output folder the dataset commands write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// A bundle of `garm-data import` (`bundle.json` kind `imported`, no `dev.json`).
    ImportedBundle,
    /// A bundle of `garm-data augment` (`bundle.json` kind `augmented`).
    AugmentedBundle,
    /// A development bundle of `garm-data dev` (kind `imported` with `dev.json`).
    DevBundle,
    /// A CTU tree of `garm-data synth`: its groups and `wardrobe.json`, nothing else.
    SynthCtuTree,
    /// An export of `garm-data export` in this format (`export.json`).
    Export(ExportFormat),
}

impl OutputKind {
    /// The kind in words, for messages.
    pub fn describe(self) -> &'static str {
        match self {
            OutputKind::ImportedBundle => "an imported bundle",
            OutputKind::AugmentedBundle => "an augmented bundle",
            OutputKind::DevBundle => "a development bundle",
            OutputKind::SynthCtuTree => "a synthetic CTU tree",
            OutputKind::Export(ExportFormat::Coco) => "a COCO export",
            OutputKind::Export(ExportFormat::YoloPose) => "a YOLO-pose export",
        }
    }
}

/// Every file or folder a bundle writer puts at a bundle's top.
const BUNDLE_ENTRIES: [&str; 10] = [
    META_FILE,
    TAXONOMY_FILE,
    MANIFEST_FILE,
    LANDMARKS_FILE,
    SPLIT_FILE,
    SPLIT_INFO_FILE,
    IMAGES_DIR,
    IMPORT_REPORT_FILE,
    AUGMENT_FILE,
    DEV_FILE,
];

/// What the existing folder `dir` is: `Ok(None)` when it is empty, `Ok(Some(kind))` when
/// it holds exactly what that kind's writer writes, else the reason it is neither, naming
/// the first file that no writer of this crate leaves.
pub fn identify(dir: &Path) -> Result<Option<OutputKind>, String> {
    let names = entry_names(dir)?;
    if names.is_empty() {
        return Ok(None);
    }
    if names.iter().any(|n| n == META_FILE) {
        return identify_bundle(dir, &names).map(Some);
    }
    if names.iter().any(|n| n == WARDROBE_FILE) {
        return identify_ctu_tree(dir, &names).map(Some);
    }
    if names.iter().any(|n| n == EXPORT_FILE) {
        return identify_export(dir, &names).map(Some);
    }
    Err("it holds neither a bundle.json, a wardrobe.json nor an export.json".to_string())
}

fn entry_names(dir: &Path) -> Result<Vec<String>, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("cannot list it: {e}"))?;
    let mut names = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| format!("cannot list it: {e}"))?;
        names.push(entry.file_name().to_string_lossy().into_owned());
    }
    names.sort();
    Ok(names)
}

fn identify_bundle(dir: &Path, names: &[String]) -> Result<OutputKind, String> {
    let meta: BundleMeta =
        read_json(&dir.join(META_FILE)).map_err(|e| format!("its bundle.json is not one: {e}"))?;
    if meta.format_version != FORMAT_VERSION {
        return Err(format!(
            "its bundle.json has format version {} (this build writes {FORMAT_VERSION})",
            meta.format_version
        ));
    }
    if let Some(extra) = names.iter().find(|n| !BUNDLE_ENTRIES.contains(&n.as_str())) {
        return Err(format!("it holds {extra:?}, which no bundle writer writes"));
    }
    let images = dir.join(IMAGES_DIR);
    if images.symlink_metadata().is_ok() {
        if !images.symlink_metadata().is_ok_and(|m| m.is_dir()) {
            return Err("its images is not a folder".to_string());
        }
        let inside = entry_names(&images)?;
        if let Some(extra) = inside
            .iter()
            .find(|n| !is_plain_file(&images.join(n), ".png"))
        {
            return Err(format!(
                "its images/ holds {extra:?}, which is not a bundle image"
            ));
        }
    }
    Ok(match meta.kind {
        BundleKind::Augmented => OutputKind::AugmentedBundle,
        BundleKind::Imported if names.iter().any(|n| n == DEV_FILE) => OutputKind::DevBundle,
        BundleKind::Imported => OutputKind::ImportedBundle,
    })
}

fn identify_ctu_tree(dir: &Path, names: &[String]) -> Result<OutputKind, String> {
    if let Some(extra) = names
        .iter()
        .find(|n| n.as_str() != WARDROBE_FILE && !GROUPS.contains(&n.as_str()))
    {
        return Err(format!("it holds {extra:?}, which synth does not write"));
    }
    let _: serde_json::Value = read_json(&dir.join(WARDROBE_FILE))
        .map_err(|e| format!("its wardrobe.json is not one: {e}"))?;
    for group in names.iter().filter(|n| GROUPS.contains(&n.as_str())) {
        let folder = dir.join(group);
        if !folder.symlink_metadata().is_ok_and(|m| m.is_dir()) {
            return Err(format!("its {group} is not a folder"));
        }
        for name in entry_names(&folder)? {
            let path = folder.join(&name);
            if !is_sample_file(&name) || !is_plain_file(&path, "") {
                return Err(format!(
                    "its {group}/ holds {name:?}, which synth does not write"
                ));
            }
        }
    }
    Ok(OutputKind::SynthCtuTree)
}

/// An export: `export.json` names the format, and the folder holds only that format's
/// entries, their folders only split folders of plain files.
fn identify_export(dir: &Path, names: &[String]) -> Result<OutputKind, String> {
    let record: ExportRecord = read_json(&dir.join(EXPORT_FILE))
        .map_err(|e| format!("its export.json is not one: {e}"))?;
    let entries = record.format.entries();
    if let Some(extra) = names.iter().find(|n| !entries.contains(&n.as_str())) {
        return Err(format!(
            "it holds {extra:?}, which garm-data export does not write"
        ));
    }
    for name in names.iter().filter(|n| !n.contains('.')) {
        let folder = dir.join(name);
        if !folder.symlink_metadata().is_ok_and(|m| m.is_dir()) {
            return Err(format!("its {name} is not a folder"));
        }
        for inner in entry_names(&folder)? {
            let path = folder.join(&inner);
            let plain_files = path.symlink_metadata().is_ok_and(|m| m.is_dir())
                && entry_names(&path)?
                    .iter()
                    .all(|f| is_plain_file(&path.join(f), ""));
            if !(plain_files || name == "annotations" && is_plain_file(&path, ".json")) {
                return Err(format!(
                    "its {name}/ holds {inner:?}, which garm-data export does not write"
                ));
            }
        }
    }
    Ok(OutputKind::Export(record.format))
}

/// A regular file (not a symlink, not a folder) whose name ends with `suffix`.
fn is_plain_file(path: &Path, suffix: &str) -> bool {
    let named = path
        .file_name()
        .is_some_and(|n| n.to_string_lossy().ends_with(suffix));
    named && path.symlink_metadata().is_ok_and(|m| m.is_file())
}

/// The names synth gives a sample's files: `clo` + a letter + digits + `.yaml` or `.png`.
fn is_sample_file(name: &str) -> bool {
    let Some(stem) = name
        .strip_suffix(".yaml")
        .or_else(|| name.strip_suffix(".png"))
    else {
        return false;
    };
    let Some(rest) = stem.strip_prefix("clo") else {
        return false;
    };
    let mut chars = rest.chars();
    chars.next().is_some_and(|c| c.is_ascii_uppercase())
        && !chars.as_str().is_empty()
        && chars.as_str().chars().all(|c| c.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_file_names_are_those_synth_writes() {
        for ok in ["cloA00001.yaml", "cloC00012.png", "cloD1.png"] {
            assert!(is_sample_file(ok), "{ok}");
        }
        for bad in [
            "cloA.yaml",
            "clo00001.yaml",
            "cloa00001.png",
            "thesis.tex",
            "cloA0001x.png",
        ] {
            assert!(!is_sample_file(bad), "{bad}");
        }
    }
}
