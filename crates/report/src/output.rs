//! The output folder rule: a report is written into a new or empty folder, or, with
//! `force`, over the report files of an existing one (other files there are left alone).

use std::path::Path;

use crate::error::ReportError;
use crate::runs::RUN_LOG_FILE;

/// Checks that `out_dir` may receive the report and creates it.
///
/// * A missing folder is created (with its parents).
/// * An existing empty folder is used as it is.
/// * An existing folder with anything in it is refused unless `force`; with `force` the
///   report's files are overwritten and nothing else is touched or deleted.
/// * The runs folder itself and any folder holding a `run.mcap` are always refused.
pub fn prepare_out_dir(out_dir: &Path, runs_dir: &Path, force: bool) -> Result<(), ReportError> {
    if out_dir.join(RUN_LOG_FILE).exists() || same_folder(out_dir, runs_dir) {
        return Err(ReportError::OutputIsInput {
            path: out_dir.to_path_buf(),
        });
    }
    if out_dir.exists() {
        let mut entries = std::fs::read_dir(out_dir)
            .map_err(|e| ReportError::io("list output folder", out_dir, e))?;
        if entries.next().is_some() && !force {
            return Err(ReportError::OutputExists {
                path: out_dir.to_path_buf(),
            });
        }
        Ok(())
    } else {
        std::fs::create_dir_all(out_dir)
            .map_err(|e| ReportError::io("create output folder", out_dir, e))
    }
}

/// Writes the report's `files` into `out_dir` without ever leaving a half-written file
/// or folder behind.
///
/// The rule of [`prepare_out_dir`] is checked first (nothing is created until the files
/// are written). Every file is written into a staged sibling folder `OUT.tmp-PID`
/// ([`garm_io::Staged`], removed on error and on Ctrl-C). A missing or empty `out_dir` is
/// then replaced by the staged folder in one rename; an existing non-empty one (`force`)
/// gets each report file renamed into it, so every file appears complete and the other
/// files there are left alone.
pub fn write_report_files(
    out_dir: &Path,
    runs_dir: &Path,
    force: bool,
    files: &std::collections::BTreeMap<&'static str, Vec<u8>>,
) -> Result<(), ReportError> {
    if out_dir.join(RUN_LOG_FILE).exists() || same_folder(out_dir, runs_dir) {
        return Err(ReportError::OutputIsInput {
            path: out_dir.to_path_buf(),
        });
    }
    let non_empty = match std::fs::read_dir(out_dir) {
        Ok(mut entries) => entries.next().is_some(),
        Err(_) => false,
    };
    if non_empty && !force {
        return Err(ReportError::OutputExists {
            path: out_dir.to_path_buf(),
        });
    }
    // The rule above allowed an existing folder; the staged folder may replace it only
    // when it is empty.
    let staged = garm_io::Staged::dir(out_dir, true, &[])?;
    for (name, bytes) in files {
        let path = staged.path().join(name);
        std::fs::write(&path, bytes).map_err(|e| ReportError::io("write", &path, e))?;
    }
    if !non_empty {
        staged.commit()?;
        return Ok(());
    }
    for name in files.keys() {
        let from = staged.path().join(name);
        let to = out_dir.join(name);
        std::fs::rename(&from, &to).map_err(|e| ReportError::io("rename into place", &to, e))?;
    }
    Ok(())
}

fn same_folder(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_files_appear_whole_and_other_files_stay() {
        let tmp = tempfile::tempdir().unwrap();
        let runs = tmp.path().join("runs");
        std::fs::create_dir(&runs).unwrap();
        let out = runs.join("report");
        let files = std::collections::BTreeMap::from([("index.md", b"new".to_vec())]);
        write_report_files(&out, &runs, false, &files).unwrap();
        assert_eq!(std::fs::read(out.join("index.md")).unwrap(), b"new");
        let err = write_report_files(&out, &runs, false, &files).unwrap_err();
        assert!(matches!(err, ReportError::OutputExists { .. }), "{err}");
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let files = std::collections::BTreeMap::from([("index.md", b"newer".to_vec())]);
        write_report_files(&out, &runs, true, &files).unwrap();
        assert_eq!(std::fs::read(out.join("index.md")).unwrap(), b"newer");
        assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
        let left: Vec<_> = std::fs::read_dir(&runs)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(left, ["report"], "a staged folder was left behind");
    }

    #[test]
    fn creates_missing_refuses_non_empty_unless_forced() {
        let tmp = tempfile::tempdir().unwrap();
        let runs = tmp.path().join("runs");
        std::fs::create_dir(&runs).unwrap();
        let out = runs.join("report");
        prepare_out_dir(&out, &runs, false).unwrap();
        assert!(out.is_dir());
        // Empty: fine again.
        prepare_out_dir(&out, &runs, false).unwrap();
        std::fs::write(out.join("index.md"), "x").unwrap();
        let err = prepare_out_dir(&out, &runs, false).unwrap_err();
        assert!(matches!(err, ReportError::OutputExists { .. }), "{err}");
        assert!(err.to_string().ends_with(&out.display().to_string()));
        prepare_out_dir(&out, &runs, true).unwrap();
    }

    #[test]
    fn refuses_input_folders_even_when_forced() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("base");
        std::fs::create_dir(&run).unwrap();
        std::fs::write(run.join(RUN_LOG_FILE), "x").unwrap();
        let err = prepare_out_dir(&run, tmp.path(), true).unwrap_err();
        assert!(matches!(err, ReportError::OutputIsInput { .. }));
        let err = prepare_out_dir(tmp.path(), tmp.path(), true).unwrap_err();
        assert!(matches!(err, ReportError::OutputIsInput { .. }));
    }
}
