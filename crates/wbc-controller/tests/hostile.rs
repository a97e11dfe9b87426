//! The daemon's behaviour towards a broken peer and its log output.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use wbc_ipc::ChannelNames;

const BIN: &str = env!("CARGO_BIN_EXE_wbc-controller");

/// Colour escapes belong on a terminal only: a log file or a pipe gets plain text.
#[test]
fn no_colour_escapes_when_the_log_is_not_a_terminal() {
    let out = Command::new(BIN)
        .args(["--config", "/nonexistent/controller.toml", "--check-config"])
        .env_remove("NO_COLOR")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("/nonexistent/controller.toml"), "{stderr}");
    assert!(!stderr.contains('\u{1b}'), "escape codes in a pipe: {stderr:?}");
}

/// A robot that advertises its joints and then publishes nothing: the daemon says so
/// every few seconds instead of waiting without a word.
#[test]
fn a_robot_that_never_publishes_a_state_is_reported() {
    let names = ChannelNames::unique_for_test("silent");
    let model = full_model();
    let st = standing(&model);
    let robot = FakeRobot::new(&names, &st.names, &model, &st);
    let log = std::env::temp_dir().join(format!("wbc-controller-silent-{}.log", std::process::id()));
    let config = log.with_extension("toml");
    std::fs::write(
        &config,
        format!("[model]\npath = \"{}\"\n", model_path().display()),
    )
    .unwrap();
    let mut child = Command::new(BIN)
        .args(["--config", config.to_str().unwrap(), "--mode", "lockstep"])
        .args([
            "--prefix",
            names.robot(),
            "--controller-prefix",
            names.controller(),
        ])
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    // A hang guard, not a timing check: the warning comes every 5 s.
    let start = Instant::now();
    let text = loop {
        robot.advertise_only();
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if text.contains("has published no state") || start.elapsed() > Duration::from_secs(60) {
            break text;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the daemon exited with {status}: {text}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_file(&log);
    let _ = std::fs::remove_file(&config);
    assert!(
        text.contains(&format!(
            "the robot advertises {} joints but has published no state on {}",
            st.names.len(),
            names.service_name(wbc_ipc::Channel::JointState)
        )),
        "{text}"
    );
}
