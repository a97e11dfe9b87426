//! Closed loop: the emulated iCub of `wbc-plant` (its library and its channel loop, in a
//! thread) and the daemon's own lock-step loop (in another thread), over real iceoryx2
//! channels, with the shipped configuration: the seed's lateral CoM sway. The test thread
//! only reads telemetry and ground truth, like the probe.

mod common;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::*;
use wbc_controller::config::LoopMode;
use wbc_controller::run::run;
use wbc_controller::SafeReason;
use wbc_ipc::{ground_truth, telemetry, ChannelNames, ControllerState, GroundTruth, Telemetry};
use wbc_plant::run::RunOptions;
use wbc_plant::{Plant, PlantConfig, TimeMode};

/// Robot seconds of the run: checking 0.5 s, blend 1 s, ramp 1.5 s, then most of a sway
/// period (6.7 s at 0.15 Hz) to see the CoM go to both sides.
const DURATION_S: f64 = 8.0;

struct Run {
    samples: Vec<Telemetry>,
    end: wbc_controller::run::RunEnd,
    misses: u64,
    rejects: u64,
    fell: bool,
    summary: wbc_ipc::plant_summary::PlantRunSummary,
}

/// Plant and daemon in lock-step for `duration` s of robot time, the shipped configuration.
fn closed_loop(tag: &str, duration: f64) -> Run {
    let names = ChannelNames::unique_for_test(tag);
    // Subscribe before anything publishes, so that no run misses its first samples.
    let node = wbc_ipc::create_node("test-probe").unwrap();
    let tele_rx = telemetry(&node, &names).unwrap().subscriber().unwrap();
    let truth_rx = ground_truth(&node, &names).unwrap().subscriber().unwrap();
    let plant_stop = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        mode: TimeMode::Lockstep,
        duration: Some(duration + 1.0),
        names: names.clone(),
        lockstep_timeout: Duration::from_secs(5),
        lockstep_start_timeout: Some(Duration::from_secs(60)),
        joint_info_period: 1.0,
        real_time_factor: 1.0,
        stop: plant_stop,
        node_name: "test-plant".into(),
    };
    let plant = std::thread::spawn(move || {
        let mut plant = Plant::new(full_model(), &PlantConfig::default()).unwrap();
        wbc_plant::run::run(&mut plant, &opts).unwrap()
    });

    let ctrl_names = names.clone();
    let controller = std::thread::spawn(move || {
        let mut d = daemon(shipped_config(LoopMode::Lockstep), &ctrl_names);
        let end = run(&mut d, &AtomicBool::new(false), Some(duration)).unwrap();
        (end, d.deadline_misses(), d.rejects().total())
    });

    let mut samples: Vec<Telemetry> = Vec::new();
    let mut fell = false;
    let mut truth = GroundTruth::zeroed();
    let start = Instant::now();
    while !controller.is_finished() {
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "the closed loop did not finish"
        );
        while let Some(t) = tele_rx.receive().unwrap() {
            samples.push(t);
        }
        while truth_rx.latest_into(&mut truth).unwrap() > 0 {
            fell |= truth.fell != 0;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    while let Some(t) = tele_rx.receive().unwrap() {
        samples.push(t);
    }
    let (end, misses, rejects) = controller.join().unwrap();
    let summary = plant.join().unwrap();
    Run {
        samples,
        end,
        misses,
        rejects,
        fell,
        summary,
    }
}

// Unoptimised, the two simulations take minutes; the numerics are meant for --release.
#[test]
#[cfg_attr(debug_assertions, ignore = "slow without optimisation: run with --release")]
fn balances_the_emulated_icub_through_the_seeds_sway() {
    let closed = closed_loop("closedloop", DURATION_S);
    let samples = &closed.samples;

    // The telemetry stream is in order, and the test thread saw nearly all of it. Not
    // all: in lock step the loop runs several times faster than real time, and on a
    // shared VM the reader's vCPU can be descheduled for longer than the 256-sample queue
    // lasts (a loss the loop does not cause and cannot see; seen once in CI: 56 of 3277).
    let mut lost = 0;
    for w in samples.windows(2) {
        assert!(w[1].header.seq > w[0].header.seq, "telemetry out of order");
        lost += w[1].header.seq - w[0].header.seq - 1;
    }
    let span = samples.last().unwrap().header.seq - samples[0].header.seq + 1;
    assert!(
        lost * 20 <= span,
        "the test thread lost {lost} of {span} telemetry samples"
    );
    assert_eq!(closed.end.stopped_by, SafeReason::DurationElapsed);
    assert_eq!(closed.end.fault, None, "the controller went safe for a fault");
    assert!(!closed.fell, "the robot fell");
    assert_eq!(closed.rejects, 0);
    assert_eq!(closed.summary.watchdog_events, 0);
    assert_eq!(closed.summary.bad_commands, 0);

    let first_blend = samples
        .iter()
        .find(|t| t.controller_state == ControllerState::Blending as u32)
        .expect("never blended in");
    let take_over = first_blend.state_sim_time_ns as f64 * 1e-9;
    // The reference starts where the CoM was at take-over.
    let y0 = first_blend.com_ref[1];
    let balancing: Vec<&Telemetry> = samples
        .iter()
        .filter(|t| t.controller_state == ControllerState::Balancing as u32)
        .collect();
    assert!(!balancing.is_empty());
    // After the ramp: tracking error and how far the CoM actually went.
    let swaying: Vec<&&Telemetry> = balancing
        .iter()
        .filter(|t| t.state_sim_time_ns as f64 * 1e-9 > take_over + 1.5)
        .collect();
    let err: Vec<f64> = swaying
        .iter()
        .map(|t| {
            (0..3)
                .map(|k| (t.com[k] - t.com_ref[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let rms = (err.iter().map(|e| e * e).sum::<f64>() / err.len() as f64).sqrt();
    let max = err.iter().cloned().fold(0.0, f64::max);
    let y: Vec<f64> = swaying.iter().map(|t| t.com[1]).collect();
    let (ymin, ymax) = y
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let tau_max = balancing
        .iter()
        .flat_map(|t| t.tau[..t.n as usize].iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let fz_min = balancing
        .iter()
        .flat_map(|t| [t.wrench_meas[2], t.wrench_meas[8]])
        .fold(f64::MAX, f64::min);
    let compute: Vec<u64> = samples
        .iter()
        .filter(|t| t.controller_state >= ControllerState::Blending as u32)
        .map(|t| t.compute_end_ns - t.compute_start_ns)
        .collect();
    let mean_us = compute.iter().sum::<u64>() as f64 / compute.len() as f64 * 1e-3;
    println!(
        "closed loop: take-over at {take_over:.3} s; CoM error after the ramp RMS {:.3} mm, max {:.3} mm; \
         CoM y from {:+.2} to {:+.2} mm around its start; |τ| ≤ {tau_max:.1} N·m; foot normal force ≥ {fz_min:.1} N; \
         compute {mean_us:.0} µs per tick on average; {} deadline misses (lock-step: not a fault); plant {:.1}× real time",
        rms * 1e3,
        max * 1e3,
        (ymin - y0) * 1e3,
        (ymax - y0) * 1e3,
        closed.misses,
        closed.summary.real_time_factor
    );
    assert!(rms < 1e-3 && max < 3e-3, "CoM tracking: RMS {rms} m, max {max} m");
    // The sway reached close to both extremes of its 2 cm amplitude.
    assert!(
        ymax - y0 > 0.015 && y0 - ymin > 0.015,
        "CoM y range [{ymin}, {ymax}] around {y0}"
    );
    assert!(fz_min > 20.0, "a foot nearly lifted: {fz_min} N");
}

/// The same lock-step run twice gives the same torques, bit for bit: the law's time and
/// every decision come from the messages, not from the wall clock.
#[test]
#[cfg_attr(debug_assertions, ignore = "slow without optimisation: run with --release")]
fn lockstep_runs_are_bit_for_bit_repeatable() {
    let key = |run: &Run| -> Vec<(u64, u32, Vec<u64>)> {
        run.samples
            .iter()
            .map(|t| {
                let bits = t.tau[..t.n as usize]
                    .iter()
                    .chain(&t.com)
                    .chain(&t.wrench_ref)
                    .map(|v| v.to_bits())
                    .collect();
                (t.state_seq, t.controller_state, bits)
            })
            .collect()
    };
    let a = closed_loop("repeat-a", 2.0);
    let b = closed_loop("repeat-b", 2.0);
    assert!(a
        .samples
        .iter()
        .any(|t| t.controller_state == ControllerState::Balancing as u32));
    // Compared tick by tick, keyed by the state each tick answered, while the law runs
    // (blending and balancing). The stop hands the robot back to position hold, and how many ticks pass
    // before the plant's answer arrives depends on the scheduler, so the phase's end is
    // not compared; and the test thread, not the loop, may drop a telemetry sample when
    // the machine starves it for longer than the queue lasts, so a missing key is
    // tolerated while a differing one is not.
    let law = [
        ControllerState::Blending as u32,
        ControllerState::Balancing as u32,
    ];
    let by_state = |k: Vec<(u64, u32, Vec<u64>)>| -> std::collections::BTreeMap<u64, Vec<u64>> {
        let mut m = std::collections::BTreeMap::new();
        for (seq, state, bits) in k {
            if law.contains(&state) {
                m.entry(seq).or_insert(bits);
            }
        }
        m
    };
    let (ka, kb) = (by_state(key(&a)), by_state(key(&b)));
    let mut common = 0;
    for (seq, bits) in &ka {
        if let Some(other) = kb.get(seq) {
            assert_eq!(bits, other, "runs differ at state {seq}");
            common += 1;
        }
    }
    // 2 s of robot time at 1 kHz: 0.5 s checking, then 1 s blending and 0.5 s balancing,
    // about 1500 ticks of the law. A CI run's starved test thread lost 104 of one run's
    // samples (the 256-sample queue overflowed): require two thirds in common, every one
    // of them equal bit for bit.
    eprintln!(
        "{common} ticks of the law compared ({} and {} received)",
        ka.len(),
        kb.len()
    );
    assert!(
        common > 1000,
        "only {common} ticks of the law in common ({} and {})",
        ka.len(),
        kb.len()
    );
}
