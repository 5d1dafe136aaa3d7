//! A global allocator that keeps freed large blocks for reuse.
//!
//! A training step allocates and frees the same large tensors every step (activations,
//! their gradients, im2col buffers: tens of MB each). glibc serves every block above 32 MiB
//! with a fresh `mmap`, so each step pays a page fault and a kernel page clear per 4 KiB:
//! 16 % of the cycles of a ResNet-50 step in `perf`. [`BlockCache`] keeps blocks of at
//! least [`MIN_BLOCK`] bytes in size classes (eight per power of two, so at most 12.5 %
//! slack) up to a byte budget, and hands them out again; smaller blocks go straight to the
//! system allocator.
//!
//! The `garm` binary installs it with
//! `#[global_allocator] static ALLOC: BlockCache = BlockCache::new(DEFAULT_BUDGET);`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Blocks smaller than this (bytes) are not cached: 128 KiB, glibc's initial `mmap`
/// threshold. The quick model's activations are 128 KiB to 1 MiB; with a 1 MiB floor they
/// went to glibc, and a `garm bench train --config configs/quick.json` run took 93 k page
/// faults against 51 k with this floor, and ran about 8 % slower (medians of eight
/// alternating rounds on 2 threads, 155 against 169 img/s).
pub const MIN_BLOCK: usize = 1 << 17;

/// Default cache budget in bytes (freed memory kept for reuse).
pub const DEFAULT_BUDGET: usize = 3 << 30;

/// Largest alignment the cache serves (bigger ones go to the system allocator).
const MAX_ALIGN: usize = 64;

/// Free blocks of one size class.
struct Class {
    size: usize,
    free: Vec<usize>,
}

struct State {
    classes: Vec<Class>,
    cached_bytes: usize,
}

/// A caching allocator for large blocks on top of [`System`].
pub struct BlockCache {
    budget: AtomicUsize,
    state: Mutex<State>,
    hits: AtomicUsize,
    misses: AtomicUsize,
}

/// Counters of a [`BlockCache`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CacheStats {
    /// Large allocations served from the cache.
    pub hits: usize,
    /// Large allocations that went to the system allocator.
    pub misses: usize,
    /// Bytes held for reuse now.
    pub cached_bytes: usize,
}

/// The size class of a request: rounded up to one of eight steps per power of two.
pub fn class_size(size: usize) -> usize {
    let size = size.max(MIN_BLOCK);
    let top = usize::BITS - 1 - size.leading_zeros();
    let step = 1usize << (top - 3);
    size.div_ceil(step) * step
}

impl BlockCache {
    /// A cache that keeps at most `budget` bytes of freed blocks.
    pub const fn new(budget: usize) -> Self {
        Self {
            budget: AtomicUsize::new(budget),
            state: Mutex::new(State {
                classes: Vec::new(),
                cached_bytes: 0,
            }),
            hits: AtomicUsize::new(0),
            misses: AtomicUsize::new(0),
        }
    }

    /// Changes the budget (blocks already held stay until they are taken).
    pub fn set_budget(&self, bytes: usize) {
        self.budget.store(bytes, Ordering::Relaxed);
    }

    /// Hits, misses and bytes held.
    pub fn stats(&self) -> CacheStats {
        CacheStats {
            hits: self.hits.load(Ordering::Relaxed),
            misses: self.misses.load(Ordering::Relaxed),
            cached_bytes: self.cached_bytes(),
        }
    }

    fn cacheable(layout: &Layout) -> bool {
        layout.size() >= MIN_BLOCK && layout.align() <= MAX_ALIGN
    }

    fn class_layout(layout: &Layout) -> Layout {
        // SAFETY-free: class_size >= size and MAX_ALIGN is a power of two.
        Layout::from_size_align(class_size(layout.size()), MAX_ALIGN).expect("valid layout")
    }

    /// Takes a cached block of the layout's class, if any.
    fn take(&self, layout: &Layout) -> Option<*mut u8> {
        let size = class_size(layout.size());
        let mut state = self.state.lock().ok()?;
        let class = state.classes.iter_mut().find(|c| c.size == size)?;
        let ptr = class.free.pop()?;
        state.cached_bytes -= size;
        Some(ptr as *mut u8)
    }

    /// Keeps a freed block if the budget allows; returns whether it did.
    fn keep(&self, ptr: *mut u8, layout: &Layout) -> bool {
        let size = class_size(layout.size());
        let Ok(mut state) = self.state.lock() else {
            return false;
        };
        if state.cached_bytes + size > self.budget.load(Ordering::Relaxed) {
            return false;
        }
        state.cached_bytes += size;
        match state.classes.iter_mut().find(|c| c.size == size) {
            Some(class) => class.free.push(ptr as usize),
            None => state.classes.push(Class {
                size,
                free: vec![ptr as usize],
            }),
        }
        true
    }

    /// Bytes currently held for reuse.
    pub fn cached_bytes(&self) -> usize {
        self.state.lock().map(|s| s.cached_bytes).unwrap_or(0)
    }
}

// SAFETY: large blocks are allocated from `System` with the class layout (size rounded up,
// alignment MAX_ALIGN >= the requested one) and only ever returned to `System` with that
// same layout; a cached block is handed to one caller at a time (the mutex). Small or
// over-aligned blocks pass straight through to `System` with their own layout.
unsafe impl GlobalAlloc for BlockCache {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !Self::cacheable(&layout) {
            return unsafe { System.alloc(layout) };
        }
        if let Some(ptr) = self.take(&layout) {
            self.hits.fetch_add(1, Ordering::Relaxed);
            return ptr;
        }
        self.misses.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(Self::class_layout(&layout)) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if !Self::cacheable(&layout) {
            return unsafe { System.alloc_zeroed(layout) };
        }
        if let Some(ptr) = self.take(&layout) {
            // SAFETY: the block holds at least layout.size() bytes.
            unsafe { std::ptr::write_bytes(ptr, 0, layout.size()) };
            self.hits.fetch_add(1, Ordering::Relaxed);
            return ptr;
        }
        self.misses.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(Self::class_layout(&layout)) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if !Self::cacheable(&layout) {
            return unsafe { System.dealloc(ptr, layout) };
        }
        if !self.keep(ptr, &layout) {
            unsafe { System.dealloc(ptr, Self::class_layout(&layout)) }
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let new_layout = Layout::from_size_align(new_size, layout.align()).expect("valid layout");
        if !Self::cacheable(&layout) && !Self::cacheable(&new_layout) {
            return unsafe { System.realloc(ptr, layout, new_size) };
        }
        if Self::cacheable(&layout)
            && Self::cacheable(&new_layout)
            && class_size(layout.size()) == class_size(new_size)
        {
            return ptr;
        }
        // SAFETY: a fresh block of the new layout, the common prefix copied, the old freed.
        unsafe {
            let new = self.alloc(new_layout);
            if !new.is_null() {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
            new
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_sizes_round_up_by_at_most_an_eighth() {
        // 1 MiB is its own class; 1 MiB + 1 rounds to 1 MiB + 128 KiB (the step below
        // 2 MiB is 1 MiB / 8); 3,000,000 lies in [2 MiB, 4 MiB), step 256 KiB, so it rounds
        // to 12 steps = 3,145,728.
        assert_eq!(class_size(1 << 20), 1 << 20);
        assert_eq!(class_size((1 << 20) + 1), (1 << 20) + (1 << 17));
        assert_eq!(class_size(3_000_000), 3_145_728);
        for size in [MIN_BLOCK, 5_000_000, 123_456_789, 1 << 33] {
            let c = class_size(size);
            assert!(c >= size && c - size <= size / 8, "{size} -> {c}");
        }
        // Small requests are lifted to the smallest class.
        assert_eq!(class_size(10), MIN_BLOCK);
    }

    #[test]
    fn a_freed_large_block_is_handed_out_again_and_zeroed_on_request() {
        let cache = BlockCache::new(64 << 20);
        let layout = Layout::from_size_align(3 << 20, 4).unwrap();
        unsafe {
            let a = cache.alloc(layout);
            assert!(!a.is_null());
            std::ptr::write_bytes(a, 7, layout.size());
            cache.dealloc(a, layout);
            assert_eq!(cache.cached_bytes(), class_size(3 << 20));
            // Same class (3 MiB - 5 bytes rounds up to the 3 MiB class: steps of 256 KiB
            // between 2 and 4 MiB, and 3 MiB is 12 of them): the same block.
            let layout_b = Layout::from_size_align((3 << 20) - 5, 4).unwrap();
            let b = cache.alloc_zeroed(layout_b);
            assert_eq!(a, b);
            assert_eq!(cache.cached_bytes(), 0);
            let bytes = std::slice::from_raw_parts(b, layout_b.size());
            assert!(bytes.iter().all(|v| *v == 0));
            cache.dealloc(b, layout_b);
        }
    }

    #[test]
    fn the_budget_caps_what_is_kept_and_small_blocks_are_never_kept() {
        let cache = BlockCache::new(5 << 20);
        let big = Layout::from_size_align(4 << 20, 8).unwrap();
        let small = Layout::from_size_align(1000, 8).unwrap();
        unsafe {
            let a = cache.alloc(big);
            let b = cache.alloc(big);
            let s = cache.alloc(small);
            cache.dealloc(a, big);
            // The second 4 MiB block would exceed the 5 MiB budget: it goes back to the system.
            cache.dealloc(b, big);
            cache.dealloc(s, small);
            assert_eq!(cache.cached_bytes(), 4 << 20);
        }
    }
}
