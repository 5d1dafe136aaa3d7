//! Holds no code: the workspace end-to-end tests live in `reproduce.rs` (the tiny
//! reproduction), with `own_data.rs` (a lab's own COCO garments) and `slurm.rs` (the grid
//! on a Slurm cluster) built into it.
