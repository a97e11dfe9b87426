//! The measuring loop of `jitter` allocates nothing once its histogram exists: a counting
//! global allocator, counting on the measuring thread only.

use wbc_probe::jitter;
use wbc_probe::stats::DurationHistogram;
use wbc_testkit::alloc::allocations;

// Counted on the measuring thread only (the counters are per thread).
wbc_testkit::count_allocations!();

#[test]
fn the_measuring_loop_does_not_allocate() {
    let mut hist = DurationHistogram::new();
    // The counter works: the histogram above allocated on this thread.
    assert!(allocations() > 0);
    let before = allocations();
    let counts = jitter::measure(&mut hist, 1000.0, 200);
    let after = allocations();
    assert_eq!(after - before, 0, "the loop allocated {} times", after - before);
    assert_eq!(counts.wakeups + counts.skipped, 200);
    assert_eq!(hist.len(), counts.wakeups);
}
