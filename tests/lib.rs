//! Holds no code: the workspace end-to-end tests live in `reproduce.rs` (the tiny
//! reproduction) and `own_data.rs` (a lab's own COCO garments, built into it).
