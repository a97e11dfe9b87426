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
    let mut child = lockstep_controller(&config, &names)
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

/// A gain of 1e308 or a CoM amplitude of 1e6 m passed `--check-config`: every quantity has
/// a plausible range, checked there, reported with line and key in scientific notation.
#[test]
fn check_config_refuses_implausible_values() {
    let shipped = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/controller.toml"
    ))
    .unwrap();
    let model = model_path().display().to_string();
    for (from, to, expected) in [
        (
            "posture_stiffness = 50.0",
            "posture_stiffness = 1e308",
            "key `control.gains.posture_stiffness`: 1e308 s⁻² is outside the plausible range 0 < value ≤ 100000 s⁻²",
        ),
        (
            "amplitude = 0.02",
            "amplitude = 1e6",
            "key `control.com_reference.amplitude`: 1e6 m is outside the plausible range 0 ≤ value ≤ 0.2 m",
        ),
    ] {
        assert!(shipped.contains(from), "{from}");
        let text = shipped.replace(from, to).replace(
            "path = \"models/iCubGenova04/model.urdf\"",
            &format!("path = {model:?}"),
        );
        let path = std::env::temp_dir().join(format!("wbc-controller-range-{}.toml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let out = Command::new(BIN)
            .args(["--config", path.to_str().unwrap(), "--check-config"])
            .output()
            .unwrap();
        let _ = std::fs::remove_file(&path);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(expected), "expected `{expected}` in {err}");
        assert!(err.contains(&format!("{}:", path.display())), "{err}");
    }
}
