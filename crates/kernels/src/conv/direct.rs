//! Direct forward convolution for stride-1 layers whose kernel volume `K = ci·kh·kw` is at
//! most 512: every output element is the fused multiply-add chain that im2col + gemm
//! computes for it, without building the im2col matrix or packing it.
//!
//! gemm computes output `(o, p)` of `W [co, K] · col [K, P]` as one register chain from
//! `+0`: `acc = fma(col[r, p], w[o, r], acc)` for `r = 0, 1, …, K - 1` (one `kc` block,
//! since `K <= 512`), then stores `1·acc`. This kernel runs the same chain, with
//! `col[r, p]` read from a zero-padded copy of the input (so the padding's zeros are
//! multiplied, not skipped), under the same flush-to-zero mode: the same bits
//! (`direct_forward_gives_the_bits_of_im2col_and_gemm`). It holds 8 output channels by
//! 3 output rows of 16 columns in 24 AVX-512 registers, reads 3 input vectors per kernel
//! tap and broadcasts 8 weights; with `K <= 512` all of a layer's weights stay in L1.
//!
//! It runs only where gemm would use AVX-512 too (so that both chains are hardware fused
//! multiply-adds with the same flush mode) and for `co` a multiple of 8; elsewhere the
//! forward keeps im2col + gemm. A portable copy with `f32::mul_add` (compiled with FMA)
//! checks the same chains on CPUs without AVX-512, in the tests.

use super::shape::ConvShape;

/// Output channels per register block (the weights broadcast at each tap).
const CO_BLOCK: usize = 8;

/// Output rows per register block (the input vectors loaded at each tap): with
/// [`CO_BLOCK`], 24 accumulators, and 11 loads per 24 multiply-adds.
const ROW_BLOCK: usize = 3;

/// Output columns per vector.
const LANES: usize = 16;

/// The largest kernel volume: gemm sums `K` in one block up to 512.
const MAX_K: usize = 512;

/// Whether [`forward_image`] computes `s` on this CPU (else: im2col + gemm).
pub fn applies(s: &ConvShape) -> bool {
    shape_fits(s) && has_avx512()
}

/// The shapes whose gemm product is one `kc` block of fused multiply-add chains per
/// element in the general micro-kernel path (not gemm's matrix-vector or dot-product
/// paths): stride 1, a kernel larger than 1x1 or padded (a 1x1 stride-1 convolution
/// multiplies its input directly), `3 <= K <= 512`, at least 2 output columns, and
/// whole blocks of [`CO_BLOCK`] output channels.
fn shape_fits(s: &ConvShape) -> bool {
    s.is_valid()
        && s.stride == [1, 1]
        && !s.is_pointwise()
        && (3..=MAX_K).contains(&s.k())
        && s.p() >= 2
        && s.co.is_multiple_of(CO_BLOCK)
}

#[cfg(target_arch = "x86_64")]
fn has_avx512() -> bool {
    std::is_x86_feature_detected!("avx512f")
}

#[cfg(not(target_arch = "x86_64"))]
fn has_avx512() -> bool {
    false
}

/// `weight [co, K]` as `[K, co]`: the 16 weights of a block at one tap side by side.
pub fn transpose_weight(s: &ConvShape, weight: &[f32]) -> Vec<f32> {
    let (k, co) = (s.k(), s.co);
    assert_eq!(weight.len(), co * k, "direct conv: weight length");
    let mut t = vec![0f32; k * co];
    for (o, row) in weight.chunks_exact(k).enumerate() {
        for (r, w) in row.iter().enumerate() {
            t[r * co + o] = *w;
        }
    }
    t
}

/// The zero-padded input planes of one image, `[ci, hp, wp]`, and `(hp, wp)`: `pad`
/// around each plane, `LANES` more zero columns on the right so that a vector load
/// starting at any output column stays inside its row, and `ROW_BLOCK - 1` more zero
/// rows at the bottom for a last block of rows that overhangs the output.
fn padded(s: &ConvShape, x_img: &[f32]) -> (Vec<f32>, usize, usize) {
    let [pt, pb, pl, pr] = s.pad;
    let (hp, wp) = (s.h + pt + pb + ROW_BLOCK - 1, s.w + pl + pr + LANES);
    let mut xp = vec![0f32; s.ci * hp * wp];
    for (c, plane) in x_img.chunks_exact(s.h * s.w).enumerate() {
        for (y, row) in plane.chunks_exact(s.w).enumerate() {
            let at = (c * hp + y + pt) * wp + pl;
            xp[at..at + s.w].copy_from_slice(row);
        }
    }
    (xp, hp, wp)
}

/// The forward product of one image, `y_img [co, P] = W · col(x_img)` (no bias), output
/// rows `rows` only (all of them for `0..oh`), with `weight_t` from [`transpose_weight`].
///
/// # Panics
///
/// When [`applies`] is false for `s`, or a length is wrong.
pub fn forward_image(
    s: &ConvShape,
    x_img: &[f32],
    weight_t: &[f32],
    y_img: &mut [f32],
    rows: std::ops::Range<usize>,
) {
    assert!(applies(s), "direct conv: shape {s:?} not supported here");
    run(s, x_img, weight_t, y_img, rows, Isa::Avx512);
}

/// Which copy of the inner loop runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Isa {
    Avx512,
    /// `f32::mul_add` compiled with FMA: the same chains, one element at a time.
    #[cfg_attr(not(test), allow(dead_code))]
    Portable,
}

fn run(
    s: &ConvShape,
    x_img: &[f32],
    weight_t: &[f32],
    y_img: &mut [f32],
    rows: std::ops::Range<usize>,
    isa: Isa,
) {
    assert!(shape_fits(s), "direct conv: shape {s:?} not supported");
    assert_eq!(x_img.len(), s.ci * s.h * s.w, "direct conv: input length");
    assert_eq!(weight_t.len(), s.k() * s.co, "direct conv: weight length");
    assert_eq!(y_img.len(), s.co * s.p(), "direct conv: output length");
    assert!(rows.end <= s.oh(), "direct conv: rows {rows:?}");
    let (xp, hp, wp) = padded(s, x_img);
    let geom = Geom {
        ci: s.ci,
        kh: s.kh,
        kw: s.kw,
        hp,
        wp,
        co: s.co,
        ow: s.ow(),
        p: s.p(),
    };
    super::flush::flushing_subnormals(|| {
        for oy in rows.clone().step_by(ROW_BLOCK) {
            let block_rows = (rows.end - oy).min(ROW_BLOCK);
            for ox0 in (0..geom.ow).step_by(LANES) {
                let lanes = (geom.ow - ox0).min(LANES);
                for o0 in (0..geom.co).step_by(CO_BLOCK) {
                    let at = Block {
                        oy,
                        rows: block_rows,
                        ox0,
                        lanes,
                        o0,
                    };
                    match isa {
                        #[cfg(target_arch = "x86_64")]
                        Isa::Avx512 => {
                            // SAFETY: `applies` checked AVX-512F; `block_avx512` reads
                            // `xp` and `weight_t` and writes `y_img` inside their bounds
                            // (asserted above and in `block_avx512`).
                            unsafe { block_avx512(&geom, &xp, weight_t, y_img, at) }
                        }
                        #[cfg(not(target_arch = "x86_64"))]
                        Isa::Avx512 => unreachable!("no AVX-512 off x86_64"),
                        Isa::Portable => {
                            // SAFETY: the tests call this only where FMA is detected.
                            unsafe { block_portable(&geom, &xp, weight_t, y_img, at) }
                        }
                    }
                }
            }
        }
    });
}

/// One register block: output rows `oy..oy + rows` (at most [`ROW_BLOCK`]), columns
/// `ox0..ox0 + lanes` (at most [`LANES`]) and channels `o0..o0 + CO_BLOCK`.
#[derive(Debug, Clone, Copy)]
struct Block {
    oy: usize,
    rows: usize,
    ox0: usize,
    lanes: usize,
    o0: usize,
}

/// What the inner loops need of the shape.
struct Geom {
    ci: usize,
    kh: usize,
    kw: usize,
    /// Padded plane height and row length.
    hp: usize,
    wp: usize,
    co: usize,
    ow: usize,
    p: usize,
}

/// One [`Block`] in AVX-512 registers: `ROW_BLOCK x CO_BLOCK` accumulators of 16 columns.
/// Rows past `b.rows` are computed from the padding's spare zero rows and not stored.
///
/// # Safety
///
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn block_avx512(g: &Geom, xp: &[f32], wt: &[f32], y: &mut [f32], b: Block) {
    use std::arch::x86_64::*;
    // The last tap's vector ends at ox0 + kw - 1 + 15 < wp (LANES spare columns), the last
    // row read is oy + ROW_BLOCK - 1 + kh - 1 < hp (ROW_BLOCK - 1 spare rows), and the
    // block's weights end at (K - 1)·co + o0 + CO_BLOCK.
    assert!(b.ox0 + g.kw - 1 + LANES <= g.wp && b.oy + ROW_BLOCK - 1 + g.kh <= g.hp);
    assert!(xp.len() >= g.ci * g.hp * g.wp && b.o0 + CO_BLOCK <= g.co);
    assert!(b.rows <= ROW_BLOCK && b.lanes <= LANES);
    let last = (b.o0 + CO_BLOCK - 1) * g.p + (b.oy + b.rows - 1) * g.ow + b.ox0 + b.lanes;
    assert!(b.rows > 0 && y.len() >= last);
    let mut acc = [[_mm512_setzero_ps(); CO_BLOCK]; ROW_BLOCK];
    let (xp, wt) = (xp.as_ptr(), wt.as_ptr());
    let mut r = 0;
    for c in 0..g.ci {
        for ky in 0..g.kh {
            // SAFETY: inside `xp` by the asserts above.
            let row = unsafe { xp.add((c * g.hp + b.oy + ky) * g.wp + b.ox0) };
            for kx in 0..g.kw {
                // SAFETY: as above; `r < K`, so the weights read lie inside `wt`.
                unsafe {
                    let w = wt.add(r * g.co + b.o0);
                    let v: [__m512; ROW_BLOCK] =
                        std::array::from_fn(|i| _mm512_loadu_ps(row.add(i * g.wp + kx)));
                    for j in 0..CO_BLOCK {
                        let wj = _mm512_set1_ps(*w.add(j));
                        for (acc, v) in acc.iter_mut().zip(&v) {
                            acc[j] = _mm512_fmadd_ps(*v, wj, acc[j]);
                        }
                    }
                }
                r += 1;
            }
        }
    }
    let mask: __mmask16 = if b.lanes == LANES {
        !0
    } else {
        (1u16 << b.lanes) - 1
    };
    for (i, acc) in acc.iter().enumerate().take(b.rows) {
        for (j, a) in acc.iter().enumerate() {
            // SAFETY: `lanes` elements from this offset lie inside `y` (asserted above).
            unsafe {
                let at = (b.o0 + j) * g.p + (b.oy + i) * g.ow + b.ox0;
                _mm512_mask_storeu_ps(y.as_mut_ptr().add(at), mask, *a);
            }
        }
    }
}

/// [`block_avx512`] one element at a time with `f32::mul_add`.
///
/// # Safety
///
/// The CPU must have FMA (so that `mul_add` is the hardware instruction, under the
/// current flush-to-zero mode).
#[cfg_attr(target_arch = "x86_64", target_feature(enable = "fma"))]
unsafe fn block_portable(g: &Geom, xp: &[f32], wt: &[f32], y: &mut [f32], b: Block) {
    for i in 0..b.rows {
        for j in 0..CO_BLOCK {
            for lane in 0..b.lanes {
                let mut acc = 0f32;
                let mut r = 0;
                for c in 0..g.ci {
                    for ky in 0..g.kh {
                        let row = (c * g.hp + b.oy + i + ky) * g.wp + b.ox0 + lane;
                        for kx in 0..g.kw {
                            acc = xp[row + kx].mul_add(wt[r * g.co + b.o0 + j], acc);
                            r += 1;
                        }
                    }
                }
                y[(b.o0 + j) * g.p + (b.oy + i) * g.ow + b.ox0 + lane] = acc;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::kernels::forward_in;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(len: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..len).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    /// The shapes: the quick model's stride-1 3x3 layers (layer1 at 32 px, layer2 at 16,
    /// the detector's unpadded 3x3 at 16 px, whose rows are 14 wide), a 5x5 with uneven
    /// padding, a 3-channel 1x1 with padding, and a layer whose `K` is exactly 512.
    fn shapes() -> Vec<ConvShape> {
        let mut detector = ConvShape::square(2, 32, 16, 64, 3, 1);
        detector.pad = [0; 4];
        let mut uneven = ConvShape::square(1, 3, 11, 16, 5, 1);
        uneven.pad = [2, 1, 0, 3];
        let mut padded_1x1 = ConvShape::square(2, 3, 5, 16, 1, 1);
        padded_1x1.pad = [1; 4];
        let mut k512 = ConvShape::square(1, 32, 6, 32, 4, 1);
        k512.pad = [1, 2, 2, 1];
        vec![
            ConvShape::square(2, 16, 32, 16, 3, 1),
            ConvShape::square(2, 32, 16, 32, 3, 1),
            detector,
            uneven,
            padded_1x1,
            k512,
        ]
    }

    /// Bit for bit the im2col + gemm forward, on every shape, in whichever copy this CPU
    /// runs (the AVX-512 kernel, and the portable chains wherever FMA exists).
    #[test]
    fn direct_forward_gives_the_bits_of_im2col_and_gemm() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut checked = 0;
        for s in shapes() {
            assert!(shape_fits(&s), "{s:?}");
            let x = random(s.n * s.ci * s.h * s.w, &mut rng);
            let w = random(s.co * s.k(), &mut rng);
            // `None`: the whole im2col matrix, gemm's product (never this module).
            let want = forward_in(&s, &x, &w, None);
            let wt = transpose_weight(&s, &w);
            let mut isas = vec![];
            if has_avx512() {
                isas.push(Isa::Avx512);
            }
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("fma") {
                isas.push(Isa::Portable);
            }
            for isa in isas {
                let mut got = vec![f32::NAN; want.len()];
                let (xl, yl) = (s.ci * s.h * s.w, s.co * s.p());
                for img in 0..s.n {
                    let y = &mut got[img * yl..(img + 1) * yl];
                    // In two row ranges, as a parallel caller would cut them.
                    let mid = s.oh() / 2;
                    run(&s, &x[img * xl..(img + 1) * xl], &wt, y, 0..mid, isa);
                    run(&s, &x[img * xl..(img + 1) * xl], &wt, y, mid..s.oh(), isa);
                }
                let same = got
                    .iter()
                    .zip(&want)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{isa:?} differs from im2col + gemm on {s:?}");
                checked += 1;
            }
        }
        if cfg!(target_arch = "x86_64") && std::is_x86_feature_detected!("fma") {
            assert!(checked >= shapes().len());
        }
    }

    /// Strided, 1x1 unpadded, too large a `K` and an odd channel count stay on gemm.
    #[test]
    fn other_shapes_are_left_to_gemm() {
        assert!(!shape_fits(&ConvShape::square(2, 16, 32, 32, 3, 2)));
        assert!(!shape_fits(&ConvShape::square(2, 16, 32, 32, 1, 1)));
        assert!(!shape_fits(&ConvShape::square(2, 64, 8, 64, 3, 1))); // K = 576
        assert!(!shape_fits(&ConvShape::square(2, 16, 32, 20, 3, 1)));
        assert!(shape_fits(&ConvShape::square(2, 16, 32, 16, 3, 1)));
    }
}
