//! Empty on purpose: it exists so that `[build-dependencies]` in Cargo.toml can give the
//! host crates the features the `wgpu` build adds (see the comment there), keeping the GPU
//! build from recompiling serde_derive and everything above it.

fn main() {}
