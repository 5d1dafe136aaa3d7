//! `garm bench`: training throughput or inference speed on random data, as key=value
//! lines.

use anyhow::{Context, Result};
use burn::prelude::Device;
use garm_model::backend;
use garm_model::bench::{BenchOptions, bench_infer, bench_train};
use garm_model::train::{TrainAugment, TrainConfig};
use garm_model::{GarmNetConfig, TrunkConfig};

use crate::ALLOC;
use crate::cli::{BenchArgs, BenchWhat, ConvArg};

/// Runs the benchmark of `args` on `device` and prints its figures.
pub fn run(args: BenchArgs, device: Device) -> Result<()> {
    let BenchArgs {
        what,
        trunk,
        width,
        size,
        batch,
        steps,
        iters,
        bridge,
        config,
        conv,
    } = args;
    garm_kernels::conv::set_impl(match conv {
        ConvArg::Garm => garm_kernels::conv::ConvImpl::Garm,
        ConvArg::Burn => garm_kernels::conv::ConvImpl::Burn,
    });
    // The augmented steps take the config's `train_augment` when it is enabled, else the
    // section's default values.
    let (model, optimizer, augment) = match config {
        Some(path) => {
            let train = TrainConfig::from_file(&path)?;
            let augment = if train.train_augment.enabled {
                ("config", train.train_augment)
            } else {
                ("default", TrainAugment::default())
            };
            (train.model.with_bridge(bridge), train.optimizer, augment)
        }
        None => {
            let trunk = TrunkConfig::by_name(&trunk)
                .with_context(|| format!("unknown trunk {trunk} (resnet18, resnet34, resnet50)"))?
                .with_base_width(width as usize);
            let model = GarmNetConfig::new(trunk)
                .with_image_size(size as usize)
                .with_bridge(bridge);
            // The same ranges as a training config's `model` (e.g. --size a
            // multiple of 16 with room for an anchor grid).
            garm_model::bench::as_train_config(&model, batch as usize)
                .check()
                .context("invalid benchmark model")?;
            (
                model,
                garm_model::bench::paper_optimizer(),
                ("default", TrainAugment::default()),
            )
        }
    };
    let options = BenchOptions {
        model: model.clone(),
        batch: batch as usize,
        steps: steps as usize,
        infer_iters: iters as usize,
        optimizer: optimizer.clone(),
        augment: augment.1,
    };
    println!("backend={}", backend::describe(&device));
    println!("threads={}", rayon::current_num_threads());
    println!("conv={conv:?}");
    println!(
        "trunk={:?}{:?}x{} size={} batch={} bridge={}",
        model.trunk.block,
        model.trunk.blocks,
        model.trunk.base_width,
        model.image_size,
        batch,
        model.bridge
    );
    // The config's own name for the optimizer (its serde `kind` tag).
    let kind = serde_json::to_value(&optimizer)?["kind"].clone();
    println!(
        "optimizer={} lr={}",
        kind.as_str().unwrap_or("?"),
        optimizer.learning_rate()
    );
    if let BenchWhat::Train = what {
        println!("train_augment={}", augment.0);
    }
    let lines = match what {
        BenchWhat::Train => bench_train(&options, &device),
        BenchWhat::Infer => bench_infer(&options, &device),
    };
    for (k, v) in lines {
        println!("{k}={v}");
    }
    let stats = ALLOC.stats();
    println!("alloc_cache_hits={}", stats.hits);
    println!("alloc_cache_misses={}", stats.misses);
    Ok(())
}
