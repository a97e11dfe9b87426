//! `Controller::update` allocates nothing: a counting global allocator around many ticks.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use wbc_control::config::{ComReference, ControlConfig};
use wbc_control::{Controller, Inputs};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn update_does_not_allocate() {
    let cfg = ControlConfig {
        com_reference: ComReference::Sinusoid {
            amplitude: 0.02,
            frequency: 0.15,
            axis: [0.0, 1.0, 0.0],
            ramp_s: 1.5,
            start_s: 0.0,
        },
        ..ControlConfig::default()
    };
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let s = common::standing_posture(ctrl.model());
    let ds: Vec<f64> = (0..s.len()).map(|i| 0.01 * (i as f64).sin()).collect();
    let tau = vec![0.5; s.len()];
    let mk = |time| Inputs {
        time,
        joint_positions: &s,
        joint_velocities: &ds,
        joint_torques: &tau,
        ft_left: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
        ft_right: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
    };
    ctrl.start(&mk(0.0)).unwrap();
    ctrl.update(&mk(0.001)).unwrap();
    let before = ALLOCS.load(Ordering::SeqCst);
    for k in 2..200 {
        ctrl.update(&mk(k as f64 * 1e-3)).unwrap();
    }
    let n = ALLOCS.load(Ordering::SeqCst) - before;
    assert_eq!(n, 0, "update() allocated {n} times in 198 ticks");
    // The counter counts.
    let before = ALLOCS.load(Ordering::SeqCst);
    std::hint::black_box(vec![0u8; 8]);
    assert_eq!(ALLOCS.load(Ordering::SeqCst) - before, 1);
}
