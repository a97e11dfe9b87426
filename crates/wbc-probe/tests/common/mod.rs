//! Helpers shared by the probe's tests over real channels.

#![allow(dead_code)]

use std::thread;
use std::time::{Duration, Instant};

/// Waits until `cond` holds (a probe thread has subscribed, a peer has appeared), at most
/// 10 s: long enough for a loaded machine, short enough that a hang fails the test.
pub fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "timed out waiting for {what}"
        );
        thread::sleep(Duration::from_millis(2));
    }
}
