//! `reproduce --profile tiny` into a temporary folder: every stage runs, every table has
//! the four ablations and the paper's columns, every plot decodes, the tables carry the
//! logs' numbers, every run predicted the real CTU photos into its folder and the report
//! has a row per run for them, and a second run skips every stage.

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
        real_photos: None,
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

    // Every run predicted the three real CTU photos (crates/dataset/tests/data/ctu) into
    // RUN/real/, in the photos' own 320 x 256 pixels, with its ground truth and overlays.
    let photos = ["cloA00023", "cloA01158", "cloA02321"];
    for ablation in ["base", "sc", "bridge", "ad"] {
        let real = out.join(format!("{ablation}-s0/real"));
        for file in ["predictions.json", "ground_truth.json"] {
            let v: serde_json::Value = serde_json::from_str(&read(&real.join(file))).unwrap();
            let images = v["images"].as_array().unwrap();
            let ids: Vec<&str> = images.iter().map(|i| i["id"].as_str().unwrap()).collect();
            assert_eq!(ids, photos, "{ablation} {file}");
            assert!(
                images
                    .iter()
                    .all(|i| i["width_px"] == 320.0 && i["height_px"] == 256.0),
                "{ablation} {file}"
            );
        }
        for id in photos {
            for suffix in [".png", ".gt.png"] {
                let overlay = real.join(format!("overlays/{id}{suffix}"));
                let img =
                    image::open(&overlay).unwrap_or_else(|e| panic!("{}: {e}", overlay.display()));
                // The photo, and below it the legend (as wide as its longest line).
                assert!(
                    img.width() >= 320 && img.height() > 256,
                    "{}",
                    overlay.display()
                );
            }
        }
    }
    // The report's section has one row per run, each naming a class for every photo.
    let index = read(&report.join("index.md"));
    let section = index
        .split("## On real photos\n")
        .nth(1)
        .expect("the report has the real-photo section")
        .split("\n## ")
        .next()
        .unwrap();
    for (ablation, model) in [
        ("base", "GarmNet"),
        ("sc", "GarmNet (S.C.)"),
        ("bridge", "GarmNet-B"),
        ("ad", "GarmNet-B (A.D.)"),
    ] {
        let prefix = format!("| `{ablation}-s0` | {model} | 0 | ");
        let rows: Vec<&str> = section.lines().filter(|l| l.starts_with(&prefix)).collect();
        assert_eq!(rows.len(), 1, "{prefix} in\n{section}");
        assert!(!rows[0].contains("not predicted"), "{}", rows[0]);
        let verdicts = rows[0].matches(", right; ").count() + rows[0].matches(", wrong; ").count();
        assert_eq!(verdicts, photos.len(), "{}", rows[0]);
    }
    assert!(section.contains("| all | 4 | "), "{section}");
    assert!(section.contains("Summary: "), "{section}");
    assert!(section.contains("](real_photos.png)"), "{section}");
    assert_eq!(
        read(&report.join("real_photos.csv")).lines().count(),
        1 + 4 * 3
    );

    // A second run finds every stage up to date and leaves the logs and the real-photo
    // predictions as they were.
    let before = std::fs::read(out.join("base-s0/run.mcap")).unwrap();
    let predicted = out.join("base-s0/real/predictions.json");
    let predicted_at = std::fs::metadata(&predicted).unwrap().modified().unwrap();
    reproduce(&ctx).unwrap();
    assert_eq!(std::fs::read(out.join("base-s0/run.mcap")).unwrap(), before);
    assert_eq!(
        std::fs::metadata(&predicted).unwrap().modified().unwrap(),
        predicted_at,
        "the real photos were predicted again"
    );

    // Training two runs at a time (one thread each, quiet, logs beside the runs) changes no
    // result: every run's metrics of every epoch equal the sequential run's.
    let parallel = tmp.path().join("tiny-jobs");
    let mut p = pipeline(&parallel);
    p.jobs = Some(2);
    p.real_photos = Some("none".into());
    reproduce(&context(&p).unwrap()).unwrap();
    for ablation in ["base", "sc", "bridge", "ad"] {
        let one = RunLog::read(&out.join(format!("{ablation}-s0/run.mcap"))).unwrap();
        let two = RunLog::read(&parallel.join(format!("{ablation}-s0/run.mcap"))).unwrap();
        assert_eq!(one.val_metrics, two.val_metrics, "{ablation}");
        assert!(parallel.join(format!("{ablation}-s0.train.log")).exists());
        // --real-photos none: no run predicted the photos.
        assert!(!parallel.join(format!("{ablation}-s0/real")).exists());
    }
    assert!(
        read(&parallel.join("report/index.md")).contains("No run has real-photo predictions"),
        "--real-photos none"
    );
}
