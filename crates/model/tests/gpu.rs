//! The GPU path on burn's wgpu backend (built with `--features wgpu`): a tiny GarmNet's
//! forward, one training step, checkpoints across backends, `garm train` and `garm
//! predict`, each against the CPU (flex) backend. Runs on any Vulkan, Metal or DX12
//! adapter; on a machine without a GPU, Mesa's lavapipe (Debian `mesa-vulkan-drivers`)
//! is a conformant Vulkan device on the CPU.
//!
//! Without an adapter every test says so and returns, unless `GARM_REQUIRE_GPU=1` (what
//! `.ci/run` and `cargo xtask gpu-check` set), which turns the absence into a failure.
//!
//! Tolerances: both backends compute in f32 but sum in different orders (tiled GPU
//! matrix products against gemm's blocks). Each product of K terms then differs by about
//! K * 2^-24 relative; the tiny model's widest reduction is K = 9 * 16 = 144 (a 3x3
//! convolution over 16 channels), five of them deep, so outputs of magnitude up to ~10
//! agree to ~1e-4. The assertions use 1e-3 absolute on outputs and losses, 1e-3 on
//! parameters after one step (Adadelta's step is about 1e-3 of the gradient's scale),
//! and 0.05 px on decoded landmark coordinates (offsets times a 26-px box).

#![cfg(feature = "wgpu")]

use std::path::Path;

use burn::optim::GradientsParams;
use burn::prelude::*;
use garm_model::anchors::AnchorGrid;
use garm_model::batch::{BatchLayout, build_batch, sample_rng};
use garm_model::train::checkpoint::{load_model, save_model};
use garm_model::train::data::load_split;

#[allow(dead_code)] // the augmented-bundle fixture is not used here
mod common;

use common::{tiny_bundle, tiny_config};

/// The wgpu device, or `None` (with the reason printed) when no adapter works here.
fn gpu() -> Option<Device> {
    let device = garm_model::backend::select("wgpu").expect("built with wgpu");
    let probe = std::panic::catch_unwind(|| {
        let t = Tensor::<1>::from_floats([1.0, 2.0, 3.0], &device);
        (t.clone() * t).sum().into_scalar::<f32>()
    });
    match probe {
        Ok(v) if (v - 14.0).abs() < 1e-6 => Some(device),
        outcome => {
            let why = format!(
                "no usable wgpu adapter ({}); install Mesa's lavapipe \
                 (`apt-get install mesa-vulkan-drivers`) or run on a GPU",
                match outcome {
                    Ok(v) => format!("1 + 4 + 9 gave {v}"),
                    Err(_) => "creating the device panicked".into(),
                }
            );
            assert!(
                std::env::var_os("GARM_REQUIRE_GPU").is_none(),
                "GARM_REQUIRE_GPU is set: {why}"
            );
            eprintln!("skipped: {why}");
            None
        }
    }
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
}

fn assert_close(what: &str, a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let worst = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= tol, "{what}: max |cpu - gpu| = {worst} > {tol}");
}

/// The tiny model initialised on the CPU, saved, and loaded on both devices.
fn twin_models(
    dir: &Path,
    gpu: &Device,
) -> (garm_model::model::GarmNet, garm_model::model::GarmNet) {
    let config = tiny_config(1).model;
    let cpu = Device::flex();
    let model = config.init_seeded(7, &cpu);
    let file = dir.join("w.bpk");
    save_model(&model, &file).unwrap();
    let mut on_gpu = config.init(gpu);
    load_model(&mut on_gpu, &file).unwrap();
    (model, on_gpu)
}

#[test]
fn forward_and_a_checkpoint_agree_across_backends() {
    let Some(gpu) = gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 12);
    let b = garm_data::bundle::Bundle::open(&bundle).unwrap();
    let samples = load_split(&b, garm_data::sample::Split::Train, 64).unwrap();
    let images: Vec<_> = samples.iter().map(|s| &s.image).collect();
    let (cpu_model, gpu_model) = twin_models(dir.path(), &gpu);
    let x_cpu = garm_model::input::images_to_tensor(&images, 64, &Device::flex());
    let x_gpu = garm_model::input::images_to_tensor(&images, 64, &gpu);
    let (a, g) = (
        cpu_model.valid().forward(x_cpu),
        gpu_model.valid().forward(x_gpu),
    );
    assert_close(
        "landmark logits",
        &values(a.landmark_logits),
        &values(g.landmark_logits),
        1e-3,
    );
    assert_close(
        "offsets",
        &values(a.landmark_offsets),
        &values(g.landmark_offsets),
        1e-3,
    );
    assert_close(
        "garment logits",
        &values(a.garment_logits),
        &values(g.garment_logits),
        1e-3,
    );
    assert_close(
        "garment box",
        &values(a.garment_box),
        &values(g.garment_box),
        1e-3,
    );

    // Saved on the GPU, loaded on the CPU: the same tensors.
    let back = dir.path().join("back.bpk");
    save_model(&gpu_model, &back).unwrap();
    let mut again = tiny_config(1).model.init(&Device::flex());
    load_model(&mut again, &back).unwrap();
    let w = |m: &garm_model::model::GarmNet| values(m.trunk.conv1.weight.val().flatten::<1>(0, 3));
    assert_eq!(
        w(&again),
        w(&cpu_model),
        "weights changed on the round trip"
    );
}

#[test]
fn one_training_step_agrees_across_backends() {
    let Some(gpu) = gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 12);
    let b = garm_data::bundle::Bundle::open(&bundle).unwrap();
    let samples = load_split(&b, garm_data::sample::Split::Train, 64).unwrap();
    let refs: Vec<_> = samples.iter().take(4).collect();
    let config = tiny_config(1);
    let layout = BatchLayout {
        grid: AnchorGrid::new(64, 16, 26.0).unwrap(),
        n_landmarks: 27,
        n_garments: 9,
        spatial_constraint: true,
        background_per_image: 10,
    };
    let step = |device: &Device, label: &str| {
        let ad = device.clone().autodiff();
        let cfg = config.model.clone().with_spatial_constraint(true);
        let model = cfg.init_seeded(3, &Device::flex());
        let file = dir.path().join(format!("step-{label}.bpk"));
        save_model(&model, &file).unwrap();
        let mut model = cfg.init(&ad);
        load_model(&mut model, &file).unwrap();
        let mut rngs: Vec<_> = (0..refs.len())
            .map(|k| sample_rng(0, 0, k as u64))
            .collect();
        let batch = build_batch(&refs, &layout, &mut rngs, &ad);
        let out = model.forward(batch.images.clone());
        let terms = garm_model::loss::compute(&out, &batch, &config.loss);
        let values_before = terms.values();
        let grads = GradientsParams::from_grads(terms.total.backward(), &model);
        let mut optim = config.optimizer.init();
        let model = optim.step(1.0, model, grads);
        let conv1 = values(model.trunk.conv1.weight.val().flatten::<1>(0, 3));
        let head = values(model.landmarks.cls.weight.val().flatten::<1>(0, 3));
        (values_before, conv1, head)
    };
    let (cpu_terms, cpu_conv1, cpu_head) = step(&Device::flex(), "cpu");
    let (gpu_terms, gpu_conv1, gpu_head) = step(&gpu, "gpu");
    assert!(
        (cpu_terms.total - gpu_terms.total).abs() < 1e-3,
        "{cpu_terms:?} vs {gpu_terms:?}"
    );
    for (name, v) in &cpu_terms.terms {
        assert!(
            (v - gpu_terms.terms[name]).abs() < 1e-3,
            "{name}: {v} vs {}",
            gpu_terms.terms[name]
        );
    }
    assert_close("conv1 after a step", &cpu_conv1, &gpu_conv1, 1e-3);
    assert_close("landmark head after a step", &cpu_head, &gpu_head, 1e-3);
}

fn garm(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_garm"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn train_and_predict_run_on_wgpu() {
    if gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bundle = tiny_bundle(dir.path(), 16);
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.json");
    let run = dir.path().join("run");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out = garm(&[
        "--backend",
        "wgpu",
        "train",
        "--data",
        &s(&bundle),
        "--ablation",
        "bridge",
        "--config",
        &s(&config),
        "--out",
        &s(&run),
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = garm_runlog::RunLog::read(&run.join("run.mcap")).unwrap();
    assert!(!log.truncated);
    assert_eq!(log.val_metrics.len(), 2, "two epochs logged");
    assert!(
        log.run_meta()
            .unwrap()
            .backend
            .to_lowercase()
            .contains("wgpu")
    );
    assert!(run.join("model.bpk").exists());

    // The GPU-trained run predicts the same landmarks on the CPU and on the GPU.
    let image = std::fs::read_dir(bundle.join("images"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let predict = |backend: &str| {
        let out = garm(&[
            "--backend",
            backend,
            "predict",
            "--run",
            &s(&run),
            &s(&image),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let (cpu, gpu) = (predict("cpu"), predict("wgpu"));
    let (c, g) = (&cpu["images"][0], &gpu["images"][0]);
    assert_eq!(c["garment"]["class"], g["garment"]["class"]);
    let (cl, gl) = (
        c["landmarks"].as_array().unwrap(),
        g["landmarks"].as_array().unwrap(),
    );
    assert_eq!(cl.len(), gl.len());
    for (a, b) in cl.iter().zip(gl) {
        assert_eq!(a["class"], b["class"]);
        for k in ["x", "y"] {
            let d = (a[k].as_f64().unwrap() - b[k].as_f64().unwrap()).abs();
            assert!(d < 0.05, "{k} differs by {d} px");
        }
    }
}
