//! A lab's own garments end to end: an aRTF-shaped COCO keypoints file (T-shirt 12
//! keypoints, towel 4, shorts 8; two images with absent points, one with two annotations)
//! imported, split, trained with the tiny profile, reported and predicted on, every step
//! naming the file's classes; and a run refused on a bundle of other classes.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{Value, json};

const TSHIRT: [&str; 12] = [
    "neck_left",
    "neck_right",
    "shoulder_left",
    "shoulder_right",
    "sleeve_outer_left",
    "sleeve_inner_left",
    "sleeve_outer_right",
    "sleeve_inner_right",
    "armpit_left",
    "armpit_right",
    "waist_left",
    "waist_right",
];
const TOWEL: [&str; 4] = [
    "corner_top_left",
    "corner_top_right",
    "corner_bottom_right",
    "corner_bottom_left",
];
const SHORTS: [&str; 8] = [
    "waist_left",
    "waist_right",
    "pipe_outer_left",
    "pipe_inner_left",
    "crotch",
    "pipe_inner_right",
    "pipe_outer_right",
    "waist_middle",
];

/// Runs a workspace binary that must succeed; returns its stdout.
fn run_ok(bin: &Path, args: &[&str]) -> String {
    let out = Command::new(bin).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{} {args:?} failed:\n{}",
        bin.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// 18 images of 64 x 48 px, six of each class: the garment a filled polygon through its
/// keypoints (jittered per image) on a grey table. Image 1 and 4 have an absent keypoint
/// (visibility 0); image 7 has a second, smaller annotation.
fn artf_like(dir: &Path) -> (PathBuf, PathBuf) {
    let images = dir.join("images");
    std::fs::create_dir_all(&images).unwrap();
    let classes: [(&str, &[&str]); 3] =
        [("tshirt", &TSHIRT), ("towel", &TOWEL), ("shorts", &SHORTS)];
    let mut image_list = Vec::new();
    let mut annotations = Vec::new();
    for i in 0..18u64 {
        let class = (i % 3) as usize;
        let names = classes[class].1;
        let name = format!("frame_{i:03}.png");
        // Keypoints on an ellipse around the centre, shifted by the image index.
        let (cx, cy) = (32.0 + (i % 5) as f64 - 2.0, 24.0 + (i % 4) as f64 - 1.5);
        let points: Vec<[f64; 2]> = (0..names.len())
            .map(|k| {
                let a = k as f64 / names.len() as f64 * std::f64::consts::TAU;
                [cx + 20.0 * a.cos(), cy + 14.0 * a.sin()]
            })
            .collect();
        let mut img = image::RgbImage::from_pixel(64, 48, image::Rgb([128, 128, 128]));
        let colour = [[200, 40, 40], [40, 160, 60], [50, 60, 200]][class];
        for (x, y, p) in img.enumerate_pixels_mut() {
            let (dx, dy) = ((f64::from(x) - cx) / 20.0, (f64::from(y) - cy) / 14.0);
            if dx * dx + dy * dy <= 1.0 {
                *p = image::Rgb(colour);
            }
        }
        img.save(images.join(&name)).unwrap();
        image_list.push(json!({"id": i + 1, "file_name": name, "width": 64, "height": 48}));
        let mut keypoints: Vec<f64> = points.iter().flat_map(|[x, y]| [*x, *y, 2.0]).collect();
        if i == 1 || i == 4 {
            keypoints[0..3].copy_from_slice(&[0.0, 0.0, 0.0]);
        }
        annotations.push(json!({
            "id": 100 + i, "image_id": i + 1, "category_id": class + 1,
            "bbox": [cx - 20.0, cy - 14.0, 40.0, 28.0], "keypoints": keypoints,
            "num_keypoints": names.len(), "iscrowd": 0, "area": 1120.0
        }));
        if i == 7 {
            let small: Vec<f64> = points
                .iter()
                .flat_map(|[x, y]| [x / 4.0, y / 4.0, 1.0])
                .collect();
            annotations.push(json!({
                "id": 900, "image_id": i + 1, "category_id": class + 1,
                "bbox": [0.0, 0.0, 10.0, 7.0], "keypoints": small, "iscrowd": 0
            }));
        }
    }
    let categories: Vec<Value> = classes
        .iter()
        .enumerate()
        .map(
            |(c, (name, kps))| json!({"id": c + 1, "name": name, "keypoints": kps, "skeleton": []}),
        )
        .collect();
    let file = dir.join("artf.json");
    let coco = json!({"images": image_list, "annotations": annotations, "categories": categories});
    std::fs::write(&file, serde_json::to_string(&coco).unwrap()).unwrap();
    (file, images)
}

#[test]
fn own_coco_garments_train_report_and_predict_by_their_names() {
    let bins = super::bin_dir();
    let (data, garm, report) = (
        bins.join("garm-data"),
        bins.join("garm"),
        bins.join("garm-report"),
    );
    let tmp = tempfile::tempdir().unwrap();
    let (file, images) = artf_like(tmp.path());
    let bundle = tmp.path().join("bundle");
    // One image has two annotations: refused by name without --largest.
    let refused = Command::new(&data)
        .args([
            "import",
            "--coco",
            s(&file),
            "--images",
            s(&images),
            "--out",
            s(&bundle),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("(ids 107, 900)"),
        "{err}"
    );
    run_ok(
        &data,
        &[
            "import",
            "--coco",
            s(&file),
            "--images",
            s(&images),
            "--out",
            s(&bundle),
            "--size",
            "64",
            "--largest",
        ],
    );
    run_ok(&data, &["split", s(&bundle), "--val", "6", "--seed", "0"]);

    let root = xtask::workspace_root();
    let runs = tmp.path().join("runs");
    let run = runs.join("base-s0");
    let config = root.join("configs/tiny.json");
    run_ok(
        &garm,
        &[
            "--threads",
            "1",
            "train",
            "--data",
            s(&bundle),
            "--ablation",
            "base",
            "--config",
            s(&config),
            "--out",
            s(&run),
            "--seed",
            "0",
            "--quiet",
        ],
    );
    // The heads were sized from the bundle: 3 garment and 22 landmark classes (12 + 4 + 8
    // keypoints, less the waist pair that T-shirt and shorts share).
    let used: Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        (
            used["model"]["n_garments"].as_u64(),
            used["model"]["n_landmarks"].as_u64()
        ),
        (Some(3), Some(22))
    );
    assert!(run.join("taxonomy.json").is_file());

    let out = tmp.path().join("report");
    run_ok(&report, &["--runs", s(&runs), "--out", s(&out)]);
    let appendix = std::fs::read_to_string(out.join("appendix.md")).unwrap();
    for name in ["neck_left", "corner_top_right", "crotch", "waist_middle"] {
        assert!(appendix.contains(name), "the appendix does not name {name}");
    }
    assert!(
        !appendix.contains("Left leg outer"),
        "CTU's rows in another taxonomy's report"
    );
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    assert!(
        index.contains("taxonomy \"artf\" (3 garment and 22 landmark classes)"),
        "{index}"
    );

    let predicted = run_ok(
        &garm,
        &[
            "predict",
            "--run",
            s(&run),
            s(&images.join("frame_000.png")),
        ],
    );
    let p: Value = serde_json::from_str(&predicted).unwrap();
    let garment = p["images"][0]["garment"]["class"].as_str().unwrap();
    assert!(
        ["tshirt", "towel", "shorts"].contains(&garment),
        "{garment}"
    );
    assert_eq!(p["taxonomy"]["name"], "artf");
    let names: Vec<&str> = TSHIRT
        .iter()
        .chain(&TOWEL)
        .chain(&SHORTS)
        .copied()
        .collect();
    for l in p["images"][0]["landmarks"].as_array().unwrap() {
        assert!(names.contains(&l["class"].as_str().unwrap()), "{l}");
    }

    // A bundle of other classes (towel renamed) is refused by name.
    let mut other: Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    other["categories"][1]["name"] = json!("blanket");
    let other_file = tmp.path().join("other.json");
    std::fs::write(&other_file, other.to_string()).unwrap();
    let other_bundle = tmp.path().join("other");
    run_ok(
        &data,
        &[
            "import",
            "--coco",
            s(&other_file),
            "--images",
            s(&images),
            "--out",
            s(&other_bundle),
            "--size",
            "64",
            "--largest",
        ],
    );
    run_ok(
        &data,
        &["split", s(&other_bundle), "--val", "6", "--seed", "0"],
    );
    let exported = Command::new(&garm)
        .args([
            "export",
            "--run",
            s(&run),
            "--data",
            s(&other_bundle),
            "--gt",
            s(&tmp.path().join("gt.json")),
            "--pred",
            s(&tmp.path().join("pred.json")),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&exported.stderr);
    assert!(
        !exported.status.success()
            && err.contains("garment class 1 is \"towel\" in taxonomy \"artf\" and \"blanket\""),
        "{err}"
    );
    assert!(!tmp.path().join("gt.json").exists());
}
