//! CPU batch-norm kernels (training mode) on plain `f32` slices in NCHW layout, parallel
//! over channels and planes.
//!
//! burn-flex runs batch norm as a chain of single-threaded element-wise operations with
//! transposing copies between them; here the forward pass is two reads and one write, the
//! backward pass two reads and one write, on all cores.
//!
//! ```text
//! forward   mean_c = Σ x / M,  var_c = Σ (x - mean_c)² / M        (biased, M = n·h·w)
//!           y = γ_c · (x - mean_c) / sqrt(var_c + ε) + β_c
//! backward  x̂ = (x - mean_c) / sqrt(var_c + ε)
//!           dβ_c = Σ dy,  dγ_c = Σ dy·x̂
//!           dx = γ_c / sqrt(var_c + ε) · (dy - dβ_c / M - x̂ · dγ_c / M)
//! ```
//!
//! Per-channel sums run in f64 in a fixed order, so results do not depend on the thread
//! count.

use std::mem::MaybeUninit;

use crate::buffer::Uninit;
use crate::{par, simd};

/// `[n, c, plane]` extents of an NCHW tensor (`plane = h·w`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NormShape {
    /// Batch size.
    pub n: usize,
    /// Channels.
    pub c: usize,
    /// Pixels per channel and image.
    pub plane: usize,
}

impl NormShape {
    fn len(&self) -> usize {
        self.n * self.c * self.plane
    }

    fn count(&self) -> f64 {
        (self.n * self.plane) as f64
    }

    fn planes<'a>(&self, data: &'a [f32], channel: usize) -> impl Iterator<Item = &'a [f32]> {
        let (c, plane) = (self.c, self.plane);
        (0..self.n).map(move |img| &data[(img * c + channel) * plane..][..plane])
    }
}

/// The outputs of [`forward_train`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainForward {
    /// Normalised, scaled and shifted input, `[n, c, h, w]`.
    pub output: Vec<f32>,
    /// Batch mean per channel, `[c]`.
    pub mean: Vec<f32>,
    /// Biased batch variance per channel, `[c]`.
    pub variance: Vec<f32>,
}

/// The outputs of [`backward_train`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrainBackward {
    /// Gradient of the input, `[n, c, h, w]`.
    pub x_grad: Vec<f32>,
    /// Gradient of γ, `[c]`.
    pub gamma_grad: Vec<f32>,
    /// Gradient of β, `[c]`.
    pub beta_grad: Vec<f32>,
}

/// Lanes of the f64 sums below: independent accumulators the compiler keeps in vector
/// registers, so a sum is not one long chain of dependent additions.
const LANES: usize = 16;

/// `Σ f(v)` over `values` in f64: element `i` goes to lane `i % LANES`, the lanes are
/// added in order at the end (a fixed order, whatever the thread count).
#[inline(always)]
fn lane_sum(values: &[f32], f: impl Fn(f32) -> f64) -> f64 {
    let mut acc = [0f64; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (a, v) in acc.iter_mut().zip(chunk) {
            *a += f(*v);
        }
    }
    for (a, v) in acc.iter_mut().zip(chunks.remainder()) {
        *a += f(*v);
    }
    acc.iter().sum()
}

/// `Σ f(a_i, b_i)` over two slices of the same length, lanes as in [`lane_sum`].
#[inline(always)]
fn lane_sum2(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> f64) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [0f64; LANES];
    let (mut ca, mut cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    for (xa, xb) in (&mut ca).zip(&mut cb) {
        for ((s, va), vb) in acc.iter_mut().zip(xa).zip(xb) {
            *s += f(*va, *vb);
        }
    }
    for ((s, va), vb) in acc.iter_mut().zip(ca.remainder()).zip(cb.remainder()) {
        *s += f(*va, *vb);
    }
    acc.iter().sum()
}

/// A new `[n, c, plane]` buffer whose plane `i` (channel `i % c`) is written by
/// `f(channel, i, plane_out)`, in parallel over planes.
fn per_plane(s: &NormShape, f: impl Fn(usize, usize, &mut [MaybeUninit<f32>]) + Sync) -> Vec<f32> {
    let mut out = Uninit::new(s.len());
    let plane = s.plane.max(1);
    // Planes are handed out a few at a time: a deep layer's are 16 floats.
    let planes_per_part = (PART_ELEMENTS / plane).max(1);
    par::for_each_part(
        [out.as_mut_slice()],
        [planes_per_part * plane],
        |part, [chunk]| {
            simd::widest(
                #[inline(always)]
                || {
                    for (j, out) in chunk.chunks_mut(plane).enumerate() {
                        let i = part * planes_per_part + j;
                        f(i % s.c, i, out);
                    }
                },
            )
        },
    );
    // SAFETY: `f` writes every element of its plane (each caller's loop zips the whole
    // plane with an input plane of the same length), and the planes cover the buffer.
    unsafe { out.assume_init() }
}

/// Elements of the output a task of [`per_plane`] writes at least (whole planes).
const PART_ELEMENTS: usize = 1 << 13;

/// `[f(0), …, f(c - 1)]`, the channels spread over the pool.
fn per_channel(c: usize, f: impl Fn(usize) -> (f64, f64) + Sync) -> Vec<(f64, f64)> {
    par::map(c, |ch| {
        simd::widest(
            #[inline(always)]
            || f(ch),
        )
    })
}

/// What the forward pass applies after the normalisation, in the same write.
#[derive(Debug, Clone, Copy, Default)]
pub struct Then<'a> {
    /// Added to the output, `[n, c, h, w]` (a residual connection).
    pub residual: Option<&'a [f32]>,
    /// Clamps the result at zero.
    pub relu: bool,
}

/// Batch statistics and the normalised output.
pub fn forward_train(
    s: &NormShape,
    x: &[f32],
    gamma: &[f32],
    beta: &[f32],
    epsilon: f64,
) -> TrainForward {
    forward_train_then(s, x, gamma, beta, epsilon, Then::default())
}

/// [`forward_train`] followed by `then`: `y = act(bn(x) [+ residual])`.
pub fn forward_train_then(
    s: &NormShape,
    x: &[f32],
    gamma: &[f32],
    beta: &[f32],
    epsilon: f64,
    then: Then<'_>,
) -> TrainForward {
    if let Some(r) = then.residual {
        assert_eq!(r.len(), s.len(), "batch norm: residual length");
    }
    assert_eq!(x.len(), s.len(), "batch norm: input length");
    assert_eq!(gamma.len(), s.c, "batch norm: gamma length");
    assert_eq!(beta.len(), s.c, "batch norm: beta length");
    let stats = per_channel(
        s.c,
        #[inline(always)]
        |ch| {
            let sum: f64 = s.planes(x, ch).map(|p| lane_sum(p, |v| v as f64)).sum();
            let mean = sum / s.count();
            let sq: f64 = s
                .planes(x, ch)
                .map(|p| lane_sum(p, |v| (v as f64 - mean).powi(2)))
                .sum();
            (mean, sq / s.count())
        },
    );
    let coeffs: Vec<(f32, f32)> = stats
        .iter()
        .zip(gamma.iter().zip(beta))
        .map(|((mean, var), (g, b))| {
            let scale = *g as f64 / (var + epsilon).sqrt();
            (scale as f32, (*b as f64 - mean * scale) as f32)
        })
        .collect();
    let output = per_plane(
        s,
        #[inline(always)]
        |ch, i, out| {
            let (scale, shift) = coeffs[ch];
            let xs = &x[i * s.plane..][..s.plane];
            match (then.residual, then.relu) {
                (None, false) => {
                    for (o, v) in out.iter_mut().zip(xs) {
                        o.write(v * scale + shift);
                    }
                }
                (None, true) => {
                    for (o, v) in out.iter_mut().zip(xs) {
                        o.write((v * scale + shift).max(0.0));
                    }
                }
                (Some(r), relu) => {
                    let rs = &r[i * s.plane..][..s.plane];
                    for ((o, v), r) in out.iter_mut().zip(xs).zip(rs) {
                        let y = v * scale + shift + r;
                        o.write(if relu { y.max(0.0) } else { y });
                    }
                }
            }
        },
    );
    TrainForward {
        output,
        mean: stats.iter().map(|(m, _)| *m as f32).collect(),
        variance: stats.iter().map(|(_, v)| *v as f32).collect(),
    }
}

/// The gradient through a ReLU from its output: `dy` where `output > 0`, else 0, in
/// parallel.
pub fn relu_backward(dy: &[f32], output: &[f32]) -> Vec<f32> {
    assert_eq!(dy.len(), output.len(), "relu grad: lengths");
    const SPAN: usize = 1 << 14;
    let mut out = Uninit::new(dy.len());
    par::for_each_part([out.as_mut_slice()], [SPAN], |i, [chunk]| {
        let at = i * SPAN;
        let (g, y) = (&dy[at..at + chunk.len()], &output[at..at + chunk.len()]);
        for ((o, g), y) in chunk.iter_mut().zip(g).zip(y) {
            o.write(if *y > 0.0 { *g } else { 0.0 });
        }
    });
    // SAFETY: the chunks cover the buffer and each element was written.
    unsafe { out.assume_init() }
}

/// `Σ f(a_i, b_i, c_i)` over three slices of the same length, lanes as in [`lane_sum`].
#[inline(always)]
fn lane_sum3(a: &[f32], b: &[f32], c: &[f32], f: impl Fn(f32, f32, f32) -> f64) -> f64 {
    debug_assert!(a.len() == b.len() && b.len() == c.len());
    let mut acc = [0f64; LANES];
    let (mut ca, mut cb, mut cc) = (
        a.chunks_exact(LANES),
        b.chunks_exact(LANES),
        c.chunks_exact(LANES),
    );
    for ((xa, xb), xc) in (&mut ca).zip(&mut cb).zip(&mut cc) {
        for (((s, va), vb), vc) in acc.iter_mut().zip(xa).zip(xb).zip(xc) {
            *s += f(*va, *vb, *vc);
        }
    }
    let rest = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .zip(cc.remainder());
    for (s, ((va, vb), vc)) in acc.iter_mut().zip(rest) {
        *s += f(*va, *vb, *vc);
    }
    acc.iter().sum()
}

/// Gradients of [`forward_train`] given the output gradient `dy`; with `relu_output` (the
/// kept output of `relu(bn(x))`), the gradients of that instead: the same bits as
/// [`relu_backward`] followed by the plain backward, without writing the masked gradient
/// out (the mask is applied where `dy` is read).
#[allow(clippy::too_many_arguments)]
pub fn backward_train(
    s: &NormShape,
    x: &[f32],
    gamma: &[f32],
    mean: &[f32],
    variance: &[f32],
    epsilon: f64,
    dy: &[f32],
    relu_output: Option<&[f32]>,
) -> TrainBackward {
    match relu_output {
        Some(output) => {
            assert_eq!(output.len(), s.len(), "batch norm grad: output length");
            backward_masked::<true>(s, x, gamma, mean, variance, epsilon, dy, output)
        }
        // The mask argument is never read without the ReLU; `dy` stands in for it.
        None => backward_masked::<false>(s, x, gamma, mean, variance, epsilon, dy, dy),
    }
}

/// The batch-norm backward on `g = dy` (`RELU = false`) or `g = dy` where `output > 0`,
/// else 0 (`RELU = true`).
#[allow(clippy::too_many_arguments)]
fn backward_masked<const RELU: bool>(
    s: &NormShape,
    x: &[f32],
    gamma: &[f32],
    mean: &[f32],
    variance: &[f32],
    epsilon: f64,
    dy: &[f32],
    output: &[f32],
) -> TrainBackward {
    assert_eq!(x.len(), s.len(), "batch norm grad: input length");
    assert_eq!(dy.len(), s.len(), "batch norm grad: output grad length");
    let masked = |g: f32, y: f32| if !RELU || y > 0.0 { g } else { 0.0 };
    let inv_std: Vec<f64> = variance
        .iter()
        .map(|v| 1.0 / (*v as f64 + epsilon).sqrt())
        .collect();
    let sums = per_channel(
        s.c,
        #[inline(always)]
        |ch| {
            let m = mean[ch] as f64;
            let mut sum_dy = 0f64;
            let mut sum_dy_xhat = 0f64;
            let planes = s
                .planes(x, ch)
                .zip(s.planes(dy, ch))
                .zip(s.planes(output, ch));
            for ((xp, gp), yp) in planes {
                if RELU {
                    sum_dy += lane_sum2(gp, yp, |g, y| masked(g, y) as f64);
                    sum_dy_xhat +=
                        lane_sum3(xp, gp, yp, |xv, g, y| masked(g, y) as f64 * (xv as f64 - m));
                } else {
                    sum_dy += lane_sum(gp, |g| g as f64);
                    sum_dy_xhat += lane_sum2(xp, gp, |xv, g| g as f64 * (xv as f64 - m));
                }
            }
            (sum_dy, sum_dy_xhat * inv_std[ch])
        },
    );
    // dx = a·dy + b·x + c per channel, with a = γ/σ, b = -a·dγ/(M σ), c = -a·dβ/M - b·mean.
    let coeffs: Vec<(f32, f32, f32)> = (0..s.c)
        .map(|ch| {
            let (sum_dy, sum_dy_xhat) = sums[ch];
            let a = gamma[ch] as f64 * inv_std[ch];
            let b = -a * sum_dy_xhat * inv_std[ch] / s.count();
            let c = -a * sum_dy / s.count() - b * mean[ch] as f64;
            (a as f32, b as f32, c as f32)
        })
        .collect();
    let x_grad = per_plane(
        s,
        #[inline(always)]
        |ch, i, out| {
            let (a, b, c) = coeffs[ch];
            let xs = &x[i * s.plane..][..s.plane];
            let gs = &dy[i * s.plane..][..s.plane];
            if RELU {
                let ys = &output[i * s.plane..][..s.plane];
                for (((o, xv), gv), yv) in out.iter_mut().zip(xs).zip(gs).zip(ys) {
                    o.write(a * masked(*gv, *yv) + b * xv + c);
                }
            } else {
                for ((o, xv), gv) in out.iter_mut().zip(xs).zip(gs) {
                    o.write(a * gv + b * xv + c);
                }
            }
        },
    );
    TrainBackward {
        x_grad,
        gamma_grad: sums.iter().map(|(_, g)| *g as f32).collect(),
        beta_grad: sums.iter().map(|(b, _)| *b as f32).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn residual_and_relu_follow_the_normalisation() {
        // One channel, x = [1, 2, 3, 6]: mean 3, biased variance (4 + 1 + 0 + 9) / 4 = 3.5;
        // with γ = 2, β = 1, ε = 0: y = 2 (x - 3) / sqrt(3.5) + 1
        //   = [-1.1381, -0.0690, 1, 4.2071]; + residual [0.5, -1, 0, 0] and ReLU:
        //   [0, 0, 1, 4.2071].
        let s = NormShape {
            n: 1,
            c: 1,
            plane: 4,
        };
        let x = [1.0, 2.0, 3.0, 6.0];
        let then = Then {
            residual: Some(&[0.5, -1.0, 0.0, 0.0]),
            relu: true,
        };
        let r = forward_train_then(&s, &x, &[2.0], &[1.0], 0.0, then);
        let want = [0.0, 0.0, 1.0, 4.207_135_6];
        for (g, w) in r.output.iter().zip(want) {
            assert!((g - w).abs() < 1e-5, "{:?}", r.output);
        }
        let relu_only = forward_train_then(
            &s,
            &x,
            &[2.0],
            &[1.0],
            0.0,
            Then {
                residual: None,
                relu: true,
            },
        );
        assert_eq!(relu_only.output[0], 0.0);
        assert!((relu_only.output[2] - 1.0).abs() < 1e-6);
        // The mask comes from the output: zero where it is zero.
        assert_eq!(
            relu_backward(&[1.0, 2.0, 3.0, 4.0], &r.output),
            [0.0, 0.0, 3.0, 4.0]
        );
    }

    #[test]
    fn lane_sums_add_every_element_once() {
        // 0 + 1 + ... + 36 = 36·37/2 = 666 (37 elements: two full lanes of 16 and 5 left);
        // Σ i·(i+1) = Σ i² + Σ i = 36·37·73/6 + 666 = 16206 + 666 = 16872.
        let a: Vec<f32> = (0..37).map(|i| i as f32).collect();
        let b: Vec<f32> = (1..38).map(|i| i as f32).collect();
        assert_eq!(lane_sum(&a, |v| v as f64), 666.0);
        assert_eq!(lane_sum2(&a, &b, |x, y| x as f64 * y as f64), 16872.0);
        assert_eq!(lane_sum(&[], |v| v as f64), 0.0);
    }

    /// The fused ReLU backward reads the mask where it reads `dy`; it must give exactly
    /// the bits of the two passes it replaces (mask written out, then the plain backward),
    /// on planes whose lengths leave a remainder after the 16 lanes (7·5 = 35 pixels).
    #[test]
    fn fused_relu_backward_gives_the_bits_of_mask_then_backward() {
        let s = NormShape {
            n: 3,
            c: 4,
            plane: 35,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let x = random(s.len(), &mut rng);
        let (gamma, beta) = (random(s.c, &mut rng), random(s.c, &mut rng));
        let dy = random(s.len(), &mut rng);
        let fwd = forward_train_then(
            &s,
            &x,
            &gamma,
            &beta,
            1e-5,
            Then {
                residual: None,
                relu: true,
            },
        );
        // About half the outputs are clamped: the mask is really exercised.
        let zeros = fwd.output.iter().filter(|v| **v == 0.0).count();
        assert!(zeros > s.len() / 4 && zeros < 3 * s.len() / 4, "{zeros}");
        let masked = relu_backward(&dy, &fwd.output);
        let two_pass = backward_train(
            &s,
            &x,
            &gamma,
            &fwd.mean,
            &fwd.variance,
            1e-5,
            &masked,
            None,
        );
        let fused = backward_train(
            &s,
            &x,
            &gamma,
            &fwd.mean,
            &fwd.variance,
            1e-5,
            &dy,
            Some(&fwd.output),
        );
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fused.x_grad), bits(&two_pass.x_grad));
        assert_eq!(bits(&fused.gamma_grad), bits(&two_pass.gamma_grad));
        assert_eq!(bits(&fused.beta_grad), bits(&two_pass.beta_grad));
        // And the unmasked gradient gives another answer.
        let unmasked = backward_train(&s, &x, &gamma, &fwd.mean, &fwd.variance, 1e-5, &dy, None);
        assert_ne!(bits(&fused.x_grad), bits(&unmasked.x_grad));
    }

    #[test]
    fn lane_sum3_adds_every_element_once() {
        // Σ_{i<37} i·1·2 = 2·666 = 1332 (two full lanes of 16 and a remainder of 5).
        let a: Vec<f32> = (0..37).map(|i| i as f32).collect();
        let (ones, twos) = (vec![1.0; 37], vec![2.0; 37]);
        assert_eq!(
            lane_sum3(&a, &ones, &twos, |x, y, z| (x * y * z) as f64),
            1332.0
        );
    }

    fn random(len: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..len).map(|_| rng.random_range(-2.0..2.0)).collect()
    }

    /// Hand-computed: one channel holding 1, 2, 3, 4 (n = 2 images of 2 pixels): mean 2.5,
    /// biased variance (2.25 + 0.25 + 0.25 + 2.25) / 4 = 1.25; with γ = 2, β = 1 and ε = 0
    /// the first output is 2·(1 - 2.5)/sqrt(1.25) + 1 = 1 - 3/1.1180 = -1.6833.
    #[test]
    fn forward_matches_a_hand_computed_channel() {
        let s = NormShape {
            n: 2,
            c: 1,
            plane: 2,
        };
        let r = forward_train(&s, &[1.0, 2.0, 3.0, 4.0], &[2.0], &[1.0], 0.0);
        assert!((r.mean[0] - 2.5).abs() < 1e-6);
        assert!((r.variance[0] - 1.25).abs() < 1e-6);
        let want = 1.0 - 3.0 / 1.25f32.sqrt();
        assert!(
            (r.output[0] - want).abs() < 1e-5,
            "{} vs {want}",
            r.output[0]
        );
        // The output has mean β and variance γ² (ε = 0).
        let m: f32 = r.output.iter().sum::<f32>() / 4.0;
        let v: f32 = r.output.iter().map(|o| (o - m).powi(2)).sum::<f32>() / 4.0;
        assert!((m - 1.0).abs() < 1e-5 && (v - 4.0).abs() < 1e-4, "{m} {v}");
    }

    /// The backward pass against central finite differences of the scalar
    /// `L = Σ g ⊙ forward(x, γ, β)` for a fixed random `g`, computed in f64 by perturbing
    /// each input in turn (an independent derivation of the same gradient).
    #[test]
    fn backward_matches_finite_differences() {
        let s = NormShape {
            n: 3,
            c: 2,
            plane: 4,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x = random(s.len(), &mut rng);
        let gamma = vec![1.5f32, -0.7];
        let beta = vec![0.3f32, 0.1];
        let g = random(s.len(), &mut rng);
        let eps = 1e-5;
        let loss = |x: &[f32], gamma: &[f32], beta: &[f32]| -> f64 {
            let r = forward_train(&s, x, gamma, beta, eps);
            r.output
                .iter()
                .zip(&g)
                .map(|(o, gv)| *o as f64 * *gv as f64)
                .sum()
        };
        let fwd = forward_train(&s, &x, &gamma, &beta, eps);
        let grads = backward_train(&s, &x, &gamma, &fwd.mean, &fwd.variance, eps, &g, None);
        let h = 1e-2f32;
        let numeric = |f: &dyn Fn(f32) -> f64| (f(h) - f(-h)) / (2.0 * h as f64);
        for i in 0..x.len() {
            let d = numeric(&|dh| {
                let mut xp = x.clone();
                xp[i] += dh;
                loss(&xp, &gamma, &beta)
            });
            assert!(
                (d - grads.x_grad[i] as f64).abs() < 2e-3,
                "dx[{i}] {d} vs {}",
                grads.x_grad[i]
            );
        }
        for ch in 0..s.c {
            let dg = numeric(&|dh| {
                let mut gp = gamma.clone();
                gp[ch] += dh;
                loss(&x, &gp, &beta)
            });
            let db = numeric(&|dh| {
                let mut bp = beta.clone();
                bp[ch] += dh;
                loss(&x, &gamma, &bp)
            });
            assert!(
                (dg - grads.gamma_grad[ch] as f64).abs() < 2e-3,
                "dgamma {dg}"
            );
            assert!((db - grads.beta_grad[ch] as f64).abs() < 2e-3, "dbeta {db}");
        }
    }
}
