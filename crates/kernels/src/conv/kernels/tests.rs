//! The kernels against the textbook convolution, bit for bit where the order is fixed.

use super::super::{backward::*, forward::*, gemm::*, im2col::*, shape::*};
use crate::buffer::Uninit;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The textbook definition, in f64:
/// `y[n, o, oy, ox] = Σ_{c, ky, kx} w[o, c, ky, kx] · x[n, c, oy·sh + ky - pt, ox·sw + kx - pl]`
/// with out-of-range input pixels read as zero.
fn direct(s: &ConvShape, x: &[f32], w: &[f32]) -> Vec<f64> {
    let (oh, ow) = (s.oh(), s.ow());
    let mut y = vec![0f64; s.n * s.co * oh * ow];
    for n in 0..s.n {
        for o in 0..s.co {
            for oy in 0..oh {
                for ox in 0..ow {
                    let mut acc = 0f64;
                    for c in 0..s.ci {
                        for ky in 0..s.kh {
                            for kx in 0..s.kw {
                                let iy = (oy * s.stride[0] + ky) as isize - s.pad[0] as isize;
                                let ix = (ox * s.stride[1] + kx) as isize - s.pad[2] as isize;
                                if iy < 0 || ix < 0 || iy >= s.h as isize || ix >= s.w as isize {
                                    continue;
                                }
                                let xv =
                                    x[((n * s.ci + c) * s.h + iy as usize) * s.w + ix as usize];
                                let wv = w[((o * s.ci + c) * s.kh + ky) * s.kw + kx];
                                acc += xv as f64 * wv as f64;
                            }
                        }
                    }
                    y[((n * s.co + o) * oh + oy) * ow + ox] = acc;
                }
            }
        }
    }
    y
}

fn random(len: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..len).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn dot(a: &[f32], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| *x as f64 * y).sum()
}

/// The shapes GarmNet uses (3x3 stride 1 and 2, 1x1 stride 1 and 2, the 7x7 stem, the
/// head's valid 3x3) plus odd sizes and asymmetric padding.
fn shapes() -> Vec<ConvShape> {
    let c = |n, ci, h, w, co, k: usize, stride: usize, pad: [usize; 4]| ConvShape {
        n,
        ci,
        h,
        w,
        co,
        kh: k,
        kw: k,
        stride: [stride, stride],
        pad,
    };
    vec![
        c(2, 3, 7, 7, 4, 3, 1, [1; 4]),
        c(3, 5, 8, 6, 2, 3, 2, [1; 4]),
        c(2, 4, 5, 5, 3, 1, 1, [0; 4]),
        c(2, 4, 9, 7, 6, 1, 2, [0; 4]),
        c(1, 3, 13, 11, 2, 7, 2, [3; 4]),
        c(2, 3, 6, 6, 5, 3, 1, [0; 4]),
        c(1, 2, 5, 6, 3, 3, 1, [0, 2, 1, 0]),
        c(9, 2, 4, 4, 3, 3, 1, [1; 4]),
        // Single images cut into blocks: P = 24·24 = 576 (two column ranges) and
        // co = 130 with P = 49 (two channel ranges); see `blocks_depend_on_the_shape`.
        c(1, 2, 24, 24, 3, 3, 1, [1; 4]),
        c(1, 3, 7, 7, 130, 3, 1, [1; 4]),
        ConvShape {
            kh: 3,
            kw: 1,
            stride: [2, 1],
            ..c(2, 2, 7, 5, 3, 1, 1, [1, 1, 0, 0])
        },
    ]
}

/// im2col by its definition: `col[(c·kh + ky)·kw + kx, oy·ow + ox] = x[c, oy·sh + ky -
/// pt, ox·sw + kx - pl]`, zero outside the image. The kernel must write exactly these
/// values (a copy, so bit for bit), strided or not, on one thread or spread over
/// channels.
#[test]
fn im2col_equals_its_definition_bit_for_bit() {
    let mut all = shapes();
    let strided = |h, w, k, stride: usize, pad| ConvShape {
        n: 1,
        ci: 2,
        h,
        w,
        co: 1,
        kh: k,
        kw: k,
        stride: [stride, stride],
        pad,
    };
    // Stride 3, widths that are and are not multiples of the stride, and a pad larger
    // than a phase.
    all.push(strided(10, 9, 3, 3, [1; 4]));
    all.push(strided(11, 13, 5, 3, [2, 0, 4, 1]));
    all.push(strided(16, 16, 7, 2, [3; 4]));
    // Stride 1 with `ow = w` (the one-copy path): a 1x1 image under a 3x3 kernel, taps
    // two columns off the row, a 2-wide kernel padded on one side, and pads that shift
    // the rows (whole rows of zeros above or below).
    all.push(strided(1, 1, 3, 1, [1; 4]));
    all.push(strided(6, 5, 5, 1, [2; 4]));
    all.push(strided(4, 3, 5, 1, [2; 4]));
    all.push(strided(5, 4, 3, 1, [2, 0, 1, 1]));
    all.push(strided(5, 4, 3, 1, [0, 2, 1, 1]));
    all.push(ConvShape {
        kw: 2,
        ..strided(3, 6, 3, 1, [1, 1, 1, 0])
    });
    all.push(strided(2, 3, 5, 1, [4, 0, 2, 2]));
    for s in all {
        let x: Vec<f32> = (0..s.n * s.x_len()).map(|i| i as f32 + 0.5).collect();
        let (oh, ow, kk) = (s.oh(), s.ow(), s.kh * s.kw);
        let x_img = &x[..s.x_len()];
        let mut expect = vec![0f32; s.ci * kk * oh * ow];
        for c in 0..s.ci {
            for ky in 0..s.kh {
                for kx in 0..s.kw {
                    for oy in 0..oh {
                        for ox in 0..ow {
                            let iy = (oy * s.stride[0] + ky) as isize - s.pad[0] as isize;
                            let ix = (ox * s.stride[1] + kx) as isize - s.pad[2] as isize;
                            let inside =
                                (0..s.h as isize).contains(&iy) && (0..s.w as isize).contains(&ix);
                            expect[((c * s.kh + ky) * s.kw + kx) * oh * ow + oy * ow + ox] =
                                if inside {
                                    x_img[(c * s.h + iy as usize) * s.w + ix as usize]
                                } else {
                                    0.0
                                };
                        }
                    }
                }
            }
        }
        for parallel in [false, true] {
            let mut col = vec![f32::NAN; expect.len()];
            im2col(&s, x_img, &mut col, parallel);
            let same = col
                .iter()
                .zip(&expect)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{s:?} parallel={parallel}");
        }
    }
}

#[test]
fn forward_matches_the_direct_definition() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for s in shapes() {
        assert!(s.is_valid());
        let x = random(s.n * s.x_len(), &mut rng);
        let w = random(s.co * s.k(), &mut rng);
        let got = forward(&s, &x, &w);
        let want = direct(&s, &x, &w);
        assert_eq!(got.len(), want.len(), "{s:?}");
        for (g, w) in got.iter().zip(&want) {
            assert!((*g as f64 - w).abs() < 1e-4, "{s:?}: {g} vs {w}");
        }
    }
}

/// The gradients are checked by the adjoint identities of the linear map
/// `y = conv(x, w)`: for any `g`, `<g, conv(x, w)> = <dx(g), x> = <dw(g), w>`, where
/// `dx(g)` and `dw(g)` are the input and weight gradients of `<g, y>`. Both sides are
/// computed independently (the left one with the f64 direct convolution).
#[test]
fn blocks_depend_on_the_shape() {
    // conv1 at 224: P = 112² = 12544, 12544 / 8 = 1568 >= 256 columns per block.
    assert_eq!(Blocks::of(64, 12544), Blocks::Columns(8));
    // P = 784: 784 / 8 = 98 and 784 / 4 = 196 are under 256, 784 / 2 = 392 is not.
    assert_eq!(Blocks::of(128, 784), Blocks::Columns(2));
    // P = 49 is narrow: split the 512 channels, 512 / 8 = 64 per block.
    assert_eq!(Blocks::of(512, 49), Blocks::Channels(8));
    assert_eq!(Blocks::of(130, 49), Blocks::Channels(2));
    assert_eq!(Blocks::of(100, 100), Blocks::Channels(1));
    assert_eq!(Blocks::of(3, 576), Blocks::Columns(2));
}

#[test]
fn the_epilogue_adds_bias_and_residual_and_clamps() {
    // Reference: the direct f64 convolution, then y + b_o (+ r), then max(0, ·),
    // element by element. Shapes with n = 1 take the parallel im2col path.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for s in shapes() {
        let x = random(s.n * s.x_len(), &mut rng);
        let w = random(s.co * s.k(), &mut rng);
        let bias = random(s.co, &mut rng);
        let residual = random(s.n * s.y_len(), &mut rng);
        let conv = direct(&s, &x, &w);
        for (with_residual, relu) in [(false, false), (false, true), (true, true)] {
            let e = Epilogue {
                bias: &bias,
                residual: with_residual.then_some(residual.as_slice()),
                relu,
            };
            let got = forward_with(&s, &x, &w, &e);
            let mut clamped = 0;
            for (i, (g, c)) in got.iter().zip(&conv).enumerate() {
                let o = (i / s.p()) % s.co;
                let mut want = c + bias[o] as f64;
                if with_residual {
                    want += residual[i] as f64;
                }
                if relu && want < 0.0 {
                    want = 0.0;
                    clamped += 1;
                }
                assert!(
                    (*g as f64 - want).abs() < 1e-4,
                    "{s:?} {e:?}: {g} vs {want}"
                );
            }
            // Random signs: the clamp really happens.
            assert_eq!(relu, clamped > 0, "{s:?}");
        }
    }
}

#[test]
fn gradients_satisfy_the_adjoint_identities() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for s in shapes() {
        let x = random(s.n * s.x_len(), &mut rng);
        let w = random(s.co * s.k(), &mut rng);
        let g = random(s.n * s.y_len(), &mut rng);
        let y = direct(&s, &x, &w);
        let lhs = dot(&g, &y);
        let dx = backward_input(&s, &w, &g);
        let dw = backward_weight(&s, &x, &g);
        let x64: Vec<f64> = x.iter().map(|v| *v as f64).collect();
        let w64: Vec<f64> = w.iter().map(|v| *v as f64).collect();
        let via_x = dot(&dx, &x64);
        let via_w = dot(&dw, &w64);
        let tol = 1e-4 * (1.0 + lhs.abs());
        assert!((lhs - via_x).abs() < tol, "{s:?}: dx {via_x} vs {lhs}");
        assert!((lhs - via_w).abs() < tol, "{s:?}: dw {via_w} vs {lhs}");
    }
}

/// Element-wise: the weight gradient of `Σ y` at `w[o, c, ky, kx]` is the sum over
/// images and output pixels of the input pixel that tap reads; with an input of all ones
/// and no padding that is `n·oh·ow` for every tap (here 2·3·3 = 18).
#[test]
fn weight_gradient_of_a_sum_over_ones_counts_the_taps() {
    let s = ConvShape {
        n: 2,
        ci: 2,
        h: 5,
        w: 5,
        co: 3,
        kh: 3,
        kw: 3,
        stride: [1, 1],
        pad: [0; 4],
    };
    let x = vec![1f32; s.n * s.x_len()];
    let g = vec![1f32; s.n * s.y_len()];
    let dw = backward_weight(&s, &x, &g);
    assert!(dw.iter().all(|v| *v == 18.0), "{dw:?}");
    // And the input gradient of Σ y with all-ones weights counts, per input pixel, the
    // output pixels that read it times co·1: the centre pixel (2, 2) is read by all 9
    // output pixels, so 9·3 = 27; the corner (0, 0) by one, so 3.
    let w = vec![1f32; s.co * s.k()];
    let dx = backward_input(&s, &w, &g);
    assert_eq!(dx[2 * 5 + 2], 27.0);
    assert_eq!(dx[0], 3.0);
}

#[test]
fn every_pass_is_the_same_bits_on_one_and_three_threads() {
    // Single images (cut into blocks, im2col over channels) and a batch, all passes.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for s in shapes().into_iter().filter(|s| s.n == 1 || s.n == 9) {
        let x = random(s.n * s.x_len(), &mut rng);
        let w = random(s.co * s.k(), &mut rng);
        let g = random(s.n * s.y_len(), &mut rng);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    [
                        forward(&s, &x, &w),
                        backward_input(&s, &w, &g),
                        backward_weight(&s, &x, &g),
                    ]
                })
        };
        let (one, three) = (run(1), run(3));
        for (a, b) in one.iter().zip(&three) {
            assert!(
                a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{s:?}"
            );
        }
    }
}

/// The quick profile's convolutions at its batch of 16 (ResNet-18 shape at width 16,
/// 128 px, the detector on conv3_x): the shapes behind the committed `runs/quick`.
fn quick_shapes() -> Vec<ConvShape> {
    let c = |ci, side, co, k, stride| ConvShape::square(16, ci, side, co, k, stride);
    vec![
        c(3, 128, 16, 7, 2),
        c(16, 32, 16, 3, 1),
        c(16, 32, 32, 3, 2),
        c(16, 32, 32, 1, 2),
        c(32, 16, 32, 3, 1),
        c(32, 16, 64, 3, 2),
        c(32, 16, 64, 1, 2),
        c(64, 8, 64, 3, 1),
        c(64, 8, 128, 3, 2),
        c(64, 8, 128, 1, 2),
        c(128, 4, 128, 3, 1),
        c(32, 16, 64, 3, 1),
        c(64, 14, 28, 1, 1),
        c(64, 14, 2, 1, 1),
    ]
}

/// The two operand orders of the weight gradient sum each element over the same
/// positions in the same gemm blocks, so they must agree bit for bit: the choice
/// between them is a matter of speed and leaves every training curve as it was.
#[test]
fn both_weight_gradient_layouts_give_the_same_bits() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let all: Vec<ConvShape> = shapes().into_iter().chain(quick_shapes()).collect();
    let chosen: Vec<WeightGradLayout> = all.iter().map(WeightGradLayout::for_shape).collect();
    // Both orders are in use: the stem takes the transposed one, layer4 the other.
    let quick = &chosen[shapes().len()..];
    assert_eq!(quick[0], WeightGradLayout::KByCo);
    assert_eq!(quick[10], WeightGradLayout::CoByK);
    for s in &all {
        let x = random(s.n * s.x_len(), &mut rng);
        let g = random(s.n * s.y_len(), &mut rng);
        let a = backward_weight_in(s, &x, &g, WeightGradLayout::CoByK);
        let b = backward_weight_in(s, &x, &g, WeightGradLayout::KByCo);
        assert_eq!(a.len(), b.len());
        assert!(
            a.iter().zip(&b).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{s:?}"
        );
    }
}

/// Row blocks change where each output column is multiplied, not how it is summed.
/// Every shape of the test set and of the quick model, forced into blocks of 1, 2 and
/// 3 output rows, and the layers that the default cuts (the quick stem; ResNet-18's
/// stem, its 56 px 3x3 with `K = 576 > 512`, and a stride-2 3x3, all at 224 px, one
/// and two images): the forward pass with and without kept matrices, on one and three
/// threads, is the same bits as the whole-matrix product, and the kept matrices are
/// im2col's.
#[test]
fn row_blocks_give_the_same_bits_as_the_whole_product() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let large = |n| {
        [
            ConvShape::square(n, 3, 224, 64, 7, 2),
            ConvShape::square(n, 64, 56, 64, 3, 1),
            ConvShape::square(n, 128, 56, 128, 3, 2),
        ]
    };
    let quick = quick_shapes();
    assert_eq!(forward_block_rows(&quick[0]), Some(7), "the quick stem");
    assert_eq!(forward_block_rows(&quick[1]), None, "quick layer1: 590 KB");
    let mut cases: Vec<(ConvShape, usize)> = Vec::new();
    for s in shapes()
        .into_iter()
        .chain(quick)
        .filter(|s| !s.is_pointwise())
    {
        for rows in [1, 2, 3].into_iter().filter(|r| *r < s.oh()) {
            cases.push((s, rows));
        }
    }
    for s in large(1).into_iter().chain(large(2)) {
        let rows = forward_block_rows(&s).expect("a matrix over 1 MiB is cut");
        assert!(rows * s.ow() >= ROW_BLOCK_MIN_COLUMNS, "{s:?}");
        cases.push((s, rows));
    }
    let same = |a: &[f32], b: &[f32]| {
        a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
    };
    for (s, rows) in cases {
        let x = random(s.n * s.x_len(), &mut rng);
        let w = random(s.co * s.k(), &mut rng);
        let whole = forward_into(&s, &x, &w, None, None, None);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let (plain, (kept_y, kept)) = pool.install(|| {
                let plain = forward_into(&s, &x, &w, None, None, Some(rows));
                let mut cols = Uninit::new(s.n * s.col_len());
                let y = forward_into(&s, &x, &w, None, Some(cols.as_mut_slice()), Some(rows));
                // SAFETY: im2col wrote every element of each image's matrix.
                (plain, (y, unsafe { cols.assume_init() }))
            });
            let case = format!("{s:?}, {rows} rows, {threads} threads");
            assert!(same(&plain, &whole), "{case}");
            assert!(same(&kept_y, &whole), "kept, {case}");
            let mut col = vec![f32::NAN; s.col_len()];
            for img in 0..s.n {
                im2col(
                    &s,
                    &x[img * s.x_len()..(img + 1) * s.x_len()],
                    &mut col,
                    false,
                );
                let slot = &kept[img * s.col_len()..(img + 1) * s.col_len()];
                assert!(same(slot, &col), "kept matrix of image {img}, {case}");
            }
        }
    }
}

/// The forward pass that keeps its im2col matrices writes the same output bits as the
/// plain one, keeps exactly im2col of each image (a copy, so bit for bit), and the
/// weight gradient read from them equals the one that builds them again, in both
/// operand orders: reusing the matrices changes no training curve. Every shape of the
/// test set and of the quick model that builds a matrix (1x1 stride-1 ones do not).
#[test]
fn kept_im2col_matrices_give_the_same_bits() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let all: Vec<ConvShape> = shapes().into_iter().chain(quick_shapes()).collect();
    let building: Vec<&ConvShape> = all.iter().filter(|s| !s.is_pointwise()).collect();
    assert!(
        building.len() >= 20,
        "{} shapes build a matrix",
        building.len()
    );
    let same = |a: &[f32], b: &[f32]| {
        a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
    };
    for s in building {
        let x = random(s.n * s.x_len(), &mut rng);
        let w = random(s.co * s.k(), &mut rng);
        let g = random(s.n * s.y_len(), &mut rng);
        let (y, cols) = forward_keeping_cols(s, &x, &w);
        assert!(same(&y, &forward(s, &x, &w)), "output, {s:?}");
        assert_eq!(cols.len(), s.n * s.col_len());
        for img in 0..s.n {
            let mut col = vec![f32::NAN; s.col_len()];
            im2col(
                s,
                &x[img * s.x_len()..(img + 1) * s.x_len()],
                &mut col,
                false,
            );
            let kept = &cols[img * s.col_len()..(img + 1) * s.col_len()];
            assert!(same(kept, &col), "image {img}, {s:?}");
        }
        for layout in [WeightGradLayout::CoByK, WeightGradLayout::KByCo] {
            let rebuilt = backward_weight_in(s, &x, &g, layout);
            let reused = backward_weight_from_cols_in(s, &cols, &g, layout);
            assert!(same(&reused, &rebuilt), "weight grad {layout:?}, {s:?}");
        }
    }
}

#[test]
fn weight_gradient_is_the_same_bits_on_one_and_two_threads() {
    let s = ConvShape {
        n: 11,
        ci: 6,
        h: 9,
        w: 9,
        co: 7,
        kh: 3,
        kw: 3,
        stride: [1, 1],
        pad: [1; 4],
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let x = random(s.n * s.x_len(), &mut rng);
    let g = random(s.n * s.y_len(), &mut rng);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| backward_weight(&s, &x, &g))
    };
    let one = run(1);
    let two = run(2);
    assert!(
        one.iter()
            .zip(&two)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

#[test]
fn valid_range_brackets_exactly_the_in_bounds_columns() {
    for out in 1..6 {
        for s in 1..4 {
            for k_off in 0..4 {
                for pad in 0..3 {
                    for w in 1..8 {
                        let (lo, hi) = valid_range(out, s, k_off, pad, w);
                        for ox in 0..out {
                            let ix = (ox * s + k_off) as isize - pad as isize;
                            let inside = ix >= 0 && ix < w as isize;
                            assert_eq!(
                                inside,
                                ox >= lo && ox < hi,
                                "out {out} s {s} k {k_off} pad {pad} w {w} ox {ox}"
                            );
                        }
                    }
                }
            }
        }
    }
}
