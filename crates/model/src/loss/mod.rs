//! The GarmNet losses, one module each, and their weighted sum.
//!
//! | term | module | on |
//! |------|--------|----|
//! | `landmark_cls` | [`landmark_cls`] | masked channel-wise cross-entropy |
//! | `spatial` | [`spatial`] | cross-entropy over grid positions (S.C. only) |
//! | `landmark_offset` | [`offset`] | masked smooth L1 on positive anchors |
//! | `garment_cls` | [`garment`] | cross-entropy on the garment class |
//! | `garment_box` | [`garment`] | MSE on the normalised box |
//!
//! With the spatial constraint the landmark classification term is
//! `0.5 * (landmark_cls + spatial)` (paper eq. 7).

pub mod garment;
pub mod landmark_cls;
pub mod offset;
pub mod spatial;

use burn::prelude::*;
use serde::{Deserialize, Serialize};

/// Weights of the loss terms (all 1 in the paper).
#[derive(Config, Debug, PartialEq)]
pub struct LossWeights {
    /// Landmark classification (channel-wise, or averaged with the spatial term).
    #[config(default = 1.0)]
    pub landmark_cls: f64,
    /// Landmark offset regression.
    #[config(default = 1.0)]
    pub landmark_offset: f64,
    /// Garment classification.
    #[config(default = 1.0)]
    pub garment_cls: f64,
    /// Garment box regression.
    #[config(default = 1.0)]
    pub garment_box: f64,
}

/// The loss of one batch: the total (differentiable) and each term as a scalar tensor.
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// Weighted sum, `[1]`.
    pub total: Tensor<1>,
    /// Channel-wise landmark cross-entropy, `[1]`.
    pub landmark_cls: Tensor<1>,
    /// Spatial cross-entropy (S.C. only), `[1]`.
    pub spatial: Option<Tensor<1>>,
    /// Offset smooth L1, `[1]`.
    pub landmark_offset: Tensor<1>,
    /// Garment cross-entropy, `[1]`.
    pub garment_cls: Tensor<1>,
    /// Garment box MSE, `[1]`.
    pub garment_box: Tensor<1>,
}

/// The terms as plain numbers, for logging.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LossValues {
    /// Weighted sum.
    pub total: f64,
    /// Named terms.
    pub terms: std::collections::BTreeMap<String, f64>,
}

impl LossTerms {
    /// Reads every term back to the host (one sync per term).
    pub fn values(&self) -> LossValues {
        let scalar = |t: &Tensor<1>| t.clone().into_scalar::<f32>() as f64;
        let mut terms = std::collections::BTreeMap::new();
        terms.insert("landmark_cls".into(), scalar(&self.landmark_cls));
        if let Some(s) = &self.spatial {
            terms.insert("spatial".into(), scalar(s));
        }
        terms.insert("landmark_offset".into(), scalar(&self.landmark_offset));
        terms.insert("garment_cls".into(), scalar(&self.garment_cls));
        terms.insert("garment_box".into(), scalar(&self.garment_box));
        LossValues {
            total: scalar(&self.total),
            terms,
        }
    }
}

/// Computes every term of a batch from the network output.
pub fn compute(
    output: &crate::model::GarmNetOutput,
    batch: &crate::batch::Batch,
    weights: &LossWeights,
) -> LossTerms {
    let channel = landmark_cls::masked_cross_entropy(
        output.landmark_logits.clone(),
        batch.landmark_onehot.clone(),
        batch.cls_mask.clone(),
    );
    let spatial = batch.spatial.as_ref().map(|(target, present)| {
        spatial::spatial_cross_entropy(
            output.landmark_logits.clone(),
            target.clone(),
            present.clone(),
        )
    });
    let cls_term = match &spatial {
        Some(s) => (channel.clone() + s.clone()).mul_scalar(0.5),
        None => channel.clone(),
    };
    let landmark_offset = offset::masked_smooth_l1(
        output.landmark_offsets.clone(),
        batch.offsets_box.clone(),
        batch.offset_mask.clone(),
    );
    let garment_cls =
        garment::cross_entropy(output.garment_logits.clone(), batch.garment_onehot.clone());
    let garment_box = garment::box_mse(output.garment_box.clone(), batch.box_norm.clone());
    let total = cls_term.mul_scalar(weights.landmark_cls)
        + landmark_offset.clone().mul_scalar(weights.landmark_offset)
        + garment_cls.clone().mul_scalar(weights.garment_cls)
        + garment_box.clone().mul_scalar(weights.garment_box);
    LossTerms {
        total,
        landmark_cls: channel,
        spatial,
        landmark_offset,
        garment_cls,
        garment_box,
    }
}
