//! What works whatever the build: the configuration check, and a clear exit without YARP.

use std::process::Command;

fn wbc_yarp(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_wbc-yarp"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_shipped_configurations_check() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    for file in ["config/yarp.toml", "crates/wbc-yarp/tests/fake-robot.toml"] {
        let out = wbc_yarp(&["bridge", "--config", &format!("{root}/{file}"), "--check-config"]);
        assert!(out.status.success(), "{file}: {out:?}");
    }
}

#[test]
fn a_bad_configuration_is_exit_status_2_with_its_line() {
    let dir = std::env::temp_dir().join(format!("wbc-yarp-badcfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, "[[boards]]\nremote = \"/r/leg\"\njoints = []\n").unwrap();
    let out = wbc_yarp(&["bridge", "--config", path.to_str().unwrap()]);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:3:") && err.contains("boards[0].joints"),
        "{err}"
    );
}

#[test]
fn without_yarp_the_bridge_says_how_to_build_it() {
    if wbc_yarp::HAS_YARP {
        eprintln!("SKIPPED: this build has YARP");
        return;
    }
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fake-robot.toml");
    let out = wbc_yarp(&["bridge", "--config", cfg]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scripts/yarp --print-env"), "{err}");
}

#[test]
fn the_robot_configuration_checks_and_a_bad_one_is_located() {
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/yarp-robot.toml");
    let out = wbc_yarp(&["robot", "--config", cfg, "--check-config"]);
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("5 part(s) with 23 joints, 2 F/T server(s), IMU"),
        "{text}"
    );

    let dir = std::env::temp_dir().join(format!("wbc-yarp-badrobot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, "[[parts]]\nname = \"/left_leg\"\njoints = [\"l_knee\"]\n").unwrap();
    let out = wbc_yarp(&["robot", "--config", path.to_str().unwrap()]);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:2:") && err.contains("parts[0].name"),
        "{err}"
    );
}

#[test]
fn without_yarp_the_robot_says_how_to_build_it() {
    if wbc_yarp::HAS_YARP {
        eprintln!("SKIPPED: this build has YARP");
        return;
    }
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/yarp-robot.toml");
    let out = wbc_yarp(&["robot", "--config", cfg]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("scripts/yarp --print-env"));
}

/// The bridge's saturation and the controller's own torque limits agree on every joint of
/// the shipped iCub configurations: a controller that believes it may apply more than the
/// robot clamps at plans torques the robot does not deliver (the controller warns of it
/// at start). The controller's rule: the URDF's effort limit, or `default_torque_limit`
/// where the URDF has a placeholder (≥ 1000 N·m), unless `torque_limits` names the joint.
#[test]
fn the_bridge_and_the_controller_limit_the_torques_alike() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let read = |f: &str| std::fs::read_to_string(root.join(f)).unwrap();
    let bridge: wbc_yarp::config::BridgeConfig = toml::from_str(&read("config/yarp.toml")).unwrap();
    let ctrl: toml::Value = toml::from_str(&read("config/controller-icub.toml")).unwrap();
    let law = ctrl
        .as_table()
        .unwrap()
        .values()
        .find_map(|t| t.get("default_torque_limit").map(|_| t))
        .expect("a table with default_torque_limit");
    let default = law["default_torque_limit"].as_float().unwrap();
    let named = law["torque_limits"].as_table().unwrap();
    let urdf = read("models/iCubGenova04/model.urdf");
    for joint in bridge.joint_names() {
        let at = urdf
            .find(&format!("<joint name=\"{joint}\""))
            .unwrap_or_else(|| panic!("{joint} not in the URDF"));
        let limit = &urdf[at..];
        let limit = &limit[limit.find("<limit").unwrap()..];
        let effort: f64 = limit
            .split("effort=\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
            .and_then(|v| v.parse().ok())
            .unwrap();
        let controller = named
            .get(joint)
            .and_then(toml::Value::as_float)
            .unwrap_or(if effort >= 1000.0 { default } else { effort });
        assert_eq!(
            bridge.effort_limit(joint),
            controller,
            "{joint}: the bridge saturates at {} N·m, the controller at {controller}",
            bridge.effort_limit(joint)
        );
    }
}

/// Every number of the shipped bridge and robot files (with every default written out,
/// and an IMU, a realtime CPU and a per-joint effort limit where a file has none) set
/// outside its declared range is refused naming that key; a number without a declared
/// range fails here (`wbc_config::walk_every_key`).
#[test]
fn every_key_outside_its_range_is_refused() {
    use wbc_yarp::config::{ImuConfig, Loaded};
    use wbc_yarp::emulated_config::LoadedRobot;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let mut tried = 0;
    for file in ["config/yarp.toml", "crates/wbc-yarp/tests/fake-robot.toml"] {
        let text = std::fs::read_to_string(format!("{root}/{file}")).unwrap();
        let mut c = Loaded::from_text(&text, "yarp.toml").unwrap().config;
        c.realtime.cpu = Some(1);
        let first = c.boards[0].joints[0].clone();
        c.joints.effort_limits_nm.insert(first, 20.0);
        c.imu.get_or_insert(ImuConfig {
            remote: "/icub/head/inertials".into(),
            orientation_index: 0,
            gyro_index: 0,
            accelerometer_index: 0,
        });
        let full = toml::to_string(&c).unwrap();
        let load = |t: &str| Loaded::from_text(t, "yarp.toml").map(|_| ());
        match wbc_config::walk_every_key(&full, wbc_yarp::config::TABLES, load) {
            Ok(n) => tried += n,
            Err(f) => panic!("{file}: {} cases failed:\n{}", f.len(), f.join("\n")),
        }
    }
    let text = std::fs::read_to_string(format!("{root}/config/yarp-robot.toml")).unwrap();
    let c = LoadedRobot::from_text(&text, "yarp-robot.toml").unwrap().config;
    let full = toml::to_string(&c).unwrap();
    let load = |t: &str| LoadedRobot::from_text(t, "yarp-robot.toml").map(|_| ());
    match wbc_config::walk_every_key(&full, wbc_yarp::emulated_config::TABLES, load) {
        Ok(n) => tried += n,
        Err(f) => panic!("yarp-robot.toml: {} cases failed:\n{}", f.len(), f.join("\n")),
    }
    assert!(tried > 150, "{tried}");
}
