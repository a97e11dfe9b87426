//! The bridge's own overhead on both paths, in the loop it serves: the emulated iCub
//! (wbc-plant at 100 Hz behind `wbc-yarp robot`, its five boards, F/T and IMU servers on
//! a private YARP name server), `wbc-yarp bridge` on config/yarp.toml and `wbc-controller`
//! on config/controller-icub.toml in event mode, balancing, all on this machine. The
//! bridge is stopped with SIGTERM at the end and its exit summary printed: the state
//! path (sample arrival in YARP's port thread → state event notified) and the command
//! path (controller's publication → `setRefTorques` returned), each with its wake-up,
//! and the robot write alone. These are the histograms `wbc-probe latency` reads from
//! `{robot}/bridge/timing:o` over the whole run (take-over included).
//!
//! ```text
//! eval "$(scripts/yarp --print-env)"
//! cargo build --release --workspace --bins
//! cargo bench -p wbc-yarp --bench bridge_overhead            # 60 s of balancing
//! WBC_BENCH_SECONDS=300 cargo bench -p wbc-yarp --bench bridge_overhead
//! ```
//!
//! Priorities as in the closed-loop test: the bridge and the controller on SCHED_FIFO
//! at `WBC_YARP_TEST_PRIORITY` (default 40), the plant and the robot side 5 below (they
//! stand for the robot's own computers); without the privilege everything runs on the
//! normal scheduler and the output says so. A real-time measurement, never a test.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use common::{Proc, Yarp};
use wbc_ipc::ChannelNames;

fn main() {
    // `cargo test --benches` runs this too: only `cargo bench` (which passes `--bench`)
    // measures.
    if !std::env::args().any(|a| a == "--bench") {
        println!(
            "bridge_overhead: a measurement; run it with `cargo bench -p wbc-yarp --bench bridge_overhead`"
        );
        return;
    }
    let Some(y) = Yarp::start("bench") else { return };
    let mut y = y.with_server();
    let seconds: f64 = std::env::var("WBC_BENCH_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60.0);
    let priority = common::test_priority();
    // Tried on a throw-away thread, as the processes will.
    let granted = priority > 0
        && std::thread::spawn(move || {
            let p = libc::sched_param {
                sched_priority: priority as i32,
            };
            // SAFETY: a plain system call on the calling thread.
            unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0 }
        })
        .join()
        .unwrap();
    y.hardware_priority = (granted && priority > 5).then(|| priority as i32 - 5);

    let plant_names = ChannelNames::unique_for_test("bench-plant");
    let ctrl_names = ChannelNames::unique_for_test("bench-ctrl");
    let (mut plant, mut robot) = y.emulated_icub(&plant_names, 1.0);
    let mut bridge_cfg = common::bridge_config(&ctrl_names, 1.0);
    // `WBC_BENCH_BRIDGE_CPU=N`: the bridge pinned to CPU N (`[realtime] cpu`; YARP's
    // threads inherit it).
    let cpu = std::env::var("WBC_BENCH_BRIDGE_CPU")
        .ok()
        .filter(|v| v.parse::<usize>().is_ok());
    if let Some(c) = &cpu {
        bridge_cfg = common::replace_line(&bridge_cfg, "# cpu", &format!("cpu = {c}"));
    }
    let mut bridge = y.bridge(&bridge_cfg);
    let mut ctrl = y.controller(&ctrl_names);
    let start = Instant::now();
    let alive = |p: &mut [&mut Proc]| p.iter_mut().all(|p| p.running());
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        assert!(
            alive(&mut [&mut plant, &mut robot, &mut ctrl]) && bridge.child.try_wait().unwrap().is_none(),
            "a process stopped; bridge log:\n{}\ncontroller log:\n{}",
            bridge.log(),
            ctrl.log()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let safe = ctrl
        .log()
        .lines()
        .find(|l| l.contains("→ safe"))
        .map(str::to_string);
    // The robot side first: its summary says how close the commands came to its timeout.
    robot.signal(libc::SIGTERM);
    let until = Instant::now() + Duration::from_secs(5);
    while robot.running() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    let gaps = robot.log().lines().find_map(|l| {
        l.split_once("in torque mode the longest")
            .map(|(_, r)| r.to_string())
    });
    bridge.terminate();
    let code = bridge.wait(Duration::from_secs(10));
    let log = bridge.log();
    let line = log
        .lines()
        .find_map(|l| l.split_once("bridge overhead").map(|(_, r)| r.to_string()))
        .unwrap_or_else(|| panic!("no overhead line (exit {code:?}):\n{log}"));
    println!(
        "bridge overhead in the closed loop (emulated iCub at 100 Hz behind wbc-yarp robot, controller balancing), {seconds:.0} s, {}:",
        if granted {
            format!(
                "bridge and controller SCHED_FIFO {priority}, plant and robot side {}{}",
                priority.saturating_sub(5),
                cpu.as_ref().map(|c| format!(", the bridge pinned to CPU {c}")).unwrap_or_default()
            )
        } else {
            "normal scheduler (no SCHED_FIFO privilege, or WBC_YARP_TEST_PRIORITY=0)".into()
        }
    );
    for part in line.trim_start_matches(':').split(';') {
        println!("  {}", part.trim());
    }
    if let Some(g) = gaps {
        println!("  robot side: the longest{g}");
    }
    if let Some(s) = safe {
        println!("  (the controller went safe during the run: {s})");
    }
}
