//! `reproduce --profile tiny` into a temporary folder: every stage runs, every table has
//! the four ablations and the paper's columns, every plot decodes, the tables carry the
//! logs' numbers, and a second run skips every stage.

use std::path::{Path, PathBuf};

use garm_runlog::RunLog;
use xtask::{Pipeline, context, reproduce};

mod own_data;
mod slurm;

/// The folder of the workspace binaries: `cargo test --workspace` builds them next to
/// this test's own executable (`target/<profile>/deps/..`).
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap().to_path_buf();
    for bin in ["garm-data", "garm", "garm-report"] {
        assert!(
            dir.join(bin).exists(),
            "{bin} not found in {}: run the whole workspace's tests (`cargo test --release --workspace`) so that it is built",
            dir.display()
        );
    }
    dir
}

fn pipeline(out: &Path) -> Pipeline {
    Pipeline {
        profile: "tiny".into(),
        data: None,
        out: Some(out.to_path_buf()),
        seeds: Some(1),
        pretrained: None,
        jobs: None,
        backend: "cpu".into(),
        force: false,
        bin_dir: Some(bin_dir()),
        executor: Default::default(),
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn tiny_reproduction_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tiny");
    let ctx = context(&pipeline(&out)).unwrap();
    let index = reproduce(&ctx).unwrap();
    assert!(index.exists());
    let report = out.join("report");

    // Table 1: the three models of the paper's Table 1 with the paper's values beside ours.
    let table1 = read(&report.join("table1.md"));
    for name in [
        "GarmNet",
        "GarmNet-B",
        "GarmNet-B (A.D.)",
        "56.7",
        "32.0",
        "17.8",
    ] {
        assert!(table1.contains(name), "table1.md lacks {name}:\n{table1}");
    }
    // The appendix: all four ablations and the paper's mean APs.
    let appendix = read(&report.join("appendix.md"));
    for name in [
        "GarmNet (S.C.)",
        "GarmNet-B (A.D.)",
        "37.8",
        "35.7",
        "34.5",
        "36.1",
        "Crotch",
        "Fold 2",
    ] {
        assert!(appendix.contains(name), "appendix.md lacks {name}");
    }

    // The numbers in Table 1 are those of the logs' last epoch (percent, one decimal).
    for (ablation, label) in [
        ("base", "| GarmNet |"),
        ("bridge", "| GarmNet-B |"),
        ("ad", "| GarmNet-B (A.D.) |"),
    ] {
        let log = RunLog::read(&out.join(format!("{ablation}-s0/run.mcap"))).unwrap();
        let m = log.final_metrics().expect("a finished run has metrics");
        let row = table1
            .lines()
            .find(|l| l.starts_with(label))
            .unwrap_or_else(|| panic!("no row {label} in\n{table1}"));
        let want = format!("{:.1}", m.cls_loc_error * 100.0);
        assert!(
            row.contains(&want),
            "row {row:?} lacks the logged cls+loc error {want}"
        );
    }

    // Every plot exists and decodes.
    let mut plots = 0;
    for entry in std::fs::read_dir(&report).unwrap() {
        let path = entry.unwrap().path();
        match path.extension().and_then(|e| e.to_str()) {
            Some("png") => {
                image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                plots += 1;
            }
            Some("svg") => assert!(read(&path).contains("<svg"), "{}", path.display()),
            _ => {}
        }
    }
    assert!(plots >= 6, "only {plots} PNG plots in {}", report.display());
    assert!(read(&report.join("index.html")).contains("data:image/png;base64,"));

    // The detector ceiling of the profile and of the paper's, for the appendix.
    let ceiling = read(&out.join("ceiling.json"));
    assert!(
        ceiling.contains("\"profile\": \"tiny\"") && ceiling.contains("\"profile\": \"paper\""),
        "{ceiling}"
    );
    assert!(read(&report.join("appendix.md")).contains("Detector ceiling"));

    // A second run finds every stage up to date and leaves the logs as they were.
    let before = std::fs::read(out.join("base-s0/run.mcap")).unwrap();
    reproduce(&ctx).unwrap();
    assert_eq!(std::fs::read(out.join("base-s0/run.mcap")).unwrap(), before);

    // Training two runs at a time (one thread each, quiet, logs beside the runs) changes no
    // result: every run's metrics of every epoch equal the sequential run's.
    let parallel = tmp.path().join("tiny-jobs");
    let mut p = pipeline(&parallel);
    p.jobs = Some(2);
    reproduce(&context(&p).unwrap()).unwrap();
    for ablation in ["base", "sc", "bridge", "ad"] {
        let one = RunLog::read(&out.join(format!("{ablation}-s0/run.mcap"))).unwrap();
        let two = RunLog::read(&parallel.join(format!("{ablation}-s0/run.mcap"))).unwrap();
        assert_eq!(one.val_metrics, two.val_metrics, "{ablation}");
        assert!(parallel.join(format!("{ablation}-s0.train.log")).exists());
    }
}
