//! Training batches: images and every target tensor the losses need, built on the host.
//!
//! # Shapes (batch `B`, `C = L + 1` landmark channels, grid `G`, `K` garments)
//!
//! - `images`: `[B, 3, S, S]`
//! - `landmark_onehot`: `[B, C, G, G]`; `cls_mask`: `[B, 1, G, G]`
//! - `offsets_box`: `[B, 2, G, G]`; `offset_mask`: `[B, 1, G, G]`
//! - `spatial_target`: `[B, C, G*G]`; `present`: `[B, C]` (spatial constraint only)
//! - `garment_onehot`: `[B, K]`; `box_norm`: `[B, 4]` (`[x1, y1, w, h] / S`)

use burn::prelude::*;
use image::RgbImage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::anchors::AnchorGrid;
use crate::input::chw_planes;
use crate::targets::{AnchorLabel, InputLandmark, assign};

/// Background anchors kept in the classification mask per image in the paper (the
/// training config's `background_per_image`).
pub const BACKGROUND_PER_IMAGE: usize = 10;

/// One training or validation sample in the network input frame.
#[derive(Debug, Clone)]
pub struct InputSample {
    /// Sample id (e.g. `cloA00023`).
    pub id: String,
    /// The image, already `S x S`.
    pub image: RgbImage,
    /// Landmarks in input pixels.
    pub landmarks: Vec<InputLandmark>,
    /// Garment class id.
    pub garment_id: usize,
    /// Garment box `[x1, y1, x2, y2]` in input pixels.
    pub box_px: [f32; 4],
}

/// Host-side shape parameters of a batch.
#[derive(Debug, Clone, Copy)]
pub struct BatchLayout {
    /// Anchor grid.
    pub grid: AnchorGrid,
    /// Landmark classes, background excluded.
    pub n_landmarks: usize,
    /// Garment classes.
    pub n_garments: usize,
    /// Build the spatial-constraint targets.
    pub spatial_constraint: bool,
    /// Background anchors drawn into the classification mask per image.
    pub background_per_image: usize,
}

/// A batch on the device.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Normalised images.
    pub images: Tensor<4>,
    /// One-hot landmark class per cell.
    pub landmark_onehot: Tensor<4>,
    /// Classification mask.
    pub cls_mask: Tensor<4>,
    /// Offset targets in box units.
    pub offsets_box: Tensor<4>,
    /// Offset mask (positive cells).
    pub offset_mask: Tensor<4>,
    /// Spatial targets and presence, with the spatial constraint.
    pub spatial: Option<(Tensor<3>, Tensor<2>)>,
    /// One-hot garment class.
    pub garment_onehot: Tensor<2>,
    /// Normalised garment box `[x1, y1, w, h]`.
    pub box_norm: Tensor<2>,
}

/// The generator of a sample's background draw: a pure function of
/// `(seed, epoch, position in the epoch)`, so a resumed run draws the same anchors.
pub fn sample_rng(seed: u64, epoch: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(epoch.wrapping_mul(1 << 32).wrapping_add(index));
    rng
}

/// Builds a batch. `rngs[i]` draws the background anchors of `samples[i]`.
pub fn build_batch(
    samples: &[&InputSample],
    layout: &BatchLayout,
    rngs: &mut [ChaCha8Rng],
    device: &Device,
) -> Batch {
    let b = samples.len();
    let g = layout.grid.grid;
    let cells = g * g;
    let c = layout.n_landmarks + 1;
    let k = layout.n_garments;
    let size = layout.grid.image_size_px as u32;
    let s = size as usize;

    let images = chw_planes(b, size, |i| &samples[i].image);
    let mut onehot = vec![0f32; b * c * cells];
    let mut cls_mask = vec![0f32; b * cells];
    let mut offsets = vec![0f32; b * 2 * cells];
    let mut offset_mask = vec![0f32; b * cells];
    let mut spatial = vec![0f32; b * c * cells];
    let mut present = vec![0f32; b * c];
    let mut garment = vec![0f32; b * k];
    let mut boxes = vec![0f32; b * 4];

    for (i, (sample, rng)) in samples.iter().zip(rngs.iter_mut()).enumerate() {
        let t = assign(
            &layout.grid,
            &sample.landmarks,
            layout.background_per_image,
            rng,
        );
        let mut per_class = vec![0usize; c];
        for cell in 0..cells {
            onehot[(i * c + t.class_ids[cell] as usize) * cells + cell] = 1.0;
            cls_mask[i * cells + cell] = t.cls_mask[cell];
            offsets[(i * 2) * cells + cell] = t.offsets[cell][0];
            offsets[(i * 2 + 1) * cells + cell] = t.offsets[cell][1];
            offset_mask[i * cells + cell] = t.offset_mask[cell];
            if let AnchorLabel::Positive(_) = t.labels[cell] {
                per_class[t.class_ids[cell] as usize] += 1;
            }
        }
        if layout.spatial_constraint {
            for cell in 0..cells {
                if let AnchorLabel::Positive(_) = t.labels[cell] {
                    let class = t.class_ids[cell] as usize;
                    spatial[(i * c + class) * cells + cell] = 1.0 / per_class[class] as f32;
                }
            }
            for class in 1..c {
                if per_class[class] > 0 {
                    present[i * c + class] = 1.0;
                }
            }
        }
        garment[i * k + sample.garment_id] = 1.0;
        let [x1, y1, x2, y2] = sample.box_px;
        let sf = s as f32;
        boxes[i * 4..i * 4 + 4].copy_from_slice(&[
            x1 / sf,
            y1 / sf,
            (x2 - x1) / sf,
            (y2 - y1) / sf,
        ]);
    }

    let t4 =
        |v: Vec<f32>, shape: [usize; 4]| Tensor::<4>::from_data(TensorData::new(v, shape), device);
    let t2 =
        |v: Vec<f32>, shape: [usize; 2]| Tensor::<2>::from_data(TensorData::new(v, shape), device);
    Batch {
        images: t4(images, [b, 3, s, s]),
        landmark_onehot: t4(onehot, [b, c, g, g]),
        cls_mask: t4(cls_mask, [b, 1, g, g]),
        offsets_box: t4(offsets, [b, 2, g, g]),
        offset_mask: t4(offset_mask, [b, 1, g, g]),
        spatial: layout.spatial_constraint.then(|| {
            (
                Tensor::<3>::from_data(TensorData::new(spatial, [b, c, cells]), device),
                t2(present, [b, c]),
            )
        }),
        garment_onehot: t2(garment, [b, k]),
        box_norm: t2(boxes, [b, 4]),
    }
}
