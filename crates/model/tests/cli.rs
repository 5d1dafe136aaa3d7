//! The `garm` binary against hostile input: out-of-range configs and flags, existing
//! outputs, images that are not what their names say, interrupted and mismatched runs.
//! Every refusal must exit non-zero with a message and leave the output path untouched.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use garm_model::train::limits::{Allowed, RULES, leaves_of};

use crate::common::tiny_bundle;

fn garm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garm"))
        .args(["--threads", "1"])
        .args(args)
        .output()
        .expect("garm runs")
}

/// `garm train --data DATA --ablation base --config CONFIG --out OUT --quiet`.
fn train_base(data: &str, config: &str, out: &str) -> Output {
    garm(&[
        "train",
        "--data",
        data,
        "--ablation",
        "base",
        "--config",
        config,
        "--out",
        out,
        "--quiet",
    ])
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn tiny_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.json");
    std::fs::read_to_string(path).unwrap()
}

/// Sets the leaf `key` (dotted; `[]` = the first element) of a JSON config to `value`.
fn set_key(config: &mut serde_json::Value, key: &str, value: serde_json::Value) {
    let mut node = config;
    let parts: Vec<&str> = key.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        if let Some(name) = part.strip_suffix("[]") {
            node = &mut node[name][0];
        } else {
            node = &mut node[*part];
        }
        if last {
            *node = value.clone();
            return;
        }
    }
}

/// Values just outside each rule's range, on each side that has one: an integer one
/// past either end, a real at an open end or past a closed one, a stride that is not
/// offered.
fn out_of_range(allowed: Allowed) -> Vec<serde_json::Value> {
    let mut bad = Vec::new();
    match allowed {
        Allowed::Int { min, max } => {
            if min > 0 {
                bad.push(serde_json::json!(min - 1));
            }
            if max < u64::MAX / 2 {
                bad.push(serde_json::json!(max + 1));
            }
        }
        Allowed::Real {
            min,
            min_open,
            max,
            max_open,
        } => {
            if min.is_finite() {
                bad.push(serde_json::json!(if min_open {
                    min
                } else {
                    min - min.abs() * 0.5 - 0.5
                }));
            }
            if max.is_finite() {
                bad.push(serde_json::json!(if max_open {
                    max
                } else {
                    max + max.abs() * 0.5 + 0.5
                }));
            }
        }
        Allowed::OneOf(offered) => {
            assert!(!offered.contains(&12));
            bad.push(serde_json::json!(12));
        }
        Allowed::Any => {}
    }
    bad
}

/// Two writers of one run folder (issue 29): while another process holds the folder's
/// claim (`OUT.lock`, here this test process), `garm train` is refused naming the holder
/// and makes no folder; the claim released, nothing of it is left.
#[test]
fn a_run_folder_claimed_by_another_process_is_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 12);
    let config = dir.path().join("tiny.json");
    std::fs::write(&config, tiny_text()).unwrap();
    let run = dir.path().join("run");
    let claim = garm_io::OutputLock::acquire(&run).unwrap();
    let result = train_base(s(&bundle), s(&config), s(&run));
    assert!(!result.status.success());
    let err = stderr(&result);
    assert!(
        err.contains(&format!(
            "process {} is writing this output",
            std::process::id()
        )),
        "{err}"
    );
    assert!(!run.exists(), "no run folder was made");
    drop(claim);
    assert!(!dir.path().join("run.lock").exists());
}

#[test]
fn every_out_of_range_config_field_is_refused_before_the_run_folder_exists() {
    let dir = tempfile::tempdir().unwrap();
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for preset in ["tiny", "quick", "paper"] {
        let text = std::fs::read_to_string(configs.join(format!("{preset}.json"))).unwrap();
        let base: serde_json::Value = serde_json::from_str(&text).unwrap();
        let mut leaves = Vec::new();
        leaves_of("", &base, &mut leaves);
        let keys: Vec<String> = leaves.iter().map(|(k, _)| k.clone()).collect();
        let (mut fields, mut tried) = (0, 0);
        for rule in RULES {
            // Optimizer fields of the other variant (Adadelta or Adam) are absent.
            if !keys.iter().any(|k| k == rule.key) {
                continue;
            }
            let values = out_of_range(rule.allowed);
            fields += usize::from(!values.is_empty());
            for bad in values {
                let mut config = base.clone();
                set_key(&mut config, rule.key, bad.clone());
                let path = dir.path().join("c.json");
                std::fs::write(&path, config.to_string()).unwrap();
                let out = dir.path().join("run");
                // The data path does not exist: the config must be refused before it is
                // read.
                let result = train_base("no-such-bundle", s(&path), s(&out));
                let err = stderr(&result);
                let case = format!("{preset}: {} = {bad}", rule.key);
                assert_eq!(result.status.code(), Some(1), "{case}: {err}");
                let key = rule.key.trim_end_matches("[]");
                assert!(
                    err.contains(key) && err.contains("allowed") && !err.contains("panicked"),
                    "{case}: {err}"
                );
                assert!(!out.exists(), "{case} created the run folder");
                tried += 1;
            }
        }
        // Every numeric field of a preset has a range: 22 or more of its leaves, most
        // with two ends.
        assert!(fields >= 20, "{preset}: only {fields} fields tried");
        assert!(
            tried > fields,
            "{preset}: {tried} values for {fields} fields"
        );
    }
}

/// A tiny bundle and a 1-epoch run trained on it, shared by the tests below.
fn trained_run(dir: &Path) -> (PathBuf, PathBuf) {
    let bundle = tiny_bundle(dir, 16);
    let mut config: serde_json::Value = serde_json::from_str(&tiny_text()).unwrap();
    config["epochs"] = serde_json::json!(1);
    let path = dir.join("one-epoch.json");
    std::fs::write(&path, config.to_string()).unwrap();
    let run = dir.join("run");
    let result = train_base(s(&bundle), s(&path), s(&run));
    assert!(result.status.success(), "{}", stderr(&result));
    (bundle, run)
}

#[test]
fn configs_that_cannot_match_the_data_and_mismatched_resumes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = trained_run(dir.path());

    // The bundle holds 64-px images; a 128-px model would silently upscale them.
    let mut config: serde_json::Value = serde_json::from_str(&tiny_text()).unwrap();
    config["model"]["image_size"] = serde_json::json!(128);
    let big = dir.path().join("big.json");
    std::fs::write(&big, config.to_string()).unwrap();
    let out = dir.path().join("big-run");
    let result = train_base(s(&bundle), s(&big), s(&out));
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("larger than the bundle's images (64 px)"),
        "{err}"
    );
    assert!(!out.exists());

    // A batch larger than the 12 training samples.
    let mut config: serde_json::Value = serde_json::from_str(&tiny_text()).unwrap();
    config["batch_size"] = serde_json::json!(100);
    let wide = dir.path().join("wide.json");
    std::fs::write(&wide, config.to_string()).unwrap();
    let result = train_base(s(&bundle), s(&wide), s(&out));
    assert!(stderr(&result).contains("batch_size 100 is larger than the training split"));
    assert!(!out.exists());

    // A run folder inside the bundle would write into an input.
    let inside = bundle.join("run");
    let tiny_config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.json");
    let result = train_base(s(&bundle), s(&tiny_config), s(&inside));
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(err.contains("run folder overlaps input"), "{err}");
    assert!(!inside.exists());

    // Resuming the finished 1-epoch run with the 2-epoch preset names `epochs`; with
    // another ablation, the ablation.
    let tiny = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.json");
    let log_before = std::fs::read(run.join("run.mcap")).unwrap();
    let result = garm(&[
        "train",
        "--data",
        s(&bundle),
        "--ablation",
        "base",
        "--config",
        s(&tiny),
        "--out",
        s(&run),
        "--resume",
        "--quiet",
    ]);
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("differing keys: epochs (run: 1, given: 2)"),
        "{err}"
    );
    let one = dir.path().join("one-epoch.json");
    let result = garm(&[
        "train",
        "--data",
        s(&bundle),
        "--ablation",
        "sc",
        "--config",
        s(&one),
        "--out",
        s(&run),
        "--resume",
        "--quiet",
    ]);
    let err = stderr(&result);
    // The sc ablation switches the spatial constraint on: a config difference first.
    assert!(
        err.contains("model.spatial_constraint (run: false, given: true)"),
        "{err}"
    );
    let result = garm(&[
        "train",
        "--data",
        s(&bundle),
        "--ablation",
        "base",
        "--config",
        s(&one),
        "--out",
        s(&run),
        "--resume",
        "--seed",
        "7",
        "--quiet",
    ]);
    assert!(stderr(&result).contains("seed (run: 0, given: 7)"));
    assert_eq!(std::fs::read(run.join("run.mcap")).unwrap(), log_before);
}

/// `garm export --format coco`: a COCO ground truth of the validation split in the paper
/// frame and the results list for it, ids and keypoint layouts matching, as pycocotools'
/// `COCOeval` reads them; the same points as the JSON files.
#[test]
fn export_as_coco_writes_a_ground_truth_and_its_results() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = trained_run(dir.path());
    let (gt, pred) = (dir.path().join("gt.json"), dir.path().join("pred.json"));
    let mut args = vec![
        "export",
        "--run",
        s(&run),
        "--data",
        s(&bundle),
        "--gt",
        s(&gt),
        "--pred",
        s(&pred),
        "--format",
        "coco",
    ];
    let refused = garm(&args);
    assert!(
        stderr(&refused).contains("add --decode per-class"),
        "{}",
        stderr(&refused)
    );
    assert!(!gt.exists() && !pred.exists());
    args.extend(["--decode", "per-class"]);
    let done = garm(&args);
    assert!(done.status.success(), "{}", stderr(&done));
    let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(&gt).unwrap()).unwrap();
    let results: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(&pred).unwrap()).unwrap();
    let b = garm_data::bundle::Bundle::open(&bundle).unwrap();
    let val = b.samples_in(garm_data::sample::Split::Val).unwrap();
    let images = gt["images"].as_array().unwrap();
    assert_eq!((images.len(), results.len()), (val.len(), val.len()));
    for (i, ((image, ann), r)) in images
        .iter()
        .zip(gt["annotations"].as_array().unwrap())
        .zip(&results)
        .enumerate()
    {
        // Ids from 1 in sample order, each result on its image; the paper frame is 224.
        assert_eq!(image["id"].as_u64(), Some(i as u64 + 1));
        assert_eq!(image["file_name"], format!("{}.png", val[i].id));
        assert_eq!(
            (image["width"].as_u64(), image["height"].as_u64()),
            (Some(224), Some(224))
        );
        assert_eq!(
            (ann["image_id"].as_u64(), r["image_id"].as_u64()),
            (Some(i as u64 + 1), Some(i as u64 + 1))
        );
        let category = &gt["categories"][(ann["category_id"].as_u64().unwrap() - 1) as usize];
        assert_eq!(category["name"], val[i].garment_name(&b.taxonomy));
        let slots = category["keypoints"].as_array().unwrap().len();
        assert_eq!(ann["keypoints"].as_array().unwrap().len(), 3 * slots);
        // Every ground-truth landmark is one labelled keypoint.
        assert_eq!(
            ann["num_keypoints"].as_u64(),
            Some(val[i].landmarks.len() as u64)
        );
        let predicted = &gt["categories"][(r["category_id"].as_u64().unwrap() - 1) as usize];
        let n = predicted["keypoints"].as_array().unwrap().len();
        assert_eq!(r["keypoints"].as_array().unwrap().len(), 3 * n);
    }
}

#[test]
fn predictions_as_coco_results_use_the_exported_ids_and_keypoints() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = trained_run(dir.path());
    let coco = dir.path().join("coco");
    garm_data::export::export(&garm_data::export::ExportConfig {
        bundle_dir: bundle.clone(),
        out_dir: coco.clone(),
        format: garm_data::export::ExportFormat::Coco,
        force: false,
    })
    .unwrap();
    let gt_file = coco.join("annotations/val.json");
    let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(&gt_file).unwrap()).unwrap();
    let mut images: Vec<PathBuf> = std::fs::read_dir(coco.join("images/val"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    images.sort();
    images.reverse(); // not the export's order: ids must come by file name
    let image_args: Vec<&str> = images.iter().map(|p| s(p)).collect();

    // COCO needs one point per keypoint: refused without --decode per-class.
    let res = dir.path().join("res.json");
    let mut args = vec![
        "predict",
        "--run",
        s(&run),
        "--format",
        "coco",
        "--out",
        s(&res),
    ];
    args.extend(&image_args);
    let refused = garm(&args);
    assert_eq!(refused.status.code(), Some(1));
    assert!(
        stderr(&refused).contains("add --decode per-class"),
        "{}",
        stderr(&refused)
    );
    assert!(!res.exists());

    args.extend(["--decode", "per-class", "--coco-images", s(&gt_file)]);
    let result = garm(&args);
    assert!(result.status.success(), "{}", stderr(&result));
    let results: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(&res).unwrap()).unwrap();
    // The same predictions as garm-eval JSON, to count the points of each image.
    let pred = dir.path().join("pred.json");
    let mut json_args = vec!["predict", "--run", s(&run), "--decode", "per-class"];
    json_args.extend(["--out", s(&pred)]);
    json_args.extend(&image_args);
    assert!(garm(&json_args).status.success());
    let set: serde_json::Value = serde_json::from_slice(&std::fs::read(&pred).unwrap()).unwrap();

    assert_eq!(results.len(), images.len());
    for ((r, path), record) in results
        .iter()
        .zip(&images)
        .zip(set["images"].as_array().unwrap())
    {
        let name = path.file_name().unwrap().to_str().unwrap();
        let image = gt["images"]
            .as_array()
            .unwrap()
            .iter()
            .find(|i| i["file_name"] == name)
            .unwrap();
        assert_eq!(r["image_id"], image["id"], "{name}");
        let category = &gt["categories"][(r["category_id"].as_u64().unwrap() - 1) as usize];
        assert_eq!(category["name"], record["garment"]["class"]);
        let kp: Vec<f64> = r["keypoints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(
            kp.len(),
            3 * category["keypoints"].as_array().unwrap().len()
        );
        let placed = kp.chunks(3).filter(|k| k[2] == 2.0).count();
        assert!(kp.chunks(3).all(|k| k[2] == 2.0 || k == [0.0, 0.0, 0.0]));
        assert_eq!(
            placed,
            record["landmarks"].as_array().unwrap().len(),
            "{name}"
        );
        let score = r["score"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&score));
    }

    // An image the COCO file does not list is named.
    let stray = dir.path().join("stray.png");
    std::fs::copy(&images[0], &stray).unwrap();
    let mut stray_args = vec!["predict", "--run", s(&run), "--format", "coco"];
    stray_args.extend([
        "--decode",
        "per-class",
        "--coco-images",
        s(&gt_file),
        s(&stray),
    ]);
    let err = stderr(&garm(&stray_args));
    assert!(
        err.contains("no image named stray.png") && err.contains("val.json"),
        "{err}"
    );
}

#[test]
fn predict_reads_images_by_content_and_never_overwrites_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = trained_run(dir.path());
    let sample = std::fs::read_dir(bundle.join("images"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .min()
        .unwrap();
    let rgb = image::open(&sample).unwrap().to_rgb8();
    // A PNG named .jpg, a real JPEG, and two files with the same stem in two folders.
    let inputs = dir.path().join("in");
    std::fs::create_dir_all(inputs.join("a")).unwrap();
    std::fs::create_dir_all(inputs.join("b")).unwrap();
    let png_as_jpg = inputs.join("a").join("shirt.jpg");
    std::fs::copy(&sample, &png_as_jpg).unwrap();
    let jpeg = inputs.join("b").join("shirt.jpeg");
    rgb.save_with_format(&jpeg, image::ImageFormat::Jpeg)
        .unwrap();
    assert_eq!(&std::fs::read(&jpeg).unwrap()[..3], &[0xFF, 0xD8, 0xFF]);

    let pred = dir.path().join("pred.json");
    let overlays = dir.path().join("overlays");
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--out",
        s(&pred),
        "--overlay",
        s(&overlays),
        s(&png_as_jpg),
        s(&jpeg),
    ]);
    assert!(result.status.success(), "{}", stderr(&result));
    let set: serde_json::Value = serde_json::from_slice(&std::fs::read(&pred).unwrap()).unwrap();
    let ids: Vec<&str> = set["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids.len(), 2);
    assert_ne!(ids[0], ids[1], "two images with stem `shirt` got one id");
    assert!(
        ids[0].ends_with("a_shirt") && ids[1].ends_with("b_shirt"),
        "{ids:?}"
    );
    let mut drawn: Vec<String> = std::fs::read_dir(&overlays)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    drawn.sort();
    assert_eq!(
        drawn,
        [format!("{}.png", ids[0]), format!("{}.png", ids[1])]
    );

    // Existing outputs need --force; the refusal leaves both untouched.
    let before = std::fs::read(&pred).unwrap();
    let result = garm(&["predict", "--run", s(&run), "--out", s(&pred), s(&jpeg)]);
    assert_eq!(result.status.code(), Some(1));
    assert!(stderr(&result).contains("refusing to overwrite (pass --force)"));
    assert_eq!(std::fs::read(&pred).unwrap(), before);
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--overlay",
        s(&overlays),
        s(&jpeg),
    ]);
    assert_eq!(result.status.code(), Some(1));
    assert_eq!(std::fs::read_dir(&overlays).unwrap().count(), 2);

    // A text file named .png fails the whole command: with --force, the earlier overlays
    // are neither replaced nor mixed with new ones, and no temporary folder remains.
    let text = inputs.join("notes.png");
    std::fs::write(&text, "not an image\n").unwrap();
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--overlay",
        s(&overlays),
        "--out",
        s(&pred),
        "--force",
        s(&jpeg),
        s(&text),
    ]);
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not a PNG or JPEG image (text)") && err.contains("notes.png"),
        "{err}"
    );
    assert_eq!(std::fs::read_dir(&overlays).unwrap().count(), 2);
    assert_eq!(std::fs::read(&pred).unwrap(), before);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // export checks both outputs before writing either.
    let gt = dir.path().join("gt.json");
    let result = garm(&[
        "export",
        "--run",
        s(&run),
        "--data",
        s(&bundle),
        "--gt",
        s(&gt),
        "--pred",
        s(&pred),
    ]);
    assert_eq!(result.status.code(), Some(1));
    assert!(!gt.exists(), "export wrote --gt before refusing --pred");
    let result = garm(&[
        "export",
        "--run",
        s(&run),
        "--data",
        s(&bundle),
        "--gt",
        s(&gt),
        "--pred",
        s(&gt),
    ]);
    assert!(stderr(&result).contains("overlap"), "{}", stderr(&result));
    assert!(!gt.exists());

    // --out as the overlay folder, or inside it: committing one would replace the other,
    // so it is refused up front even with --force, and nothing is written.
    let both = dir.path().join("both");
    for out in [both.clone(), both.join("pred.json")] {
        let result = garm(&[
            "predict",
            "--run",
            s(&run),
            "--overlay",
            s(&both),
            "--out",
            s(&out),
            "--force",
            s(&jpeg),
        ]);
        let err = stderr(&result);
        assert_eq!(result.status.code(), Some(1), "{err}");
        assert!(err.contains("overlap"), "{err}");
        assert!(!both.exists(), "{}", out.display());
    }
}

#[test]
fn flags_out_of_range_are_usage_errors_not_panics() {
    for args in [
        &["bench", "infer", "--size", "0"][..],
        &["bench", "train", "--batch", "1"],
        &["bench", "infer", "--width", "0"],
        &["bench", "infer", "--iters", "0"],
        &["train", "--stop-after", "0"],
        &["--threads", "0", "runs", "list"],
    ] {
        let result = Command::new(env!("CARGO_BIN_EXE_garm"))
            .args(args)
            .output()
            .unwrap();
        let err = stderr(&result);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("error: invalid value") && !err.contains("panicked"),
            "{err}"
        );
    }
    // In range for clap but not a multiple of 16: our check, exit 1.
    let result = garm(&["bench", "infer", "--size", "70", "--trunk", "resnet18"]);
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("`model.image_size` is 70, allowed: a multiple of 16"),
        "{err}"
    );
    // --config takes the model from the file: a trunk flag beside it would be ignored,
    // so clap refuses the pair.
    let result = garm(&["bench", "infer", "--config", "x.json", "--width", "8"]);
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot be used with"), "{err}");
}

#[cfg(unix)]
#[test]
fn an_interrupted_first_epoch_leaves_no_run_folder() {
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 16);
    // A wider trunk and batch 2 make the first epoch last long enough to interrupt.
    let mut config: serde_json::Value = serde_json::from_str(&tiny_text()).unwrap();
    config["model"]["trunk"]["base_width"] = serde_json::json!(32);
    config["batch_size"] = serde_json::json!(2);
    let path = dir.path().join("slow.json");
    std::fs::write(&path, config.to_string()).unwrap();
    let run = dir.path().join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_garm"))
        .args([
            "--threads",
            "1",
            "train",
            "--data",
            s(&bundle),
            "--ablation",
            "base",
        ])
        .args(["--config", s(&path), "--out", s(&run), "--quiet"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !run.join("run.mcap").exists() {
        assert!(started.elapsed().as_secs() < 60, "the run never started");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let checkpointed_before_signal = run.join("checkpoint").exists();
    // SAFETY: sending SIGINT to our own child process.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let status = child.wait().unwrap();
    assert!(
        !checkpointed_before_signal,
        "the first epoch ended before the signal"
    );
    assert_eq!(status.code(), Some(130));
    assert!(!run.exists(), "the unfinished run folder was left behind");
}

#[test]
fn runs_recover_refuses_empty_and_headerless_logs_and_existing_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let text = dir.path().join("text.mcap");
    std::fs::write(&text, b"this is not an mcap file at all\n").unwrap();
    // MCAP's 8 magic bytes, then no header record.
    let headerless = dir.path().join("magic.mcap");
    std::fs::write(&headerless, b"\x89MCAP0\r\n").unwrap();
    for (file, reason) in [
        (&empty, "nothing to recover: the file is empty"),
        (&text, "not an mcap file (bad magic bytes)"),
        (
            &headerless,
            "nothing to recover: the file has no mcap header record",
        ),
    ] {
        let result = garm(&["runs", "recover", s(file)]);
        let err = stderr(&result);
        assert_eq!(result.status.code(), Some(1), "{err}");
        assert!(err.contains(reason), "{err}");
        // Neither the output nor its temporary sibling is left behind.
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.contains("recovered") || n.contains(".tmp-"))
            .collect();
        assert!(names.is_empty(), "{names:?}");
    }
    // An existing output needs --force, and the input is never the output.
    let out = dir.path().join("out.mcap");
    std::fs::write(&out, b"keep").unwrap();
    let result = garm(&["runs", "recover", s(&empty), "--out", s(&out)]);
    assert!(stderr(&result).contains("refusing to overwrite (pass --force)"));
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
    let result = garm(&["runs", "recover", s(&empty), "--out", s(&empty), "--force"]);
    assert!(
        stderr(&result).contains("overlaps input"),
        "{}",
        stderr(&result)
    );
}

#[test]
fn predict_over_a_log_never_overwrites_its_output_or_input() {
    let dir = tempfile::tempdir().unwrap();
    let (_, run) = trained_run(dir.path());
    let log = run.join("run.mcap");
    let out = dir.path().join("annotated.mcap");
    std::fs::write(&out, b"keep").unwrap();
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&log),
        "--out",
        s(&out),
    ]);
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("refusing to overwrite (pass --force)"),
        "{err}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
    // The input log as the output, even with --force.
    let before = std::fs::read(&log).unwrap();
    let result = garm(&[
        "predict",
        "--run",
        s(&run),
        "--mcap",
        s(&log),
        "--out",
        s(&log),
        "--force",
    ]);
    assert!(
        stderr(&result).contains("overlaps input"),
        "{}",
        stderr(&result)
    );
    assert_eq!(std::fs::read(&log).unwrap(), before);
}

#[test]
fn a_cut_or_flipped_model_file_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = trained_run(dir.path());
    let image = std::fs::read_dir(bundle.join("images"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let model = run.join("model.bpk");
    // The weights were written beside their path and renamed: no temporary remains.
    assert!(!run.join("model.bpk.tmp").exists());
    assert!(!run.join("checkpoint/model.bpk.tmp").exists());
    let bytes = std::fs::read(&model).unwrap();
    // Cuts at fixed fractions (the header, the middle, the last byte) and one flip in the
    // header's first bytes.
    let mut cases: Vec<Vec<u8>> = [0.0, 0.01, 0.5, 0.999]
        .iter()
        .map(|f| bytes[..(bytes.len() as f64 * f) as usize].to_vec())
        .collect();
    let mut flipped = bytes.clone();
    flipped[2] ^= 0xFF;
    cases.push(flipped);
    for (k, damaged) in cases.iter().enumerate() {
        std::fs::write(&model, damaged).unwrap();
        let result = garm(&["predict", "--run", s(&run), s(&image)]);
        let err = stderr(&result);
        assert_eq!(result.status.code(), Some(1), "case {k}: {err}");
        assert!(
            !err.contains("panicked") && err.contains("model.bpk"),
            "case {k}: {err}"
        );
    }

    // A hand-made run whose config is too large for any machine this runs on (the largest
    // the limits allow: bottleneck blocks, 64 per stage, base width 1024; stage 4 alone
    // has 64 x (32768 x 8192 + 9 x 8192^2 + 8192 x 32768) = 73 G parameters, over 0.8 TB
    // at three copies of the weights) is refused with the estimate before anything is
    // allocated, not aborted by an allocation failure.
    let huge = dir.path().join("huge");
    std::fs::create_dir(&huge).unwrap();
    let mut config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    config["model"]["trunk"]["base_width"] = serde_json::json!(1024);
    config["model"]["trunk"]["block"] = serde_json::json!("bottleneck");
    config["model"]["trunk"]["blocks"] = serde_json::json!([64, 64, 64, 64]);
    std::fs::write(huge.join("config.json"), config.to_string()).unwrap();
    std::fs::write(huge.join("model.bpk"), &bytes).unwrap();
    let result = garm(&["predict", "--run", s(&huge), s(&image)]);
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("refusing to load the run: the model has")
            && err.contains("this machine has available"),
        "{err}"
    );
}

/// The limits read from the environment are checked before anything runs: a memory
/// limit that is not a whole number of MiB (or overflows when shifted to bytes), or a
/// spin time that is not a whole number of milliseconds, is an error that names the
/// variable, and a valid one lets the same command succeed.
#[test]
fn limits_in_the_environment_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let list = |name: &str, value: &str| {
        Command::new(env!("CARGO_BIN_EXE_garm"))
            .env(name, value)
            .args(["runs", "list"])
            .arg(tmp.path())
            .output()
            .expect("garm runs")
    };
    for (name, value) in [
        ("GARM_CONV_KEEP_MB", "lots"),
        ("GARM_CONV_KEEP_MB", "-1"),
        // 2^44 MiB is 2^64 bytes: does not fit a usize.
        ("GARM_CONV_KEEP_MB", "17592186044416"),
        ("GARM_ALLOC_CACHE_MB", "1.5"),
    ] {
        let out = list(name, value);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}={value}: {stderr}");
        assert!(
            stderr.contains(name) && stderr.contains("is not a size in MiB"),
            "{name}={value}: {stderr}"
        );
    }
    for value in ["soon", "-5", "2.5"] {
        let out = list("GARM_SPIN_MS", value);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "GARM_SPIN_MS={value}: {stderr}");
        assert!(
            stderr.contains("GARM_SPIN_MS") && stderr.contains("is not a number of milliseconds"),
            "GARM_SPIN_MS={value}: {stderr}"
        );
    }
    for (name, value) in [
        ("GARM_CONV_KEEP_MB", "0"),
        ("GARM_ALLOC_CACHE_MB", " 256 "),
        ("GARM_SPIN_MS", "0"),
        ("GARM_SPIN_MS", "250"),
    ] {
        let out = list(name, value);
        assert!(out.status.success(), "{name}={value}: {out:?}");
    }
}

/// An endless config (a device, a wrong path to a disk image) is read up to the metadata
/// limit and refused with it, naming the file, instead of filling the memory.
#[cfg(unix)]
#[test]
fn an_endless_config_is_refused_at_the_metadata_limit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let result = train_base(s(dir.path()), "/dev/zero", s(&out));
    let err = stderr(&result);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(
        err.contains("larger than 64.0 MiB, the most read from a file of this kind")
            && err.contains("/dev/zero"),
        "{err}"
    );
    assert!(!out.exists());
}

/// `--decode per-class` keeps per image and landmark class at most what the predicted
/// garment can have (`garm_taxonomy::max_landmark_instances`), records its mode in the
/// file, and its files score with garm-eval; `all` keeps the duplicates it removes.
#[test]
fn per_class_decoding_keeps_what_the_garment_can_have_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let (bundle, run) = trained_run(dir.path());
    // A copy of the run decoding at threshold 0: every cell whose argmax is a landmark,
    // so a one-epoch model has duplicates to remove.
    let low = dir.path().join("low");
    std::fs::create_dir(&low).unwrap();
    std::fs::copy(run.join("model.bpk"), low.join("model.bpk")).unwrap();
    let mut config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    config["score_threshold"] = serde_json::json!(0.0);
    std::fs::write(low.join("config.json"), config.to_string()).unwrap();
    let export = |mode: &str| {
        let (gt, pred) = (
            dir.path().join("gt.json"),
            dir.path().join(format!("{mode}.json")),
        );
        let result = garm(&[
            "export",
            "--run",
            s(&low),
            "--data",
            s(&bundle),
            "--gt",
            s(&gt),
            "--pred",
            s(&pred),
            "--decode",
            mode,
            "--force",
        ]);
        assert!(result.status.success(), "{}", stderr(&result));
        (
            garm_eval::EvalSet::from_json_file(&gt).unwrap(),
            garm_eval::EvalSet::from_json_file(&pred).unwrap(),
        )
    };
    let (gt, all) = export("all");
    let (_, per_class) = export("per-class");
    assert_eq!(all.decoding.as_ref().unwrap().mode, "all");
    assert_eq!(per_class.decoding.as_ref().unwrap().mode, "per-class");
    let count =
        |set: &garm_eval::EvalSet| set.images.iter().map(|i| i.landmarks.len()).sum::<usize>();
    assert!(
        count(&per_class) < count(&all),
        "{} {}",
        count(&per_class),
        count(&all)
    );
    for image in &per_class.images {
        let garment = garm_taxonomy::garment_id(&image.garment.as_ref().unwrap().class).unwrap();
        let mut per: std::collections::BTreeMap<&str, usize> = Default::default();
        for l in &image.landmarks {
            *per.entry(l.class.as_str()).or_default() += 1;
        }
        for (class, n) in per {
            let most = garm_taxonomy::max_landmark_instances(
                garment,
                garm_taxonomy::landmark_id(class).unwrap(),
            );
            assert!(
                n <= most,
                "{}: {n} x {class} on a garment that has {most}",
                image.id
            );
        }
    }
    let metrics = garm_eval::evaluate(&gt, &per_class, &garm_eval::EvalConfig::default()).unwrap();
    assert!(metrics.map_11pt.is_some());

    // On image files the mode and the least distance are written into the JSON.
    let image = std::fs::read_dir(bundle.join("images"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let out = dir.path().join("photo.json");
    let result = garm(&[
        "predict",
        "--run",
        s(&low),
        s(&image),
        "--out",
        s(&out),
        "--decode",
        "per-class",
        "--min-distance",
        "5",
    ]);
    assert!(result.status.success(), "{}", stderr(&result));
    let set = garm_eval::EvalSet::from_json_file(&out).unwrap();
    let decoding = set.decoding.unwrap();
    assert_eq!(
        (decoding.mode.as_str(), decoding.min_distance_px),
        ("per-class", 5.0)
    );
    let result = garm(&["predict", "--run", s(&low), s(&image), "--min-distance=-1"]);
    assert_eq!(result.status.code(), Some(2), "{}", stderr(&result));
    assert!(
        stderr(&result).contains("-1 is outside [0, 100000] px"),
        "{}",
        stderr(&result)
    );
}
