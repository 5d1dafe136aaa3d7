//! End-to-end tests of the `garm-data` binary: synth -> import -> split -> stats
//! -> augment -> show on a tiny synthetic set, and the failure paths of import.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use garm_data::bundle::{self, Bundle};
use garm_data::ctu;
use garm_data::sample::Split;

#[path = "cli/coco.rs"]
mod coco;

const TREE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ctu");

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garm-data"))
        .args(args)
        .output()
        .expect("cannot start garm-data")
}

/// Runs a command that must succeed and returns its stdout.
fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "garm-data {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs a command that must fail and returns its stderr.
fn fails(args: &[&str]) -> String {
    let out = run(args);
    assert!(!out.status.success(), "garm-data {args:?} succeeded");
    String::from_utf8(out.stderr).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

fn files_of(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn pipeline_from_synth_to_show() {
    let tmp = tempfile::tempdir().unwrap();
    let ctu_dir = tmp.path().join("ctu");
    let bundle_dir = tmp.path().join("bundle");
    let aug_dir = tmp.path().join("aug");

    ok(&[
        "synth",
        "--out",
        s(&ctu_dir),
        "--count",
        "20",
        "--seed",
        "3",
        "--width",
        "160",
        "--height",
        "128",
    ]);
    let annotations = ctu::discover(&ctu_dir).unwrap();
    assert_eq!(annotations.len(), 20);
    let synth_files = files_of(&ctu_dir);

    let stdout = ok(&[
        "import",
        "--ctu",
        s(&ctu_dir),
        "--out",
        s(&bundle_dir),
        "--size",
        "64",
    ]);
    assert!(stdout.contains("imported 20 of 20 samples"), "{stdout}");
    assert_eq!(
        files_of(&ctu_dir),
        synth_files,
        "import modified its source"
    );

    // Round trip: the bundle holds exactly the generator's YAML points.
    let b = Bundle::open(&bundle_dir).unwrap();
    assert_eq!(b.samples.len(), 20);
    for f in &annotations {
        let text = std::fs::read_to_string(&f.path).unwrap();
        let parsed = ctu::parse_annotation(&text, &f.path).unwrap();
        let rec = b.sample(&f.id).unwrap();
        assert_eq!(rec.garment_id, parsed.garment_id);
        assert_eq!((rec.source_width_px, rec.source_height_px), (160, 128));
        let ids: Vec<usize> = rec.landmarks.iter().map(|p| p.landmark_id).collect();
        assert_eq!(ids, parsed.landmark_ids, "{}", f.id);
        for (p, [x, y]) in rec.landmarks.iter().zip(&parsed.points_px) {
            assert_eq!((p.x_px, p.y_px), (*x as f32, *y as f32), "{}", f.id);
        }
        assert_eq!(b.load_image(rec).unwrap().dimensions(), (64, 64));
    }

    let stdout = ok(&["split", s(&bundle_dir), "--val", "5", "--seed", "1"]);
    assert!(stdout.contains("15 train, 5 val"), "{stdout}");
    let err = fails(&["split", s(&bundle_dir), "--val", "5"]);
    assert!(
        err.contains("refusing to overwrite (pass --force)"),
        "{err}"
    );
    assert!(err.contains("split.parquet"), "{err}");
    ok(&[
        "split",
        s(&bundle_dir),
        "--val",
        "5",
        "--seed",
        "1",
        "--force",
    ]);
    let err = fails(&["split", s(&bundle_dir), "--val", "20", "--force"]);
    assert!(err.contains("leaves no training sample"), "{err}");

    let stdout = ok(&["stats", s(&bundle_dir)]);
    for word in [
        "pants",
        "bluse",
        "total",
        "wrinkled",
        "train",
        "val",
        "FlatAndWrinkled",
    ] {
        assert!(stdout.contains(word), "stats lacks {word}:\n{stdout}");
    }

    let before = files_of(&bundle_dir);
    let stdout = ok(&[
        "augment",
        s(&bundle_dir),
        "--out",
        s(&aug_dir),
        "--flip",
        "0.5",
        "--seed",
        "2",
    ]);
    assert!(
        stdout.contains("before") && stdout.contains("after"),
        "{stdout}"
    );
    assert_eq!(files_of(&bundle_dir), before, "augment modified its input");
    let aug = Bundle::open(&aug_dir).unwrap();
    assert!(aug.is_augmented());
    assert_eq!(aug.samples_in(Split::Val).unwrap().len(), 5);
    let split_bundle = Bundle::open(&bundle_dir).unwrap();
    let train_sources = split_bundle.samples_in(Split::Train).unwrap().len();
    assert_eq!(train_sources, 15);
    assert!(aug.samples_in(Split::Train).unwrap().len() >= train_sources);
    assert!(aug_dir.join(bundle::AUGMENT_FILE).is_file());
    let err = fails(&["augment", s(&bundle_dir), "--out", s(&aug_dir)]);
    assert!(err.contains("refusing to overwrite"), "{err}");

    // `--balance sqrt`: each class repeated round(sqrt(n_max / n_c)) times (at least once),
    // recomputed here from the split's own training counts.
    let sqrt_dir = tmp.path().join("aug-sqrt");
    ok(&[
        "augment",
        s(&bundle_dir),
        "--out",
        s(&sqrt_dir),
        "--balance",
        "sqrt",
    ]);
    let mut counts = std::collections::BTreeMap::<usize, usize>::new();
    for rec in split_bundle.samples_in(Split::Train).unwrap() {
        *counts.entry(rec.garment_id).or_default() += 1;
    }
    let n_max = *counts.values().max().unwrap() as f64;
    let expected: usize = counts
        .values()
        .map(|&n| n * ((n_max / n as f64).sqrt().round() as usize).max(1))
        .sum();
    let sqrt_aug = Bundle::open(&sqrt_dir).unwrap();
    assert_eq!(sqrt_aug.samples_in(Split::Train).unwrap().len(), expected);
    let info = std::fs::read_to_string(sqrt_dir.join(bundle::AUGMENT_FILE)).unwrap();
    assert!(info.contains(r#""balance": "sqrt""#), "{info}");

    let copy = &aug.samples_in(Split::Train).unwrap()[0].id.clone();
    let picture = tmp.path().join("show.png");
    ok(&[
        "show",
        s(&aug_dir),
        copy,
        "--out",
        s(&picture),
        "--size",
        "128",
    ]);
    let img = image::open(&picture).unwrap();
    assert!(img.width() >= 128 && img.height() >= 128);
    let err = fails(&[
        "show",
        s(&aug_dir),
        "nope",
        "--out",
        s(&tmp.path().join("x.png")),
    ]);
    assert!(err.contains("no sample with id \"nope\""), "{err}");
}

#[test]
fn bad_input_fails_naming_the_file_and_leaves_nothing_behind() {
    let tmp = tempfile::tempdir().unwrap();
    let ctu_dir = tmp.path().join("ctu");
    copy_tree(Path::new(TREE), &ctu_dir);
    let yaml = ctu_dir.join("Folded/cloA02321.yaml");
    let text = std::fs::read_to_string(&yaml).unwrap();
    std::fs::write(&yaml, text.replace("[crotch]", "[left-ear]")).unwrap();
    let out = tmp.path().join("bundle");

    let err = fails(&[
        "import",
        "--ctu",
        s(&ctu_dir),
        "--out",
        s(&out),
        "--size",
        "16",
    ]);
    assert!(err.contains("unknown landmark name \"left-ear\""), "{err}");
    assert!(err.contains(s(&yaml)), "{err}");
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left,
        vec![std::ffi::OsString::from("ctu")],
        "a failed import left files"
    );

    let stdout = ok(&[
        "import",
        "--ctu",
        s(&ctu_dir),
        "--out",
        s(&out),
        "--size",
        "16",
        "--skip-invalid",
    ]);
    assert!(stdout.contains("imported 2 of 3 samples"), "{stdout}");
    assert!(stdout.contains("skipped 1 invalid samples"), "{stdout}");
    assert!(stdout.contains("cloA02321.yaml"), "{stdout}");
    let report = std::fs::read_to_string(out.join(bundle::IMPORT_REPORT_FILE)).unwrap();
    assert!(report.contains("left-ear"), "{report}");
}

#[test]
fn synth_is_deterministic_and_refuses_to_overwrite() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    for dir in [&a, &b] {
        ok(&[
            "synth",
            "--out",
            s(dir),
            "--count",
            "4",
            "--seed",
            "9",
            "--width",
            "96",
            "--height",
            "80",
        ]);
    }
    assert_eq!(files_of(&a), files_of(&b));
    let err = fails(&[
        "synth",
        "--out",
        s(&a),
        "--count",
        "4",
        "--width",
        "96",
        "--height",
        "80",
    ]);
    assert!(err.contains("refusing to overwrite"), "{err}");
    ok(&[
        "synth",
        "--out",
        s(&a),
        "--count",
        "2",
        "--width",
        "96",
        "--height",
        "80",
        "--force",
    ]);
    assert_eq!(ctu::discover(&a).unwrap().len(), 2);
}

#[test]
fn help_documents_every_command() {
    let help = ok(&["--help"]);
    for cmd in [
        "synth", "import", "split", "stats", "augment", "show", "export",
    ] {
        assert!(help.contains(cmd), "--help lacks {cmd}");
    }
    let synth = ok(&["synth", "--help"]);
    for word in ["--garments-per-class", "--folded-share", "wardrobe.json"] {
        assert!(synth.contains(word), "synth --help lacks {word}");
    }
    let split = ok(&["split", "--help"]);
    for word in ["--unseen-garments", "split.json", "--stratify"] {
        assert!(split.contains(word), "split --help lacks {word}");
    }
    let augment = ok(&["augment", "--help"]);
    for word in [
        "channel-offset",
        "hsv",
        "--balance",
        "--noise-sigma",
        "--flip",
    ] {
        assert!(augment.contains(word), "augment --help lacks {word}");
    }
}

#[test]
fn the_wardrobe_flows_from_synth_to_an_unseen_garments_split() {
    use garm_data::split::SplitKind;
    use std::collections::{BTreeMap, BTreeSet};
    let tmp = tempfile::tempdir().unwrap();
    let ctu_dir = tmp.path().join("ctu");
    let bundle_dir = tmp.path().join("bundle");
    let synth = [
        "synth",
        "--out",
        s(&ctu_dir),
        "--count",
        "24",
        "--seed",
        "5",
        "--width",
        "160",
        "--height",
        "128",
        "--garments-per-class",
        "2",
    ];
    let stdout = ok(&synth);
    assert!(stdout.contains("garments: 2 per class"), "{stdout}");
    let text = std::fs::read_to_string(ctu_dir.join("wardrobe.json")).unwrap();
    let wardrobe: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(wardrobe["garments_per_class"], 2);
    let listed = wardrobe["samples"].as_object().unwrap();
    assert_eq!(listed.len(), 24);

    ok(&[
        "import",
        "--ctu",
        s(&ctu_dir),
        "--out",
        s(&bundle_dir),
        "--size",
        "32",
    ]);
    let b = Bundle::open(&bundle_dir).unwrap();
    for rec in &b.samples {
        let instance = rec.garment_instance.as_deref().unwrap();
        assert_eq!(listed[&rec.id], instance, "{}", rec.id);
        let name = rec.garment_name(&b.taxonomy);
        assert!(
            instance == format!("{name}-01") || instance == format!("{name}-02"),
            "{} is a {name} but shows {instance}",
            rec.id
        );
    }

    let err = fails(&["split", s(&bundle_dir), "--stratify", "--unseen-garments"]);
    assert!(err.contains("cannot be used with"), "{err}");
    let stdout = ok(&[
        "split",
        s(&bundle_dir),
        "--val",
        "6",
        "--seed",
        "2",
        "--unseen-garments",
    ]);
    assert!(stdout.contains("unseen-garments split"), "{stdout}");
    let b = Bundle::open(&bundle_dir).unwrap();
    assert_eq!(b.split_kind(), Some(SplitKind::UnseenGarments));
    let mut sides: BTreeMap<&str, BTreeSet<Split>> = BTreeMap::new();
    for rec in &b.samples {
        let side = b.split_of(&rec.id).unwrap();
        sides
            .entry(rec.garment_instance.as_deref().unwrap())
            .or_default()
            .insert(side);
    }
    assert!(sides.values().all(|s| s.len() == 1), "{sides:?}");
    let n_val = b.samples_in(Split::Val).unwrap().len();
    assert!(n_val >= 6, "{n_val}");
    assert_eq!(b.split_info.as_ref().unwrap().val_count, n_val);
    let info = std::fs::read_to_string(bundle_dir.join(bundle::SPLIT_INFO_FILE)).unwrap();
    assert!(info.contains(r#""kind": "unseen-garments""#), "{info}");

    let stdout = ok(&["stats", s(&bundle_dir)]);
    for word in ["garments", "val_garments", "unseen-garments"] {
        assert!(stdout.contains(word), "stats lacks {word}:\n{stdout}");
    }

    let aug_dir = tmp.path().join("aug");
    ok(&[
        "augment",
        s(&bundle_dir),
        "--out",
        s(&aug_dir),
        "--seed",
        "1",
    ]);
    let aug = Bundle::open(&aug_dir).unwrap();
    assert_eq!(aug.split_kind(), Some(SplitKind::UnseenGarments));
    for c in &aug.samples {
        let source = b.sample(c.source_id.as_deref().unwrap()).unwrap();
        assert_eq!(c.garment_instance, source.garment_instance, "{}", c.id);
    }

    // The real CTU samples have no wardrobe: imported with nulls, and refused.
    let real = tmp.path().join("real");
    ok(&["import", "--ctu", TREE, "--out", s(&real), "--size", "16"]);
    assert!(!Bundle::open(&real).unwrap().has_garment_instances());
    let err = fails(&["split", s(&real), "--val", "1", "--unseen-garments"]);
    assert!(err.contains("bundle has no garment_instance"), "{err}");
    assert!(err.contains(s(&real)), "{err}");
}

#[test]
fn synth_rejects_bad_wardrobe_and_shape_options() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ctu");
    for (flag, value, want) in [
        ("--garments-per-class", "0", "0 is not in 1..=1000"),
        ("--garments-per-class", "1001", "1001 is not in 1..=1000"),
        (
            "--folded-share",
            "1.5",
            "folded share must be in [0, 1], got 1.5",
        ),
        (
            "--folded-share",
            "-0.1",
            "folded share must be in [0, 1], got -0.1",
        ),
    ] {
        let arg = format!("{flag}={value}");
        let err = fails(&["synth", "--out", s(&out), "--count", "2", &arg]);
        assert!(err.contains(want), "{flag} {value}: {err}");
        assert!(!out.exists(), "{flag} {value} left {}", out.display());
    }
}

#[test]
fn synth_import_round_trip_keeps_the_drawn_landmarks() {
    use garm_data::import::{ImportConfig, import_ctu};
    use garm_synth::{SynthConfig, generate};
    let tmp = tempfile::tempdir().unwrap();
    let ctu_dir = tmp.path().join("ctu");
    let config = SynthConfig {
        count: 12,
        seed: 4,
        width_px: 128,
        height_px: 96,
        ..SynthConfig::default()
    };
    let summary = generate(&config, &ctu_dir, false).unwrap();
    let bundle_dir = tmp.path().join("bundle");
    import_ctu(&ImportConfig {
        ctu_dir: ctu_dir.clone(),
        out_dir: bundle_dir.clone(),
        size_px: 32,
        skip_invalid: false,
        force: false,
        progress: false,
    })
    .unwrap();
    let b = Bundle::open(&bundle_dir).unwrap();
    assert_eq!(b.samples.len(), summary.samples.len());
    for drawn in &summary.samples {
        let rec = b
            .sample(&drawn.id)
            .unwrap_or_else(|| panic!("{} not imported", drawn.id));
        assert_eq!(rec.garment_id, drawn.garment_id, "{}", drawn.id);
        assert_eq!(rec.group, drawn.group, "{}", drawn.id);
        assert_eq!(rec.shape.as_str(), drawn.shape.as_str(), "{}", drawn.id);
        assert_eq!(rec.facing.as_str(), drawn.facing, "{}", drawn.id);
        assert_eq!(
            rec.garment_instance.as_deref(),
            Some(drawn.garment_instance.as_str()),
            "{}",
            drawn.id
        );
        // Both sides round the generator's f64 points to f32 the same way; CTU files carry
        // no visibility.
        let imported: Vec<(usize, f32, f32, Option<u8>)> = rec
            .landmarks
            .iter()
            .map(|p| (p.landmark_id, p.x_px, p.y_px, p.visibility))
            .collect();
        let written: Vec<(usize, f32, f32, Option<u8>)> = drawn
            .landmarks
            .iter()
            .map(|p| (p.landmark_id, p.x_px, p.y_px, None))
            .collect();
        assert_eq!(imported, written, "{}", drawn.id);
    }
}

/// A tiny split bundle: the three fixture samples at 16 px, one validation sample.
fn split_fixture(root: &Path) -> PathBuf {
    let bundle_dir = root.join("bundle");
    ok(&[
        "import",
        "--ctu",
        TREE,
        "--out",
        s(&bundle_dir),
        "--size",
        "16",
    ]);
    ok(&["split", s(&bundle_dir), "--val", "1"]);
    bundle_dir
}

/// The names directly in `dir`, sorted.
fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names
}

#[test]
fn out_of_range_flags_are_refused_with_the_range_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let bundle_dir = split_fixture(tmp.path());
    let before = files_of(&bundle_dir);
    let out = tmp.path().join("out");
    let b = s(&bundle_dir);
    let o = s(&out);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["augment", b, "--out", o, "--balance", "pants=1000000"],
            "repeat factor 1000000 of class pants is too large (allowed 0..=100)",
        ),
        (
            vec!["augment", b, "--out", o, "--balance", "pants=0,polo=0"],
            "leave no training copy",
        ),
        (
            vec!["augment", b, "--out", o, "--noise-sigma", "nan"],
            "invalid noise sigma: must be in [0, 255], got NaN",
        ),
        (
            vec!["augment", b, "--out", o, "--noise-sigma", "1e30"],
            "invalid noise sigma: must be in [0, 255]",
        ),
        (
            vec!["augment", b, "--out", o, "--hue-sigma=-1"],
            "invalid hue sigma: must be in [0, 360], got -1",
        ),
        (
            vec!["augment", b, "--out", o, "--flip", "inf"],
            "invalid flip probability: must be in [0, 1], got inf",
        ),
        (
            vec!["import", "--ctu", TREE, "--out", o, "--size", "0"],
            "0 is not in 1..=4096",
        ),
        (
            vec!["import", "--ctu", TREE, "--out", o, "--size", "100000"],
            "100000 is not in 1..=4096",
        ),
        (
            vec!["show", b, "cloA00023", "--out", o, "--size", "5000"],
            "5000 is not in 1..=4096",
        ),
        (
            vec!["synth", "--out", o, "--count", "0"],
            "0 is not in 1..=99999",
        ),
        (
            vec!["synth", "--out", o, "--width", "100000"],
            "100000 is not in 32..=8192",
        ),
        (
            vec!["synth", "--out", o, "--count", "2", "--folded-share", "NaN"],
            "folded share must be in [0, 1], got NaN",
        ),
        (
            vec!["split", b, "--val", "0", "--force"],
            "--val must be at least 1 and below 3 (the sample count), got 0",
        ),
    ];
    for (args, want) in cases {
        let err = fails(&args);
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {o}");
        assert_eq!(names_in(tmp.path()), ["bundle"], "{args:?} left files");
        assert_eq!(files_of(&bundle_dir), before, "{args:?} changed the bundle");
    }
    let augment = ok(&["augment", "--help"]);
    for range in ["0..=100", "[0, 255]", "[0, 360]", "[0, 1]"] {
        assert!(augment.contains(range), "augment --help lacks {range}");
    }
    let synth = ok(&["synth", "--help"]);
    for range in ["1..=99999", "32..=8192", "1..=1000"] {
        assert!(synth.contains(range), "synth --help lacks {range}");
    }
}

#[test]
fn outputs_whose_size_is_known_are_refused_when_the_disk_cannot_hold_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("huge");
    // 99999 x (8192 x 8192 x 3 + 640 x 480 x 2 + ...) bytes: about 18 TiB.
    let err = fails(&[
        "synth",
        "--out",
        s(&out),
        "--count",
        "99999",
        "--width",
        "8192",
        "--height",
        "8192",
    ]);
    assert!(
        err.contains("not enough free disk space: the output needs about 18."),
        "{err}"
    );
    assert!(err.contains("TiB"), "{err}");
    assert!(err.trim_end().ends_with(s(&out)), "{err}");
    assert!(names_in(tmp.path()).is_empty(), "synth left files");
}

#[test]
fn show_never_overwrites_without_force_and_never_writes_into_the_bundle() {
    let tmp = tempfile::tempdir().unwrap();
    let bundle_dir = split_fixture(tmp.path());
    let before = files_of(&bundle_dir);
    let picture = tmp.path().join("show.png");
    std::fs::write(&picture, b"keep me").unwrap();
    let err = fails(&["show", s(&bundle_dir), "cloA00023", "--out", s(&picture)]);
    assert!(
        err.contains("refusing to overwrite (pass --force)"),
        "{err}"
    );
    assert_eq!(std::fs::read(&picture).unwrap(), b"keep me");
    ok(&[
        "show",
        s(&bundle_dir),
        "cloA00023",
        "--out",
        s(&picture),
        "--size",
        "8",
        "--force",
    ]);
    // The 8-px image above its legend (caption and one entry per landmark class),
    // which is wider than the image.
    let drawn = image::open(&picture).unwrap();
    assert!(
        drawn.width() > 8 && drawn.height() > 8,
        "{:?}",
        (drawn.width(), drawn.height())
    );
    let inside = bundle_dir.join("images").join("cloA00023.png");
    let err = fails(&[
        "show",
        s(&bundle_dir),
        "cloA00023",
        "--out",
        s(&inside),
        "--force",
    ]);
    assert!(err.contains("overlaps input"), "{err}");
    assert_eq!(files_of(&bundle_dir), before, "show wrote into its bundle");
    assert_eq!(names_in(tmp.path()), ["bundle", "show.png"]);
}

#[test]
fn import_reads_images_by_content_not_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let ctu_dir = tmp.path().join("ctu");
    copy_tree(Path::new(TREE), &ctu_dir);
    let annotation = ctu::discover(&ctu_dir).unwrap()[0].path.clone();
    let colour = ctu::load_annotation(&ctu::discover(&ctu_dir).unwrap()[0])
        .unwrap()
        .color_image;
    // A JPEG under the .png name the annotation gives: decoded as JPEG.
    let rgb = image::open(&colour).unwrap().to_rgb8();
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .encode_image(&rgb)
        .unwrap();
    std::fs::write(&colour, &jpeg).unwrap();
    let out = tmp.path().join("bundle");
    ok(&[
        "import",
        "--ctu",
        s(&ctu_dir),
        "--out",
        s(&out),
        "--size",
        "16",
    ]);
    let b = Bundle::open(&out).unwrap();
    assert_eq!(b.samples.len(), 3);
    // Text and a GIF named .png: refused, saying what the file is.
    for (bytes, found) in [
        (&b"id: 1\n"[..], "text"),
        (&b"GIF89a\x01\0\x01\0"[..], "a GIF image"),
    ] {
        std::fs::write(&colour, bytes).unwrap();
        let err = fails(&[
            "import",
            "--ctu",
            s(&ctu_dir),
            "--out",
            s(&tmp.path().join("b2")),
        ]);
        assert!(
            err.contains(&format!(
                "not a PNG or JPEG image ({found}) {}",
                colour.display()
            )),
            "{err}"
        );
        assert!(!tmp.path().join("b2").exists());
    }
    assert!(annotation.is_file());
}

#[cfg(unix)]
#[test]
fn ctrl_c_removes_the_staged_output_and_exits_130() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ctu");
    let mut child = Command::new(env!("CARGO_BIN_EXE_garm-data"))
        .args([
            "synth",
            "--out",
            s(&out),
            "--count",
            "3000",
            "--width",
            "128",
            "--height",
            "96",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let temp = tmp.path().join(format!("ctu.tmp-{}", child.id()));
    let start = std::time::Instant::now();
    // Wait until samples are being written into the staged directory.
    while !temp.join("FlatAndWrinkled").is_dir()
        || std::fs::read_dir(temp.join("FlatAndWrinkled"))
            .map(|d| d.count())
            .unwrap_or(0)
            == 0
    {
        assert!(
            start.elapsed().as_secs() < 60,
            "no staged output appeared at {}",
            temp.display()
        );
        assert!(child.try_wait().unwrap().is_none(), "synth ended early");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    // SAFETY: plain kill(2) of our own child process.
    let rc = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(rc, 0);
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(!out.exists(), "the output appeared");
    assert!(
        names_in(tmp.path()).is_empty(),
        "left {:?}",
        names_in(tmp.path())
    );
}

#[test]
fn a_damaged_split_is_refused_and_split_force_replaces_it() {
    let tmp = tempfile::tempdir().unwrap();
    let bundle_dir = split_fixture(tmp.path());
    let split = bundle_dir.join(bundle::SPLIT_FILE);
    let mut bytes = std::fs::read(&split).unwrap();
    let last = bytes.len() - 1;
    bytes[last / 2] ^= 0x40;
    std::fs::write(&split, &bytes).unwrap();
    let err = fails(&["stats", s(&bundle_dir)]);
    assert!(
        err.contains("invalid bundle: the table is damaged"),
        "{err}"
    );
    assert!(err.trim_end().ends_with(s(&split)), "{err}");
    let err = fails(&["split", s(&bundle_dir), "--val", "1"]);
    assert!(
        err.contains("refusing to overwrite (pass --force)"),
        "{err}"
    );
    ok(&["split", s(&bundle_dir), "--val", "1", "--force"]);
    let b = Bundle::open(&bundle_dir).unwrap();
    assert_eq!(b.samples_in(Split::Val).unwrap().len(), 1);
    assert!(b.split_info.unwrap().table.is_some());
}

/// The bundle's landmarks of sample `id` in the frame of its `side`-px image, by name:
/// what an export must carry.
fn landmarks_by_name(b: &Bundle, id: &str) -> Vec<(String, [f32; 2])> {
    let sample = b.sample(id).unwrap();
    let side = b.image_size_px();
    let (points, _) = sample.to_image_frame(side, side);
    let mut out: Vec<(String, [f32; 2])> = points
        .iter()
        .map(|p| {
            let name = garm_taxonomy::landmark_name(p.landmark_id).unwrap();
            (name.to_string(), [p.x_px, p.y_px])
        })
        .collect();
    out.sort_by(|a, b| a.partial_cmp(b).unwrap());
    out
}

/// A keypoint name of an export back to its landmark class (`fold_1-a` -> `fold_1`).
fn landmark_of_keypoint(name: &str) -> &str {
    name.strip_suffix("-a")
        .or_else(|| name.strip_suffix("-b"))
        .filter(|n| n.starts_with("fold_"))
        .unwrap_or(name)
}

#[test]
fn export_writes_coco_and_yolo_pose_that_read_back_as_the_bundle() {
    let tmp = tempfile::tempdir().unwrap();
    let bundle_dir = split_fixture(tmp.path());
    let b = Bundle::open(&bundle_dir).unwrap();
    let side = b.image_size_px() as f64;

    // COCO, read as plain JSON (not with the writer's types).
    let coco = tmp.path().join("coco");
    let said = ok(&[
        "export",
        s(&bundle_dir),
        "--format",
        "coco",
        "--out",
        s(&coco),
    ]);
    assert!(said.contains("train 2, val 1"), "{said}");
    let mut seen = 0;
    for split in ["train", "val"] {
        let text = std::fs::read_to_string(coco.join(format!("annotations/{split}.json"))).unwrap();
        let file: serde_json::Value = serde_json::from_str(&text).unwrap();
        let categories = file["categories"].as_array().unwrap();
        assert_eq!(categories.len(), 9);
        for (image, ann) in file["images"]
            .as_array()
            .unwrap()
            .iter()
            .zip(file["annotations"].as_array().unwrap())
        {
            assert_eq!(image["id"], ann["image_id"]);
            let name = image["file_name"].as_str().unwrap();
            let id = name.strip_suffix(".png").unwrap();
            let png = image::open(coco.join("images").join(split).join(name)).unwrap();
            assert_eq!((png.width(), png.height()), (16, 16));
            let sample = b.sample(id).unwrap();
            assert_eq!(b.split_of(id).unwrap().as_str(), split);
            let cat = &categories[(ann["category_id"].as_u64().unwrap() - 1) as usize];
            assert_eq!(cat["name"], sample.garment_name(&b.taxonomy));
            let kp_names: Vec<&str> = cat["keypoints"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            let kp: Vec<f64> = ann["keypoints"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(kp.len(), 3 * kp_names.len());
            // The labelled keypoints (v = 2) are exactly the bundle's landmarks, to 1e-3 px.
            let mut got: Vec<(String, [f32; 2])> = kp_names
                .iter()
                .zip(kp.chunks(3))
                .filter(|(_, k)| k[2] > 0.0)
                .map(|(n, k)| {
                    (
                        landmark_of_keypoint(n).to_string(),
                        [k[0] as f32, k[1] as f32],
                    )
                })
                .collect();
            got.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let want = landmarks_by_name(&b, id);
            assert_eq!(ann["num_keypoints"].as_u64().unwrap() as usize, want.len());
            assert_eq!(got.len(), want.len(), "{id}");
            for (g, w) in got.iter().zip(&want) {
                assert_eq!(g.0, w.0, "{id}");
                assert!((g.1[0] - w.1[0]).abs() <= 1e-3 && (g.1[1] - w.1[1]).abs() <= 1e-3);
            }
            // bbox is [x, y, w, h] of the bundle's [x1, y1, x2, y2].
            let (_, [x1, y1, x2, y2]) = sample.to_image_frame(16, 16);
            let bbox: Vec<f64> = ann["bbox"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let want_box = [x1, y1, x2 - x1, y2 - y1];
            for (g, w) in bbox.iter().zip(want_box) {
                assert!((g - f64::from(w)).abs() <= 1e-3, "{bbox:?} vs {want_box:?}");
            }
            seen += 1;
        }
    }
    assert_eq!(seen, 3);

    // YOLO-pose, read as its documents define it.
    let yolo = tmp.path().join("yolo");
    ok(&[
        "export",
        s(&bundle_dir),
        "--format",
        "yolo-pose",
        "--out",
        s(&yolo),
    ]);
    let yaml: serde_json::Value =
        serde_norway::from_str(&std::fs::read_to_string(yolo.join("data.yaml")).unwrap()).unwrap();
    assert_eq!(yaml["kpt_shape"], serde_json::json!([29, 3]));
    // Ultralytics resolves a relative `path` against its own datasets folder.
    assert_eq!(yaml["path"], s(&std::path::absolute(&yolo).unwrap()));
    assert_eq!(yaml["train"], "images/train");
    assert_eq!(yaml["val"], "images/val");
    let flip: Vec<usize> = yaml["flip_idx"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let names: Vec<&str> = yaml["kpt_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    // flip_idx mirrors twins by name: left <-> right, a fold line's ends a <-> b.
    for (i, &j) in flip.iter().enumerate() {
        let mirrored = if names[i].starts_with("fold_") {
            let (line, end) = names[i].split_at(names[i].len() - 1);
            format!("{line}{}", if end == "a" { "b" } else { "a" })
        } else if names[i].contains("left") {
            names[i].replace("left", "right")
        } else {
            names[i].replace("right", "left")
        };
        assert_eq!(names[j], mirrored, "flip_idx[{i}]");
    }
    for split in ["train", "val"] {
        for entry in std::fs::read_dir(yolo.join("labels").join(split)).unwrap() {
            let path = entry.unwrap().path();
            let id = path.file_stem().unwrap().to_str().unwrap().to_string();
            assert!(yolo.join(format!("images/{split}/{id}.png")).is_file());
            let text = std::fs::read_to_string(&path).unwrap();
            let v: Vec<f64> = text
                .split_whitespace()
                .map(|t| t.parse().unwrap())
                .collect();
            assert_eq!(v.len(), 5 + 3 * 29, "{id}");
            let sample = b.sample(&id).unwrap();
            assert_eq!(v[0] as usize, sample.garment_id);
            assert!(v[1..].iter().all(|x| (0.0..=2.0).contains(x)));
            let (_, [x1, y1, x2, y2]) = sample.to_image_frame(16, 16);
            assert!((v[1] * side - f64::from(x1 + x2) / 2.0).abs() < 1e-3);
            assert!((v[4] * side - f64::from(y2 - y1)).abs() < 1e-3);
            let mut got: Vec<(String, [f32; 2])> = names
                .iter()
                .zip(v[5..].chunks(3))
                .filter(|(_, k)| k[2] > 0.0)
                .map(|(n, k)| {
                    let xy = [(k[0] * side) as f32, (k[1] * side) as f32];
                    (landmark_of_keypoint(n).to_string(), xy)
                })
                .collect();
            got.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let want = landmarks_by_name(&b, &id);
            assert_eq!(got.len(), want.len(), "{id}");
            for (g, w) in got.iter().zip(&want) {
                assert_eq!(g.0, w.0, "{id}");
                assert!((g.1[0] - w.1[0]).abs() <= 1e-3 && (g.1[1] - w.1[1]).abs() <= 1e-3);
            }
            // Absent keypoints are 0 0 0.
            assert!(
                v[5..]
                    .chunks(3)
                    .all(|k| k[2] == 2.0 || k == [0.0, 0.0, 0.0])
            );
        }
    }

    // Nothing is replaced without --force, and --force replaces only an export of the
    // same format.
    let again = fails(&[
        "export",
        s(&bundle_dir),
        "--format",
        "coco",
        "--out",
        s(&coco),
    ]);
    assert!(
        again.contains("--force") && again.contains(s(&coco)),
        "{again}"
    );
    ok(&[
        "export",
        s(&bundle_dir),
        "--format",
        "coco",
        "--out",
        s(&coco),
        "--force",
    ]);
    let other = fails(&[
        "export",
        s(&bundle_dir),
        "--format",
        "yolo-pose",
        "--out",
        s(&coco),
        "--force",
    ]);
    assert!(other.contains("it is a COCO export"), "{other}");
    std::fs::write(coco.join("notes.txt"), "mine").unwrap();
    let mine = fails(&[
        "export",
        s(&bundle_dir),
        "--format",
        "coco",
        "--out",
        s(&coco),
        "--force",
    ]);
    assert!(mine.contains("notes.txt"), "{mine}");
    assert!(coco.join("notes.txt").is_file());

    // A bundle without a split is refused by name, and nothing is written.
    let unsplit = tmp.path().join("unsplit");
    ok(&[
        "import",
        "--ctu",
        TREE,
        "--out",
        s(&unsplit),
        "--size",
        "16",
    ]);
    let out = tmp.path().join("never");
    let err = fails(&["export", s(&unsplit), "--format", "coco", "--out", s(&out)]);
    assert!(
        err.contains("no split") && err.contains(s(&unsplit)),
        "{err}"
    );
    assert!(!out.exists());
}
