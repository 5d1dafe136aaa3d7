//! CPU kernels for burn's flex backend, behind burn's extension mechanism: what GarmNet's
//! trunk and heads run on the CPU instead of burn's own operations, and nothing that
//! knows about garments.
//!
//! - [`conv`]: 2-D convolution as one wide im2col + gemm product per image, forward and
//!   backward (input, weight and bias gradients), with fused activation and residual sum
//!   at inference, and a direct forward for stride-1 layers with small kernels that
//!   gives gemm's bits; [`conv::set_impl`] switches back to burn's `conv2d`.
//! - [`norm`]: batch norm (training statistics, inference, fused ReLU and residual sum)
//!   with a hand-written backward pass.
//! - [`pool`]: the stem's max pool at inference without burn-flex's per-element integer
//!   divisions, the same maxima and indices.
//! - [`optim`]: Adam's and Adadelta's steps as one fused parallel pass per parameter
//!   tensor, the same bits as the tensor-operation versions.
//! - [`buffer`]: uninitialised output buffers (no zeroing pass before a kernel that
//!   writes every element).
//! - [`alloc`]: a global allocator that caches large blocks between training steps.
//! - [`par`]: the kernels' parallel loops, whose caller spins instead of sleeping while
//!   the last items finish on other threads.
//! - [`simd`]: runs a loop compiled for AVX-512F or AVX2 when the CPU has them (the
//!   same operations in the same order, so the same bits).
//! - [`spin`]: keeps the pool's idle workers spinning for work while a command runs, so
//!   that each parallel kernel call does not wait for a sleeping worker to wake.
//!
//! The invariants (see the README): the kernels are chosen by shape, never by thread
//! count; every reduction has a fixed summation order, so results are bit-identical on 1
//! and 2 threads; and every kernel is tested against burn's own module through autodiff
//! (output and every gradient) and against a direct definition.

pub mod alloc;
pub mod buffer;
pub mod conv;
pub mod norm;
pub mod optim;
pub mod par;
pub mod pool;
pub mod simd;
pub mod spin;
