//! End-to-end tests of the `garm-eval` binary on hand-written JSON files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

// Two images. a: pants, box 200 x 100, crotch and top-left; b: towel, box 100 x 100, top-left.
const GT: &str = r#"{"images":[
  {"id":"a","garment":{"class":"pants","box":[0,0,200,100]},
   "landmarks":[{"class":"crotch","x":100,"y":50},{"class":"top-left","x":0,"y":0}]},
  {"id":"b","garment":{"class":"towel","box":[0,0,100,100]},
   "landmarks":[{"class":"top-left","x":10,"y":10}]}]}"#;

// a: right class, box [0,0,200,50] (IoU 0.5 -> localized); crotch exact (.9) plus a
//    duplicate 3 px away (.8); top-left 8 px away (.6): 26-px squares, overlap 18*26 = 468,
//    union 1352 - 468 = 884, IoU 0.529 -> TP.
// b: wrong class (skirt) -> both garment errors; top-left exact (.7).
const PRED: &str = r#"{"images":[
  {"id":"a","garment":{"class":"pants","box":[0,0,200,50],"score":0.9},
   "landmarks":[{"class":"crotch","x":100,"y":50,"score":0.9},
                {"class":"crotch","x":103,"y":50,"score":0.8},
                {"class":"top-left","x":8,"y":0,"score":0.6}]},
  {"id":"b","garment":{"class":"skirt","box":[0,0,100,100],"score":0.4},
   "landmarks":[{"class":"top-left","x":10,"y":10,"score":0.7}]}]}"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn garm_eval(gt: &Path, pred: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garm-eval"))
        .arg("--gt")
        .arg(gt)
        .arg("--pred")
        .arg(pred)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn json_output_has_the_hand_computed_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = garm_eval(
        &write(dir.path(), "gt.json", GT),
        &write(dir.path(), "pred.json", PRED),
        &["--json"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Top-level keys in the documented order (serde_json's Value would sort them, so look
    // at the text: each key's first occurrence at the top level, found as `\n  "key"`).
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    let keys = [
        "images",
        "classification_error",
        "cls_loc_error",
        "map_11pt",
        "map_all",
        "ap_11pt",
        "ap_all",
        "pck",
        "duplicates",
        "duplicates_per_image",
    ];
    let positions: Vec<usize> = keys
        .iter()
        .map(|k| text.find(&format!("\n  \"{k}\"")).unwrap())
        .collect();
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "{text}");
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v.as_object().unwrap().len(), keys.len());
    assert_eq!(v["images"], 2);
    // b is the wrong class; a is right with IoU exactly 0.5 -> 1/2 and 1/2.
    assert_eq!(v["classification_error"], 0.5);
    assert_eq!(v["cls_loc_error"], 0.5);
    // crotch: ranked TP (.9), FP duplicate (.8); 1 GT: precision 1, 1/2; recall 1, 1.
    //   Both interpolations: precision 1 up to recall 1 -> AP 1.
    // top-left: ranked b (.7) TP, a (.6) TP; 2 GT -> AP 1.
    assert_eq!(v["ap_11pt"]["crotch"], 1.0);
    assert_eq!(v["ap_all"]["top-left"], 1.0);
    assert_eq!(v["map_all"], 1.0);
    // PCK: crotch exact and b's top-left exact hit at both thresholds; a's top-left is 8 px
    // away with box side 200: radius 10 at 0.05 (hit), 20 at 0.1 (hit) -> 1 and 1.
    assert_eq!(v["pck"]["0.05"], 1.0);
    assert_eq!(v["pck"]["0.1"], 1.0);
    // Duplicates: a has crotch twice against one in the ground truth -> 2 - max(1, 1) = 1;
    // top-left once in a and once in b -> 0. 1 duplicate over 2 images -> 0.5 per image.
    assert_eq!(v["duplicates"], 1);
    assert_eq!(v["duplicates_per_image"], 0.5);

    // A 10-px landmark box: a's top-left 8 px away overlaps 2*10 = 20 of union 180 -> FP.
    // top-left ranked TP (.7), FP (.6) with 2 GT: precision 1, 1/2; recall 1/2, 1/2.
    //   11-point: t = 0..0.5 -> 1, t = 0.6..1 -> 0: 6/11. all-point: 0.5 * 1 = 0.5.
    // crotch: duplicate 3 px away: overlap 7*10 = 70, union 130, IoU 0.54 -> best GT is
    //   matched -> FP; AP still 1. map_all = (1 + 0.5) / 2 = 0.75.
    let out = garm_eval(
        &dir.path().join("gt.json"),
        &dir.path().join("pred.json"),
        &["--json", "--landmark-box", "10"],
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["ap_11pt"]["top-left"].as_f64().unwrap() - 6.0 / 11.0).abs() < 1e-12);
    assert_eq!(v["ap_all"]["top-left"], 0.5);
    assert_eq!(v["map_all"], 0.75);
}

/// Issue 39's PCK: `--pck-match any` tries every point of the class, `--pck-exclude`
/// leaves classes out; a name the taxonomy lacks is an error.
#[test]
fn pck_match_and_exclude_change_pck_as_computed_by_hand() {
    // a: pants, box 200 x 100 -> radius 20 px at 0.1, 10 px at 0.05.
    // crotch (100,50): top-scored prediction (100,90) is 40 px away, the other (105,50) 5 px.
    // fold_1 (50,100): its only prediction (150,100) is 100 px away.
    let gt = r#"{"images":[{"id":"a","garment":{"class":"pants","box":[0,0,200,100]},
      "landmarks":[{"class":"crotch","x":100,"y":50},{"class":"fold_1","x":50,"y":100}]}]}"#;
    let pred = r#"{"images":[{"id":"a","garment":{"class":"pants","box":[0,0,200,100],"score":0.9},
      "landmarks":[{"class":"crotch","x":100,"y":90,"score":0.9},
                   {"class":"crotch","x":105,"y":50,"score":0.5},
                   {"class":"fold_1","x":150,"y":100,"score":0.9}]}]}"#;
    let dir = tempfile::tempdir().unwrap();
    let (gt, pred) = (
        write(dir.path(), "gt.json", gt),
        write(dir.path(), "pred.json", pred),
    );
    let pck = |extra: &[&str]| {
        let mut args = vec!["--json"];
        args.extend_from_slice(extra);
        let out = garm_eval(&gt, &pred, &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        (v["pck"]["0.05"].clone(), v["pck"]["0.1"].clone())
    };
    // Best (the default): crotch misses (40 px), fold_1 misses: 0 of 2 at both.
    assert_eq!(pck(&[]), (0.0.into(), 0.0.into()));
    // Any: the second crotch is 5 px away (within 10 and 20): 1 of 2 at both.
    assert_eq!(pck(&["--pck-match", "any"]), (0.5.into(), 0.5.into()));
    // Any without the fold points: 1 of 1.
    assert_eq!(
        pck(&["--pck-match", "any", "--pck-exclude", "fold_1,fold_2"]),
        (1.0.into(), 1.0.into())
    );
    // Best without the fold points: the crotch alone, missed: 0 of 1.
    assert_eq!(
        pck(&["--pck-exclude", "fold_1", "--pck-exclude", "fold_2"]),
        (0.0.into(), 0.0.into())
    );
    let out = garm_eval(&gt, &pred, &["--pck-exclude", "fold-1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(r#"pck cannot leave out "fold-1""#), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn table_output_lists_the_paper_rows() {
    let dir = tempfile::tempdir().unwrap();
    let out = garm_eval(
        &write(dir.path(), "gt.json", GT),
        &write(dir.path(), "pred.json", PRED),
        &[],
    );
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("classification error (%)"));
    let per_image = text
        .lines()
        .find(|l| l.starts_with("duplicate landmarks per image"))
        .unwrap();
    assert!(per_image.ends_with("0.50"), "{per_image}");
    let crotch = text.lines().find(|l| l.starts_with("Crotch")).unwrap();
    assert_eq!(
        crotch.split_whitespace().collect::<Vec<_>>(),
        ["Crotch", "100.0", "100.0"]
    );
    let hood = text.lines().find(|l| l.starts_with("Hood top")).unwrap();
    assert!(hood.ends_with('-'));
}

/// Runs the binary on the two texts, asserts it fails with empty stdout and returns
/// stderr and the two paths (as they appear in messages; the files are gone by then).
fn failure(gt_text: &str, pred_text: &str) -> (String, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let (gt, pred) = (
        write(dir.path(), "gt.json", gt_text),
        write(dir.path(), "pred.json", pred_text),
    );
    let out = garm_eval(&gt, &pred, &["--json"]);
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    (String::from_utf8(out.stderr).unwrap(), gt, pred)
}

#[test]
fn bad_inputs_exit_non_zero_naming_file_and_image() {
    let (err, _, pred) = failure(GT, r#"{"images":[{"id":"nope"}]}"#);
    assert!(
        err.contains(&format!(
            r#"prediction for image "nope" which is not in the ground truth in {}"#,
            pred.display()
        )),
        "{err}"
    );

    let (err, _, pred) = failure(
        GT,
        r#"{"images":[{"id":"a","landmarks":[{"class":"ear","x":1,"y":1,"score":1}]}]}"#,
    );
    assert!(
        err.contains(&format!(
            r#"unknown landmark class "ear" in image "a" in {}"#,
            pred.display()
        )),
        "{err}"
    );

    let (err, gt, _) = failure(r#"{"images":[{"id":"a","#, PRED);
    assert!(
        err.contains(&format!("malformed json in {}", gt.display())),
        "{err}"
    );

    let (err, _, pred) = failure(GT, r#"{"images":[{"id":"a"},{"id":"a"}]}"#);
    assert!(
        err.contains(&format!(r#"duplicate image id "a" in {}"#, pred.display())),
        "{err}"
    );

    let (err, gt, _) = failure(r#"{"images":[{"id":"q"}]}"#, r#"{"images":[]}"#);
    assert!(
        err.contains(&format!(
            r#"ground-truth image "q" has no garment in {}"#,
            gt.display()
        )),
        "{err}"
    );
}

#[test]
fn out_of_range_landmark_boxes_and_damaged_files_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let gt = write(dir.path(), "gt.json", GT);
    let pred = write(dir.path(), "pred.json", PRED);
    for value in ["0", "-3", "nan", "inf", "1e7"] {
        let arg = format!("--landmark-box={value}");
        let out = garm_eval(&gt, &pred, &[&arg]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{value}: {err}");
        assert!(
            err.contains("landmark box side must be a positive number up to 1e6 px"),
            "{value}: {err}"
        );
        assert!(!err.contains("panicked"), "{value}: {err}");
    }
    let help = Command::new(env!("CARGO_BIN_EXE_garm-eval"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&help.stdout).contains("up to 1e6"));
    // Binary garbage and a cut file: an error naming the file, exit 1, no panic.
    for (name, bytes) in [
        ("garbage.json", vec![0xff, 0xfe, 0x00, 0x13]),
        ("cut.json", PRED.as_bytes()[..PRED.len() / 2].to_vec()),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let out = garm_eval(&gt, &path, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(path.to_str().unwrap()), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

/// The fixture of `tests/data/original_crosscheck.py`: 8 random images on the paper's
/// 12 x 12 grid, scored by the authors' own `mean_average_precision` and `iou_accuracy`
/// (loaded from their repository by that script, run under Python 3 with NaN for
/// Python 2's None). `--protocol original` must give the same figures.
#[test]
fn original_protocol_matches_the_authors_code() {
    let fixture: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/original_crosscheck.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let garment = |v: &Value| garm_taxonomy::GARMENT_NAMES[v.as_u64().unwrap() as usize];
    let landmark = |v: &Value| garm_taxonomy::landmark_name(v.as_u64().unwrap() as usize).unwrap();
    let gt: Vec<Value> = fixture["gt"]
        .as_array()
        .unwrap()
        .iter()
        .map(|im| {
            serde_json::json!({
                "id": im["id"],
                "garment": {"class": garment(&im["garment"]["class"]), "box": im["garment"]["box"]},
                "landmarks": im["landmarks"].as_array().unwrap().iter().map(|l| serde_json::json!({
                    "class": landmark(&l["class"]), "x": l["x"], "y": l["y"]})).collect::<Vec<_>>(),
            })
        })
        .collect();
    let pred: Vec<Value> = fixture["pred"]
        .as_array()
        .unwrap()
        .iter()
        .map(|im| {
            serde_json::json!({"id": im["id"], "garment": {
                "class": garment(&im["garment"]["class"]), "box": im["garment"]["box"],
                "score": im["garment"]["score"]}})
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let gt = write(
        dir.path(),
        "gt.json",
        &serde_json::json!({"images": gt}).to_string(),
    );
    let pred = write(
        dir.path(),
        "pred.json",
        &serde_json::json!({"images": pred}).to_string(),
    );
    let anchors = write(dir.path(), "anchors.json", &fixture["anchors"].to_string());
    let out = garm_eval(
        &gt,
        &pred,
        &[
            "--protocol",
            "original",
            "--json",
            "--anchors",
            anchors.to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: Value = serde_json::from_slice(&out.stdout).unwrap();
    let want = &fixture["expected"];
    let close = |a: &Value, b: &Value| (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-12;
    assert!(
        close(&got["cls_loc_error"], &want["cls_loc_error"]),
        "{got}"
    );
    assert!(
        close(&got["map"], &want["map"]),
        "{} against {}",
        got["map"],
        want["map"]
    );
    for (i, ap) in want["ap"].as_array().unwrap().iter().enumerate() {
        let name = garm_taxonomy::landmark_name(i + 1).unwrap();
        assert!(
            close(&got["ap"][name], ap),
            "{name}: {} against {ap}",
            got["ap"][name]
        );
    }
    // The fixture is not degenerate: some classes found, some not.
    assert!(want["map"].as_f64().unwrap() > 0.1 && want["map"].as_f64().unwrap() < 0.9);
}
