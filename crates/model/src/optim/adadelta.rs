//! Adadelta (Zeiler 2012), the optimizer of the paper (learning rate 1.0).
//!
//! Per parameter, with gradient `g`, decay `rho` and `epsilon`:
//!
//! ```text
//! v     <- rho * v + (1 - rho) * g^2                 (running mean of squared gradients)
//! delta <- sqrt(u + epsilon) / sqrt(v + epsilon) * g
//! u     <- rho * u + (1 - rho) * delta^2             (running mean of squared updates)
//! theta <- theta - lr * delta
//! ```
//!
//! This is PyTorch's `torch.optim.Adadelta` update. Defaults: `rho = 0.95` (Keras'
//! default, the original GarmNet code is Keras; PyTorch uses 0.9) and `epsilon = 1e-6`
//! (PyTorch's default; Keras uses 1e-7). The state (`v`, `u`) is a burn optimizer record,
//! so [`ModuleOptimizer::save`](burn::optim::ModuleOptimizer::save) checkpoints it.
//!
//! On the CPU the step is one fused parallel pass per parameter
//! (`garm_kernels::optim::adadelta`), the same bits as these formulas written as tensor
//! operations (tested against that form below).

use burn::optim::{ModuleOptimizer, Optimizer, RecordState, StateSink, StateSource};
use burn::prelude::*;
use garm_kernels::optim::{self, AdadeltaStep};

/// Adadelta hyperparameters.
#[derive(Config, Debug, PartialEq)]
pub struct AdadeltaConfig {
    /// Decay of both running averages.
    #[config(default = 0.95)]
    pub rho: f64,
    /// Added inside both square roots.
    #[config(default = 1e-6)]
    pub epsilon: f64,
}

/// The Adadelta optimizer of one parameter.
#[derive(Debug, Clone)]
pub struct Adadelta {
    rho: f64,
    epsilon: f64,
}

/// Running averages of one parameter.
#[derive(Clone)]
pub struct AdadeltaState<const D: usize> {
    /// Running mean of squared gradients, `v`.
    pub square_avg: Tensor<D>,
    /// Running mean of squared updates, `u`.
    pub acc_delta: Tensor<D>,
}

// burn's `#[derive(RecordState)]` only works inside burn-optim; the two leaves by hand.
impl<const D: usize> RecordState for AdadeltaState<D> {
    fn state_flatten(&self, prefix: &str, out: &mut StateSink) {
        out.push_tensor(prefix, "square_avg", self.square_avg.to_data());
        out.push_tensor(prefix, "acc_delta", self.acc_delta.to_data());
    }

    fn state_unflatten(prefix: &str, src: &mut StateSource, device: &Device) -> Option<Self> {
        let square_avg = src.take_tensor(prefix, "square_avg")?;
        let acc_delta = src.take_tensor(prefix, "acc_delta")?;
        Some(Self {
            square_avg: Tensor::from_data(square_avg, device),
            acc_delta: Tensor::from_data(acc_delta, device),
        })
    }
}

impl Optimizer for Adadelta {
    type State<const D: usize> = AdadeltaState<D>;

    fn step<const D: usize>(
        &self,
        lr: burn::optim::LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let (square_avg, acc_delta) = match state {
            Some(s) => (s.square_avg, s.acc_delta),
            None => (grad.zeros_like(), grad.zeros_like()),
        };
        let scalars = AdadeltaStep::new(self.rho, self.epsilon, lr);
        let (tensor, square_avg, acc_delta) =
            optim::adadelta(tensor, grad, square_avg, acc_delta, scalars);
        (
            tensor,
            Some(AdadeltaState {
                square_avg,
                acc_delta,
            }),
        )
    }

    fn to_device<const D: usize>(state: Self::State<D>, device: &Device) -> Self::State<D> {
        AdadeltaState {
            square_avg: state.square_avg.to_device(device),
            acc_delta: state.acc_delta.to_device(device),
        }
    }
}

impl AdadeltaConfig {
    /// The bare per-parameter optimizer.
    pub fn build(&self) -> Adadelta {
        Adadelta {
            rho: self.rho,
            epsilon: self.epsilon,
        }
    }

    /// A whole-module optimizer.
    pub fn init(&self) -> ModuleOptimizer {
        ModuleOptimizer::from(self.build())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::GradientsParams;

    /// A 1 -> 1 linear layer with weight `w` and bias 0, so that `loss = w * x` has
    /// gradient `x` with respect to the weight.
    fn scalar_layer(w: f32, device: &Device) -> Linear {
        let mut l = LinearConfig::new(1, 1).init(device);
        l.weight = Param::from_tensor(Tensor::from_floats([[w]], device));
        l.bias = Some(Param::from_tensor(Tensor::from_floats([0.0], device)));
        l
    }

    fn weight(l: &Linear) -> f32 {
        l.weight.val().into_scalar::<f32>()
    }

    #[test]
    fn two_steps_match_a_hand_computation() {
        let device = Device::default().autodiff();
        let mut model = scalar_layer(1.0, &device);
        let mut optim = AdadeltaConfig::new().init();
        // Step 1: g = 2 (x = 2), rho = 0.95, eps = 1e-6, lr = 1.
        //   v1 = 0.05 * 4 = 0.2
        //   d1 = sqrt(1e-6) / sqrt(0.200001) * 2 = 0.001 / 0.4472147 * 2 = 0.00447213
        //   u1 = 0.05 * d1^2 = 1.0e-6
        //   w1 = 1 - 0.00447213 = 0.99552787
        // Step 2: g = 2 again.
        //   v2 = 0.95 * 0.2 + 0.2 = 0.39
        //   d2 = sqrt(1.0e-6 + 1e-6) / sqrt(0.390001) * 2 = 0.00141421 / 0.6245007 * 2 = 0.00452911
        //   w2 = 0.99552787 - 0.00452911 = 0.99099876
        // (numpy: v=0;u=0;w=1
        //  for _ in range(2): v=.95*v+.05*4; d=np.sqrt(u+1e-6)/np.sqrt(v+1e-6)*2; u=.95*u+.05*d*d; w-=d)
        let x = Tensor::<2>::from_floats([[2.0]], &device);
        for expected in [0.995_527_9_f32, 0.990_998_8] {
            let grads = model.forward(x.clone()).sum().backward();
            let grads = GradientsParams::from_grads(grads, &model);
            model = optim.step(1.0, model, grads);
            let w = weight(&model);
            assert!((w - expected).abs() < 1e-6, "{w} vs {expected}");
        }
    }

    /// The update as it was written before the fused pass, tensor operation by tensor
    /// operation: the reference the fused step must match bit for bit.
    fn tensor_ops_step<const D: usize>(
        rho: f64,
        epsilon: f64,
        lr: f64,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        square_avg: Tensor<D>,
        acc_delta: Tensor<D>,
    ) -> (Tensor<D>, Tensor<D>, Tensor<D>) {
        let square_avg =
            square_avg.mul_scalar(rho) + grad.clone().powf_scalar(2.0).mul_scalar(1.0 - rho);
        let delta = acc_delta.clone().add_scalar(epsilon).sqrt()
            / square_avg.clone().add_scalar(epsilon).sqrt()
            * grad;
        let acc_delta =
            acc_delta.mul_scalar(rho) + delta.clone().powf_scalar(2.0).mul_scalar(1.0 - rho);
        (tensor - delta.mul_scalar(lr), square_avg, acc_delta)
    }

    /// Thirty steps of the fused optimizer on a 300 x 70 parameter (two parallel chunks
    /// and a ragged one) against the tensor-operation form, with gradients of every sign
    /// and size and a learning rate that changes every step: the parameter and both
    /// running averages agree bit for bit after every step.
    #[test]
    fn fused_step_is_the_tensor_operations_bit_for_bit() {
        let device = Device::flex();
        let values = |seed: usize, scale: f32| {
            let v: Vec<f32> = (0..300 * 70)
                .map(|i| (((i * 37 + seed * 101) % 211) as f32 - 105.0) / 105.0 * scale)
                .collect();
            Tensor::<2>::from_data(burn::tensor::TensorData::new(v, [300, 70]), &device)
        };
        let bits = |t: &Tensor<2>| -> Vec<u32> {
            let v = t.to_data().try_to_vec::<f32>().unwrap();
            v.iter().map(|x| x.to_bits()).collect()
        };
        let optim = AdadeltaConfig::new().build();
        let (rho, epsilon) = (optim.rho, optim.epsilon);
        let mut ours: (Tensor<2>, Option<AdadeltaState<2>>) = (values(0, 1.0), None);
        let mut reference = (values(0, 1.0), values(0, 0.0), values(0, 0.0));
        for step in 0..30 {
            let grad = values(step + 1, 10f32.powi(step as i32 % 5 - 2));
            let lr = 1.0 - step as f64 / 40.0;
            let (p, state) = optim.step(lr, ours.0, grad.clone(), ours.1);
            let (rp, rv, ru) = tensor_ops_step(
                rho,
                epsilon,
                lr,
                reference.0,
                grad,
                reference.1,
                reference.2,
            );
            let state = state.unwrap();
            assert!(bits(&p) == bits(&rp), "parameter after step {step}");
            assert!(bits(&state.square_avg) == bits(&rv), "v after step {step}");
            assert!(bits(&state.acc_delta) == bits(&ru), "u after step {step}");
            ours = (p, Some(state));
            reference = (rp, rv, ru);
        }
        assert!(
            bits(&ours.0) != bits(&values(0, 1.0)),
            "the parameter moved"
        );
    }

    #[test]
    fn state_survives_a_checkpoint() {
        let device = Device::default().autodiff();
        let dir = tempfile::tempdir().unwrap();
        let x = Tensor::<2>::from_floats([[2.0]], &device);
        let step = |model: Linear, optim: &mut ModuleOptimizer| {
            let grads = model.forward(x.clone()).sum().backward();
            let grads = GradientsParams::from_grads(grads, &model);
            optim.step(1.0, model, grads)
        };
        let mut a = AdadeltaConfig::new().init();
        let model = step(scalar_layer(1.0, &device), &mut a);
        let path = dir.path().join("optim.bpk");
        a.save(&path).unwrap();
        let mut b = AdadeltaConfig::new().init().load(&path).unwrap();
        let fresh = AdadeltaConfig::new().init();
        let after_a = weight(&step(model.clone(), &mut a));
        let after_b = weight(&step(model.clone(), &mut b));
        let mut fresh = fresh;
        let after_fresh = weight(&step(model, &mut fresh));
        assert_eq!(after_a, after_b);
        // A fresh state takes a different step (u = 0 instead of 1e-6), so the test can fail.
        assert_ne!(after_a, after_fresh);
    }
}
