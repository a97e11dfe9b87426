//! The tick's torques on recorded seed states, unchanged to 1e-12 (issue "Speed at the
//! limit": a faster tick must compute the same torques).
//!
//! `tests/fixtures/seed_ticks.json` holds 200 consecutive states of the seed experiment as
//! the emulated iCub published them (joint positions, velocities and torques by name, the
//! foot F/T readings; `scripts/gen-tick-fixture` records them). A fresh law (the shipped
//! gains, the CoM held where it starts, no blend, no IMU: the tick of the `tick` benchmark)
//! is fed them one after another, and its torques are compared with
//! `tests/fixtures/seed_ticks_torques.json`. Those were written by this test with
//! `WBC_BLESS_TICKS=1` from the code of the commit that added them: they are this law's
//! own torques, kept to catch any change of its arithmetic, not a reference for its
//! correctness (that is the Pinocchio fixtures', the QP's cross-check against Clarabel's
//! and the closed-loop tests'). A change that moves them beyond 1e-12 must be blessed
//! again on purpose, and its commit must say why.
//!
//! "To 1e-12" is normwise, per tick: the largest change of any joint's torque relative to
//! the tick's largest torque (at least 1 N·m). A joint whose torque is near zero cannot be
//! held to 1e-12 of itself, nor of 1 N·m: the task Gram matrix ΛΛᵀ has a condition
//! number near 5 · 10⁵ on the standing iCub, and factoring it by another correct order of
//! operations than faer's fused multiply-add kernels moves `torso_roll` by more than
//! 10⁻¹² N·m: nalgebra's fixed-size Cholesky by 2.3 · 10⁻¹², 2.6 · 10⁻¹³ of that tick's
//! torques; the hierarchy's own (`small_cholesky`) by 1.4 · 10⁻¹², 1.6 · 10⁻¹³.

mod common;

use std::path::PathBuf;

use serde_json::Value;
use wbc_control::config::ComReference;
use wbc_control::{Controller, Inputs};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// The law's torques on every recorded state, in the model's joint order.
fn replay() -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(fixture("seed_ticks.json")).expect("seed_ticks.json");
    let rec: Value = serde_json::from_str(&text).expect("seed_ticks.json: JSON");
    let names: Vec<String> = rec["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    let cfg = wbc_control::config::ControlConfig {
        com_reference: ComReference::Hold,
        blend_s: 0.0,
        ..common::seed_sway()
    };
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let model_names: Vec<String> = ctrl.model().joint_names().to_vec();
    // The recording's index of each model joint, by name.
    let from: Vec<usize> = model_names
        .iter()
        .map(|n| {
            names
                .iter()
                .position(|r| r == n)
                .unwrap_or_else(|| panic!("joint {n} is not in the recording"))
        })
        .collect();
    let pick = |v: &[f64]| from.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let mut torques = Vec::new();
    for (k, tick) in rec["ticks"].as_array().unwrap().iter().enumerate() {
        let (q, v, tau) = (
            pick(&numbers(&tick["position"])),
            pick(&numbers(&tick["velocity"])),
            pick(&numbers(&tick["torque"])),
        );
        let ft = |key: &str| -> [f64; 6] { numbers(&tick[key]).try_into().expect("6 numbers") };
        let inputs = Inputs {
            time: tick["time_s"].as_f64().unwrap(),
            joint_positions: &q,
            joint_velocities: &v,
            joint_torques: &tau,
            ft_left: ft("ft_left"),
            ft_right: ft("ft_right"),
            imu: None,
        };
        if k == 0 {
            ctrl.start(&inputs).unwrap();
        }
        let out = ctrl.update(&inputs).unwrap_or_else(|e| panic!("tick {k}: {e}"));
        torques.push(out.tau.clone());
    }
    (model_names, torques)
}

#[test]
fn the_torques_on_the_recorded_seed_states_are_unchanged() {
    let (names, torques) = replay();
    let path = fixture("seed_ticks_torques.json");
    if std::env::var_os("WBC_BLESS_TICKS").is_some() {
        let doc = serde_json::json!({
            "source": "tests/tick_regression.rs with WBC_BLESS_TICKS=1: the law's torques on tests/fixtures/seed_ticks.json, model joint order, N·m",
            "joint_names": names,
            "torques": torques,
        });
        std::fs::write(&path, serde_json::to_string(&doc).unwrap() + "\n").unwrap();
        eprintln!("blessed {}", path.display());
        return;
    }
    let text =
        std::fs::read_to_string(&path).expect("seed_ticks_torques.json (bless with WBC_BLESS_TICKS=1)");
    let want: Value = serde_json::from_str(&text).unwrap();
    let want_names: Vec<&str> = want["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(want_names, names, "the model's joint order changed");
    let want = want["torques"].as_array().unwrap();
    assert_eq!(want.len(), torques.len());
    let (mut worst, mut worst_abs) = ((0.0, 0, 0), 0.0f64);
    for (k, (w, got)) in want.iter().zip(&torques).enumerate() {
        let w = numbers(w);
        let scale = w.iter().fold(1.0f64, |m, t| m.max(t.abs()));
        for (j, (a, b)) in w.iter().zip(got).enumerate() {
            let rel = (a - b).abs() / scale;
            worst_abs = worst_abs.max((a - b).abs());
            if rel > worst.0 {
                worst = (rel, k, j);
            }
        }
    }
    let (rel, k, j) = worst;
    eprintln!(
        "largest change: {rel:e} of the tick's torques (tick {k}, {}); {worst_abs:e} N·m",
        names[j]
    );
    assert!(
        rel <= 1e-12,
        "tick {k}, {}: {rel:e} relative to the tick's largest blessed torque (bound 1e-12)",
        names[j]
    );
    // The replay is not idle: the law works through the sway (torques up to tens of N·m).
    let peak = torques.iter().flatten().fold(0.0f64, |m, t| m.max(t.abs()));
    assert!(peak > 5.0, "peak torque {peak}");
}

/// The replay sees what a tick sees: run twice, bit-identical (nothing carried over from
/// outside the law, no uninitialised scratch).
#[test]
fn the_replay_is_deterministic() {
    let (_, a) = replay();
    let (_, b) = replay();
    assert_eq!(a, b);
}
