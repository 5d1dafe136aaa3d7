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
