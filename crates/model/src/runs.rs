//! `garm runs list` (the runs under a folder, read from their logs) and `garm runs
//! recover` (a truncated run log rewritten complete).

use std::path::Path;

use anyhow::{Context, Result};
use garm_io::Staged;
use garm_runlog::RunLog;

use crate::cli::RunsCommand;

/// Runs `garm runs COMMAND`.
pub fn run(command: RunsCommand) -> Result<()> {
    match command {
        RunsCommand::List { dir } => list(&dir),
        RunsCommand::Recover { file, out, force } => recover(&file, out, force),
    }
}

/// Rewrites the damaged log `file` into `out` (default: FILE with `.recovered.mcap`).
fn recover(file: &Path, out: Option<std::path::PathBuf>, force: bool) -> Result<()> {
    let out = out.unwrap_or_else(|| file.with_extension("recovered.mcap"));
    let staged = Staged::file(&out, force, &[file])?;
    let report = garm_runlog::recover(file, staged.path())
        .with_context(|| format!("cannot recover {}", file.display()))?;
    staged.commit()?;
    println!("{report:?}");
    println!("wrote {}", out.display());
    Ok(())
}

/// Prints one line per run folder that holds a `run.mcap`.
pub fn list(dir: &Path) -> Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.join("run.mcap").exists())
        .collect();
    entries.sort();
    println!(
        "{:<28} {:<8} {:>6} {:>9} {:>9} {:>9} note",
        "run", "ablation", "epochs", "cls_err", "clsloc", "mAP11"
    );
    for path in entries {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        match RunLog::read(&path.join("run.mcap")) {
            Ok(log) => {
                let ablation = log
                    .run_meta()
                    .map(|m| m.ablation)
                    .unwrap_or_else(|_| "?".into());
                let epochs = log.epochs_done().unwrap_or(0);
                let (c, cl, m) = log
                    .final_metrics()
                    .map(|m| {
                        (
                            format!("{:.3}", m.classification_error),
                            format!("{:.3}", m.cls_loc_error),
                            format!("{:.3}", m.map_11pt),
                        )
                    })
                    .unwrap_or_else(|| ("-".into(), "-".into(), "-".into()));
                let note = if log.truncated { "truncated log" } else { "" };
                println!("{name:<28} {ablation:<8} {epochs:>6} {c:>9} {cl:>9} {m:>9} {note}");
            }
            Err(e) => println!("{name:<28} unreadable log: {e}"),
        }
    }
    Ok(())
}
