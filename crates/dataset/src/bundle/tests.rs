//! The bundle's round trips and its refusals of damaged or foreign input.

use super::*;
use crate::sample::{Facing, LandmarkPoint, Shape};
use garm_taxonomy::Taxonomy;

fn record(id: &str, n_points: usize) -> SampleRecord {
    let landmarks: Vec<LandmarkPoint> = (0..n_points)
        .map(|i| LandmarkPoint {
            landmark_id: 15 + i,
            x_px: 10.5 + i as f32,
            y_px: 20.25 * (i + 1) as f32,
            visibility: None,
        })
        .collect();
    SampleRecord {
        id: id.to_string(),
        group: "FlatAndWrinkled".into(),
        shape: Shape::Wrinkled,
        facing: Facing::Back,
        garment_id: 6,
        image: format!("images/{id}.png"),
        source_image: format!("FlatAndWrinkled/{id}.png"),
        source_width_px: 1280,
        source_height_px: 1024,
        box_px: crate::sample::box_of(&landmarks).unwrap(),
        landmarks,
        source_id: None,
        copy: None,
        flipped: None,
        garment_instance: None,
    }
}

fn write_bundle(dir: &Path, samples: &[SampleRecord], kind: BundleKind) {
    std::fs::create_dir_all(dir).unwrap();
    Taxonomy::ctu().write(&dir.join(TAXONOMY_FILE)).unwrap();
    write_tables(
        dir,
        samples,
        kind == BundleKind::Augmented,
        &Taxonomy::ctu(),
    )
    .unwrap();
    let meta = BundleMeta {
        format_version: FORMAT_VERSION,
        kind,
        image_size_px: 64,
        samples: samples.len(),
        tables: BTreeMap::new(),
    };
    write_json(&dir.join(META_FILE), &meta).unwrap();
}

#[test]
fn tables_round_trip_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let samples = vec![record("cloA00001", 4), record("cloA00002", 3)];
    write_bundle(tmp.path(), &samples, BundleKind::Imported);
    let b = Bundle::open(tmp.path()).unwrap();
    assert_eq!(b.samples, samples);
    assert!(!b.is_augmented());
    assert_eq!(b.split, None);
    assert_eq!(b.sample("cloA00002").unwrap().landmarks.len(), 3);
    assert!(b.sample("cloA00003").is_none());
    assert!(matches!(
        b.samples_in(Split::Val),
        Err(DataError::NoSplit { .. })
    ));
}

#[test]
fn garment_instances_round_trip_and_old_manifests_read_as_none() {
    let tmp = tempfile::tempdir().unwrap();
    let mut a = record("cloA00001", 2);
    a.garment_instance = Some("towel-03".into());
    let b = record("cloA00002", 2);
    write_bundle(tmp.path(), &[a.clone(), b.clone()], BundleKind::Imported);
    let opened = Bundle::open(tmp.path()).unwrap();
    assert_eq!(opened.samples, vec![a.clone(), b.clone()]);
    assert!(opened.has_garment_instances());

    // A manifest written before the column existed.
    let path = tmp.path().join(MANIFEST_FILE);
    let mut old = read_parquet(&path)
        .unwrap()
        .drop("garment_instance")
        .unwrap();
    write_parquet(&path, &mut old).unwrap();
    let opened = Bundle::open(tmp.path()).unwrap();
    assert!(opened.samples.iter().all(|s| s.garment_instance.is_none()));
    assert_eq!(opened.samples[1], b);
}

#[test]
fn split_json_gives_the_split_kind_and_must_match_the_split() {
    let tmp = tempfile::tempdir().unwrap();
    write_bundle(
        tmp.path(),
        &[record("a", 1), record("b", 1), record("c", 1)],
        BundleKind::Imported,
    );
    let split: BTreeMap<String, Split> =
        [("a", Split::Val), ("b", Split::Train), ("c", Split::Val)]
            .into_iter()
            .map(|(id, s)| (id.to_string(), s))
            .collect();
    write_split(&tmp.path().join(SPLIT_FILE), &split).unwrap();
    assert_eq!(
        Bundle::open(tmp.path()).unwrap().split_kind(),
        None,
        "no split.json"
    );
    let info_path = tmp.path().join(SPLIT_INFO_FILE);
    let info = SplitInfo {
        kind: SplitKind::UnseenGarments,
        seed: 7,
        val_count: 2,
        table: None,
    };
    write_json_atomic(&info_path, &info).unwrap();
    let text = std::fs::read_to_string(&info_path).unwrap();
    assert!(text.contains(r#""kind": "unseen-garments""#), "{text}");
    let b = Bundle::open(tmp.path()).unwrap();
    assert_eq!(b.split_kind(), Some(SplitKind::UnseenGarments));
    assert_eq!(b.split_kind().unwrap().as_str(), "unseen-garments");
    assert_eq!(b.split_info, Some(info.clone()));
    write_json(
        &info_path,
        &SplitInfo {
            val_count: 1,
            ..info
        },
    )
    .unwrap();
    let err = Bundle::open(tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains("split.json says 1 validation samples but split.parquet has 2"),
        "{err}"
    );
    assert!(err.ends_with("split.json"), "{err}");
}

#[test]
fn augmented_columns_round_trip() {
    let tmp = tempfile::tempdir().unwrap();
    let mut a = record("cloA00001-c0", 4);
    a.source_id = Some("cloA00001".into());
    a.copy = Some(0);
    a.flipped = Some(true);
    let mut v = record("cloA00002", 2);
    v.source_id = Some("cloA00002".into());
    v.flipped = Some(false);
    write_bundle(tmp.path(), &[a.clone(), v.clone()], BundleKind::Augmented);
    let mut split = BTreeMap::new();
    split.insert(a.id.clone(), Split::Train);
    split.insert(v.id.clone(), Split::Val);
    write_split(&tmp.path().join(SPLIT_FILE), &split).unwrap();
    let b = Bundle::open(tmp.path()).unwrap();
    assert!(b.is_augmented());
    assert_eq!(b.samples, vec![a, v]);
    assert_eq!(b.split_of("cloA00002"), Some(Split::Val));
    let train: Vec<&str> = b
        .samples_in(Split::Train)
        .unwrap()
        .iter()
        .map(|s| s.id.as_str())
        .collect();
    assert_eq!(train, vec!["cloA00001-c0"]);
}

#[test]
fn split_must_cover_the_manifest() {
    let tmp = tempfile::tempdir().unwrap();
    write_bundle(
        tmp.path(),
        &[record("a", 1), record("b", 1)],
        BundleKind::Imported,
    );
    let mut split = BTreeMap::new();
    split.insert("a".to_string(), Split::Train);
    write_split(&tmp.path().join(SPLIT_FILE), &split).unwrap();
    let err = Bundle::open(tmp.path()).unwrap_err().to_string();
    assert!(err.contains("sample b has no split"), "{err}");
    assert!(err.ends_with("split.parquet"), "{err}");
}

#[test]
fn writing_the_same_tables_twice_gives_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let samples = vec![record("x", 5)];
    for sub in ["one", "two"] {
        let d = tmp.path().join(sub);
        std::fs::create_dir_all(&d).unwrap();
        write_tables(&d, &samples, false, &Taxonomy::ctu()).unwrap();
    }
    for f in [MANIFEST_FILE, LANDMARKS_FILE] {
        let a = std::fs::read(tmp.path().join("one").join(f)).unwrap();
        let b = std::fs::read(tmp.path().join("two").join(f)).unwrap();
        assert_eq!(a, b, "{f}");
    }
}

#[test]
fn writer_is_atomic_and_refuses_overwrites() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    {
        let w = BundleWriter::create(&out, false, &[], OutputKind::ImportedBundle).unwrap();
        std::fs::write(w.dir().join("partial"), "x").unwrap();
        // dropped without finish: nothing remains
    }
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);

    let w = BundleWriter::create(&out, false, &[], OutputKind::ImportedBundle).unwrap();
    write_samples(
        w.dir(),
        &[record("a", 2)],
        BundleKind::Imported,
        64,
        &Taxonomy::ctu(),
    )
    .unwrap();
    w.finish().unwrap();
    assert!(out.join(META_FILE).is_file());

    let err = BundleWriter::create(&out, false, &[], OutputKind::ImportedBundle).unwrap_err();
    assert!(matches!(err, DataError::OutputExists { .. }), "{err}");
    let w = BundleWriter::create(&out, true, &[], OutputKind::ImportedBundle).unwrap();
    w.finish().unwrap();
    assert!(!out.join(META_FILE).exists(), "the old bundle was replaced");

    let foreign = tmp.path().join("home");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.tex"), "x").unwrap();
    let err = BundleWriter::create(&foreign, true, &[], OutputKind::ImportedBundle).unwrap_err();
    assert!(matches!(err, DataError::NotReplaceable { .. }), "{err}");

    let err = BundleWriter::create(
        &tmp.path().join("home/sub"),
        true,
        &[&foreign],
        OutputKind::ImportedBundle,
    )
    .unwrap_err();
    assert!(
        matches!(err, DataError::OutputOverlapsInput { .. }),
        "{err}"
    );
    let err = BundleWriter::create(tmp.path(), true, &[&foreign], OutputKind::ImportedBundle)
        .unwrap_err();
    assert!(
        matches!(err, DataError::OutputOverlapsInput { .. }),
        "{err}"
    );
}

/// `--force` replaces only what the command writes (issue 29): a folder whose bundle.json
/// is not a bundle's, a bundle with a person's file or folder inside, or a bundle or CTU
/// tree of another kind is refused, naming why, and nothing in it is touched.
#[test]
fn force_replaces_only_an_output_of_the_commands_kind() {
    let tmp = tempfile::tempdir().unwrap();
    let refused = |out: &Path, kind: OutputKind| -> String {
        let err = BundleWriter::create(out, true, &[], kind).unwrap_err();
        assert!(matches!(err, DataError::NotReplaceable { .. }), "{err}");
        assert!(
            err.to_string()
                .ends_with(out.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
        err.to_string()
    };

    // A garbage bundle.json beside a person's thesis.
    let garbage = tmp.path().join("garbage");
    std::fs::create_dir_all(garbage.join("thesis")).unwrap();
    std::fs::write(garbage.join("thesis/chapter1.tex"), "x").unwrap();
    std::fs::write(garbage.join(META_FILE), "{}").unwrap();
    let err = refused(&garbage, OutputKind::ImportedBundle);
    assert!(err.contains("its bundle.json is not one"), "{err}");
    assert!(garbage.join("thesis/chapter1.tex").is_file());

    // A valid bundle with a person's folder inside.
    let bundle = tmp.path().join("bundle");
    write_bundle(&bundle, &[record("a", 2)], BundleKind::Imported);
    std::fs::create_dir_all(bundle.join("notes")).unwrap();
    let err = refused(&bundle, OutputKind::ImportedBundle);
    assert!(
        err.contains("it holds \"notes\", which no bundle writer writes"),
        "{err}"
    );
    std::fs::remove_dir(bundle.join("notes")).unwrap();
    std::fs::create_dir_all(bundle.join("images/sub")).unwrap();
    let err = refused(&bundle, OutputKind::ImportedBundle);
    assert!(err.contains("its images/ holds \"sub\""), "{err}");
    std::fs::remove_dir(bundle.join("images/sub")).unwrap();
    std::fs::write(bundle.join("images/a.png"), "png").unwrap();

    // Another kind: an imported bundle is not augment's, nor a development bundle.
    let err = refused(&bundle, OutputKind::AugmentedBundle);
    assert!(
        err.contains("not an augmented bundle") && err.contains("it is an imported bundle"),
        "{err}"
    );
    refused(&bundle, OutputKind::DevBundle);
    refused(&bundle, OutputKind::SynthCtuTree);
    // ... and of its own kind it is replaced.
    BundleWriter::create(&bundle, true, &[], OutputKind::ImportedBundle)
        .unwrap()
        .finish()
        .unwrap();
    assert!(!bundle.join(META_FILE).exists());

    // A CTU tree made by hand (no wardrobe.json) or holding another file.
    let tree = tmp.path().join("ctu");
    std::fs::create_dir_all(tree.join("Folded")).unwrap();
    std::fs::write(tree.join("Folded/cloA00001.yaml"), "x").unwrap();
    let err = refused(&tree, OutputKind::SynthCtuTree);
    assert!(
        err.contains("neither a bundle.json, a wardrobe.json nor an export.json"),
        "{err}"
    );
    std::fs::write(tree.join(WARDROBE_FILE), "{}").unwrap();
    std::fs::write(tree.join("Folded/README.txt"), "mine").unwrap();
    let err = refused(&tree, OutputKind::SynthCtuTree);
    assert!(err.contains("its Folded/ holds \"README.txt\""), "{err}");
    refused(&tree, OutputKind::ImportedBundle);
    std::fs::remove_file(tree.join("Folded/README.txt")).unwrap();
    BundleWriter::create_empty(&tree, true, &[], OutputKind::SynthCtuTree)
        .unwrap()
        .finish()
        .unwrap();
    assert!(!tree.join(WARDROBE_FILE).exists());
}

/// One rule for symlinks, `garm_io`'s: a symlink at the output path exists (dangling or
/// not), so it needs `--force`, and with `--force` it is refused as not replaceable, so
/// neither the link nor the folder it points to is touched.
#[cfg(unix)]
#[test]
fn a_symlink_output_needs_force_and_is_never_replaced() {
    let tmp = tempfile::tempdir().unwrap();
    let dangling = tmp.path().join("dangling");
    std::os::unix::fs::symlink(tmp.path().join("nowhere"), &dangling).unwrap();
    let err = BundleWriter::create(&dangling, false, &[], OutputKind::ImportedBundle).unwrap_err();
    assert!(matches!(err, DataError::OutputExists { .. }), "{err}");
    let err = BundleWriter::create(&dangling, true, &[], OutputKind::ImportedBundle).unwrap_err();
    assert!(matches!(err, DataError::NotReplaceable { .. }), "{err}");

    // A symlink into the input: the output resolves inside it, refused even with --force.
    let input = tmp.path().join("input");
    std::fs::create_dir_all(&input).unwrap();
    let into_input = tmp.path().join("into-input");
    std::os::unix::fs::symlink(&input, &into_input).unwrap();
    for out in [into_input.join("out"), into_input.clone()] {
        let err =
            BundleWriter::create(&out, true, &[&input], OutputKind::ImportedBundle).unwrap_err();
        assert!(
            matches!(err, DataError::OutputOverlapsInput { .. }),
            "{err}"
        );
    }
    assert_eq!(std::fs::read_dir(&input).unwrap().count(), 0);

    // A link to a real bundle: replacing through it would delete the linked bundle.
    let target = tmp.path().join("bundle");
    write_bundle(&target, &[record("a", 2)], BundleKind::Imported);
    let link = tmp.path().join("link");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let err = BundleWriter::create(&link, true, &[], OutputKind::ImportedBundle).unwrap_err();
    assert!(matches!(err, DataError::NotReplaceable { .. }), "{err}");
    assert!(err.to_string().ends_with("link"), "{err}");
    assert!(link.symlink_metadata().unwrap().file_type().is_symlink());
    assert_eq!(Bundle::open(&target).unwrap().samples.len(), 1);
    // Nothing was staged beside them.
    let mut names: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["bundle", "dangling", "input", "into-input", "link"]);
}

#[test]
fn bundle_json_with_an_impossible_image_size_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    write_bundle(tmp.path(), &[record("a", 2)], BundleKind::Imported);
    let path = tmp.path().join(META_FILE);
    let mut meta: BundleMeta = read_json(&path).unwrap();
    meta.image_size_px = 0;
    write_json(&path, &meta).unwrap();
    let err = Bundle::open(tmp.path()).unwrap_err().to_string();
    assert!(err.contains("image_size_px 0 is outside 1..=4096"), "{err}");
    assert!(err.ends_with("bundle.json"), "{err}");
}

#[test]
fn manifest_images_outside_the_bundle_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    for image in [
        "../../secret.png",
        "/etc/passwd",
        "images/../../x.png",
        "other/x.png",
    ] {
        let mut r = record("a", 2);
        r.image = image.to_string();
        write_bundle(tmp.path(), &[r], BundleKind::Imported);
        let err = Bundle::open(tmp.path()).unwrap_err();
        assert!(
            matches!(&err, DataError::InvalidValue { field: "image", .. }),
            "{image}: {err}"
        );
        assert!(err.to_string().ends_with("manifest.parquet"), "{err}");
    }
}

#[test]
fn png_size_bound_holds_for_incompressible_images() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let img = RgbImage::from_fn(67, 45, |_, _| image::Rgb(rng.random()));
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("noise.png");
    save_png(&img, &path).unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    // 67 * 45 * 3 = 9045 raw bytes; + 45 + 9 + 1024 = 10123.
    assert_eq!(png_size_bound(67, 45, 3), 10123);
    assert!(size > 9045 && size <= png_size_bound(67, 45, 3), "{size}");
}

/// Seeded truncations and byte flips of each table of a valid bundle (with
/// and without the checks of bundle.json and split.json): `Bundle::open`
/// never panics; with the checks, a damaged manifest, landmarks or split
/// table is always refused, naming the file.
#[test]
fn damaged_tables_give_clean_errors_never_panics() {
    use rand::{Rng, SeedableRng};
    let tmp = tempfile::tempdir().unwrap();
    let samples: Vec<SampleRecord> = (0..6)
        .map(|i| record(&format!("cloA0000{i}"), 3 + i % 3))
        .collect();
    let dir = tmp.path().join("b");
    write_bundle(&dir, &samples, BundleKind::Imported);
    let split: BTreeMap<String, Split> = samples
        .iter()
        .enumerate()
        .map(|(i, s)| (s.id.clone(), if i < 2 { Split::Val } else { Split::Train }))
        .collect();
    write_split(&dir.join(SPLIT_FILE), &split).unwrap();
    let mut meta: BundleMeta = read_json(&dir.join(META_FILE)).unwrap();
    let unchecked = serde_json::to_string(&meta).unwrap();
    meta.tables = table_checks(&dir).unwrap();
    let checked = serde_json::to_string(&meta).unwrap();
    assert!(checked.contains("fnv1a64"), "{checked}");
    let split_info = SplitInfo {
        kind: SplitKind::Random,
        seed: 0,
        val_count: 2,
        table: Some(file_check(&dir.join(SPLIT_FILE)).unwrap()),
    };
    Bundle::open(&dir).unwrap();

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xb0d1e);
    let files = [MANIFEST_FILE, LANDMARKS_FILE, SPLIT_FILE, META_FILE];
    let mut refused = 0;
    for case in 0..48 {
        let with_checks = case % 2 == 0;
        let name = files[(case / 2) % files.len()];
        let json = if with_checks { &checked } else { &unchecked };
        std::fs::write(dir.join(META_FILE), json).unwrap();
        let info_path = dir.join(SPLIT_INFO_FILE);
        if with_checks {
            write_json(&info_path, &split_info).unwrap();
            Bundle::open(&dir).unwrap();
        } else if info_path.exists() {
            std::fs::remove_file(&info_path).unwrap();
        }
        let path = dir.join(name);
        let valid = std::fs::read(&path).unwrap();
        let mut bytes = valid.clone();
        let what = if rng.random_bool(0.5) {
            let cut = rng.random_range(0..bytes.len());
            bytes.truncate(cut);
            format!("{name} cut at {cut}")
        } else {
            let at = rng.random_range(0..bytes.len());
            let mask = rng.random_range(1..=255u8);
            bytes[at] ^= mask;
            format!("{name} byte {at} xor {mask:#04x}")
        };
        std::fs::write(&path, &bytes).unwrap();
        let opened = std::panic::catch_unwind(|| Bundle::open(&dir));
        std::fs::write(&path, &valid).unwrap();
        match opened {
            Err(_) => {
                panic!("case {case} ({what}, checks {with_checks}): Bundle::open panicked")
            }
            Ok(Ok(_)) => assert!(
                !(with_checks && name != META_FILE),
                "case {case} ({what}): a damaged checked table was accepted"
            ),
            Ok(Err(e)) => {
                refused += 1;
                let msg = e.to_string();
                assert!(
                    msg.contains(dir.to_str().unwrap()),
                    "case {case} ({what}): {msg:?} names no file of the bundle"
                );
            }
        }
    }
    assert!(
        refused > 24,
        "only {refused} of 48 damaged bundles were refused"
    );
}

/// Issue 29: `bundle.json`'s `image_size_px` is checked against each image read, so a
/// size that contradicts the images is an error naming the image, not a silent resize.
#[test]
fn an_image_of_another_size_than_bundle_json_says_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    write_bundle(tmp.path(), &[record("a", 2)], BundleKind::Imported);
    std::fs::create_dir_all(tmp.path().join(IMAGES_DIR)).unwrap();
    let b = Bundle::open(tmp.path()).unwrap();
    let sample = b.sample("a").unwrap();
    save_png(&RgbImage::new(64, 64), &b.image_path(sample)).unwrap();
    assert_eq!(b.load_image(sample).unwrap().dimensions(), (64, 64));
    save_png(&RgbImage::new(64, 32), &b.image_path(sample)).unwrap();
    let err = b.load_image(sample).unwrap_err().to_string();
    assert!(
        err.contains("the image is 64 x 32 px, bundle.json says 64 x 64"),
        "{err}"
    );
    assert!(err.ends_with("a.png"), "{err}");
}
