//! The atomic bundle writer and the rule for which existing outputs `--force` may replace.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use garm_io::IoError;
use garm_taxonomy::Taxonomy;

use super::files::{write_json, write_json_atomic};
use super::format::{
    BundleKind, BundleMeta, FORMAT_VERSION, IMAGES_DIR, META_FILE, SPLIT_FILE, SPLIT_INFO_FILE,
    SplitInfo, TAXONOMY_FILE, file_check, table_checks,
};
use super::ownership::{OutputKind, identify};
use super::tables::{write_split, write_tables};
use crate::error::DataError;
use crate::sample::{SampleRecord, Split};

/// Builds a bundle (or any output directory) in `OUT.tmp-<pid>` (a
/// [`garm_io::Staged`] directory, so Ctrl-C removes it once
/// [`garm_io::interrupt::install`] has run) and renames it to `OUT` in
/// [`BundleWriter::finish`]; dropping it unfinished removes the temporary
/// directory.
#[derive(Debug)]
pub struct BundleWriter {
    staged: garm_io::Staged,
}

impl BundleWriter {
    /// Checks that `out` may be written (absent, or `force` and replaceable; not
    /// overlapping any of `inputs`) and creates the temporary directory with its
    /// `images/` folder.
    pub fn create(
        out: &Path,
        force: bool,
        inputs: &[&Path],
        kind: OutputKind,
    ) -> Result<BundleWriter, DataError> {
        let writer = BundleWriter::create_empty(out, force, inputs, kind)?;
        std::fs::create_dir(writer.images_dir())
            .map_err(|e| DataError::io("create directory", writer.images_dir(), e))?;
        Ok(writer)
    }

    /// Like [`BundleWriter::create`] but without the `images/` folder (for other
    /// output trees, such as a synthetic CTU tree).
    pub fn create_empty(
        out: &Path,
        force: bool,
        inputs: &[&Path],
        kind: OutputKind,
    ) -> Result<BundleWriter, DataError> {
        check_output(out, force, inputs, kind)?;
        if out.file_name().is_none() {
            return Err(DataError::InvalidParameter {
                what: "output path",
                reason: format!("{} has no file name", out.display()),
            });
        }
        let staged = garm_io::Staged::dir(out, force, inputs)?;
        Ok(BundleWriter { staged })
    }

    /// The directory to write into (the temporary one).
    pub fn dir(&self) -> &Path {
        self.staged.path()
    }

    /// `dir()/images`.
    pub fn images_dir(&self) -> PathBuf {
        self.dir().join(IMAGES_DIR)
    }

    /// Moves the finished directory to its final place (replacing an existing
    /// output, which `create` has checked) and returns that path.
    pub fn finish(self) -> Result<PathBuf, DataError> {
        Ok(self.staged.commit()?)
    }
}

/// Writes the tables of `samples` (sorted by id) and their `bundle.json`, with the
/// tables' checks, into `dir` (a [`BundleWriter`]'s directory): how every command that
/// makes a bundle finishes its contents. An augmented bundle's manifest has the
/// `source_id`, `copy` and `flipped` columns. `taxonomy` names the ids of `samples` and
/// is written beside them ([`TAXONOMY_FILE`], checked in `bundle.json` with the tables).
pub fn write_samples(
    dir: &Path,
    samples: &[SampleRecord],
    kind: BundleKind,
    image_size_px: u32,
    taxonomy: &Taxonomy,
) -> Result<BundleMeta, DataError> {
    taxonomy.write(&dir.join(TAXONOMY_FILE))?;
    write_tables(dir, samples, kind == BundleKind::Augmented, taxonomy)?;
    let meta = BundleMeta {
        format_version: FORMAT_VERSION,
        kind,
        image_size_px,
        samples: samples.len(),
        tables: table_checks(dir)?,
    };
    write_json(&dir.join(META_FILE), &meta)?;
    Ok(meta)
}

/// Writes `split.parquet` and then `split.json` (`info` with the table's check, both
/// through temporary files renamed into place) into the bundle `dir`, and returns the
/// `split.json` written.
pub fn write_split_files(
    dir: &Path,
    split: &BTreeMap<String, Split>,
    info: SplitInfo,
) -> Result<SplitInfo, DataError> {
    let split_path = dir.join(SPLIT_FILE);
    write_split(&split_path, split)?;
    let info = SplitInfo {
        table: Some(file_check(&split_path)?),
        ..info
    };
    write_json_atomic(&dir.join(SPLIT_INFO_FILE), &info)?;
    Ok(info)
}

/// Checks that an output directory may be (re)written as `kind`: [`garm_io::check_output`]'s
/// rule (not overlapping an input; an existing path, a symlink included, needs `force`),
/// and an existing one must be a real directory (never a symlink: neither it nor what it
/// points to is replaced) that is empty or holds exactly an output of `kind`
/// ([`identify`](super::identify)): `--force` never replaces another kind of output, nor
/// one with anything inside that its writer did not write.
pub fn check_output(
    out: &Path,
    force: bool,
    inputs: &[&Path],
    kind: OutputKind,
) -> Result<(), DataError> {
    garm_io::check_output(out, force, inputs).map_err(|e| match e {
        IoError::Exists { path } => DataError::OutputExists { path },
        IoError::OverlapsInput { output, input } => {
            DataError::OutputOverlapsInput { output, input }
        }
        other => other.into(),
    })?;
    let Ok(meta) = out.symlink_metadata() else {
        return Ok(());
    };
    let refuse = |reason: String| DataError::NotReplaceable {
        reason,
        wanted: kind.describe(),
        path: out.to_path_buf(),
    };
    if meta.file_type().is_symlink() {
        return Err(refuse("it is a symlink".to_string()));
    }
    if !meta.is_dir() {
        return Err(refuse("it is a file".to_string()));
    }
    match identify(out) {
        Ok(None) => Ok(()),
        Ok(Some(found)) if found == kind => Ok(()),
        Ok(Some(found)) => Err(refuse(format!("it is {}", found.describe()))),
        Err(reason) => Err(refuse(reason)),
    }
}
