//! A tiny training run end to end: the run log, resumption, refusals, loss decrease.

use std::path::Path;

use burn::prelude::*;
use garm_model::train::{Ablation, TrainOptions, train};
use garm_runlog::RunLog;

use crate::common::{tiny_augmented, tiny_bundle, tiny_config};

fn options(data: &Path, out: &Path, ablation: Ablation, epochs: usize) -> TrainOptions {
    TrainOptions {
        data: data.to_path_buf(),
        ablation,
        config: tiny_config(epochs),
        out: out.to_path_buf(),
        resume: false,
        stop_after_epochs: None,
        device: Device::default(),
        progress: false,
    }
}

/// Every tensor of a run's final weights, by name (the file itself also holds random
/// parameter ids, so bytes differ between runs even when the values agree).
fn weights_of(run: &Path) -> Vec<(String, Vec<u8>)> {
    use burn::store::ModuleSnapshot;
    let mut model = tiny_config(2).model.init(&Device::default());
    garm_model::train::checkpoint::load_model(&mut model, &run.join("model.bpk")).unwrap();
    let mut tensors: Vec<(String, Vec<u8>)> = model
        .collect(None, None, false)
        .into_iter()
        .map(|t| {
            let (name, _, _, _, bytes) = t.into_parts().unwrap();
            (name, bytes.to_vec())
        })
        .collect();
    tensors.sort();
    tensors
}

/// Resume checks what it resumes (issue 29): a damaged checkpoint file, a state past the
/// config's epochs or ahead of the log, a missing state, and a bundle re-split under the
/// same path are each refused by name; the run as it was then resumes.
#[test]
fn resume_refuses_a_checkpoint_or_data_that_is_not_the_runs() {
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 20);
    let run = dir.path().join("run");
    let mut first = options(&bundle, &run, Ablation::Base, 2);
    first.stop_after_epochs = Some(1);
    assert_eq!(train(&first).unwrap().epochs_done, 1);
    let mut again = options(&bundle, &run, Ablation::Base, 2);
    again.resume = true;
    let refusal = |options: &TrainOptions| train(options).unwrap_err().to_string();

    let checkpoint = run.join("checkpoint");
    let optimizer = checkpoint.join("optimizer.bpk");
    let original = std::fs::read(&optimizer).unwrap();
    let mut flipped = original.clone();
    let at = flipped.len() / 2;
    flipped[at] ^= 0x10;
    std::fs::write(&optimizer, &flipped).unwrap();
    let err = refusal(&again);
    assert!(err.contains("the checkpoint is damaged"), "{err}");
    assert!(err.ends_with("optimizer.bpk"), "{err}");
    std::fs::write(&optimizer, &original).unwrap();

    // state.json is in checks.json too; these are refused before that check, by what they say.
    let state = checkpoint.join("state.json");
    let saved_state = std::fs::read_to_string(&state).unwrap();
    let saved_checks = std::fs::read_to_string(checkpoint.join("checks.json")).unwrap();
    for (epochs_done, expected) in [
        (
            5,
            "the checkpoint says 5 epochs done, more than the config's 2",
        ),
        (
            2,
            "the run log ends at epoch 1 but the checkpoint is at epoch 2",
        ),
    ] {
        let edited = saved_state.replace(
            "\"epochs_done\": 1",
            &format!("\"epochs_done\": {epochs_done}"),
        );
        assert_ne!(edited, saved_state);
        std::fs::write(&state, edited).unwrap();
        let err = refusal(&again);
        assert!(err.contains(expected), "{err}");
    }
    std::fs::remove_file(&state).unwrap();
    let err = refusal(&again);
    assert!(
        err.contains("the checkpoint has weights but no state.json"),
        "{err}"
    );
    std::fs::write(&state, &saved_state).unwrap();
    std::fs::write(checkpoint.join("checks.json"), &saved_checks).unwrap();

    // The same path, another split.
    let split = bundle.join("split.parquet");
    let (split_bytes, info) = (
        std::fs::read(&split).unwrap(),
        std::fs::read(bundle.join("split.json")).unwrap(),
    );
    garm_data::split::split_bundle(&bundle, 5, 99, false, true).unwrap();
    let err = refusal(&again);
    assert!(
        err.contains("the bundle's tables are not those the run trained on"),
        "{err}"
    );
    std::fs::write(&split, split_bytes).unwrap();
    std::fs::write(bundle.join("split.json"), info).unwrap();

    assert_eq!(train(&again).unwrap().epochs_done, 2);
}

#[test]
fn two_epochs_write_a_complete_log_and_resume_equals_uninterrupted() {
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 20);

    // Uninterrupted: 2 epochs.
    let full = dir.path().join("full");
    let summary = train(&options(&bundle, &full, Ablation::Sc, 2)).unwrap();
    assert_eq!(summary.epochs_done, 2);

    let log = RunLog::read(&full.join("run.mcap")).unwrap();
    assert!(!log.truncated);
    assert_eq!(
        log.val_metrics.iter().map(|m| m.epoch).collect::<Vec<_>>(),
        vec![1, 2]
    );
    // 15 training samples, batch 4: 4 steps per epoch (the last has 3 samples).
    assert_eq!(log.train_loss.len(), 8);
    assert!(
        log.train_loss
            .iter()
            .all(|l| l.total.is_finite() && l.terms.contains_key("spatial"))
    );
    assert_eq!(log.run_meta().unwrap().ablation, "sc");
    let config = log.config().unwrap();
    assert_eq!(config["model.spatial_constraint"], "true");
    assert_eq!(config["batch_size"], "4");
    let attached: serde_json::Value = serde_json::from_str(log.config_json().unwrap()).unwrap();
    assert_eq!(attached["epochs"], 2);
    assert_eq!(
        log.augment_json(),
        None,
        "a plain bundle has no augment.json"
    );
    // Two logged validation images per epoch (tiny.json), each a decodable 64x64 PNG.
    assert_eq!(log.val_images.len(), 4);
    let png = image::load_from_memory(&log.val_images[0].data).unwrap();
    assert_eq!((png.width(), png.height()), (64, 64));
    assert_eq!(log.val_samples.len(), 4);
    assert!(!log.class_counts.is_empty());
    // The metrics are those of garm-eval on 5 validation images.
    assert_eq!(log.val_metrics[1].images, 5);
    // Each epoch is also scored decoded one point per landmark class: never more
    // duplicates than with every cell, and its mAPs are fractions.
    for m in &log.val_metrics {
        let p = m.per_class.as_ref().expect("per-class scoring logged");
        assert!(p.duplicates_per_image <= m.duplicates_per_image.unwrap() + 1e-12);
        assert!((0.0..=1.0).contains(&p.map_11pt) && (0.0..=1.0).contains(&p.map_all));
    }

    // Interrupted after epoch 1, then resumed.
    let split = dir.path().join("split");
    let mut first = options(&bundle, &split, Ablation::Sc, 2);
    first.stop_after_epochs = Some(1);
    assert_eq!(train(&first).unwrap().epochs_done, 1);
    assert!(!split.join("model.bpk").exists());
    let mut second = options(&bundle, &split, Ablation::Sc, 2);
    second.resume = true;
    assert_eq!(train(&second).unwrap().epochs_done, 2);

    let resumed = RunLog::read(&split.join("run.mcap")).unwrap();
    let losses = |l: &RunLog| {
        l.train_loss
            .iter()
            .map(|t| (t.step, t.total))
            .collect::<Vec<_>>()
    };
    assert_eq!(losses(&resumed), losses(&log));
    assert_eq!(resumed.val_metrics, log.val_metrics);
    let (a, b) = (weights_of(&full), weights_of(&split));
    assert!(a.len() > 20);
    assert!(a == b, "resumed weights differ");

    // A log cut at arbitrary bytes still yields every epoch flushed before the cut.
    let bytes = std::fs::read(full.join("run.mcap")).unwrap();
    for cut in [bytes.len() / 3, bytes.len() / 2, bytes.len() - 100] {
        let partial = RunLog::from_bytes(&bytes[..cut]).unwrap();
        assert!(partial.truncated);
        let epochs: Vec<u32> = partial.val_metrics.iter().map(|m| m.epoch).collect();
        assert!(epochs.iter().all(|e| *e <= 2));
        assert_eq!(partial.val_metrics[..], log.val_metrics[..epochs.len()]);
    }

    // The run folder is never silently overwritten.
    let err = train(&options(&bundle, &full, Ablation::Sc, 2))
        .unwrap_err()
        .to_string();
    assert!(err.contains("already exists"), "{err}");
}

#[test]
fn ad_needs_an_augmented_bundle_and_trains_on_one() {
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 16);
    let err = train(&options(&bundle, &dir.path().join("ad"), Ablation::Ad, 1))
        .unwrap_err()
        .to_string();
    assert!(err.contains("augmented"), "{err}");
    assert!(
        !dir.path().join("ad").exists(),
        "a refused run leaves nothing behind"
    );

    let aug = tiny_augmented(dir.path(), &bundle);
    let run = dir.path().join("ad-ok");
    train(&options(&aug, &run, Ablation::Ad, 1)).unwrap();
    let log = RunLog::read(&run.join("run.mcap")).unwrap();
    let stages: Vec<_> = log.class_counts.iter().map(|c| c.stage.as_str()).collect();
    assert!(
        stages.contains(&"before_balance") && stages.contains(&"after_balance"),
        "{stages:?}"
    );
    // The bundle's augment.json travels in the log byte for byte; the plain run has none.
    let augment_json = std::fs::read_to_string(aug.join("augment.json")).unwrap();
    assert_eq!(log.augment_json(), Some(augment_json.as_str()));
    assert!(augment_json.contains("hue_sigma"), "{augment_json}");
}

#[test]
fn a_few_steps_reduce_the_loss() {
    use burn::optim::GradientsParams;
    use garm_model::anchors::AnchorGrid;
    use garm_model::batch::{BatchLayout, build_batch, sample_rng};
    use garm_model::train::data::load_split;

    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 12);
    let b = garm_data::bundle::Bundle::open(&bundle).unwrap();
    let samples = load_split(&b, garm_data::sample::Split::Train, 64).unwrap();
    // A model input above the bundle's 64 px would upscale every image: refused.
    let err = load_split(&b, garm_data::sample::Split::Train, 65).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("the model's 65 px input is larger than the bundle's 64 px images"),
        "{err}"
    );
    let refs: Vec<_> = samples.iter().collect();
    let config = tiny_config(1);
    let device = Device::default().autodiff();
    device.seed(0);
    let mut model = config.model.init(&device);
    let mut optim = config.optimizer.init();
    let layout = BatchLayout {
        grid: AnchorGrid::new(64, 16, 26.0).unwrap(),
        n_landmarks: 27,
        n_garments: 9,
        spatial_constraint: false,
        background_per_image: garm_model::batch::BACKGROUND_PER_IMAGE,
    };
    // The same batch (same background draw) every step: the loss must go down.
    let mut losses = Vec::new();
    for _ in 0..8 {
        let mut rngs: Vec<_> = (0..refs.len())
            .map(|k| sample_rng(0, 0, k as u64))
            .collect();
        let batch = build_batch(&refs, &layout, &mut rngs, &device);
        let out = model.forward(batch.images.clone());
        let terms = garm_model::loss::compute(&out, &batch, &config.loss);
        losses.push(terms.values().total);
        let grads = GradientsParams::from_grads(terms.total.backward(), &model);
        model = optim.step(1.0, model, grads);
    }
    assert!(losses[7] < 0.8 * losses[0], "{losses:?}");
}

#[test]
fn the_training_curve_does_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 16);
    let curve = |threads: usize| {
        let out = dir.path().join(format!("t{threads}"));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| train(&options(&bundle, &out, Ablation::Bridge, 2)).unwrap());
        let log = RunLog::read(&out.join("run.mcap")).unwrap();
        let losses: Vec<f64> = log.train_loss.iter().map(|l| l.total).collect();
        (losses, log.val_metrics)
    };
    let (one, m1) = curve(1);
    let (two, m2) = curve(2);
    assert_eq!(one.len(), 6); // 12 training samples, batch 4, 2 epochs
    assert_eq!(one, two, "1 and 2 threads give different losses");
    assert_eq!(m1, m2);
}

/// `train_augment` on (issue 39): the same seed gives the same loss curve twice, another
/// seed another curve, and the run's config (what the report reads its departures from)
/// says how the training images were transformed.
#[test]
fn training_time_augmentation_is_seeded_and_listed_among_the_departures() {
    use garm_model::train::TrainAugment;
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 16);
    // Each run on a pool of `threads`: the curve must not depend on them.
    let curve = |name: &str, augment: TrainAugment, threads: usize| {
        let out = dir.path().join(name);
        let mut o = options(&bundle, &out, Ablation::Base, 1);
        o.config.train_augment = augment;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| train(&o).unwrap());
        let log = RunLog::read(&out.join("run.mcap")).unwrap();
        let losses: Vec<f64> = log.train_loss.iter().map(|l| l.total).collect();
        let attached: serde_json::Value = serde_json::from_str(log.config_json().unwrap()).unwrap();
        (losses, attached["departures_from_paper"].clone())
    };
    let on = |seed: u64| TrainAugment {
        enabled: true,
        seed,
        ..TrainAugment::default()
    };
    let (plain, plain_departures) = curve("plain", TrainAugment::default(), 2);
    let (a, departures) = curve("a", on(0), 2);
    let (again, _) = curve("again", on(0), 1);
    let (other, _) = curve("other", on(1), 2);
    assert_eq!(a.len(), 3); // 12 training samples, batch 4, 1 epoch
    assert_eq!(
        a, again,
        "the same train_augment seed gave another curve on 1 thread"
    );
    assert_ne!(a, other, "another train_augment seed gave the same curve");
    assert_ne!(a, plain, "augmentation changed nothing");
    // The first step's batch differs only by its images, so its loss already moves.
    assert_ne!(a[0], plain[0]);
    let listed = |d: &serde_json::Value| {
        d.as_array()
            .unwrap()
            .iter()
            .filter(|s| {
                s.as_str()
                    .unwrap()
                    .starts_with(garm_model::augment::DEPARTURE_PREFIX)
            })
            .count()
    };
    assert_eq!(listed(&departures), 1, "{departures}");
    assert_eq!(listed(&plain_departures), 0, "{plain_departures}");
    assert!(departures.to_string().contains("seed 0"), "{departures}");
}
