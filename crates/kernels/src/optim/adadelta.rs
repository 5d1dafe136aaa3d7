//! Adadelta's update of one parameter tensor as one parallel pass on plain `f32` slices,
//! with the arithmetic of the model crate's tensor-operation Adadelta operation by
//! operation, so that the bits are the same.

use super::map3;

/// The scalars of one Adadelta step, rounded to `f32` as the tensor operations round them
/// (`mul_scalar(1.0 - rho)` computes `1 - rho` in `f64` first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdadeltaStep {
    /// `rho`, the decay of both running averages.
    pub rho: f32,
    /// `1 - rho`, computed in `f64`.
    pub one_minus_rho: f32,
    /// Added inside both square roots.
    pub epsilon: f32,
    /// The learning rate.
    pub learning_rate: f32,
}

impl AdadeltaStep {
    /// The scalars from the configuration's `f64` values.
    pub fn new(rho: f64, epsilon: f64, learning_rate: f64) -> Self {
        Self {
            rho: rho as f32,
            one_minus_rho: (1.0 - rho) as f32,
            epsilon: epsilon as f32,
            learning_rate: learning_rate as f32,
        }
    }
}

/// The updated parameter and running averages, `[len]` each.
#[derive(Debug, Clone, PartialEq)]
pub struct AdadeltaUpdate {
    /// `param - lr · delta`.
    pub param: Vec<f32>,
    /// Running mean of squared gradients, `v`.
    pub square_avg: Vec<f32>,
    /// Running mean of squared updates, `u`.
    pub acc_delta: Vec<f32>,
}

/// One Adadelta step of `param` with gradient `grad` and the running averages
/// `(v, u)` of the step before (zeros on the first step). Per element, in the order of
/// the tensor operations:
///
/// ```text
/// v' = v·ρ + (g·g)·(1 - ρ)
/// δ  = (sqrt(u + ε) / sqrt(v' + ε)) · g
/// u' = u·ρ + (δ·δ)·(1 - ρ)
/// p' = p - δ·lr
/// ```
///
/// # Panics
///
/// When the lengths differ.
pub fn adadelta_step(
    step: &AdadeltaStep,
    param: &[f32],
    grad: &[f32],
    square_avg: &[f32],
    acc_delta: &[f32],
) -> AdadeltaUpdate {
    let len = param.len();
    assert_eq!(
        (grad.len(), square_avg.len(), acc_delta.len()),
        (len, len, len),
        "adadelta: lengths"
    );
    let s = *step;
    let [param, square_avg, acc_delta] =
        map3([param, grad, square_avg, acc_delta], |[p, g, v, u]| {
            let v = v * s.rho + (g * g) * s.one_minus_rho;
            let delta = ((u + s.epsilon).sqrt() / (v + s.epsilon).sqrt()) * g;
            let u = u * s.rho + (delta * delta) * s.one_minus_rho;
            (p - delta * s.learning_rate, v, u)
        });
    AdadeltaUpdate {
        param,
        square_avg,
        acc_delta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One element by hand, ρ = 0.5, ε = 0 (every intermediate exact in binary) except the
    /// first step's δ, which is 0 because u = 0:
    /// step 1, g = 2: v = 0 + 4·0.5 = 2, δ = sqrt(0) / sqrt(2) · 2 = 0, u = 0, p = 3.
    /// With ε = 1 instead: v = 2, δ = sqrt(1) / sqrt(3) · 2, u = δ²·0.5 = 2/3, and with
    /// lr = 0.5, p = 3 - δ / 2 = 3 - 1/sqrt(3).
    #[test]
    fn one_step_matches_the_hand_computed_update() {
        let zero = [0.0];
        let u = adadelta_step(
            &AdadeltaStep::new(0.5, 0.0, 1.0),
            &[3.0],
            &[2.0],
            &zero,
            &zero,
        );
        assert_eq!(
            (u.param[0], u.square_avg[0], u.acc_delta[0]),
            (3.0, 2.0, 0.0)
        );
        let u = adadelta_step(
            &AdadeltaStep::new(0.5, 1.0, 0.5),
            &[3.0],
            &[2.0],
            &zero,
            &zero,
        );
        assert_eq!(u.square_avg[0], 2.0);
        let delta = 2.0 / 3f64.sqrt();
        assert!((u.acc_delta[0] as f64 - delta * delta * 0.5).abs() < 1e-6);
        assert!((u.param[0] as f64 - (3.0 - delta * 0.5)).abs() < 1e-6);
    }

    /// `1 - ρ` is taken in `f64` and then rounded, as `mul_scalar(1.0 - rho)` does: for
    /// ρ = 0.95 that is not `1 - (ρ as f32)` computed in `f32`.
    #[test]
    fn one_minus_rho_is_rounded_from_f64() {
        let s = AdadeltaStep::new(0.95, 1e-6, 1.0);
        assert_eq!(s.one_minus_rho, (1.0f64 - 0.95) as f32);
        assert_ne!(s.one_minus_rho, 1.0f32 - 0.95f32);
    }
}
