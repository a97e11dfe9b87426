//! The binary's command line: help, usage errors, and `latency --duration --json` end to
//! end against a fake controller.

use std::process::{Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use wbc_ipc::iceoryx2::prelude::PortFactory;
use wbc_ipc::*;

fn probe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wbc-probe"))
}

#[test]
fn every_subcommand_has_help() {
    for (sub, flags) in [
        (
            "latency",
            &["--duration", "--json", "--prefix", "--controller-prefix"][..],
        ),
        ("list", &["--cleanup"]),
        ("record", &["--out", "--duration"]),
        ("plot", &["--input", "--out", "--sole", "HEEL,TOE,INNER,OUTER"]),
        ("summarize", &["--recording", "--latency", "--out"]),
        ("ping", &["--count", "--wake", "--process"]),
        ("push", &["--link", "--force", "--at", "--duration"]),
        (
            "walk",
            &[
                "--goal",
                "--velocity",
                "--stop",
                "--wait",
                "--controller-prefix",
                "next tick",
                "next touch-down",
                "clipped",
            ],
        ),
        ("jitter", &["--rate", "--duration", "--json", "--require-ok"]),
        ("walk-envelope", &["--runs", "--out", "walk-envelope.md"]),
    ] {
        let out = probe().args([sub, "--help"]).output().unwrap();
        assert!(out.status.success(), "{sub} --help failed");
        let text = String::from_utf8_lossy(&out.stdout);
        for f in flags {
            assert!(text.contains(f), "`{sub} --help` does not mention {f}:\n{text}");
        }
    }
}

#[test]
fn bad_arguments_exit_with_status_2_and_say_why() {
    let out = probe()
        .args([
            "push",
            "--link",
            "chest",
            "--force",
            "1,2",
            "--at",
            "1",
            "--duration",
            "1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("three comma-separated numbers"));
    // --at and --in together, or neither: usage errors naming both.
    let push = |start: &[&str]| {
        probe()
            .args(["push", "--link", "chest", "--force", "1,2,3", "--duration", "1"])
            .args(start)
            .output()
            .unwrap()
    };
    let out = push(&["--at", "1", "--in", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("'--at <SIM_S>' cannot be used with '--in <S>'"),
        "{err}"
    );
    let out = push(&[]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--at <SIM_S>"), "{err}");
    let out = probe()
        .args(["latency", "--prefix", "no-slash"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("must start with '/'"));
    let out = probe()
        .args(["summarize", "--recording", "/nonexistent/rec.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/rec.csv"));
    // One path for both recordings: refused before anything is written (both writers
    // used to report success and leave a file that was neither format), also when the
    // two spellings differ.
    let dir = std::env::temp_dir().join(format!("wbc-probe-cli-same-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("x.csv");
    let other = dir.join(".").join("x.csv");
    for mcap in [&csv, &other] {
        let out = probe()
            .args(["record", "--out"])
            .arg(&csv)
            .arg("--mcap")
            .arg(mcap)
            .args(["--duration", "1"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("are the same file"), "{err}");
        assert!(!csv.exists(), "nothing written");
    }
    let _ = std::fs::remove_dir_all(&dir);
    // serve's rate is a rate limit.
    for rate in ["1e-300", "1e300", "0", "nan", "-5"] {
        let out = probe()
            .args(["serve", &format!("--rate={rate}"), "--duration", "1"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--rate {rate}: {out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--rate"), "{err}");
    }
    // An axis that is not one lists the ones that are.
    let out = probe()
        .args(["summarize", "--recording", "rec.csv", "--axis", "w"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("invalid value 'w' for '--axis <AXIS>'") && err.contains("auto, x, y, z"),
        "{err}"
    );
    // A walk's sole box: four finite numbers, heel behind toe, inner edge inside the outer.
    for (sole, why) in [
        ("-0.05,0.1,-0.03", "want 4 numbers, got 3"),
        ("0.1,-0.05,-0.03,0.04", "HEEL < TOE"),
        ("-0.05,0.1,-0.03,nan", "finite"),
        ("-0.05,0.1,-0.03,x", "\"x\""),
    ] {
        let out = probe()
            .args(["plot", "--input", "rec.csv", "--out", "plots", "--sole", sole])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--sole {sole}: {out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--sole") && err.contains(why),
            "--sole {sole}: {err}"
        );
    }
}

/// `walk` takes exactly one of --goal, --velocity and --stop, each with three finite
/// numbers; anything else is a usage error (status 2) that says what is wrong, before any
/// channel is opened.
#[test]
fn walk_needs_exactly_one_command_of_three_finite_numbers() {
    let walk = |args: &[&str]| {
        let out = probe()
            .arg("walk")
            .args(args)
            // A prefix of its own: should a case slip through, it waits for nobody briefly.
            .args(["--controller-prefix", "/cli-walk-nobody", "--wait", "0.1"])
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = walk(&[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--goal <X,Y,YAW>") && err.contains("--velocity <VX,VY,WZ>") && err.contains("--stop"),
        "{err}"
    );
    for two in [
        &["--goal", "1,0,0", "--velocity", "0.1,0,0"][..],
        &["--goal", "1,0,0", "--stop"],
        &["--velocity", "0.1,0,0", "--stop"],
    ] {
        let (code, err) = walk(two);
        assert_eq!(code, Some(2), "{two:?}: {err}");
        assert!(err.contains("cannot be used with"), "{two:?}: {err}");
    }
    for (value, why) in [
        ("0.1,0", "three comma-separated numbers"),
        ("0.1,0,0,0", "three comma-separated numbers"),
        ("", "three comma-separated numbers"),
        ("0.1,x,0", "`x` in `0.1,x,0` is not a number"),
        ("nan,0,0", "is not finite"),
        ("0,inf,0", "is not finite"),
        ("0,0,-inf", "is not finite"),
    ] {
        for flag in ["--goal", "--velocity"] {
            let (code, err) = walk(&[flag, value]);
            assert_eq!(code, Some(2), "{flag} {value}: {err}");
            assert!(err.contains(why), "{flag} {value}: {err}");
        }
    }
    // --stop takes no value.
    let (code, err) = walk(&["--stop", "1,0,0"]);
    assert_eq!(code, Some(2), "{err}");
    let (code, err) = walk(&["--stop", "--wait", "nan"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--wait"), "{err}");
}

#[test]
fn latency_binary_writes_its_json_after_the_duration() {
    let names = ChannelNames::unique_for_test("cli-latency");
    let json = std::env::temp_dir().join(format!("wbc-probe-cli-{}.json", std::process::id()));
    let _ = std::fs::remove_file(&json);
    let mut child = probe()
        .args(["latency", "--duration", "2", "--display", "final", "--json"])
        .arg(&json)
        .args([
            "--prefix",
            names.robot(),
            "--controller-prefix",
            names.controller(),
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let node = create_node("fake-controller-cli").unwrap();
    let topic = telemetry(&node, &names).unwrap();
    let tx = topic.publisher().unwrap();
    let start = Instant::now();
    while topic.port_factory().dynamic_config().number_of_subscribers() == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the probe never subscribed"
        );
        thread::sleep(Duration::from_millis(5));
    }
    let mut k = 0u64;
    while child.try_wait().unwrap().is_none() && k < 10_000 {
        k += 1;
        let stamp = monotonic_ns();
        let t = Telemetry {
            header: Header::new(k, stamp, 0),
            state_seq: k,
            state_stamp_ns: stamp,
            compute_start_ns: stamp + 1_000,
            compute_end_ns: stamp + 16_000,
            torque_publish_ns: stamp + 70_000,
            period_ns: 1_000_000,
            ticks: k,
            controller_state: ControllerState::Balancing as u32,
            ..Telemetry::zeroed()
        };
        tx.publish(&t).unwrap();
        thread::sleep(Duration::from_millis(1));
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("sensor -> torque published"), "{table}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let count = v
        .pointer("/sensor_to_torque_us/count")
        .and_then(|c| c.as_u64())
        .unwrap();
    let received = v
        .pointer("/channels/telemetry/received")
        .and_then(|c| c.as_u64())
        .unwrap();
    assert!(count > 0 && count == received, "{v}");
    let p50 = v
        .pointer("/sensor_to_torque_us/p50")
        .and_then(|c| c.as_f64())
        .unwrap();
    assert!((p50 - 70.0).abs() < 0.1, "{v}");
    assert!((v["duration_s"].as_f64().unwrap() - 2.0).abs() < 0.5, "{v}");
    let _ = std::fs::remove_file(&json);
}
