//! Adam with the step fused into one parallel pass per parameter on the CPU
//! (`garm_kernels::optim`): the same update, bit for bit, and the same optimizer record as
//! burn's `Adam` (its `AdamState`), so checkpoints of either resume with the other.
//!
//! burn's `Adam` runs about a dozen element-wise tensor operations per parameter and
//! step; for the quick model that was a tenth of a training step.

use burn::optim::{AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer};
use burn::prelude::*;
use garm_kernels::optim::{self, AdamStep};

/// Adam without weight decay, AMSGrad or gradient clipping (what `OptimizerConfig::Adam`
/// configures).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedAdam {
    /// Decay of the first moment.
    pub beta_1: f32,
    /// Decay of the second moment.
    pub beta_2: f32,
    /// Added to the square root of the second moment.
    pub epsilon: f32,
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let (time, moments) = match state {
            Some(s) => (
                s.momentum.time + 1,
                Some((s.momentum.moment_1, s.momentum.moment_2)),
            ),
            None => (1, None),
        };
        let scalars = AdamStep::new(self.beta_1, self.beta_2, self.epsilon, time, lr);
        let (tensor, moment_1, moment_2) = optim::adam(tensor, grad, moments, scalars);
        let momentum = AdaptiveMomentumState {
            time,
            moment_1,
            moment_2,
            max_moment_2: None,
        };
        (tensor, Some(AdamState { momentum }))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

impl FusedAdam {
    /// A whole-module optimizer.
    pub fn init(self) -> ModuleOptimizer {
        ModuleOptimizer::from(self)
    }
}

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::TensorData;

    use super::*;

    fn bits(t: Tensor<2>) -> Vec<u32> {
        let v = t.to_data().try_to_vec::<f32>().unwrap();
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// `None` when the two are the same bits, else how many elements differ and the first.
    fn differ(a: &[u32], b: &[u32]) -> Option<(usize, usize)> {
        let diff: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
        (a.len() != b.len() || !diff.is_empty())
            .then(|| (diff.len(), diff.first().copied().unwrap_or(0)))
    }

    /// Forty steps of a linear layer with burn's `Adam` and with this one, from the same
    /// weights and inputs, at a learning rate that changes every step: the weights agree
    /// bit for bit after every step (the fused pass does burn's operations in burn's
    /// order), and the optimizer records have the same entries.
    #[test]
    fn fused_adam_is_burns_adam_bit_for_bit() {
        let device = Device::flex().autodiff();
        // Both layers from the same values (the bias too: burn initialises it at random).
        let init = |device: &Device| {
            let mut layer: Linear = LinearConfig::new(70, 300).init(device);
            let w: Vec<f32> = (0..70 * 300)
                .map(|i| ((i * 37 % 101) as f32 - 50.0) / 97.0)
                .collect();
            let b: Vec<f32> = (0..300)
                .map(|i| ((i * 11 % 23) as f32 - 11.0) / 50.0)
                .collect();
            layer.weight =
                Param::from_tensor(Tensor::from_data(TensorData::new(w, [70, 300]), device));
            layer.bias = Some(Param::from_tensor(Tensor::from_data(
                TensorData::new(b, [300]),
                device,
            )));
            layer
        };
        let mut ours = FusedAdam {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
        }
        .init();
        let mut burns = AdamConfig::new()
            .with_beta_1(0.9)
            .with_beta_2(0.999)
            .with_epsilon(1e-8)
            .init();
        let (mut a, mut b) = (init(&device), init(&device));
        for step in 0..40 {
            let x: Vec<f32> = (0..8 * 70)
                .map(|i| (((i + step * 13) * 29 % 83) as f32 - 41.0) / 40.0)
                .collect();
            let x = Tensor::<2>::from_data(TensorData::new(x, [8, 70]), &device);
            let lr = 2e-3 * (1.0 + (step as f64 * 0.3).cos()) / 2.0 + 1e-4;
            let ga = GradientsParams::from_grads(
                a.forward(x.clone()).powf_scalar(2.0).sum().backward(),
                &a,
            );
            let gb =
                GradientsParams::from_grads(b.forward(x).powf_scalar(2.0).sum().backward(), &b);
            a = ours.step(lr, a, ga);
            b = burns.step(lr, b, gb);
            let weights = differ(&bits(a.weight.val()), &bits(b.weight.val()));
            assert_eq!(
                weights, None,
                "weight after step {step}: (differing, first)"
            );
            let bias = |l: &Linear| l.bias.as_ref().unwrap().val().reshape([1, 300]);
            let biases = differ(&bits(bias(&a)), &bits(bias(&b)));
            assert_eq!(biases, None, "bias after step {step}: (differing, first)");
        }
        // The weights moved: the comparison is not between two untouched layers.
        assert_ne!(bits(a.weight.val()), bits(init(&device).weight.val()));

        // burn's record resumes this optimizer: one more step from burn's saved moments
        // gives burn's next weights.
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("adam.bpk");
        burns.save(&path).unwrap();
        let mut resumed = FusedAdam {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
        }
        .init()
        .load(&path)
        .unwrap();
        // The record is keyed by parameter id: the resumed optimizer steps a clone of
        // burn's layer (the same ids), burn's own the layer itself.
        let x = Tensor::<2>::ones([8, 70], &device);
        let b2 = b.clone();
        let g2 = GradientsParams::from_grads(b2.forward(x.clone()).sum().backward(), &b2);
        let gb = GradientsParams::from_grads(b.forward(x).sum().backward(), &b);
        let a = resumed.step(1e-3, b2, g2);
        let b = burns.step(1e-3, b, gb);
        let weights = differ(&bits(a.weight.val()), &bits(b.weight.val()));
        assert_eq!(weights, None, "after resuming: (differing, first)");
    }
}
