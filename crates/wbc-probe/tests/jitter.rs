//! `wbc-probe jitter` end to end: its JSON is complete and self-consistent, bad arguments
//! are refused naming the option, `--require-ok` sets the exit status. The timing figures
//! themselves are never asserted on: the test machine is noisy.

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

fn probe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wbc-probe"))
}

fn temp_json(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("wbc-probe-jitter-{tag}-{}.json", std::process::id()));
    let _ = std::fs::remove_file(&p);
    p
}

/// `wbc-probe jitter ARGS --json JSON`.
fn jitter(args: &[&str], json: &std::path::Path) -> Output {
    probe()
        .arg("jitter")
        .args(args)
        .arg("--json")
        .arg(json)
        .output()
        .unwrap()
}

fn run_json(tag: &str, args: &[&str]) -> (Output, Value) {
    let json = temp_json(tag);
    let out = jitter(args, &json);
    let text = std::fs::read_to_string(&json).unwrap_or_else(|e| {
        panic!(
            "no JSON written ({e}); status {:?}, stderr:\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let _ = std::fs::remove_file(&json);
    (out, serde_json::from_str(&text).unwrap())
}

fn f(v: &Value, ptr: &str) -> f64 {
    v.pointer(ptr)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("{ptr} missing or not a number in {v}"))
}

fn u(v: &Value, ptr: &str) -> u64 {
    v.pointer(ptr)
        .and_then(Value::as_u64)
        .unwrap_or_else(|| panic!("{ptr} missing or not a count in {v}"))
}

/// Every relation between the fields that must hold whatever the machine's timing.
fn check_consistent(v: &Value, rate_hz: f64, duration_s: f64, threshold_us: f64) {
    assert_eq!(f(v, "/rate_hz"), rate_hz, "{v}");
    assert_eq!(f(v, "/duration_s"), duration_s, "{v}");
    assert!((f(v, "/period_us") - 1e6 / rate_hz).abs() < 1e-9, "{v}");
    assert!(v.get("priority").and_then(Value::as_u64).is_some(), "{v}");
    let wakeups = u(v, "/wakeups");
    let skipped = u(v, "/skipped_periods");
    // Every deadline is either woken up for or skipped after a late wake-up; on a loaded
    // machine many may be skipped, but at least the first deadline is measured.
    let planned = (rate_hz * duration_s).floor() as u64;
    assert_eq!(wakeups + skipped, planned, "{v}");
    assert!(wakeups >= 1, "{v}");
    assert_eq!(u(v, "/late_us/count"), wakeups, "{v}");
    let (p50, p99, p999, max) = (
        f(v, "/late_us/p50"),
        f(v, "/late_us/p99"),
        f(v, "/late_us/p999"),
        f(v, "/late_us/max"),
    );
    assert!(0.0 <= p50 && p50 <= p99 && p99 <= p999 && p999 <= max, "{v}");
    let over = u(v, "/late_over_period");
    assert!(over <= wakeups, "{v}");
    if over > 0 {
        assert!(
            max >= 1e6 / rate_hz,
            "late wake-ups counted but max < one period: {v}"
        );
    }
    if skipped > 0 {
        assert!(over > 0, "periods skipped without a wake-up one period late: {v}");
    }
    assert_eq!(f(v, "/max_late_us"), threshold_us, "{v}");
    let ok = v["verdict_ok"].as_bool().unwrap();
    assert_eq!(
        ok,
        p999 < threshold_us && over == 0,
        "verdict inconsistent with the figures: {v}"
    );
}

#[test]
fn a_short_check_writes_consistent_json_and_exits_0() {
    let (out, v) = run_json("default", &["--duration", "0.2"]);
    assert!(
        out.status.success(),
        "{:?}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    check_consistent(&v, 1000.0, 0.2, 200.0);
    assert_eq!(v["priority_requested"], Value::Null, "{v}");
    assert_eq!(u(&v, "/priority"), 0, "{v}");
    let table = String::from_utf8_lossy(&out.stdout);
    let verdict = table.lines().last().unwrap_or_default();
    let ok = v["verdict_ok"].as_bool().unwrap();
    assert!(
        verdict.starts_with(if ok {
            "verdict: this machine can hold 1000 Hz"
        } else {
            "verdict: this machine cannot hold 1000 Hz"
        }),
        "{table}"
    );
    assert!(table.contains("p99.9"), "{table}");
}

#[test]
fn rate_threshold_and_priority_are_taken_into_account() {
    // 500 Hz for 0.3 s: 150 deadlines, threshold given; SCHED_FIFO applied when permitted,
    // else a warning and the normal scheduler.
    let (out, v) = run_json(
        "options",
        &[
            "--rate",
            "500",
            "--duration",
            "0.3",
            "--max-late-us",
            "1500",
            "--priority",
            "10",
        ],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    check_consistent(&v, 500.0, 0.3, 1500.0);
    assert_eq!(u(&v, "/priority_requested"), 10, "{v}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    match u(&v, "/priority") {
        10 => assert!(v["warnings"].as_array().unwrap().is_empty(), "{v}"),
        0 => assert!(
            stderr.contains("SCHED_FIFO") && stderr.contains("warning"),
            "{stderr}"
        ),
        p => panic!("ran at priority {p}, asked for 10: {v}"),
    }
}

#[test]
fn require_ok_exits_5_when_the_machine_cannot_hold_the_rate() {
    // No wake-up is ever less than 1 ns late: with that threshold the verdict must fail.
    let (out, v) = run_json(
        "fail",
        &["--duration", "0.05", "--max-late-us", "0.001", "--require-ok"],
    );
    assert_eq!(v["verdict_ok"], Value::Bool(false), "{v}");
    assert_eq!(out.status.code(), Some(5), "{v}");
    // Without --require-ok the same verdict is only reported.
    let (out, v) = run_json("fail-report", &["--duration", "0.05", "--max-late-us", "0.001"]);
    assert_eq!(v["verdict_ok"], Value::Bool(false), "{v}");
    assert_eq!(out.status.code(), Some(0), "{v}");
    // With a generous threshold the status follows the verdict, whichever it is.
    let (out, v) = run_json(
        "generous",
        &["--duration", "0.05", "--max-late-us", "1e9", "--require-ok"],
    );
    check_consistent(&v, 1000.0, 0.05, 1e9);
    let expected = if v["verdict_ok"].as_bool().unwrap() { 0 } else { 5 };
    assert_eq!(out.status.code(), Some(expected), "{v}");
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    for (args, option) in [
        (&["--rate", "0"][..], "--rate"),
        (&["--rate", "-100"], "--rate"),
        (&["--rate", "fast"], "--rate"),
        (&["--duration", "-1"], "--duration"),
        (&["--duration=-0.5"], "--duration"),
        (&["--duration", "0"], "--duration"),
        (&["--priority", "0"], "--priority"),
        (&["--priority", "100"], "--priority"),
        (&["--max-late-us", "0"], "--max-late-us"),
    ] {
        let json = temp_json("bad");
        let out = jitter(args, &json);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(option),
            "{args:?}: the message does not name {option}: {stderr}"
        );
        assert!(!json.exists(), "{args:?}: a JSON was written");
    }
}

#[test]
fn help_lists_the_subcommand_and_its_options() {
    let out = probe().arg("--help").output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("jitter"));
    let out = probe().args(["jitter", "--help"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--rate",
        "--duration",
        "--priority",
        "--cpu",
        "--max-late-us",
        "--require-ok",
        "--json",
    ] {
        assert!(
            text.contains(flag),
            "`jitter --help` does not mention {flag}:\n{text}"
        );
    }
    assert!(text.contains("status") && text.contains('5'), "{text}");
}
