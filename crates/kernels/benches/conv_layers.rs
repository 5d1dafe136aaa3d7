//! Wall time and achieved GFLOP/s of this crate's convolution kernels for every convolution
//! shape of a ResNet-50 trunk at 224 px, batch 30, per pass (forward, input gradient,
//! weight gradient), on the global rayon pool.
//!
//! `cargo bench --workspace --bench conv_layers` (`RAYON_NUM_THREADS=1` for one thread);
//! `-- quick` measures the quick profile's model instead (ResNet-18 shape at width 16,
//! 128 px, `conv3_x` detector, batch 16). Each figure is the fastest of three passes.
//! The data are fresh buffers of normal numbers, so this is the kernels' best case: a
//! training step reuses memory (see `conv/flush.rs` for what that costs without FTZ).
//! Like the `garm` binary, the bench allocates through [`BlockCache`], so a pass that
//! allocates a large buffer reuses the previous pass's block instead of paying its page
//! faults again.
//!
//! The weight gradient is also timed in the operand order the kernel did not choose
//! (`dw other`), alternating with the chosen one, and the line ends with their ratio:
//! the measurement behind `WeightGradLayout::for_shape`. A layer that builds an im2col
//! matrix gets a second line: training's forward and weight gradient keeping the matrices
//! (`conv/keep.rs`) and building them again. A layer whose forward pass is cut into row
//! blocks (`kernels::forward_block_rows`) gets a third: that forward against the matrix
//! whole. A layer whose forward runs the direct kernel (`conv/direct.rs`) gets one more:
//! direct against im2col + gemm. Each line ends with the ratio.

use std::time::Instant;

use garm_kernels::alloc::{BlockCache, DEFAULT_BUDGET};
use garm_kernels::conv::kernels::{self, ConvShape, WeightGradLayout};

#[global_allocator]
static ALLOC: BlockCache = BlockCache::new(DEFAULT_BUDGET);

/// The convolutions of torchvision's ResNet-50 (stride on the 3x3, "v1.5"), as
/// (name, shape, how many times it occurs).
fn resnet50(n: usize) -> Vec<(&'static str, ConvShape, usize)> {
    let mut layers = vec![("conv1 7x7", ConvShape::square(n, 3, 224, 64, 7, 2), 1)];
    // (width, output channels, input side, blocks, stride of the first block)
    let stages = [
        (64, 256, 56, 3, 1),
        (128, 512, 56, 4, 2),
        (256, 1024, 28, 6, 2),
        (512, 2048, 14, 3, 2),
    ];
    let mut c_in = 64;
    for (width, out, side, blocks, stride) in stages {
        let side_out = side / stride;
        layers.push((
            "first 1x1 in",
            ConvShape::square(n, c_in, side, width, 1, 1),
            1,
        ));
        layers.push((
            "first 3x3",
            ConvShape::square(n, width, side, width, 3, stride),
            1,
        ));
        layers.push((
            "first 1x1 out",
            ConvShape::square(n, width, side_out, out, 1, 1),
            1,
        ));
        layers.push((
            "downsample",
            ConvShape::square(n, c_in, side, out, 1, stride),
            1,
        ));
        layers.push((
            "1x1 in",
            ConvShape::square(n, out, side_out, width, 1, 1),
            blocks - 1,
        ));
        layers.push((
            "3x3",
            ConvShape::square(n, width, side_out, width, 3, 1),
            blocks - 1,
        ));
        layers.push((
            "1x1 out",
            ConvShape::square(n, width, side_out, out, 1, 1),
            blocks - 1,
        ));
        c_in = out;
    }
    layers
}

/// The convolutions of the quick profile's model (configs/quick.json): ResNet-18 shape at
/// base width 16 and 128 px, and the detector's 3x3 (valid padding) and 1x1 convolutions
/// on `conv3_x`.
fn quick(n: usize) -> Vec<(&'static str, ConvShape, usize)> {
    let w = 16;
    let mut layers = vec![
        ("conv1 7x7", ConvShape::square(n, 3, 128, w, 7, 2), 1),
        ("layer1 3x3", ConvShape::square(n, w, 32, w, 3, 1), 4),
    ];
    let mut side = 32;
    for (i, name) in ["layer2", "layer3", "layer4"].into_iter().enumerate() {
        let (c_in, c_out) = (w << i, w << (i + 1));
        layers.push((name, ConvShape::square(n, c_in, side, c_out, 3, 2), 1));
        layers.push((
            "  downsample",
            ConvShape::square(n, c_in, side, c_out, 1, 2),
            1,
        ));
        side /= 2;
        layers.push(("  3x3", ConvShape::square(n, c_out, side, c_out, 3, 1), 3));
    }
    let valid = |ci: usize, hw: usize, co: usize, k: usize| ConvShape {
        pad: [0; 4],
        ..ConvShape::square(n, ci, hw, co, k, 1)
    };
    layers.push(("detector 3x3", valid(2 * w, 16, 64, 3), 1));
    layers.push(("detector cls", valid(64, 14, 28, 1), 1));
    layers.push(("detector reg", valid(64, 14, 2, 1), 1));
    layers
}

/// Adds two timings of a layer that occurs `count` times to `totals` and prints them,
/// named, with the second's ratio to the first.
fn compare(totals: &mut [f64; 2], (first, second): (&str, &str), (a, b): (f64, f64), count: usize) {
    totals[0] += a * count as f64;
    totals[1] += b * count as f64;
    println!(
        "{:14} {first} {a:6.1} ms, {second} {b:6.1} ms ({:.2}x)",
        "",
        b / a
    );
}

/// Deterministic values in [-0.5, 0.5).
fn values(len: usize) -> Vec<f32> {
    (0..len)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
        .collect()
}

fn main() {
    let quick_model = std::env::args().skip(1).any(|a| a == "quick");
    let (model, layers) = if quick_model {
        ("quick", quick(16))
    } else {
        ("resnet50", resnet50(30))
    };
    println!("threads={}", rayon::current_num_threads());
    let mut total_ms = [0f64; 4];
    // Training's forward + weight gradient of the layers that build an im2col matrix:
    // keeping it, building it again.
    let mut pair_ms = [0f64; 2];
    // Forward of the layers cut into row blocks: blocked, whole.
    let mut blocked_ms = [0f64; 2];
    // Forward of the layers the direct kernel takes: direct, im2col + gemm.
    let mut direct_ms = [0f64; 2];
    for (name, s, count) in layers {
        let x = values(s.n * s.ci * s.h * s.w);
        let w = values(s.co * s.ci * s.kh * s.kw);
        let dy = values(s.n * s.co * s.oh() * s.ow());
        let chosen = WeightGradLayout::for_shape(&s);
        let other = match chosen {
            WeightGradLayout::CoByK => WeightGradLayout::KByCo,
            WeightGradLayout::KByCo => WeightGradLayout::CoByK,
        };
        let rows = kernels::forward_block_rows(&s);
        // Passes: forward, input gradient, weight gradient, weight gradient in the other
        // order; for a layer that builds an im2col matrix, training's forward + weight
        // gradient keeping the matrix and building it again; for a layer cut into row
        // blocks, the forward with the matrix whole. Rounds alternate between the passes
        // so that the pairs compared see the same machine.
        let mut passes: Vec<usize> = match (s.is_pointwise(), rows.is_some()) {
            (true, _) => vec![0, 1, 2, 3],
            (false, false) => vec![0, 1, 2, 3, 4, 5],
            (false, true) => vec![0, 1, 2, 3, 4, 5, 6],
        };
        let direct = kernels::goes_direct(&s);
        if direct {
            passes.push(7);
        }
        let mut ms = [f64::INFINITY; 8];
        for _ in 0..3 {
            for &pass in &passes {
                let t = Instant::now();
                let out = match pass {
                    0 => kernels::forward(&s, &x, &w),
                    1 => kernels::backward_input(&s, &w, &dy),
                    2 => kernels::backward_weight_in(&s, &x, &dy, chosen),
                    3 => kernels::backward_weight_in(&s, &x, &dy, other),
                    4 => {
                        let (y, cols) = kernels::forward_keeping_cols(&s, &x, &w);
                        std::hint::black_box(y);
                        kernels::backward_weight_from_cols(&s, &cols, &dy)
                    }
                    5 => {
                        std::hint::black_box(kernels::forward(&s, &x, &w));
                        kernels::backward_weight(&s, &x, &dy)
                    }
                    6 => kernels::forward_in(&s, &x, &w, None),
                    // im2col + gemm, as the forward runs without the direct kernel.
                    _ => kernels::forward_in(&s, &x, &w, rows),
                };
                ms[pass] = ms[pass].min(t.elapsed().as_secs_f64() * 1000.0);
                std::hint::black_box(out);
            }
        }
        for (total, ms) in total_ms.iter_mut().zip(&ms) {
            *total += ms * count as f64;
        }
        let mflop = s.flops() as f64 / 1e6;
        println!(
            "{name:14} ci={:4} co={:4} side={:3} k={} stride={} x{count}: fwd {:6.1} ms {:4.0} GFLOP/s, dx {:6.1} ms {:4.0}, dw {:6.1} ms {:4.0} ({chosen:?}), dw other {:6.1} ms ({:.2}x)",
            s.ci,
            s.co,
            s.h,
            s.kh,
            s.stride[0],
            ms[0],
            mflop / ms[0],
            ms[1],
            mflop / ms[1],
            ms[2],
            mflop / ms[2],
            ms[3],
            ms[3] / ms[2]
        );
        if !s.is_pointwise() {
            let what = (
                "fwd + dw keeping the im2col matrices",
                "building them again",
            );
            compare(&mut pair_ms, what, (ms[4], ms[5]), count);
        }
        if direct {
            let what = ("fwd direct", "im2col + gemm");
            compare(&mut direct_ms, what, (ms[0], ms[7]), count);
        }
        if let Some(rows) = rows {
            let blocked = format!("fwd in blocks of {rows} output rows");
            compare(
                &mut blocked_ms,
                (&blocked, "the matrix whole"),
                (ms[0], ms[6]),
                count,
            );
        }
    }
    println!(
        "{model}_conv_fwd_ms={:.1} {model}_conv_dx_ms={:.1} {model}_conv_dw_ms={:.1} \
         {model}_conv_dw_other_layout_ms={:.1} dw_speedup={:.2}",
        total_ms[0],
        total_ms[1],
        total_ms[2],
        total_ms[3],
        total_ms[3] / total_ms[2]
    );
    println!(
        "{model}_fwd_dw_keeping_ms={:.1} {model}_fwd_dw_rebuilding_ms={:.1} keeping_speedup={:.2}",
        pair_ms[0],
        pair_ms[1],
        pair_ms[1] / pair_ms[0]
    );
    println!(
        "{model}_direct_fwd_ms={:.1} {model}_im2col_gemm_fwd_ms={:.1} direct_speedup={:.2}",
        direct_ms[0],
        direct_ms[1],
        direct_ms[1] / direct_ms[0].max(f64::MIN_POSITIVE)
    );
    println!(
        "{model}_row_blocked_fwd_ms={:.1} {model}_whole_fwd_ms={:.1} row_block_speedup={:.2}",
        blocked_ms[0],
        blocked_ms[1],
        blocked_ms[1] / blocked_ms[0].max(f64::MIN_POSITIVE)
    );
}
