//! The real `wbc-controller` binary against the fake robot: start, take over, SIGTERM.

mod common;

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use wbc_ipc::{telemetry, ChannelNames, ControlMode, ControllerState, Telemetry};

const BIN: &str = env!("CARGO_BIN_EXE_wbc-controller");

fn write_config(tag: &str, body: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("wbc-controller-{tag}-{}.toml", std::process::id()));
    let text = format!("[model]\npath = \"{}\"\n{body}", model_path().display());
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn sigterm_goes_safe_asks_for_position_hold_and_exits_0() {
    let names = ChannelNames::unique_for_test("sigterm");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    let config = write_config(
        "sigterm",
        "[control]\nblend_s = 0.05\n[loop]\nchecking_s = 0.02\n",
    );
    let node = wbc_ipc::create_node("test-telemetry").unwrap();
    let tele_rx = telemetry(&node, &names).unwrap().subscriber().unwrap();

    let mut child = lockstep_controller(&config, &names)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    let start = Instant::now();
    let mut signalled = false;
    let mut tele = Telemetry::zeroed();
    let status = loop {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the daemon did not finish"
        );
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        // Lock-step from the robot's side: publish, wait (a while) for the answer.
        robot.publish();
        let asked = Instant::now();
        while asked.elapsed() < Duration::from_millis(200) {
            robot.serve_modes();
            if robot.commands().iter().any(|c| c.state_seq == robot.seq) {
                break;
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        if !signalled
            && tele_rx.latest_into(&mut tele).unwrap() > 0
            && tele.controller_state == ControllerState::Balancing as u32
        {
            // SAFETY: plain kill(2) of our own child.
            assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) }, 0);
            signalled = true;
        }
    };
    let mut stderr = String::new();
    child.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
    let _ = std::fs::remove_file(&config);
    assert!(signalled, "never saw the daemon balancing; its log:\n{stderr}");
    assert_eq!(status.code(), Some(0), "log:\n{stderr}");
    robot.serve_modes();
    assert_eq!(
        robot.mode_requests,
        [ControlMode::Torque, ControlMode::Position],
        "log:\n{stderr}"
    );
    assert!(
        stderr.contains("→ safe: stop requested by a signal"),
        "log:\n{stderr}"
    );
    assert!(
        stderr.contains("the robot confirmed position mode"),
        "log:\n{stderr}"
    );
}

#[test]
fn check_config_reports_a_bad_key_with_file_line_and_exit_2() {
    let config = write_config("badkey", "[loop]\nrate_hz = 1000.0\nrate_hzz = 2\n");
    let out = Command::new(BIN)
        .args(["--config", config.to_str().unwrap(), "--check-config"])
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&config);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    let expected = format!("{}:5:1: key `loop.rate_hzz`", config.display());
    assert!(stderr.contains(&expected), "expected `{expected}` in:\n{stderr}");
}

#[test]
fn check_config_accepts_the_shipped_file() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/controller.toml");
    let out = Command::new(BIN)
        .args(["--config", path, "--check-config"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("controlled: 23 joints"), "{stdout}");
}
