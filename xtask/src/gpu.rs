//! `cargo xtask gpu-check`: the first command for a machine with a GPU. Builds and runs,
//! with burn's wgpu backend (the GPU backend that builds offline), the GPU tests (`crates/model/tests/gpu.rs`) with `GARM_REQUIRE_GPU=1`, then prints `garm bench
//! --backend wgpu` for ResNet-50 at 224 and for the quick model as key=value lines.
//!
//! wgpu takes the first adapter it finds: a real GPU when there is one, Mesa's lavapipe
//! (a Vulkan device on the CPU) otherwise; the `backend=` line of each benchmark names the
//! device, and lavapipe's figures say only that the path works, not how fast a GPU is.

use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};

/// The cargo feature that adds the wgpu backend to the `garm` binary.
pub const FEATURE: &str = "garm-model/wgpu";

/// The cargo that runs this xtask (`$CARGO`), or `cargo` on the path.
pub(crate) fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

fn run(mut command: Command, what: &str) -> Result<()> {
    let status = command
        .status()
        .with_context(|| format!("cannot run {what}"))?;
    if !status.success() {
        bail!("{what} failed ({status})");
    }
    Ok(())
}

/// See the module docs.
pub fn gpu_check(root: &Path) -> Result<()> {
    // A drift only makes the build slower (it recompiles polars too), so it is a warning here;
    // `.ci/run` runs `cargo xtask features`, where it is an error.
    if let Err(err) = crate::features::check(root) {
        eprintln!("warning: {err:#}");
    }
    // One build in the shape of the README's test command (`cargo test --workspace`): it
    // also builds `target/release/garm` with the feature. A separate `cargo build --bins`
    // would unify features differently and rebuild polars on top (measured).
    println!(
        "== GPU tests with --features {FEATURE} (GARM_REQUIRE_GPU=1: no adapter is a failure)"
    );
    let mut test = cargo();
    test.current_dir(root).env("GARM_REQUIRE_GPU", "1").args([
        "test",
        "--release",
        "--workspace",
        "--features",
        FEATURE,
        "--test",
        "gpu",
    ]);
    run(test, "the GPU tests")?;

    let garm = crate::release_dir(root).join("garm");
    let software = software_vulkan_only();
    if software {
        println!(
            "== no GPU device node here (/dev/dri/renderD*, /dev/nvidia*): wgpu runs on \
             Mesa's lavapipe, a Vulkan device on the CPU. Its figures say only that the path \
             works; ResNet-50 @224 (about 15 min of lavapipe per benchmark) is skipped"
        );
    }
    let benches: [(&str, &[&str]); 4] = [
        (
            "resnet50_224_train",
            &[
                "bench", "train", "--trunk", "resnet50", "--size", "224", "--batch", "30",
                "--bridge",
            ],
        ),
        (
            "resnet50_224_infer",
            &[
                "bench", "infer", "--trunk", "resnet50", "--size", "224", "--batch", "30",
                "--bridge",
            ],
        ),
        (
            "quick_train",
            &["bench", "train", "--config", "configs/quick.json"],
        ),
        (
            "quick_infer",
            &["bench", "infer", "--config", "configs/quick.json"],
        ),
    ];
    for (name, args) in benches {
        if software && name.starts_with("resnet50") {
            continue;
        }
        println!("== {name}");
        let out = Command::new(&garm)
            .current_dir(root)
            .args(["--backend", "wgpu"])
            .args(args)
            .output()
            .with_context(|| format!("cannot run {}", garm.display()))?;
        if !out.status.success() {
            bail!(
                "garm bench {name} failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            println!("{name}.{line}");
        }
    }
    Ok(())
}

/// Whether this machine has no GPU device node, so that wgpu's only adapter is a software
/// one (lavapipe): Linux exposes every GPU as `/dev/dri/renderD*` (Mesa and AMD/Intel
/// drivers) or `/dev/nvidia*` (NVIDIA's driver). Elsewhere (macOS, Windows) assume a GPU.
fn software_vulkan_only() -> bool {
    if !cfg!(target_os = "linux") {
        return false;
    }
    let has = |dir: &str, prefix: &str| {
        std::fs::read_dir(dir).is_ok_and(|entries| {
            entries
                .flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with(prefix))
        })
    };
    !has("/dev/dri", "renderD") && !has("/dev", "nvidia")
}
