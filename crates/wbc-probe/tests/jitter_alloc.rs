//! The measuring loop of `jitter` allocates nothing once its histogram exists: a counting
//! global allocator, counting on the measuring thread only.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use wbc_probe::jitter;
use wbc_probe::stats::DurationHistogram;

struct Counting;

thread_local! {
    // Const-initialised and without a destructor: reading it never allocates.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_measuring_loop_does_not_allocate() {
    let mut hist = DurationHistogram::new();
    // The counter works: the histogram above allocated on this thread.
    assert!(ALLOCS.with(Cell::get) > 0);
    let before = ALLOCS.with(Cell::get);
    let counts = jitter::measure(&mut hist, 1000.0, 200);
    let after = ALLOCS.with(Cell::get);
    assert_eq!(after - before, 0, "the loop allocated {} times", after - before);
    assert_eq!(counts.wakeups + counts.skipped, 200);
    assert_eq!(hist.len(), counts.wakeups);
}
