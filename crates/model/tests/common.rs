//! Shared fixtures: a tiny model config and a tiny synthetic bundle.

use std::path::{Path, PathBuf};

use garm_data::augment::{AugmentConfig, HueMode};
use garm_data::augment_bundle::{AugmentBundleConfig, Balance, augment_bundle};
use garm_data::import::{ImportConfig, import_ctu};
use garm_data::split::split_bundle;
use garm_model::train::TrainConfig;
use garm_synth::{SynthConfig, generate};

/// The committed tiny profile (configs/tiny.json) with `epochs` epochs.
pub fn tiny_config(epochs: usize) -> TrainConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.json");
    let mut c = TrainConfig::from_file(&path).expect("configs/tiny.json is valid");
    c.epochs = epochs;
    c
}

/// A synthetic CTU set of `count` small images, imported at 64 px and split.
pub fn tiny_bundle(dir: &Path, count: usize) -> PathBuf {
    let ctu = dir.join("ctu");
    generate(
        &SynthConfig {
            count,
            seed: 3,
            width_px: 160,
            height_px: 128,
            ..SynthConfig::default()
        },
        &ctu,
        false,
    )
    .expect("synth");
    let bundle = dir.join("bundle");
    import_ctu(&ImportConfig {
        ctu_dir: ctu,
        out_dir: bundle.clone(),
        size_px: 64,
        skip_invalid: false,
        force: false,
        progress: false,
    })
    .expect("import");
    split_bundle(&bundle, count / 4, 0, false, false).expect("split");
    bundle
}

/// The augmented version of a tiny bundle.
pub fn tiny_augmented(dir: &Path, bundle: &Path) -> PathBuf {
    let out = dir.join("augmented");
    augment_bundle(&AugmentBundleConfig {
        bundle_dir: bundle.to_path_buf(),
        out_dir: out.clone(),
        balance: Balance::Auto,
        augment: AugmentConfig {
            noise_sigma: 10.0,
            hue_mode: HueMode::Hsv,
            hue_sigma: 10.0,
            flip_prob: 0.0,
            seed: 0,
        },
        force: false,
        progress: false,
    })
    .expect("augment");
    out
}
