//! One optimisation step (forward, the four losses, backward, the optimizer), and the
//! seeded order and background-anchor generators of an epoch's batches. Changing a loss
//! or the optimizer's use starts and ends here.

use burn::optim::{GradientsParams, ModuleOptimizer};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::batch::{Batch, sample_rng};
use crate::loss::{self, LossTerms, LossWeights};
use crate::model::GarmNet;

/// The order in which epoch `epoch` visits `n` training samples: a shuffle seeded by
/// `(seed, epoch)`, so a resumed run visits them as an uninterrupted one.
pub(super) fn epoch_order(seed: u64, epoch: usize, n: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut shuffle_rng = ChaCha8Rng::seed_from_u64(seed);
    shuffle_rng.set_stream(epoch as u64);
    order.shuffle(&mut shuffle_rng);
    order
}

/// The background-anchor generators of a batch of `len` samples that starts at position
/// `first_position` of epoch `epoch`'s order: one per sample, seeded by
/// `(seed, epoch, position)`.
pub(super) fn batch_rngs(
    seed: u64,
    epoch: usize,
    first_position: usize,
    len: usize,
) -> Vec<ChaCha8Rng> {
    (0..len)
        .map(|k| sample_rng(seed, epoch as u64, (first_position + k) as u64))
        .collect()
}

/// One step on `batch` at learning rate `lr`: the weighted loss sum's gradients applied
/// by `optim`. Returns the updated model and the loss terms (read them with
/// [`LossTerms::values`] only when logging: it waits for the device).
pub(super) fn train_step(
    model: GarmNet,
    optim: &mut ModuleOptimizer,
    batch: &Batch,
    weights: &LossWeights,
    lr: f64,
) -> (GarmNet, LossTerms) {
    let output = model.forward(batch.images.clone());
    let terms = loss::compute(&output, batch, weights);
    let grads = terms.total.backward();
    let grads = GradientsParams::from_grads(grads, &model);
    let model = optim.step(lr, model, grads);
    (model, terms)
}
