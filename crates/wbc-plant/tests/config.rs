//! The shipped configuration, and errors that name the file, the line and the key.

mod common;

use std::path::PathBuf;
use std::process::Command;

use wbc_plant::{LoadedConfig, Plant, PlantConfig, PlantError};

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/plant.toml")
}

#[test]
fn the_shipped_configuration_is_the_default() {
    let loaded = LoadedConfig::from_file(shipped()).unwrap();
    let expected = PlantConfig {
        model: Some("../models/iCubGenova04/model.urdf".into()),
        ..PlantConfig::default()
    };
    assert_eq!(loaded.config, expected);
    assert_eq!(
        loaded.model_path().unwrap().canonicalize().unwrap(),
        common::model_path().canonicalize().unwrap()
    );
}

/// The error `Plant::new` gives for configuration `text`, located in it.
fn model_error(text: &str) -> String {
    let loaded = LoadedConfig::from_str(text, "test/plant.toml").expect("parses");
    match Plant::new(common::model(), &loaded.config) {
        Err(PlantError::Config(k)) => loaded.error(&k).to_string(),
        Err(other) => panic!("expected a configuration error, got {other}"),
        Ok(_) => panic!("the configuration was accepted"),
    }
}

#[test]
fn model_checks_name_line_and_key() {
    let e = model_error("[initial_posture]\nsettle_time_s = 0.0\n\n[initial_posture.joints]\nl_kne = 0.3\n");
    assert!(
        e.starts_with("test/plant.toml:5:1: initial_posture.joints.l_kne: the model has no joint `l_kne`"),
        "{e}"
    );
    let e = model_error("[initial_posture.joints]\nl_knee = 1.5\n");
    assert!(
        e.starts_with("test/plant.toml:2:1: initial_posture.joints.l_knee: 1.5 rad is outside"),
        "{e}"
    );
    let e = model_error("[joints]\nheld = [\"neck_*\", \"tail_*\"]\n");
    assert!(e.starts_with("test/plant.toml:2:"), "{e}");
    assert!(e.contains("joints.held[1]: `tail_*` matches no joint"), "{e}");
    let e = model_error("[joints.effort_limits]\n\"*_knee\" = 30.0\n\"l_*\" = 20.0\n");
    assert!(e.contains("joint `l_knee` is matched by both"), "{e}");
    let e = model_error("[[push]]\nlink = \"chest\"\nstart_s = 1.0\nduration_s = 0.1\n[[push]]\nlink = \"chset\"\nstart_s = 1.0\nduration_s = 0.1\n");
    assert!(
        e.starts_with("test/plant.toml:6:1: push[1].link: the model has no link `chset`"),
        "{e}"
    );
    let e = model_error("[contact]\nleft_sole = \"l_foot\"\n");
    assert!(e.starts_with("test/plant.toml:2:1: contact.left_sole:"), "{e}");
    let e = model_error("[contact]\nleft_sole = \"l_hand\"\n");
    assert!(
        e.starts_with("test/plant.toml:2:1: contact.left_sole: `l_hand` is"),
        "{e}"
    );
    assert!(e.contains("not a foot"), "{e}");
    // A reason given skips the check (a hand is then refused, if at all, for another reason).
    let loaded = LoadedConfig::from_str(
        "[contact]\nleft_sole = \"l_hand\"\nsole_frame_reason = \"a test of the key\"\n",
        "test/plant.toml",
    )
    .unwrap();
    if let Err(e) = Plant::new(common::model(), &loaded.config) {
        assert!(!e.to_string().contains("not a foot"), "{e}");
    }
    let e = model_error("[sensors.ft_offset]\nl_hand_ft = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n");
    assert!(
        e.contains("sensors.ft_offset.l_hand_ft: no such F/T sensor"),
        "{e}"
    );
}

#[test]
fn the_binary_reports_a_bad_file_and_exits_with_status_2() {
    let dir = std::env::temp_dir().join(format!("wbc-plant-config-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, "[contact]\nfriction = 0.5\nnormal_stifness = 1e6\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_wbc-plant"))
        .arg("--config")
        .arg(&file)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "{}:3:1: contact.normal_stifness: unknown field",
            file.display()
        )),
        "{err}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_wbc-plant"))
        .args(["--mode", "slow"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("invalid value 'slow' for '--mode <MODE>'"), "{err}");
    assert!(
        err.contains("[possible values: realtime, lockstep, fast]"),
        "{err}"
    );
}

/// Every number of the shipped files, with every default written out and the tables no
/// shipped file has (a push, per-joint gains, F/T offsets, a sole rectangle), set outside
/// its declared range (just outside, ±1e300, ±inf, NaN) is refused by the loader naming
/// that key; a number without a declared range fails here (`wbc_config::walk_every_key`).
#[test]
fn every_key_outside_its_range_is_refused() {
    let load = |text: &str| LoadedConfig::from_str(text, "test/plant.toml").map(|_| ());
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let mut tried = 0;
    for name in ["plant.toml", "plant-icub.toml"] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let mut c = LoadedConfig::from_str(&text, "test/plant.toml").unwrap().config;
        c.pushes.push(wbc_plant::config::PushConfig {
            link: "chest".into(),
            force: [0.0, 40.0, 0.0],
            torque: [0.0, 0.0, 1.0],
            start: 1.0,
            duration: 0.1,
        });
        c.position_control
            .gains
            .insert("l_knee".into(), wbc_plant::config::Gains { kp: 100.0, kd: 1.0 });
        c.sensors
            .ft_offset
            .insert("l_leg_ft".into(), [1.0, 0.0, 0.0, 0.0, 0.1, 0.0]);
        c.contact.sole_x = Some([-0.05, 0.1]);
        c.contact.sole_y = Some([-0.03, 0.04]);
        let full = toml::to_string(&c).unwrap();
        match wbc_config::walk_every_key(&full, wbc_plant::config::TABLES, load) {
            Ok(n) => tried += n,
            Err(faults) => panic!("{name}: {} cases failed:\n{}", faults.len(), faults.join("\n")),
        }
    }
    assert!(tried > 400, "{tried}");
}
