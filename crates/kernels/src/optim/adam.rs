//! Adam's update of one parameter tensor as one parallel pass on plain `f32` slices,
//! with burn's arithmetic operation by operation, so that the bits are burn's.
//!
//! burn's `Adam` runs about a dozen element-wise tensor operations per parameter and
//! step, each a full pass over the tensor; here each element is read once from the
//! parameter, its gradient and the two moments, and the three results are written once.

use super::map3;

/// The scalars of one Adam step, computed as burn's `Adam` computes them (in `f32`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamStep {
    /// Decay of the first moment.
    pub beta_1: f32,
    /// Decay of the second moment.
    pub beta_2: f32,
    /// `sqrt(1 - beta_2^t) / (1 - beta_1^t)`, both bias corrections in one factor.
    pub combined_factor: f32,
    /// `epsilon · sqrt(1 - beta_2^t)`, the epsilon scaled as burn adds it.
    pub epsilon_scaled: f32,
    /// The learning rate, rounded to `f32` as burn's `mul_scalar` does.
    pub learning_rate: f32,
}

impl AdamStep {
    /// The scalars of step `time` (1 for the first step).
    pub fn new(beta_1: f32, beta_2: f32, epsilon: f32, time: usize, learning_rate: f64) -> Self {
        let t = i32::try_from(time).unwrap_or(i32::MAX);
        let bias_correction2_sqrt = (1.0 - beta_2.powi(t)).sqrt();
        Self {
            beta_1,
            beta_2,
            combined_factor: bias_correction2_sqrt / (1.0 - beta_1.powi(t)),
            epsilon_scaled: epsilon * bias_correction2_sqrt,
            learning_rate: learning_rate as f32,
        }
    }
}

/// The updated parameter and moments, `[len]` each.
#[derive(Debug, Clone, PartialEq)]
pub struct AdamUpdate {
    /// `param - lr · m̂ / (sqrt(v̂) + ε)`.
    pub param: Vec<f32>,
    /// The first moment `m`.
    pub moment_1: Vec<f32>,
    /// The second moment `v`.
    pub moment_2: Vec<f32>,
}

/// One Adam step of `param` with gradient `grad`; `moments` are `(m, v)` from the step
/// before, `None` on the first step. Per element, in burn's order of operations:
///
/// ```text
/// m' = m·β₁ + g·(1 - β₁)            (first step: g·(1 - β₁))
/// v' = v·β₂ + (g·g)·(1 - β₂)        (first step: (g·g)·(1 - β₂))
/// p' = p - ((m'·c) / (sqrt(v') + ε')) · lr
/// ```
///
/// with `c` = [`AdamStep::combined_factor`] and `ε'` = [`AdamStep::epsilon_scaled`].
///
/// # Panics
///
/// When the lengths differ.
pub fn adam_step(
    step: &AdamStep,
    param: &[f32],
    grad: &[f32],
    moments: Option<(&[f32], &[f32])>,
) -> AdamUpdate {
    let len = param.len();
    assert_eq!(grad.len(), len, "adam: gradient length");
    if let Some((m, v)) = moments {
        assert_eq!((m.len(), v.len()), (len, len), "adam: moment lengths");
    }
    let s = *step;
    let (f1, f2) = (1.0 - s.beta_1, 1.0 - s.beta_2);
    let update = move |p: f32, m: f32, v: f32| {
        let update = (m * s.combined_factor) / (v.sqrt() + s.epsilon_scaled);
        (p - update * s.learning_rate, m, v)
    };
    let [param, moment_1, moment_2] = match moments {
        Some((m, v)) => map3([param, grad, m, v], |[p, g, m, v]| {
            update(p, m * s.beta_1 + g * f1, v * s.beta_2 + (g * g) * f2)
        }),
        None => map3([param, grad], |[p, g]| update(p, g * f1, (g * g) * f2)),
    };
    AdamUpdate {
        param,
        moment_1,
        moment_2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::SPAN;

    /// One element by hand, first and second step, β₁ = 0.5, β₂ = 0.75, ε = 0, lr = 0.5
    /// (every intermediate is exact in binary):
    /// step 1, g = 2: m = 2·0.5 = 1, v = 4·0.25 = 1, c = sqrt(1 - 0.75) / (1 - 0.5) = 1,
    /// p = 3 - (1·1 / 1)·0.5 = 2.5.
    /// step 2, g = -2: m = 1·0.5 - 1 = -0.5, v = 0.75 + 1 = 1.75,
    /// c = sqrt(1 - 0.5625) / (1 - 0.25) = 0.661437... / 0.75, p = 2.5 + c·0.5 / sqrt(1.75)·0.5.
    #[test]
    fn two_steps_match_the_hand_computed_update() {
        let s1 = AdamStep::new(0.5, 0.75, 0.0, 1, 0.5);
        assert_eq!((s1.combined_factor, s1.epsilon_scaled), (1.0, 0.0));
        let u1 = adam_step(&s1, &[3.0], &[2.0], None);
        assert_eq!(
            (u1.param[0], u1.moment_1[0], u1.moment_2[0]),
            (2.5, 1.0, 1.0)
        );
        let s2 = AdamStep::new(0.5, 0.75, 0.0, 2, 0.5);
        let u2 = adam_step(&s2, &u1.param, &[-2.0], Some((&u1.moment_1, &u1.moment_2)));
        assert_eq!((u2.moment_1[0], u2.moment_2[0]), (-0.5, 1.75));
        let c = 0.4375f64.sqrt() / 0.75;
        let expected = 2.5 + c * 0.5 / 1.75f64.sqrt() * 0.5;
        assert!(
            (u2.param[0] as f64 - expected).abs() < 1e-6,
            "{}",
            u2.param[0]
        );
    }

    /// Lengths over several chunks and a ragged last one: every element is updated (none
    /// is left from another chunk), each by its own gradient.
    #[test]
    fn every_chunk_is_written() {
        let len = 2 * SPAN + 37;
        let param: Vec<f32> = (0..len).map(|i| i as f32).collect();
        let grad = vec![1.0; len];
        // First step with β₁ = 0.5, β₂ = 0.75, ε = 0, lr = 1: m = 0.5, v = 0.25, c = 1,
        // update = 0.5 / 0.5 = 1, so p' = p - 1.
        let u = adam_step(&AdamStep::new(0.5, 0.75, 0.0, 1, 1.0), &param, &grad, None);
        assert!(
            u.param
                .iter()
                .enumerate()
                .all(|(i, p)| *p == i as f32 - 1.0)
        );
        assert!(u.moment_1.iter().all(|m| *m == 0.5));
        assert!(u.moment_2.iter().all(|v| *v == 0.25));
    }
}
