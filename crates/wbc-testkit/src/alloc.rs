//! A global allocator that forwards to the system allocator and counts.
//!
//! Counters are kept per thread, so that tests running beside each other (and the test
//! harness's own threads) do not count each other's set-up; [`all_threads`] is the one
//! process-wide count, for a test binary with a single test. A test binary declares the
//! allocator with [`count_allocations!`](crate::count_allocations) — `#[global_allocator]`
//! must sit in the binary itself.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// Forwards every call to [`System`] and counts allocations (a `realloc` is one
/// allocation and one free), bytes asked for and the size of the last allocation.
pub struct CountingAllocator;

thread_local! {
    // `const` initialisation and no destructor: reading these never allocates, so the
    // allocator can use them without recursing.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
    static LAST_SIZE: Cell<usize> = const { Cell::new(0) };
}

static ALL_THREADS: AtomicU64 = AtomicU64::new(0);

fn count_alloc(size: usize) {
    ALL_THREADS.fetch_add(1, Ordering::SeqCst);
    // `try_with` because the allocator also runs while thread-locals are torn down.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
    let _ = BYTES.try_with(|c| c.set(c.get() + size as u64));
    let _ = LAST_SIZE.try_with(|c| c.set(size));
}

fn count_free() {
    let _ = FREES.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator unchanged; counting has no effect on the memory.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_alloc(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_alloc(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count_free();
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_alloc(new_size);
        count_free();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations (including reallocations) made by the calling thread so far.
pub fn allocations() -> u64 {
    ALLOCS.with(Cell::get)
}

/// Frees (including reallocations) made by the calling thread so far.
pub fn frees() -> u64 {
    FREES.with(Cell::get)
}

/// Bytes asked for by the calling thread's allocations so far.
pub fn bytes() -> u64 {
    BYTES.with(Cell::get)
}

/// Size of the calling thread's last allocation, bytes (0 after [`reset_last_size`]).
pub fn last_size() -> usize {
    LAST_SIZE.with(Cell::get)
}

/// Forgets the size of the last allocation.
pub fn reset_last_size() {
    LAST_SIZE.with(|c| c.set(0));
}

/// Allocations made by every thread of the process so far.
pub fn all_threads() -> u64 {
    ALL_THREADS.load(Ordering::SeqCst)
}

/// Allocations the calling thread makes while running `f`.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = allocations();
    let r = f();
    (r, allocations() - before)
}

/// Declares [`CountingAllocator`] as the global allocator of the test binary it is
/// written in.
#[macro_export]
macro_rules! count_allocations {
    () => {
        #[global_allocator]
        static GLOBAL: $crate::CountingAllocator = $crate::CountingAllocator;
    };
}
