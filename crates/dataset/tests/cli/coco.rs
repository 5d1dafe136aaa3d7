//! `garm-data import --coco`: a small COCO keypoints file in, the bundle's taxonomy and
//! samples out; every malformed file refused by name with nothing written; and CTU ->
//! COCO -> CTU giving the same samples.

use std::path::{Path, PathBuf};

use garm_data::bundle::Bundle;
use serde_json::{Value, json};

use super::{fails, ok, s, split_fixture};

/// A towel (4 corners) and shorts (waist pair, crotch) in three 40 x 30 images: `a.png` a
/// towel with one corner absent (v 0) and one occluded (v 1), `b.png` shorts without a
/// bbox, `sub/c.png` shorts. Returns the file and the images folder.
fn small_coco(dir: &Path) -> (PathBuf, PathBuf) {
    let images = dir.join("images");
    std::fs::create_dir_all(images.join("sub")).unwrap();
    for name in ["a.png", "b.png", "sub/c.png"] {
        image::RgbImage::from_pixel(40, 30, image::Rgb([90, 120, 200]))
            .save(images.join(name))
            .unwrap();
    }
    let file = dir.join("labels.json");
    write(&file, &small_json());
    (file, images)
}

fn small_json() -> Value {
    json!({
        "info": {"description": "made by hand"},
        "licenses": [],
        "images": [
            {"id": 1, "file_name": "a.png", "width": 40, "height": 30},
            {"id": 2, "file_name": "b.png", "width": 40, "height": 30},
            {"id": 3, "file_name": "sub/c.png"}
        ],
        "categories": [
            {"id": 7, "name": "towel", "supercategory": "cloth",
             "keypoints": ["corner_left_top", "corner_right_top", "corner_right_bottom", "corner_left_bottom"]},
            {"id": 9, "name": "shorts",
             "keypoints": ["waist_left", "waist_right", "crotch"]}
        ],
        "annotations": [
            {"id": 10, "image_id": 1, "category_id": 7, "bbox": [2, 3, 30, 20], "iscrowd": 0,
             "segmentation": [], "keypoints": [2, 3, 2, 32, 3, 1, 32, 23, 2, 0, 0, 0]},
            {"id": 11, "image_id": 2, "category_id": 9,
             "keypoints": [5, 6, 2, 25, 6, 2, 15, 20, 2]},
            {"id": 12, "image_id": 3, "category_id": 9, "bbox": [1, 1, 20, 20],
             "keypoints": [5, 6, 2, 25, 6, 2, 0, 0, 0]}
        ]
    })
}

fn write(path: &Path, value: &Value) {
    std::fs::write(path, serde_json::to_string_pretty(value).unwrap()).unwrap();
}

#[test]
fn a_coco_file_becomes_a_bundle_of_its_own_classes() {
    let tmp = tempfile::tempdir().unwrap();
    let (file, images) = small_coco(tmp.path());
    let out = tmp.path().join("bundle");
    let printed = ok(&[
        "import",
        "--coco",
        s(&file),
        "--images",
        s(&images),
        "--out",
        s(&out),
        "--size",
        "16",
    ]);
    assert!(printed.contains("imported 3 of 3 images"), "{printed}");
    let b = Bundle::open(&out).unwrap();
    let t = &b.taxonomy;
    assert_eq!(t.name, "labels");
    assert_eq!(t.garment_names(), ["towel", "shorts"]);
    assert_eq!(
        t.landmark_names(),
        [
            "corner_left_top",
            "corner_right_top",
            "corner_right_bottom",
            "corner_left_bottom",
            "waist_left",
            "waist_right",
            "crotch"
        ]
    );
    // Twins read off the names: left <-> right in any word position; crotch has none.
    let id = |n: &str| t.landmark_id(n).unwrap();
    assert_eq!(
        t.mirrored_landmark_id(id("corner_left_top")),
        id("corner_right_top")
    );
    assert_eq!(t.mirrored_landmark_id(id("waist_right")), id("waist_left"));
    assert_eq!(t.mirrored_landmark_id(id("crotch")), id("crotch"));
    // Ids are the file stems; `sub/c.png` is `c`.
    let ids: Vec<&str> = b.samples.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["a", "b", "c"]);
    let a = b.sample("a").unwrap();
    // v 0 is no point; v 1 and 2 are points with their flag.
    assert_eq!(a.landmarks.len(), 3);
    assert_eq!(a.landmarks[1].visibility, Some(1));
    assert_eq!(a.landmarks[0].visibility, Some(2));
    // bbox [x, y, w, h] = [2, 3, 30, 20] -> corners [2, 3, 32, 23].
    assert_eq!(a.box_px, [2.0, 3.0, 32.0, 23.0]);
    assert_eq!((a.source_width_px, a.source_height_px), (40, 30));
    assert_eq!(a.garment_name(t), "towel");
    // Without a bbox the box is the keypoints' extent: x 5..25, y 6..20.
    assert_eq!(b.sample("b").unwrap().box_px, [5.0, 6.0, 25.0, 20.0]);
    assert_eq!(b.sample("c").unwrap().source_image, "sub/c.png");
    // The flag survives the bundle: a COCO export writes it back.
    ok(&["split", s(&out), "--val", "1", "--seed", "0"]);
    let export = tmp.path().join("export");
    ok(&["export", s(&out), "--format", "coco", "--out", s(&export)]);
    let mut flags = Vec::new();
    for split in ["train", "val"] {
        let text =
            std::fs::read_to_string(export.join(format!("annotations/{split}.json"))).unwrap();
        let file: Value = serde_json::from_str(&text).unwrap();
        for ann in file["annotations"].as_array().unwrap() {
            let kp = ann["keypoints"].as_array().unwrap();
            flags.extend(kp.chunks(3).map(|k| k[2].as_f64().unwrap() as u8));
        }
    }
    flags.sort();
    // a: 2, 1, 2, absent; b: 2, 2, 2; c: 2, 2, absent -> two 0s, one 1, seven 2s.
    assert_eq!(flags, [0, 0, 1, 2, 2, 2, 2, 2, 2, 2]);
}

/// One malformed file: the change to the small file, and what the error must say.
struct Bad {
    change: fn(&mut Value),
    says: &'static str,
}

#[test]
fn malformed_coco_files_are_refused_by_annotation_and_nothing_is_written() {
    let cases = [
        Bad {
            change: |v| v["images"][1]["file_name"] = json!("gone.png"),
            says: "annotation 11 (image gone.png): the image file",
        },
        Bad {
            change: |v| v["annotations"][1]["category_id"] = json!(5),
            says: "annotation 11: category_id 5 is not in categories",
        },
        Bad {
            change: |v| v["annotations"][0]["keypoints"] = json!([2, 3, 2]),
            says: "annotation 10 (image a.png): keypoints has 3 values, its category has 4 keypoints (12 values)",
        },
        // JSON has no non-finite numbers: one out of f64's range (the marker becomes
        // `1e999` in the text) is a parse error with its line and column.
        Bad {
            change: |v| v["annotations"][1]["keypoints"][0] = json!(123456.5),
            says: "not the expected json (number out of range at line",
        },
        Bad {
            change: |v| v["annotations"][1]["keypoints"][2] = json!(3),
            says: "annotation 11 (image b.png): keypoint 0 has visibility 3",
        },
        Bad {
            change: |v| v["annotations"][2]["image_id"] = json!(99),
            says: "annotation 12: image_id 99 is not in images",
        },
        Bad {
            change: |v| v["annotations"][2]["id"] = json!(11),
            says: "annotation id 11 is listed twice",
        },
        Bad {
            change: |v| v["annotations"][2]["image_id"] = json!(2),
            says: "image 2 (b.png) has 2 annotations (ids 11, 12)",
        },
        Bad {
            change: |v| {
                v["annotations"].as_array_mut().unwrap().remove(2);
            },
            says: "image 3 (sub/c.png) has no annotation",
        },
        Bad {
            change: |v| v["annotations"][0]["bbox"] = json!([2, 3, -1, 20]),
            says: "annotation 10 (image a.png): bbox [2.0, 3.0, -1.0, 20.0]",
        },
        Bad {
            change: |v| v["annotations"][1]["keypoints"] = json!([0, 0, 0, 0, 0, 0, 0, 0, 0]),
            says: "annotation 11 (image b.png): no keypoint is labelled",
        },
        Bad {
            change: |v| v["images"][0]["file_name"] = json!("../a.png"),
            says: "annotation 10 (image ../a.png): file_name \"../a.png\" is not a relative path",
        },
        Bad {
            change: |v| v["images"][0]["width"] = json!(41),
            says: "annotation 10 (image a.png): the file gives width 41 but",
        },
        Bad {
            change: |v| v["categories"][1]["name"] = json!("towel"),
            says: "categories 7 (\"towel\") and 9 (\"towel\") share an id or a name",
        },
        Bad {
            change: |v| v["images"] = json!("none"),
            says: "not the expected json",
        },
    ];
    for (i, bad) in cases.iter().enumerate() {
        let tmp = tempfile::tempdir().unwrap();
        let (file, images) = small_coco(tmp.path());
        let mut value = small_json();
        (bad.change)(&mut value);
        let text = serde_json::to_string_pretty(&value).unwrap();
        std::fs::write(&file, text.replace("123456.5", "1e999")).unwrap();
        let out = tmp.path().join("bundle");
        let args = [
            "import",
            "--coco",
            s(&file),
            "--images",
            s(&images),
            "--out",
            s(&out),
        ];
        let err = fails(&args);
        assert!(
            err.contains(bad.says) && err.contains("labels.json") && !err.contains("panicked"),
            "case {i}: {err:?} should say {:?} and name the file",
            bad.says
        );
        assert!(!out.exists(), "case {i}: an output was written");
        let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains("tmp"))
            .collect();
        assert!(leftovers.is_empty(), "case {i}: {leftovers:?}");
    }
}

#[test]
fn largest_skip_invalid_and_flip_pairs_change_what_is_taken() {
    let tmp = tempfile::tempdir().unwrap();
    let (file, images) = small_coco(tmp.path());
    let mut value = small_json();
    // Image 2 gets a second, larger shorts annotation; image 3's keypoints are too few.
    let mut big = value["annotations"][1].clone();
    big["id"] = json!(13);
    big["bbox"] = json!([0, 0, 39, 29]);
    big["keypoints"] = json!([1, 1, 2, 38, 1, 2, 20, 28, 2]);
    value["annotations"].as_array_mut().unwrap().push(big);
    value["annotations"][2]["keypoints"] = json!([1, 1, 2]);
    write(&file, &value);
    let pairs = tmp.path().join("pairs.json");
    write(
        &pairs,
        &json!([
            ["corner_left_top", "corner_left_bottom"],
            ["waist_left", "waist_right"]
        ]),
    );
    let out = tmp.path().join("bundle");
    let printed = ok(&[
        "import",
        "--coco",
        s(&file),
        "--images",
        s(&images),
        "--out",
        s(&out),
        "--size",
        "16",
        "--largest",
        "--skip-invalid",
        "--flip-pairs",
        s(&pairs),
    ]);
    assert!(
        printed.contains("skipped 1") && printed.contains("annotation 12"),
        "{printed}"
    );
    let b = Bundle::open(&out).unwrap();
    assert_eq!(b.samples.len(), 2);
    // The larger annotation (13) of image 2 was taken.
    assert_eq!(b.sample("b").unwrap().box_px, [0.0, 0.0, 39.0, 29.0]);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("import-report.json")).unwrap())
            .unwrap();
    assert_eq!(report["skipped"].as_array().unwrap().len(), 1);
    // The pairs replace the names: top and bottom of the left side swap, not left and right.
    let t = &b.taxonomy;
    let id = |n: &str| t.landmark_id(n).unwrap();
    assert_eq!(
        t.mirrored_landmark_id(id("corner_left_top")),
        id("corner_left_bottom")
    );
    assert_eq!(
        t.mirrored_landmark_id(id("corner_right_top")),
        id("corner_right_top")
    );
}

#[test]
fn ctu_to_coco_and_back_gives_the_same_samples() {
    let tmp = tempfile::tempdir().unwrap();
    let bundle = split_fixture(tmp.path());
    let export = tmp.path().join("coco");
    ok(&[
        "export",
        s(&bundle),
        "--format",
        "coco",
        "--out",
        s(&export),
    ]);
    let before = Bundle::open(&bundle).unwrap();
    let side = before.image_size_px();
    let mut seen = 0;
    for split in ["train", "val"] {
        let back = tmp.path().join(format!("back-{split}"));
        let file = export.join(format!("annotations/{split}.json"));
        let images = export.join("images").join(split);
        let size = side.to_string();
        ok(&[
            "import",
            "--coco",
            s(&file),
            "--images",
            s(&images),
            "--out",
            s(&back),
            "--size",
            &size,
        ]);
        let after = Bundle::open(&back).unwrap();
        // The export records its taxonomy: CTU's comes back, twins and ids included.
        assert_eq!(after.taxonomy, before.taxonomy);
        for s in &after.samples {
            let original = before.sample(&s.id).unwrap();
            seen += 1;
            assert_eq!(s.garment_id, original.garment_id, "{}", s.id);
            // Both in the bundle image's frame, where training reads them.
            let (a, box_a) = s.to_image_frame(side, side);
            let (b, box_b) = original.to_image_frame(side, side);
            for (u, v) in box_a.iter().zip(&box_b) {
                assert!(
                    (u - v).abs() <= 1e-3,
                    "{}: box {box_a:?} vs {box_b:?}",
                    s.id
                );
            }
            let key = |p: &garm_data::LandmarkPoint| (p.landmark_id, (p.x_px * 1e3).round() as i64);
            let mut a: Vec<_> = a.iter().map(|p| (key(p), p.y_px)).collect();
            let mut b: Vec<_> = b.iter().map(|p| (key(p), p.y_px)).collect();
            a.sort_by(|x, y| x.partial_cmp(y).unwrap());
            b.sort_by(|x, y| x.partial_cmp(y).unwrap());
            assert_eq!(a.len(), b.len(), "{}", s.id);
            for ((ka, ya), (kb, yb)) in a.iter().zip(&b) {
                assert_eq!(ka.0, kb.0, "{}", s.id);
                assert!(
                    (ka.1 - kb.1).abs() <= 1 && (ya - yb).abs() <= 1e-3,
                    "{}",
                    s.id
                );
            }
        }
    }
    assert_eq!(seen, before.samples.len());
}
