//! Loading a torchvision state dict (the committed tiny fixture, made by
//! `tests/data/make_resnet_fixture.py` with torch 2.15.0 / torchvision 0.29.2).

use std::path::{Path, PathBuf};

use burn::prelude::*;
use garm_model::weights::{WeightsError, load_torchvision_trunk};
use garm_model::{BlockKind, TrunkConfig};
use serde_json::Value;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn expected() -> Value {
    serde_json::from_str(&std::fs::read_to_string(data("tiny_resnet_expected.json")).unwrap())
        .unwrap()
}

fn values(v: &Value) -> Vec<f32> {
    v["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn tiny_trunk(device: &Device) -> garm_model::trunk::ResNetTrunk {
    TrunkConfig::new(BlockKind::Basic, [1, 1, 1, 1])
        .with_base_width(4)
        .init(device)
}

fn assert_close(got: &[f32], want: &[f32], tol: f32, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol, "{what}[{i}]: {g} vs {w}");
    }
}

fn check_loaded(file: &str) {
    let device = Device::default();
    let mut trunk = tiny_trunk(&device);
    let report = load_torchvision_trunk(&mut trunk, &data(file)).unwrap();
    // fc.weight and fc.bias have no counterpart in the trunk.
    assert!(
        report.unused.iter().any(|k| k.starts_with("fc.")),
        "{:?}",
        report.unused
    );
    let e = expected();
    let t = &e["tensors"];
    let v = |x: Tensor<1>| x.into_data().try_to_vec::<f32>().unwrap();
    let v4 = |x: Tensor<4>| x.into_data().try_to_vec::<f32>().unwrap();
    assert_close(
        &v4(trunk.conv1.weight.val()),
        &values(&t["conv1.weight"]),
        0.0,
        "conv1.weight",
    );
    assert_close(
        &v(trunk.bn1.gamma.val()),
        &values(&t["bn1.weight"]),
        0.0,
        "bn1.weight",
    );
    assert_close(
        &v(trunk.bn1.beta.val()),
        &values(&t["bn1.bias"]),
        0.0,
        "bn1.bias",
    );
    assert_close(
        &v(trunk.bn1.running_mean.value()),
        &values(&t["bn1.running_mean"]),
        0.0,
        "bn1.running_mean",
    );
    assert_close(
        &v(trunk.bn1.running_var.value()),
        &values(&t["bn1.running_var"]),
        0.0,
        "bn1.running_var",
    );
    let d = trunk.layer2[0].downsample.as_ref().unwrap();
    assert_close(
        &v4(d.conv.weight.val()),
        &values(&t["layer2.0.downsample.0.weight"]),
        0.0,
        "downsample conv",
    );
    assert_close(
        &v(d.bn.running_var.value()),
        &values(&t["layer2.0.downsample.1.running_var"]),
        0.0,
        "downsample bn",
    );
    assert_close(
        &v(trunk.layer4[0].bn2.gamma.val()),
        &values(&t["layer4.0.bn2.weight"]),
        0.0,
        "layer4 bn2",
    );

    // The forward pass in eval mode equals torch's on the fixture's input formula.
    let input: Vec<f32> = (0..3 * 32 * 32)
        .map(|i| {
            let (c, h, w) = (i / 1024, (i / 32) % 32, i % 32);
            ((c * 1024 + h * 32 + w) % 17) as f32 / 8.0 - 1.0
        })
        .collect();
    let x = Tensor::<4>::from_data(TensorData::new(input, [1, 3, 32, 32]), &device);
    let f = trunk.forward(x);
    let fw = &e["forward"];
    assert_close(&v4(f.conv4), &values(&fw["layer3"]), 1e-4, "layer3 output");
    let pooled = f.pooled5.into_data().try_to_vec::<f32>().unwrap();
    assert_close(
        &pooled,
        &values(&fw["layer4"]),
        1e-4,
        "layer4 output (1x1, so pooling is the identity)",
    );
}

#[test]
fn loads_a_torchvision_pth() {
    check_loaded("tiny_resnet.pth");
}

#[test]
fn loads_a_torchvision_safetensors() {
    check_loaded("tiny_resnet.safetensors");
}

#[test]
fn a_trunk_of_another_shape_is_refused_with_the_path() {
    let device = Device::default();
    let mut trunk = TrunkConfig::new(BlockKind::Basic, [2, 1, 1, 1])
        .with_base_width(4)
        .init(&device);
    let err = load_torchvision_trunk(&mut trunk, &data("tiny_resnet.pth")).unwrap_err();
    assert!(matches!(err, WeightsError::Mismatch { .. }), "{err}");
    assert!(err.to_string().contains("tiny_resnet.pth"), "{err}");
    let err = load_torchvision_trunk(&mut trunk, Path::new("/nonexistent/r50.pth")).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/r50.pth"));
}

/// Seeded cuts and byte flips of both fixtures: each load ends in `Ok` (a flip inside a
/// tensor's values changes only numbers) or a clean error naming the file, never a panic.
#[test]
fn cut_or_flipped_weight_files_give_clean_errors() {
    let dir = tempfile::tempdir().unwrap();
    let device = Device::default();
    for name in ["tiny_resnet.pth", "tiny_resnet.safetensors"] {
        let bytes = std::fs::read(data(name)).unwrap();
        // A small xorshift: the same cases on every run.
        let mut state = 0x9E37_79B9_7F4A_7C15_u64 ^ bytes.len() as u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut errors = 0;
        for case in 0..24 {
            let mut damaged = bytes.clone();
            if case % 2 == 0 {
                damaged.truncate((next() % bytes.len() as u64) as usize);
            } else {
                for _ in 0..4 {
                    let at = (next() % bytes.len() as u64) as usize;
                    damaged[at] ^= 1 << (next() % 8);
                }
            }
            let path = dir.path().join(format!("{case}-{name}"));
            std::fs::write(&path, &damaged).unwrap();
            let mut trunk = tiny_trunk(&device);
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                load_torchvision_trunk(&mut trunk, &path)
            }));
            match result {
                Err(_) => panic!("{name} case {case} panicked"),
                Ok(Ok(_)) => {}
                Ok(Err(e)) => {
                    assert!(e.to_string().contains(&path.display().to_string()), "{e}");
                    errors += 1;
                }
            }
        }
        // Every cut of the file loses tensors: at least the 12 cuts are errors.
        assert!(errors >= 12, "{name}: only {errors} errors");
    }
}
