//! GarmNet in burn: the ResNet trunk, the landmark detector, the garment localizer, the
//! bridge, the losses, Adadelta, target assignment, decoding, training and inference.
//!
//! # Data flow
//!
//! ```text
//! image [B,3,S,S] -> trunk -> conv4_x [B,c4,S/16,S/16] -> detector -> logits [B,L+1,G,G]
//!                         (or conv3_x [B,c3,S/8,S/8] with detector_stride 8)
//!                                                                  -> offsets [B,2,G,G]
//!                         -> pooled conv5_x [B,c5] (+ bridge: softmax(logits) flattened)
//!                                   -> localizer -> garment logits [B,K], box [B,4]
//! ```
//!
//! with `S` the input side (224 in the paper), `G = S/16 - 2` the anchor grid (12; `S/8 - 2`
//! on `conv3_x`),
//! `L = 27` landmark classes and `K = 9` garment classes. The modules:
//!
//! - [`config`]: `GarmNetConfig`, `TrunkConfig` (burn `Config`s).
//! - [`trunk`], [`head::landmarks`], [`head::localizer`], [`model`]: the network.
//! - [`anchors`]: anchor geometry; [`targets`]: anchor assignment and the loss mask;
//!   [`ceiling`]: the targets scored as predictions, the best a grid allows.
//! - [`loss`]: one module per loss term; [`optim::adadelta`]: the paper's optimizer.
//! - [`decode`]: outputs to predictions; [`weights`]: torchvision ResNet weights.
//! - [`backend`]: the one place where the device is chosen.
//! - [`augment`]: training-time augmentation (`train_augment`), geometry and colour.
//! - [`train`], [`predict`], [`bench`](mod@bench): what the `garm` binary runs.

pub mod anchors;
pub mod augment;
pub mod backend;
pub mod batch;
pub mod bench;
pub mod ceiling;
pub mod config;
pub mod decode;
pub mod fuse;
pub mod head;
pub mod init;
pub mod input;
pub mod loss;
pub mod model;
pub mod optim;
pub mod overlay;
pub mod predict;
pub mod robotlog;
pub mod targets;
pub mod train;
pub mod trunk;
pub mod weights;

pub use config::{BlockKind, GarmNetConfig, TrunkConfig};
pub use model::{GarmNet, GarmNetOutput};
