//! Wall time of the stem's max pool (3 x 3, stride 2, padding 1): this crate's kernels
//! against burn's `MaxPool2d::forward` on the same flex device, at inference and as a
//! training step (forward with indices, then the backward scatter), for the quick
//! profile's stem (`[16, 16, 64, 64]`) and ResNet-50's (`[30, 64, 112, 112]`).
//!
//! `cargo bench --workspace --bench pool_layers` (`RAYON_NUM_THREADS=1` for one thread).
//! The two implementations alternate in blocks of ten calls, five blocks each, and each
//! figure is the fastest block's time per call; the line ends with burn's time over ours.
//! Both sides read their output back (`into_data`), which costs them the same.
//!
//! Blocks, not single calls: with the previous kernel, alternating one call of each
//! measured a training step at 0.7x burn's, and twenty calls in a row of each at 1.4x.
//! One side's frees leave the allocator in a state that the other side's first
//! allocations pay for; a training step runs the same layer at the same shapes every
//! step, which the blocks resemble.

use std::time::Instant;

use burn::nn::PaddingConfig2d;
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::prelude::*;
use burn::tensor::Distribution;

fn time_ms(f: &mut dyn FnMut()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1000.0
}

/// Calls per timed block.
const BLOCK: usize = 10;

/// The fastest of five alternating blocks of `ours` and `burns`, in ms per call.
fn race(ours: &mut dyn FnMut(), burns: &mut dyn FnMut()) -> (f64, f64) {
    let block = |f: &mut dyn FnMut()| time_ms(&mut || (0..BLOCK).for_each(|_| f())) / BLOCK as f64;
    let (mut a, mut b) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..5 {
        a = a.min(block(ours));
        b = b.min(block(burns));
    }
    (a, b)
}

fn main() {
    let pool: MaxPool2d = MaxPool2dConfig::new([3, 3])
        .with_strides([2, 2])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .init();
    println!("threads={}", rayon::current_num_threads());
    for (name, dims) in [
        ("quick stem", [16, 16, 64, 64]),
        ("resnet50 stem", [30, 64, 112, 112]),
    ] {
        let device = Device::default();
        let x = Tensor::<4>::random(dims, Distribution::Default, &device);
        let (ours, burns) = race(
            &mut || drop(garm_kernels::pool::forward(&pool, x.clone()).into_data()),
            &mut || drop(pool.forward(x.clone()).into_data()),
        );
        println!(
            "{name:14} {dims:?} inference: ours {ours:7.2} ms, burn {burns:7.2} ms ({:.2}x)",
            burns / ours
        );
        let ad = device.autodiff();
        let xa = Tensor::<4>::from_data(x.into_data(), &ad);
        let step = |ours: bool| {
            let x = xa.clone().detach().require_grad();
            let y = if ours {
                garm_kernels::pool::forward(&pool, x.clone())
            } else {
                pool.forward(x.clone())
            };
            let grads = y.sum().backward();
            drop(x.grad(&grads).unwrap().into_data());
        };
        let (ours, burns) = race(&mut || step(true), &mut || step(false));
        println!(
            "{name:14} {dims:?} training:  ours {ours:7.2} ms, burn {burns:7.2} ms ({:.2}x)",
            burns / ours
        );
    }
}
