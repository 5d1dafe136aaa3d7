//! The paper's four ablations: one definition, `garm_taxonomy::Ablation`, shared with
//! training (the report's plot colours are in `plot/style.rs`).

pub use garm_taxonomy::Ablation;
