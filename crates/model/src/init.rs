//! Deterministic weight initialisation on the host.
//!
//! burn's backend generator is seeded globally (`Device::seed`), so two models initialised
//! at the same time in one process (parallel tests, or a training run next to anything else
//! that draws random numbers) would steal each other's numbers. Every random initial weight
//! is therefore drawn here from a ChaCha generator the caller seeds, and uploaded.

use burn::module::Param;
use burn::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The generator of one model's initial weights.
pub struct InitRng(ChaCha8Rng);

impl InitRng {
    /// A generator for seed `seed`.
    pub fn new(seed: u64) -> Self {
        Self(ChaCha8Rng::seed_from_u64(seed))
    }

    /// A trainable tensor of `shape` drawn from N(0, std^2).
    pub fn normal<const D: usize>(
        &mut self,
        shape: [usize; D],
        std: f64,
        device: &Device,
    ) -> Param<Tensor<D>> {
        let n: usize = shape.iter().product();
        let dist = Normal::new(0.0f32, std as f32).expect("finite positive std");
        let values: Vec<f32> = (0..n).map(|_| dist.sample(&mut self.0)).collect();
        Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), device))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_weights_and_the_requested_spread() {
        let device = Device::default();
        let a = InitRng::new(7).normal([64, 64], 0.5, &device).val();
        let b = InitRng::new(7).normal([64, 64], 0.5, &device).val();
        let c = InitRng::new(8).normal([64, 64], 0.5, &device).val();
        assert!(a.clone().equal(b).all().into_scalar::<bool>());
        assert!(!a.clone().equal(c).all().into_scalar::<bool>());
        // 4096 draws: the sample std is within a few percent of 0.5.
        let v: Vec<f32> = a.into_data().try_to_vec::<f32>().unwrap();
        let mean = v.iter().sum::<f32>() / v.len() as f32;
        let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / v.len() as f32).sqrt();
        assert!((std - 0.5).abs() < 0.03, "{std}");
        assert!(mean.abs() < 0.03, "{mean}");
    }
}
