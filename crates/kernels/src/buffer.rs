//! Output buffers for the CPU kernels that are written in parallel and never zeroed first.
//!
//! `vec![0f32; len]` zeroes the whole buffer on the calling thread (a `memset`, or the
//! kernel clearing freshly mapped pages) before any worker runs: in a ResNet-50 training
//! step that was three quarters of the single-threaded time. A [`Uninit`] buffer is
//! allocated without touching its memory; each worker writes its own chunks (first touch,
//! so page faults happen in parallel too) and [`Uninit::assume_init`] hands the result on.

use std::mem::{ManuallyDrop, MaybeUninit};

/// A buffer of `T` (`f32` unless said otherwise) whose elements are written before it is
/// read.
pub struct Uninit<T: Copy = f32>(Vec<MaybeUninit<T>>);

impl<T: Copy> Uninit<T> {
    /// `len` unwritten elements (no memory is touched).
    pub fn new(len: usize) -> Self {
        let mut v = Vec::with_capacity(len);
        // SAFETY: `MaybeUninit<T>` needs no initialisation, and the capacity is `len`.
        unsafe { v.set_len(len) };
        Self(v)
    }

    /// The elements, to be written.
    pub fn as_mut_slice(&mut self) -> &mut [MaybeUninit<T>] {
        &mut self.0
    }

    /// The finished buffer.
    ///
    /// # Safety
    ///
    /// Every element must have been written.
    pub unsafe fn assume_init(self) -> Vec<T> {
        let mut v = ManuallyDrop::new(self.0);
        // SAFETY: same allocation, length and capacity; `MaybeUninit<T>` has the layout
        // of `T`, and the caller guarantees that every element is initialised.
        unsafe { Vec::from_raw_parts(v.as_mut_ptr().cast::<T>(), v.len(), v.capacity()) }
    }
}

/// Writes `value` into every element and returns the slice as initialised floats.
pub fn fill(dst: &mut [MaybeUninit<f32>], value: f32) -> &mut [f32] {
    dst.fill(MaybeUninit::new(value));
    // SAFETY: every element was just written, and the layouts are the same.
    unsafe { &mut *(dst as *mut [MaybeUninit<f32>] as *mut [f32]) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    #[test]
    fn chunks_written_in_parallel_make_up_the_buffer() {
        let mut buf = Uninit::new(10_000);
        buf.as_mut_slice()
            .par_chunks_mut(37)
            .enumerate()
            .for_each(|(i, chunk)| {
                for (j, v) in chunk.iter_mut().enumerate() {
                    v.write((i * 37 + j) as f32);
                }
            });
        // SAFETY: the chunks cover the buffer and every element was written.
        let v = unsafe { buf.assume_init() };
        assert_eq!(v.len(), 10_000);
        assert!(v.iter().enumerate().all(|(i, x)| *x == i as f32));
    }

    #[test]
    fn fill_initialises_every_element() {
        let mut buf = Uninit::new(5);
        let s = fill(buf.as_mut_slice(), 2.5);
        s[1] += 1.0;
        // SAFETY: `fill` wrote every element.
        let v = unsafe { buf.assume_init() };
        assert_eq!(v, [2.5, 3.5, 2.5, 2.5, 2.5]);
    }
}
