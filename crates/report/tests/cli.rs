//! End-to-end tests of `garm-report`: small synthetic run logs written with
//! `garm_runlog::RunLogWriter` into a temporary folder, the binary run on them, and its files
//! checked against the numbers in the logs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use garm_report::REPORT_FILES;
use garm_runlog::{
    BoxPx, ClassCounts, CountStage, GroundTruth, GtLandmark, OriginalMetrics, PredLandmark,
    Prediction, RunLogWriter, RunMeta, TrainLoss, ValMetrics, ValSample,
};

mod fixtures {
    use super::*;

    pub const EPOCHS: u32 = 3;
    pub const STEPS_PER_EPOCH: u64 = 4;
    pub const IDS: [&str; 2] = ["cloA00001", "cloF00002"];
    /// Landmarks with ground truth in the synthetic validation set; all others are absent.
    pub const LANDMARKS: [&str; 3] = ["crotch", "left-leg-outer", "top-left"];

    /// (folder, ablation, seed) of every synthetic run: two seeds of base, one of the others.
    pub const RUNS: [(&str, &str, u64); 5] = [
        ("base-s1", "base", 1),
        ("base-s2", "base", 2),
        ("sc-s1", "sc", 1),
        ("bridge-s1", "bridge", 1),
        ("ad-s1", "ad", 1),
    ];

    fn ablation_index(ablation: &str) -> f64 {
        ["base", "sc", "bridge", "ad"]
            .iter()
            .position(|a| *a == ablation)
            .unwrap_or(4) as f64
    }

    /// The original protocol's metrics of a synthetic run after `epoch`; `sc` logs none (like
    /// a log written before the field existed), every other ablation logs them.
    pub fn original(ablation: &str, seed: u64, epoch: u32) -> Option<OriginalMetrics> {
        let a = ablation_index(ablation);
        let s = seed as f64;
        let e = f64::from(epoch);
        let ap = |k: f64| 0.1 + 0.02 * a + 0.01 * s + 0.05 * e + 0.01 * k;
        (ablation != "sc").then(|| OriginalMetrics {
            cls_loc_error: 0.7 - 0.1 * a - 0.05 * e + 0.02 * s,
            map: ap(0.0),
            ap: garm_taxonomy::LANDMARK_NAMES
                .iter()
                .map(|l| {
                    let k = LANDMARKS.iter().position(|x| x == l);
                    ((*l).to_owned(), k.map_or(0.0, |k| ap(k as f64)))
                })
                .collect(),
        })
    }

    /// The metrics every synthetic run logs after `epoch`: distinct per ablation, seed, epoch.
    pub fn metrics(ablation: &str, seed: u64, epoch: u32) -> ValMetrics {
        let a = ablation_index(ablation);
        let s = seed as f64;
        let e = f64::from(epoch);
        let ap = |k: f64| 0.05 * a + 0.01 * s + 0.1 * e + 0.02 * k;
        ValMetrics {
            epoch,
            classification_error: 0.2 / e + 0.01 * s,
            cls_loc_error: 0.9 - 0.1 * a - 0.1 * e + 0.03 * s,
            map_11pt: ap(0.0),
            map_all: ap(0.0) + 0.005,
            ap_11pt: LANDMARKS
                .iter()
                .enumerate()
                .map(|(k, l)| ((*l).to_owned(), ap(k as f64)))
                .collect(),
            ap_all: LANDMARKS
                .iter()
                .enumerate()
                .map(|(k, l)| ((*l).to_owned(), ap(k as f64) + 0.005))
                .collect(),
            pck: BTreeMap::from([("0.1".to_owned(), 0.5)]),
            images: 2,
            duplicates_per_image: Some(1.0 - 0.2 * a + 0.1 * s),
            original: original(ablation, seed, epoch),
            // Decoded per class: 2 points less mAP, a tenth of the duplicates.
            per_class: Some(garm_runlog::PerClassMetrics {
                map_11pt: ap(0.0) - 0.02,
                map_all: ap(0.0) - 0.015,
                duplicates_per_image: 0.1 * (1.0 - 0.2 * a + 0.1 * s),
            }),
        }
    }

    fn png(salt: u8) -> Vec<u8> {
        let img = image::RgbImage::from_fn(16, 16, |x, y| {
            image::Rgb([(x * 16) as u8, (y * 16) as u8, salt])
        });
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png).unwrap();
        out.into_inner()
    }

    fn sample(epoch: u32, id: &str, shift: f64) -> ValSample {
        ValSample {
            epoch,
            id: id.to_owned(),
            width_px: 16,
            height_px: 16,
            gt: GroundTruth {
                class: "pants".into(),
                box_px: BoxPx {
                    x_min: 2.0,
                    y_min: 2.0,
                    x_max: 14.0,
                    y_max: 14.0,
                },
                landmarks: vec![GtLandmark {
                    class: "crotch".into(),
                    x_px: 8.0,
                    y_px: 8.0,
                }],
            },
            pred: Prediction {
                class: "pants".into(),
                score: 0.75,
                box_px: BoxPx {
                    x_min: 2.0 + shift,
                    y_min: 2.0,
                    x_max: 14.0,
                    y_max: 13.0,
                },
                landmarks: vec![PredLandmark {
                    class: "crotch".into(),
                    x_px: 8.0 + shift,
                    y_px: 7.0,
                    score: 0.9,
                }],
            },
        }
    }

    /// Writes one run log into `runs/folder/run.mcap`.
    pub fn write_run(runs: &Path, folder: &str, ablation: &str, seed: u64) {
        write_run_with(runs, folder, ablation, seed, &[], r#"{"epochs": 3}"#);
    }

    /// [`write_run`] with extra `run` record keys and a given `config.json` text.
    pub fn write_run_with(
        runs: &Path,
        folder: &str,
        ablation: &str,
        seed: u64,
        extra: &[(&str, &str)],
        config_json: &str,
    ) {
        let dir = runs.join(folder);
        std::fs::create_dir_all(&dir).unwrap();
        let meta = RunMeta {
            ablation: ablation.to_owned(),
            seed,
            git_commit: None,
            start_time_unix_ns: 1_700_000_000_000_000_000,
            backend: "flex".into(),
            threads: 1,
            extra: extra
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect(),
        };
        let config = BTreeMap::from([("epochs".to_owned(), EPOCHS.to_string())]);
        let mut w =
            RunLogWriter::create(&dir.join("run.mcap"), &meta, config_json, &config).unwrap();
        let train = BTreeMap::from([("pants".to_owned(), 6), ("towel".to_owned(), 2)]);
        if ablation == "ad" {
            w.log_class_counts(&ClassCounts {
                stage: CountStage::BeforeBalance,
                counts: train.clone(),
            })
            .unwrap();
            w.log_class_counts(&ClassCounts {
                stage: CountStage::AfterBalance,
                counts: BTreeMap::from([("pants".to_owned(), 6), ("towel".to_owned(), 6)]),
            })
            .unwrap();
        } else {
            w.log_class_counts(&ClassCounts {
                stage: CountStage::Train,
                counts: train,
            })
            .unwrap();
        }
        for epoch in 1..=EPOCHS {
            for i in 0..STEPS_PER_EPOCH {
                let step = u64::from(epoch - 1) * STEPS_PER_EPOCH + i;
                w.log_train_loss(&TrainLoss {
                    epoch,
                    step,
                    total: 4.0 / (step as f64 + 1.0) + seed as f64 * 0.1,
                    terms: BTreeMap::from([("landmark_cls".to_owned(), 1.0)]),
                    learning_rate: 1.0,
                    images_per_sec: 10.0,
                })
                .unwrap();
            }
            w.log_val_metrics(&metrics(ablation, seed, epoch)).unwrap();
            for (k, id) in IDS.iter().enumerate() {
                let shift = ablation_index(ablation) + f64::from(epoch) * 0.5;
                w.log_val_image(&sample(epoch, id, shift), &png(epoch as u8 * 40 + k as u8))
                    .unwrap();
            }
            w.flush().unwrap();
        }
        w.finish().unwrap();
    }

    /// A temporary runs folder with every run of [`RUNS`], the real photos of
    /// [`REAL_PREDICTIONS`] in the runs that predicted them.
    pub fn runs_dir() -> tempfile::TempDir {
        let tmp = tempfile::tempdir().unwrap();
        for (folder, ablation, seed) in RUNS {
            write_run(tmp.path(), folder, ablation, seed);
        }
        for (folder, pred) in REAL_PREDICTIONS {
            write_real(&tmp.path().join(folder), REAL_GT, pred);
        }
        tmp
    }

    /// Two real photos, in their own pixels. cloA00023: pants, box 200 x 100 (PCK radius
    /// 0.1 x 200 = 20 px), five landmarks of which three count (the two fold_1 ends do not);
    /// cloA01158: polo, box 100 x 150 (radius 15 px), two landmarks.
    pub const REAL_GT: &str = r#"{"images":[
      {"id":"cloA00023","width_px":320,"height_px":256,
       "garment":{"class":"pants","box":[0,0,200,100]},
       "landmarks":[{"class":"crotch","x":100,"y":50},{"class":"top-left","x":0,"y":0},
                    {"class":"top-right","x":200,"y":0},{"class":"fold_1","x":50,"y":100},
                    {"class":"fold_1","x":150,"y":100}]},
      {"id":"cloA01158","width_px":320,"height_px":256,
       "garment":{"class":"polo","box":[0,0,100,150]},
       "landmarks":[{"class":"left-armpit","x":10,"y":40},{"class":"right-armpit","x":90,"y":40}]}]}"#;

    /// What base-s1, base-s2 and sc-s1 predicted (bridge-s1 and ad-s1 predicted nothing):
    ///
    /// * base-s1: cloA00023 pants 0.90, right: crotch (160,50) at .9 is 60 px away but
    ///   (110,50) at .3 is 10 px away (any point of the class counts: hit), top-left (30,0)
    ///   30 px (miss), top-right (200,10) 10 px (hit), the fold_1 guess does not count:
    ///   2 of 3. cloA01158 tshirt 0.60, wrong: left-armpit exact (hit), right-armpit
    ///   (90,60) 20 px > 15 (miss): 1 of 2. Run: 1 of 2 classes right, 3 of 5 = 60 %.
    /// * base-s2: cloA00023 pants 0.80, right: crotch (100,70) 20 px (inclusive: hit),
    ///   top-left exact (hit), no top-right: 2 of 3. cloA01158 polo 0.70, right: both
    ///   armpits within 15 px (5 and 0 px): 2 of 2. Run: 2 of 2, 4 of 5 = 80 %.
    /// * sc-s1: cloA00023 towel 0.50, wrong: top-left exact, top-right (180,0) 20 px
    ///   (both hits), no crotch: 2 of 3. cloA01158 polo 0.95, right, no landmarks: 0 of 2.
    ///   Run: 1 of 2, 2 of 5 = 40 %.
    ///
    /// GarmNet: 3 of 4 classes right, PCK mean (60 + 80) / 2 = 70, sample sd of 60 and
    /// 80 = sqrt(10^2 + 10^2) = 14.1; GarmNet (S.C.): 1 of 2, 40; all: 4 of 6, mean
    /// (60 + 80 + 40) / 3 = 60, sample sd sqrt((0 + 20^2 + 20^2) / 2) = 20.
    pub const REAL_PREDICTIONS: [(&str, &str); 3] = [
        (
            "base-s1",
            r#"{"decoding":{"mode":"per-class","min_distance_px":0},"images":[
          {"id":"cloA00023","width_px":320,"height_px":256,
           "garment":{"class":"pants","box":[0,0,200,100],"score":0.9},
           "landmarks":[{"class":"crotch","x":160,"y":50,"score":0.9},
                        {"class":"crotch","x":110,"y":50,"score":0.3},
                        {"class":"top-left","x":30,"y":0,"score":0.8},
                        {"class":"top-right","x":200,"y":10,"score":0.7},
                        {"class":"fold_1","x":300,"y":250,"score":0.7}]},
          {"id":"cloA01158","width_px":320,"height_px":256,
           "garment":{"class":"tshirt","box":[0,0,100,150],"score":0.6},
           "landmarks":[{"class":"left-armpit","x":10,"y":40,"score":0.5},
                        {"class":"right-armpit","x":90,"y":60,"score":0.5}]}]}"#,
        ),
        (
            "base-s2",
            r#"{"images":[
          {"id":"cloA00023","width_px":320,"height_px":256,
           "garment":{"class":"pants","box":[0,0,190,100],"score":0.8},
           "landmarks":[{"class":"crotch","x":100,"y":70,"score":0.9},
                        {"class":"top-left","x":0,"y":0,"score":0.8}]},
          {"id":"cloA01158","width_px":320,"height_px":256,
           "garment":{"class":"polo","box":[0,0,100,150],"score":0.7},
           "landmarks":[{"class":"left-armpit","x":13,"y":44,"score":0.5},
                        {"class":"right-armpit","x":90,"y":40,"score":0.5}]}]}"#,
        ),
        (
            "sc-s1",
            r#"{"images":[
          {"id":"cloA00023","width_px":320,"height_px":256,
           "garment":{"class":"towel","box":[0,0,200,100],"score":0.5},
           "landmarks":[{"class":"top-left","x":0,"y":0,"score":0.9},
                        {"class":"top-right","x":180,"y":0,"score":0.9}]},
          {"id":"cloA01158","width_px":320,"height_px":256,
           "garment":{"class":"polo","box":[0,0,100,150],"score":0.95}}]}"#,
        ),
    ];

    /// Writes `RUN/real/` with the two files and a small overlay PNG per photo and kind.
    pub fn write_real(run: &Path, gt: &str, pred: &str) {
        let real = run.join("real");
        std::fs::create_dir_all(real.join("overlays")).unwrap();
        std::fs::write(real.join("ground_truth.json"), gt).unwrap();
        std::fs::write(real.join("predictions.json"), pred).unwrap();
        for (k, id) in ["cloA00023", "cloA01158"].iter().enumerate() {
            for (j, suffix) in [".png", ".gt.png"].iter().enumerate() {
                std::fs::write(
                    real.join("overlays").join(format!("{id}{suffix}")),
                    png(100 + 20 * k as u8 + j as u8),
                )
                .unwrap();
            }
        }
    }

    /// Mean and sample std of `values`.
    pub fn mean_std(values: &[f64]) -> (f64, Option<f64>) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let std = (values.len() > 1)
            .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
        (mean, std)
    }

    /// The final-epoch values of `pick` for every seed of `ablation`.
    pub fn finals(ablation: &str, pick: impl Fn(&ValMetrics) -> f64) -> Vec<f64> {
        RUNS.iter()
            .filter(|r| r.1 == ablation)
            .map(|r| pick(&metrics(ablation, r.2, EPOCHS)))
            .collect()
    }
}

use fixtures::*;

fn report_bin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garm-report"))
        .args(args)
        .output()
        .unwrap()
}

fn generate_into(runs: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "--runs",
        runs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    report_bin(&args)
}

fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "garm-report failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A CSV file as rows of header -> field.
fn read_csv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|line| {
            // The report's CSV fields contain no commas except inside quoted model names,
            // which hold none either.
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), header.len(), "{line}");
            header
                .iter()
                .cloned()
                .zip(fields.into_iter().map(String::from))
                .collect()
        })
        .collect()
}

fn assert_close(field: &str, expected: f64) {
    let got: f64 = field
        .parse()
        .unwrap_or_else(|_| panic!("not a number: {field:?}"));
    // CSV values are percent rounded to 3 decimals.
    assert!((got - expected).abs() <= 5e-4 + 1e-9, "{got} != {expected}");
}

fn report_of_fixture() -> (tempfile::TempDir, PathBuf) {
    let runs = runs_dir();
    let out = runs.path().join("report");
    assert_success(&generate_into(runs.path(), &out, &[]));
    (runs, out)
}

#[test]
fn every_file_is_written_and_every_plot_decodes() {
    let (_runs, out) = report_of_fixture();
    for name in REPORT_FILES {
        let path = out.join(name);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        if name.ends_with(".png") {
            let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(img.width() >= 600 && img.height() >= 300, "{name} is tiny");
        }
        if name.ends_with(".svg") {
            let text = String::from_utf8(bytes).unwrap();
            assert!(text.starts_with("<svg"), "{name}");
            assert!(text.trim_end().ends_with("</svg>"), "{name}");
        }
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    // Ten PNGs: every PNG file, the curves scored as the original code included (four of the
    // five runs log it) and the real photos (three runs predicted them).
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 10);
    assert!(
        !html.contains("src=\"data:image/png;base64,\""),
        "an image was not embedded"
    );
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    for name in REPORT_FILES.iter().filter(|n| n.ends_with(".png")) {
        assert!(
            index.contains(&format!("]({name})")),
            "index.md does not link {name}"
        );
    }
    assert!(index.contains("synthetic"));
}

/// The section "On real photos": one row per run, the predicted class, its confidence and
/// whether it is right per photo, PCK@0.1 as issue 39 defines it (fold points left out, any
/// point of the class), per photo and per run, and the summary, all as derived by hand in
/// [`REAL_PREDICTIONS`]; the CSV holds the same; the figure holds the overlays.
#[test]
fn real_photos_section_counts_classes_and_pck_by_hand() {
    let (_runs, out) = report_of_fixture();
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    let section = index
        .split("## On real photos\n")
        .nth(1)
        .expect("the section")
        .split("\n## ")
        .next()
        .unwrap();
    assert!(
        section.contains(
            "| run | model | seed | `cloA00023` (pants) | `cloA01158` (polo) | classes right | PCK@0.1 (%) |"
        ),
        "{section}"
    );
    for row in [
        "| `base-s1` | GarmNet | 1 | pants 0.90, right; 2 of 3 | tshirt 0.60, wrong; 1 of 2 | 1 of 2 | 60.0 (3 of 5) |",
        "| `base-s2` | GarmNet | 2 | pants 0.80, right; 2 of 3 | polo 0.70, right; 2 of 2 | 2 of 2 | 80.0 (4 of 5) |",
        "| `sc-s1` | GarmNet (S.C.) | 1 | towel 0.50, wrong; 2 of 3 | polo 0.95, right; 0 of 2 | 1 of 2 | 40.0 (2 of 5) |",
        "| `bridge-s1` | GarmNet-B | 1 | not predicted | not predicted | - | - |",
        "| `ad-s1` | GarmNet-B (A.D.) | 1 | not predicted | not predicted | - | - |",
    ] {
        assert!(section.contains(row), "no row {row} in\n{section}");
    }
    // One row per run in the runs table: five runs.
    assert_eq!(section.matches("\n| `").count(), 5, "{section}");
    for row in [
        "| GarmNet | 2 | 3 of 4 | 70.0 ± 14.1 |",
        "| GarmNet (S.C.) | 1 | 1 of 2 | 40.0 |",
        "| all | 3 | 4 of 6 | 60.0 ± 20.0 |",
    ] {
        assert!(section.contains(row), "no row {row} in\n{section}");
    }
    assert!(section.contains(
        "Summary: 4 of 6 predictions (runs x photos) name the garment class right; mean \
         PCK@0.1 over the runs: GarmNet 70.0 %, GarmNet (S.C.) 40.0 %, overall 60.0 % (3 runs)."
    ));
    assert!(section.contains("](real_photos.png)"));
    assert!(section.contains("GarmNet (run `base-s1`), GarmNet (S.C.) (run `sc-s1`)"));

    let rows = read_csv(&out.join("real_photos.csv"));
    assert_eq!(rows.len(), 6, "3 predicted runs x 2 photos");
    let find = |run: &str, photo: &str| {
        rows.iter()
            .find(|r| r["run"] == run && r["photo"] == photo)
            .unwrap_or_else(|| panic!("no row {run} {photo}"))
    };
    let r = find("base-s1", "cloA01158");
    assert_eq!(
        (
            r["ablation"].as_str(),
            r["true_class"].as_str(),
            r["predicted_class"].as_str(),
            r["class_right"].as_str()
        ),
        ("base", "polo", "tshirt", "false")
    );
    assert_close(&r["score"], 0.6);
    assert_eq!(
        (r["pck_hits"].as_str(), r["pck_landmarks"].as_str()),
        ("1", "2")
    );
    assert_close(&r["pck_pct"], 50.0);
    let r = find("base-s1", "cloA00023");
    assert_eq!(r["class_right"], "true");
    assert_close(&r["pck_pct"], 200.0 / 3.0);

    // The figure: the ground truth and two runs (base-s1, sc-s1) of 16 x 16 overlays, on a
    // canvas no smaller than the other plots; the cells hold the overlays' own pixels.
    let png = image::open(out.join("real_photos.png")).unwrap().to_rgb8();
    assert!(png.width() >= 600 && png.height() >= 300);
    let overlay = |salt: u8| {
        image::RgbImage::from_fn(16, 16, |x, y| {
            image::Rgb([(x * 16) as u8, (y * 16) as u8, salt])
        })
    };
    // Row 0 (ground truth) column 0 is cloA00023.gt.png (salt 101) at (170, 34).
    let cell = image::imageops::crop_imm(&png, 170, 34, 16, 16).to_image();
    assert_eq!(cell, overlay(101));
    // Row 2 (sc-s1) column 1 is cloA01158.png (salt 120) at (170 + 16 + 10, 34 + 2 x 26).
    let cell = image::imageops::crop_imm(&png, 196, 86, 16, 16).to_image();
    assert_eq!(cell, overlay(120));
}

/// Runs without `real/` (the committed runs/quick) give a section that says so; a damaged
/// predictions file stops the report naming it.
#[test]
fn runs_without_real_photos_say_so_and_a_damaged_file_is_named() {
    let runs = tempfile::tempdir().unwrap();
    write_run(runs.path(), "base-s1", "base", 1);
    write_run(runs.path(), "sc-s1", "sc", 1);
    let out = runs.path().join("report");
    assert_success(&generate_into(runs.path(), &out, &[]));
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    assert!(
        index.contains(
            "## On real photos\n\nNo run has real-photo predictions (`RUN/real/`, which `cargo \
             xtask reproduce` writes for every run it trained, with its weights `model.bpk`): \
             not predicted: `base-s1`, `sc-s1`.\n"
        ),
        "{index}"
    );
    assert!(!index.contains("](real_photos.png)"));
    let csv = std::fs::read_to_string(out.join("real_photos.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1, "header only: {csv}");
    image::open(out.join("real_photos.png")).unwrap();

    write_real(
        &runs.path().join("sc-s1"),
        REAL_GT,
        r#"{"images":[{"id":"elsewhere"}]}"#,
    );
    let failed = generate_into(runs.path(), &out, &["--force"]);
    assert!(!failed.status.success());
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert!(
        stderr.contains("unusable real-photo file")
            && stderr.contains("sc-s1/real/predictions.json"),
        "{stderr}"
    );
}

#[test]
fn table1_holds_the_logged_final_epoch_values_and_the_paper_columns() {
    let (_runs, out) = report_of_fixture();
    let rows = read_csv(&out.join("table1.csv"));
    let ids: Vec<&str> = rows.iter().map(|r| r["ablation"].as_str()).collect();
    assert_eq!(ids, ["base", "sc", "bridge", "ad"]);
    for row in &rows {
        let ablation = row["ablation"].as_str();
        let (cls, cls_std) = mean_std(&finals(ablation, |m| m.classification_error));
        let (cl, cl_std) = mean_std(&finals(ablation, |m| m.cls_loc_error));
        assert_close(&row["classification_error_pct"], 100.0 * cls);
        assert_close(&row["cls_loc_error_pct"], 100.0 * cl);
        match cl_std {
            Some(std) => {
                assert_close(&row["cls_loc_error_std_pct"], 100.0 * std);
                assert_close(
                    &row["classification_error_std_pct"],
                    100.0 * cls_std.unwrap(),
                );
                assert_eq!(row["runs"], "2");
            }
            None => {
                assert_eq!(row["cls_loc_error_std_pct"], "");
                assert_eq!(row["runs"], "1");
            }
        }
    }
    let paper: Vec<&str> = rows
        .iter()
        .map(|r| r["paper_cls_loc_error_pct"].as_str())
        .collect();
    assert_eq!(paper, ["56.700", "", "32.000", "17.800"]);
    // Hand-computed for base (ablation index 0, epoch 3): cls_loc = 0.9 - 0.3 + 0.03 * seed,
    // i.e. 0.63 and 0.66: mean 64.5 %, sample std sqrt(2 * 0.015^2) = 2.12 %.
    assert_eq!(rows[0]["cls_loc_error_pct"], "64.500");
    assert_eq!(rows[0]["cls_loc_error_std_pct"], "2.121");
    // Scored as the original code: cls_loc = 0.7 - 0.1 * a - 0.05 * 3 + 0.02 * seed. Base
    // (a = 0): 0.57 and 0.59, mean 58.0 %, std sqrt(2 * 0.01^2) = 1.414 %; bridge (a = 2,
    // seed 1) 0.37; ad (a = 3, seed 1) 0.27; sc logs none (empty cells).
    let original: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| {
            (
                r["cls_loc_error_original_pct"].as_str(),
                r["cls_loc_error_original_std_pct"].as_str(),
            )
        })
        .collect();
    assert_eq!(
        original,
        [
            ("58.000", "1.414"),
            ("", ""),
            ("37.000", ""),
            ("27.000", "")
        ]
    );
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(md.contains("| GarmNet | 2 |"), "{md}");
    assert!(md.contains("64.5 ± 2.1"), "{md}");
    assert!(md.contains("| 64.5 ± 2.1 | 58.0 ± 1.4 | 56.7 |"), "{md}");
    // The sc run's log has no `original`: "-" beside its VOC value (0.9 - 0.1 - 0.3 + 0.03).
    assert!(md.contains("| 53.0 | - | - |"), "{md}");
    assert!(md.contains("classif.+local. error, ours scored as the original code (%)"));
    assert!(md.contains("| GarmNet-B (A.D.) | 1 |"), "{md}");
    assert!(md.contains("classif.+local. error, paper (%)"));
}

#[test]
fn appendix_holds_the_logged_ap_in_paper_row_order() {
    let (_runs, out) = report_of_fixture();
    for (file, pick_all) in [("appendix.csv", false), ("appendix_all_point.csv", true)] {
        let rows = read_csv(&out.join(file));
        assert_eq!(rows.len(), 28, "{file}");
        assert_eq!(rows[0]["landmark"], "mean");
        let order: Vec<&str> = rows[1..].iter().map(|r| r["landmark"].as_str()).collect();
        let expected: Vec<&str> = garm_taxonomy::PAPER_LANDMARK_ROWS
            .iter()
            .map(|r| r.0)
            .collect();
        assert_eq!(order, expected);
        for ablation in ["base", "sc", "bridge", "ad"] {
            assert!(rows[0].contains_key(&format!("{ablation}_paper_ap_pct")));
            let (map, _) = mean_std(&finals(ablation, |m| {
                if pick_all { m.map_all } else { m.map_11pt }
            }));
            assert_close(&rows[0][&format!("{ablation}_ap_pct")], 100.0 * map);
            for row in &rows[1..] {
                let landmark = row["landmark"].clone();
                let cell = &row[&format!("{ablation}_ap_pct")];
                if LANDMARKS.contains(&landmark.as_str()) {
                    let (ap, _) = mean_std(&finals(ablation, |m| {
                        let map = if pick_all { &m.ap_all } else { &m.ap_11pt };
                        map[&landmark]
                    }));
                    assert_close(cell, 100.0 * ap);
                } else {
                    assert_eq!(cell, "", "{file} {ablation} {landmark}");
                }
            }
        }
        // Paper values alongside: crotch row, paper order base, sc, bridge, ad.
        let crotch = rows.iter().find(|r| r["landmark"] == "crotch").unwrap();
        let paper: Vec<&str> = ["base", "sc", "bridge", "ad"]
            .iter()
            .map(|a| crotch[&format!("{a}_paper_ap_pct")].as_str())
            .collect();
        assert_eq!(paper, ["46.400", "42.500", "43.700", "34.300"]);
    }
    // The 11-point file has the columns scored as the original code: its mAP is
    // 0.1 + 0.02 a + 0.01 seed + 0.05 * 3 (+ 0.01 k for the k-th landmark with ground truth,
    // 0 for the others); sc logs none.
    let rows = read_csv(&out.join("appendix.csv"));
    for ablation in ["base", "sc", "bridge", "ad"] {
        let col = format!("{ablation}_original_ap_pct");
        if ablation == "sc" {
            assert!(rows.iter().all(|r| r[&col].is_empty()), "{col}");
            continue;
        }
        let (map, _) = mean_std(
            &RUNS
                .iter()
                .filter(|r| r.1 == ablation)
                .map(|r| original(ablation, r.2, EPOCHS).unwrap().map)
                .collect::<Vec<_>>(),
        );
        assert_close(&rows[0][&col], 100.0 * map);
        let fold = rows.iter().find(|r| r["landmark"] == "fold_2").unwrap();
        assert_eq!(fold[&col], "0.000");
        let crotch = rows.iter().find(|r| r["landmark"] == "crotch").unwrap();
        assert_close(&crotch[&col], 100.0 * map);
    }
    // Base seeds 1 and 2: 0.26 and 0.27 -> 26.5 %, std 0.707 %.
    assert_eq!(rows[0]["base_original_ap_pct"], "26.500");
    assert_eq!(rows[0]["base_original_ap_std_pct"], "0.707");
    assert_eq!(rows[0]["base_original_runs"], "2");
    let all_point = read_csv(&out.join("appendix_all_point.csv"));
    assert!(!all_point[0].contains_key("base_original_ap_pct"));
    let md = std::fs::read_to_string(out.join("appendix.md")).unwrap();
    assert!(md.contains("GarmNet, scored as the original code"), "{md}");
    for model in [
        "GarmNet, ours",
        "GarmNet (S.C.), ours",
        "GarmNet-B, ours",
        "GarmNet-B (A.D.), paper",
    ] {
        assert!(md.contains(model), "{model}");
    }
    // Hood top has no ground truth in the synthetic set: dashes for ours, paper beside.
    // In the 11-point table the original code's AP of hood top is 0 (every class is
    // scored; sc logs none); the all-point table has no such columns.
    assert!(
        md.contains(
            "| Hood top | - | 0.0 ± 0.0 | 0.0 | - | - | 0.0 | - | 0.0 | 42.5 | - | 0.0 | 40.9 |"
        ),
        "{md}"
    );
    assert!(
        md.contains("| Hood top | - | 0.0 | - | 0.0 | - | 42.5 | - | 40.9 |"),
        "{md}"
    );
}

#[test]
fn a_second_report_is_byte_identical_and_overwriting_needs_force() {
    let (runs, out) = report_of_fixture();
    let again = runs.path().join("report-again");
    assert_success(&generate_into(runs.path(), &again, &[]));
    for name in REPORT_FILES {
        let a = std::fs::read(out.join(name)).unwrap();
        let b = std::fs::read(again.join(name)).unwrap();
        assert!(
            a == b,
            "{name} differs between two reports of the same logs"
        );
    }
    let refused = generate_into(runs.path(), &out, &[]);
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("--force"), "{stderr}");
    assert!(
        stderr.trim_end().ends_with(out.to_str().unwrap()),
        "{stderr}"
    );
    std::fs::write(out.join("index.md"), "stale").unwrap();
    assert_success(&generate_into(runs.path(), &out, &["--force"]));
    assert_eq!(
        std::fs::read(out.join("index.md")).unwrap(),
        std::fs::read(again.join("index.md")).unwrap()
    );
}

#[test]
fn a_cut_log_is_used_up_to_its_cut_and_reported() {
    let runs = runs_dir();
    let log = runs.path().join("sc-s1").join("run.mcap");
    let bytes = std::fs::read(&log).unwrap();
    // Drop the summary and footer and part of the last chunk: a SIGKILLed run.
    std::fs::write(&log, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let out = runs.path().join("report");
    let result = generate_into(runs.path(), &out, &[]);
    assert_success(&result);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(
        stderr.contains("warning: run sc-s1: the log is cut short"),
        "{stderr}"
    );
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    assert!(index.contains("cut short |"), "{index}");
    let rows = read_csv(&out.join("table1.csv"));
    assert_eq!(rows[1]["ablation"], "sc");
    assert_eq!(rows[1]["runs"], "1");
}

#[test]
fn errors_name_the_path_and_exit_non_zero() {
    let tmp = tempfile::tempdir().unwrap();
    let result = generate_into(tmp.path(), &tmp.path().join("report"), &[]);
    assert!(!result.status.success());
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(
        stderr.contains("no run logs (*/run.mcap) found in"),
        "{stderr}"
    );

    write_run(tmp.path(), "odd", "dropout", 1);
    let result = generate_into(tmp.path(), &tmp.path().join("report"), &[]);
    assert!(!result.status.success());
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(stderr.contains("unknown ablation \"dropout\""), "{stderr}");
    assert!(
        !tmp.path().join("report").exists(),
        "a failed report wrote files"
    );
}

#[test]
fn claims_files_hold_the_tests_of_the_logged_numbers() {
    let (_runs, out) = report_of_fixture();
    let rows = read_csv(&out.join("claims.csv"));
    // Tests: (a) 2, (b) 3, (c) 6 (Pascal VOC and as the original code), (d) one per
    // ablation that ran: 4.
    let claims: Vec<&str> = rows.iter().map(|r| r["claim"].as_str()).collect();
    assert_eq!(
        claims,
        [
            "a", "a", "b", "b", "b", "c", "c", "c", "c", "c", "c", "d", "d", "d", "d"
        ]
    );
    // (a) bridge (index 2, seed 1): cls_loc 0.9 - 0.2 - 0.3 + 0.03 = 0.43; base seeds 1, 2:
    // 0.63, 0.66 -> mean 0.645, sd 0.02121. d = -0.215. Two validation images:
    // σ² = 0.00045/2 + 0.43*0.57/2 + 0.645*0.355/2 = 0.2372625, σ = 0.48710 -> 2σ 97.4
    // points > 21.5: within noise.
    let a = &rows[0];
    assert_eq!(a["a"], "bridge");
    assert_close(&a["a_mean"], 43.0);
    assert_eq!(a["a_sd"], "");
    assert_close(&a["b_mean"], 64.5);
    assert_close(&a["b_sd"], 2.121);
    assert_close(&a["difference"], -21.5);
    assert_close(&a["sigma"], 48.710);
    assert_eq!(a["test_verdict"], "within noise");
    assert_eq!(a["protocol"], "voc");
    // (a) scored as the original code: bridge 0.7 - 0.2 - 0.15 + 0.02 = 0.37; base 0.57,
    // 0.59 -> mean 0.58, sd 0.01414. d = -0.21; σ² = 0.0002/2 + 0.37*0.63/2 + 0.58*0.42/2
    // = 0.0001 + 0.11655 + 0.1218 = 0.23845, σ = 0.48831 -> within noise.
    let a = &rows[1];
    assert_eq!(
        (a["measure"].as_str(), a["protocol"].as_str()),
        ("cls_loc_error_original", "original")
    );
    assert_close(&a["a_mean"], 37.0);
    assert_close(&a["b_mean"], 58.0);
    assert_close(&a["difference"], -21.0);
    assert_close(&a["sigma"], 48.831);
    assert_eq!(a["test_verdict"], "within noise");
    assert_eq!(a["claim_verdict_original"], "within noise");
    // (b) duplicates: sc has one seed -> no seed spread -> not testable.
    assert_eq!(rows[3]["measure"], "duplicates_per_image");
    assert_eq!(rows[3]["protocol"], "either");
    // sc (index 1, seed 1): 1.0 - 0.2 + 0.1 = 0.9 duplicates per image.
    assert_close(&rows[3]["a_mean"], 0.9);
    assert_eq!(rows[3]["test_verdict"], "not testable");
    // (b) mAP scored as the original code: the sc log predates it.
    assert_eq!(rows[4]["measure"], "map_original");
    assert_eq!(rows[4]["a_mean"], "");
    assert_eq!(rows[4]["test_verdict"], "not testable");
    let md = std::fs::read_to_string(out.join("claims.md")).unwrap();
    assert!(md.contains("| (a) the bridge lowers"), "{md}");
    assert!(md.contains("How the verdicts are reached"));
    assert!(
        md.contains("| (a) | as the original code | as above |"),
        "{md}"
    );
    // GarmNet's classif.+local. error: Pascal VOC 64.5 %, original 58.0 %, the paper 56.7 %:
    // gaps 7.8 and 1.3 points, so the scoring explains 7.8 - 1.3 = 6.5 points.
    let sentence = "Scored as the original code, GarmNet's classif.+local. error is 58.0 % \
                    against the paper's 56.7 %; scored by Pascal VOC it is 64.5 %. Of the 7.8 \
                    points between ours scored by Pascal VOC and the paper's, the scoring \
                    explains 6.5; the remaining 1.3 points (ours above the paper's) are the \
                    model's or the data's.";
    assert!(md.contains(sentence), "{md}");
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    assert!(index.contains("## Claims of the paper"));
    assert!(index.contains(sentence), "{index}");
    assert!(index.contains("### Gaps to the paper and the scoring"));
}

#[test]
fn unseen_runs_ceiling_and_departures_reach_the_report() {
    let runs = runs_dir();
    write_run_with(
        runs.path(),
        "base-unseen-s1",
        "base",
        1,
        &[("split", "unseen-garments")],
        r#"{"epochs": 3, "departures_from_paper": ["detector on conv3_x (stride 8)", "128 px"]}"#,
    );
    std::fs::write(
        runs.path().join("ceiling.json"),
        r#"{"ceilings": [{"profile": "quick", "image_size_px": 128, "grid": 14,
            "stride_px": 8.65, "box_px": 14.86, "detector_map": "conv3", "images": 300,
            "map_11pt": 0.97, "map_all": 0.98, "classification_error": 0.0,
            "cls_loc_error": 0.0}]}"#,
    )
    .unwrap();
    let out = runs.path().join("report");
    assert_success(&generate_into(runs.path(), &out, &[]));
    // Table 1 still averages the two ordinary base seeds only.
    let rows = read_csv(&out.join("table1.csv"));
    assert_eq!(rows[0]["runs"], "2");
    assert_eq!(rows[0]["cls_loc_error_pct"], "64.500");
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    // Unseen base seed 1, epoch 3: classification 0.2/3 + 0.01 = 7.7 %, cls_loc 63.0 %,
    // mAP 0.01 + 0.3 = 31.0 %, duplicates 1.0 + 0.1 = 1.10.
    assert!(
        index.contains("## Unseen garments (our extension)"),
        "{index}"
    );
    assert!(
        index.contains("| GarmNet | 1 | 2 | 7.7 | 63.0 | 31.0 | 1.10 |"),
        "{index}"
    );
    assert!(index.contains(
        "From the `departures_from_paper` list of the configuration of run `base-unseen-s1`:\n\n\
         - detector on conv3_x (stride 8)\n- 128 px\n"
    ));
    assert!(
        index.contains("| quick | 128 | 14 x 14 | 8.65 | 14.86 | `conv3` | 300 | 97.0 | 98.0 |")
    );
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("<code>base-unseen-s1</code>"));

    // A malformed ceiling file stops the report, naming the file.
    std::fs::write(runs.path().join("ceiling.json"), r#"{"ceilings": [{}]}"#).unwrap();
    let failed = generate_into(runs.path(), &runs.path().join("report-2"), &[]);
    assert!(!failed.status.success());
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert!(
        stderr.contains("malformed detector ceiling file"),
        "{stderr}"
    );
    assert!(stderr.contains("ceiling.json"), "{stderr}");
}

/// The committed quick reproduction (`runs/quick/`): its report must be exactly what the
/// report code makes of its logs, so that a change to either is noticed.
#[test]
fn committed_quick_report_is_up_to_date() {
    let runs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../runs/quick");
    let committed = runs.join("report");
    assert!(
        committed.join("index.md").exists(),
        "no committed report in {}; make one with `cargo xtask reproduce`",
        committed.display()
    );
    let (summaries, warnings) = garm_report::load_runs(&runs).unwrap();
    let ceiling = garm_report::Ceilings::load(&runs).unwrap();
    let report = garm_report::build_report(
        &summaries,
        ceiling.as_ref(),
        warnings,
        &garm_report::ReportOptions::default(),
    )
    .unwrap();
    for (name, bytes) in &report.files {
        let on_disk = std::fs::read(committed.join(name)).unwrap_or_default();
        assert!(
            &on_disk == bytes,
            "{name} in {} differs from what the logs give; refresh it with \
             `cargo run --release -p garm-report -- --runs runs/quick --out runs/quick/report --force`",
            committed.display()
        );
    }
}

/// A one-epoch run log whose train loss and val metrics `edit` may spoil.
fn write_edited_run(runs: &Path, folder: &str, edit: impl Fn(&mut TrainLoss, &mut ValMetrics)) {
    let dir = runs.join(folder);
    std::fs::create_dir_all(&dir).unwrap();
    let meta = RunMeta {
        ablation: "base".into(),
        seed: 1,
        git_commit: None,
        start_time_unix_ns: 1_700_000_000_000_000_000,
        backend: "flex".into(),
        threads: 1,
        extra: BTreeMap::new(),
    };
    let mut w = RunLogWriter::create(&dir.join("run.mcap"), &meta, "{}", &BTreeMap::new()).unwrap();
    let mut loss = TrainLoss {
        epoch: 1,
        step: 0,
        total: 1.0,
        terms: BTreeMap::from([("landmark_cls".to_owned(), 1.0)]),
        learning_rate: 0.01,
        images_per_sec: 10.0,
    };
    let mut m = metrics("base", 1, 1);
    edit(&mut loss, &mut m);
    w.log_train_loss(&loss).unwrap();
    w.log_val_metrics(&m).unwrap();
    w.finish().unwrap();
}

#[test]
fn implausible_logged_values_are_refused_naming_log_and_field() {
    type Edit = fn(&mut TrainLoss, &mut ValMetrics);
    let cases: [(Edit, &str); 6] = [
        (
            |_, m| m.map_11pt = 1.5,
            "/val/metrics epoch 1 map_11pt is 1.5, expected a fraction in [0, 1]",
        ),
        (
            |_, m| {
                m.ap_all.insert("crotch".into(), -0.25);
            },
            "/val/metrics epoch 1 ap_all.crotch is -0.25, expected a fraction in [0, 1]",
        ),
        (
            |_, m| m.original.as_mut().unwrap().map = 1.5,
            "/val/metrics epoch 1 original.map is 1.5, expected a fraction in [0, 1]",
        ),
        (
            |l, _| l.total = -0.5,
            "/train/loss step 0 total is -0.5, expected a finite number >= 0",
        ),
        (
            |_, m| m.epoch = 3,
            "/val/metrics epoch 3 epoch is 3, expected no validation epoch beyond the last trained epoch",
        ),
        (
            |l, _| l.epoch = 0,
            "/train/loss step 0 epoch is 0, expected an epoch numbered from 1",
        ),
    ];
    for (edit, want) in cases {
        let tmp = tempfile::tempdir().unwrap();
        write_edited_run(tmp.path(), "base-s1", edit);
        let out = tmp.path().join("report");
        let result = generate_into(tmp.path(), &out, &[]);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{want}: accepted");
        assert!(stderr.contains(want), "{stderr}");
        let log = tmp.path().join("base-s1").join("run.mcap");
        assert!(
            stderr.contains(&format!("in {}", log.display())),
            "{stderr}"
        );
        let left: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(left, ["base-s1"], "{want}: the failed report left {left:?}");
    }
    // The unspoilt run reports, and no staged folder is left beside the report.
    let tmp = tempfile::tempdir().unwrap();
    write_edited_run(tmp.path(), "base-s1", |_, _| {});
    let out = tmp.path().join("report");
    assert_success(&generate_into(tmp.path(), &out, &[]));
    let mut left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    left.sort();
    assert_eq!(left, ["base-s1", "report"]);
}

#[test]
fn grid_samples_out_of_range_is_refused_with_the_range() {
    let tmp = tempfile::tempdir().unwrap();
    write_edited_run(tmp.path(), "base-s1", |_, _| {});
    for n in ["0", "65", "-1"] {
        let arg = format!("--grid-samples={n}");
        let result = generate_into(tmp.path(), &tmp.path().join("report"), &[&arg]);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{n}");
        assert!(stderr.contains("1..=64"), "{n}: {stderr}");
        assert!(!tmp.path().join("report").exists());
    }
    let help = report_bin(&["--help"]);
    assert!(String::from_utf8_lossy(&help.stdout).contains("(1..=64)"));
}
