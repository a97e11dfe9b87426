//! Configuration errors name the file, the line:column and the key.

mod common;

use wbc_controller::config::{ConfigError, LoadedConfig, LoopMode, DEFAULT_CONTROLLED_JOINTS};
use wbc_controller::ControllerConfig;

fn invalid(text: &str) -> (usize, usize, String, String, String) {
    match LoadedConfig::from_str(text, "/etc/wbc/ctrl.toml") {
        Err(e @ ConfigError::Invalid { .. }) => {
            let shown = e.to_string();
            let ConfigError::Invalid {
                line,
                column,
                key,
                message,
                ..
            } = e
            else {
                unreachable!()
            };
            (line, column, key, message, shown)
        }
        Err(e) => panic!("expected a located error, got {e}"),
        Ok(_) => panic!("accepted:\n{text}"),
    }
}

#[test]
fn the_shipped_configuration_loads_and_its_model_resolves() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/controller.toml");
    let loaded = LoadedConfig::from_file(path).unwrap();
    let c = &loaded.config;
    assert_eq!(c.model.controlled_joints, DEFAULT_CONTROLLED_JOINTS);
    assert_eq!(c.loop_.rate_hz, 1000.0);
    assert_eq!(c.loop_.mode, LoopMode::Periodic);
    assert!(matches!(
        c.control.com_reference,
        wbc_control::config::ComReference::Sinusoid { amplitude, frequency, axis, ramp_s, .. }
            if amplitude == 0.02 && frequency == 0.15 && axis == [0.0, 1.0, 0.0] && ramp_s == 1.5
    ));
    let model = loaded.load_model().unwrap();
    assert_eq!(model.njoints(), 32);
    wbc_controller::check_controller(c, &model).unwrap();
}

#[test]
fn an_empty_file_gives_the_documented_defaults() {
    let loaded = LoadedConfig::from_str("", "/x/c.toml").unwrap();
    assert_eq!(loaded.config, ControllerConfig::default());
    assert_eq!(loaded.config.model.controlled_joints.len(), 23);
    assert_eq!(loaded.config.loop_.stale_periods, 20);
}

#[test]
fn an_unknown_key_is_named_with_its_line() {
    let (line, col, key, message, shown) = invalid("[loop]\nrate_hz = 500.0\nrate = 3\n");
    assert_eq!((line, col), (3, 1));
    assert_eq!(key, "loop.rate");
    assert!(message.contains("unknown field `rate`"), "{message}");
    assert!(
        shown.starts_with("/etc/wbc/ctrl.toml:3:1: key `loop.rate`: "),
        "{shown}"
    );
}

#[test]
fn an_unknown_key_in_a_nested_table_is_named() {
    let (line, _, key, _, _) =
        invalid("[control]\nblend_s = 1.0\n\n[control.gains]\ncom_stifness = [1.0, 1.0, 1.0]\n");
    assert_eq!(line, 5);
    assert_eq!(key, "control.gains.com_stifness");
}

#[test]
fn a_value_of_the_wrong_type_is_named() {
    let (line, col, key, message, _) = invalid("[realtime]\nmlockall = \"yes\"\n");
    assert_eq!((line, col), (2, 12));
    assert_eq!(key, "realtime.mlockall");
    assert!(message.contains("bool"), "{message}");
}

#[test]
fn a_negative_gain_is_named_down_to_the_array_element() {
    let (line, col, key, message, _) =
        invalid("[control.gains]\nposture_damping = 14.0\ncom_stiffness = [400.0, -400.0, 400.0]\n");
    assert_eq!(key, "control.gains.com_stiffness[1]");
    assert_eq!((line, col), (3, 25));
    assert!(message.contains("-400"), "{message}");
}

#[test]
fn bad_loop_and_safety_values_are_named() {
    assert_eq!(invalid("[loop]\nmode = \"fast\"\n").2, "loop.mode");
    assert_eq!(invalid("[loop]\nrate_hz = 0.0\n").2, "loop.rate_hz");
    assert_eq!(invalid("[loop]\nstale_periods = 0\n").2, "loop.stale_periods");
    assert_eq!(invalid("[realtime]\npriority = 120\n").2, "realtime.priority");
    assert_eq!(
        invalid("[safety]\nmax_joint_velocity_s = 0.5\n").2,
        "safety.max_joint_velocity_s"
    );
    assert_eq!(
        invalid("[safety]\nmax_joint_velocity_s = -0.01\n").2,
        "safety.max_joint_velocity_s"
    );
    assert_eq!(
        invalid("[safety]\nweight_tolerance = 1.5\n").2,
        "safety.weight_tolerance"
    );
    assert_eq!(
        invalid("[channels]\nrobot_prefix = \"icub\"\n").2,
        "channels.robot_prefix"
    );
    assert_eq!(
        invalid("[control]\ncom_reference = { kind = \"sinusoid\", amplitude = 0.02, frequency = 0.15, axis = [0, 2, 0] }\n").2,
        "control.com_reference.axis[1]"
    );
    assert_eq!(
        invalid("[model]\ncontrolled_joints = [\"l_knee\", \"r_knee\", \"l_knee\"]\n").2,
        "model.controlled_joints[2]"
    );
    // Rules between keys: a floor above its ceiling, a sole of a nanometre, a plan's
    // shift of no duration (which faulted the law at its first step).
    let (_, _, key, message, _) =
        invalid("[control.distribution]\nmin_normal_force = 500.0\nmax_normal_force = 100.0\n");
    assert_eq!(key, "control.distribution.min_normal_force");
    assert!(message.contains("floor must be below the ceiling"), "{message}");
    let (_, _, key, message, _) = invalid("[control.estimator]\nsole_y = [-1e-9, 1e-9]\n");
    assert_eq!(key, "control.estimator.sole_y");
    assert!(message.contains("2e-9 m wide"), "{message}");
    assert_eq!(
        invalid("[control.sequence]\nshift_s = 0.0\n").2,
        "control.sequence.shift_s"
    );
}

/// The walk's rules between keys, each named: a width outside its bounds, ramps longer
/// than the double support, a touch-down CoP margin that leaves no room in the sole, a
/// plan entry that is two commands or none, entries out of
/// order, a plan without a walk, a walk beside a one-foot plan.
#[test]
fn bad_walk_values_are_named() {
    let walk = "[control.walk]\n";
    let key = |extra: &str| invalid(&format!("{walk}{extra}")).2;
    assert_eq!(
        key("[control.walk.limits]\nwidth = 0.3\n"),
        "control.walk.limits.width"
    );
    let (_, _, k, message, _) = invalid(&format!("{walk}unload_s = 0.15\nreload_s = 0.15\n"));
    assert_eq!(k, "control.walk.unload_s");
    assert!(message.contains("double_support_s"), "{message}");
    // A touch-down margin as wide as the sole: no CoP could ever confirm a landing.
    let (_, _, k, message, _) = invalid(&format!("{walk}touchdown_cop_margin = 0.04\n"));
    assert_eq!(k, "control.walk.touchdown_cop_margin");
    assert!(message.contains("leaves no room inside"), "{message}");
    assert_eq!(
        key("[[control.walk_plan]]\nat_s = 1.0\ngoal = [1.0, 0.0, 0.0]\nstop = true\n"),
        "control.walk_plan[0]"
    );
    assert_eq!(key("[[control.walk_plan]]\nat_s = 1.0\n"), "control.walk_plan[0]");
    assert_eq!(
        key("[[control.walk_plan]]\nat_s = 2.0\nstop = true\n[[control.walk_plan]]\nat_s = 1.0\nstop = true\n"),
        "control.walk_plan[1].at_s"
    );
    assert_eq!(
        invalid("[[control.walk_plan]]\nat_s = 1.0\nstop = true\n").2,
        "control.walk_plan"
    );
    assert_eq!(
        key("[control.sequence]\nsteps = [{ stance = \"left\", hold_s = 1.0 }]\n"),
        "control.walk"
    );
    assert_eq!(
        key("[control.walk.timing]\nsingle_support_s = 0.0\n"),
        "control.walk.timing.single_support_s"
    );
}

#[test]
fn a_joint_the_model_lacks_is_located_in_the_list() {
    let text = format!(
        "[model]\npath = \"{}\"\ncontrolled_joints = [\n  \"torso_pitch\",\n  \"l_kneee\",\n]\n",
        common::model_path().display()
    );
    let loaded = LoadedConfig::from_str(&text, "/x/c.toml").unwrap();
    let err = loaded.load_model().unwrap_err().to_string();
    assert!(
        err.starts_with("/x/c.toml:5:3: key `model.controlled_joints[1]`"),
        "{err}"
    );
    assert!(err.contains("l_kneee"), "{err}");
}

/// A sole that is no foot (`l_hand`), and a ceiling of the feet's normal force below
/// what the robot's weight needs, are refused against the model, naming the key.
#[test]
fn a_hand_is_no_sole_and_the_feet_must_carry_the_weight() {
    let model = common::model_path().display().to_string();
    let model_error = |text: &str| {
        LoadedConfig::from_str(text, "/x/c.toml")
            .unwrap()
            .load_model()
            .unwrap_err()
            .to_string()
    };
    let err = model_error(&format!(
        "[model]\npath = \"{model}\"\n[control]\nleft_sole = \"l_hand\"\n"
    ));
    assert!(
        err.starts_with("/x/c.toml:4:1: key `control.left_sole`: `l_hand` is"),
        "{err}"
    );
    assert!(err.contains("not a foot"), "{err}");
    // ... unless the file says why the soles must not be checked.
    let text = format!(
        "[model]\npath = \"{model}\"\n[control]\nleft_sole = \"l_hand\"\nsole_frame_reason = \"a hand on a rail\"\n"
    );
    LoadedConfig::from_str(&text, "/x/c.toml")
        .unwrap()
        .load_model()
        .unwrap();
    let err = model_error(&format!(
        "[model]\npath = \"{model}\"\n[control.distribution]\nmax_normal_force = 100.0\n"
    ));
    assert!(
        err.starts_with(
            "/x/c.toml:4:1: key `control.distribution.max_normal_force`: 100 N per foot cannot carry"
        ),
        "{err}"
    );
}

#[test]
fn a_relative_model_path_that_does_not_exist_is_an_error() {
    let loaded = LoadedConfig::from_str("[model]\npath = \"no/such/model.urdf\"\n", "/tmp/c.toml").unwrap();
    let err = loaded.model_path().unwrap_err().to_string();
    assert!(err.starts_with("/tmp/c.toml:2:1: key `model.path`"), "{err}");
}

#[test]
fn a_syntax_error_is_located() {
    let (line, _, _, _, shown) = invalid("[loop]\nrate_hz = = 3\n");
    assert_eq!(line, 2);
    assert!(shown.starts_with("/etc/wbc/ctrl.toml:2:"), "{shown}");
}

/// A gain the loop's timing cannot hold is a configuration error naming the gain: the
/// shipped gains hold at 1 kHz and at the iCub's 100 Hz with its 5 ms delay, the swing
/// foot's damping (40 s⁻¹) not at 20 Hz.
#[test]
fn a_gain_too_fast_for_the_loop_rate_and_delay_is_named() {
    let model = "[model]\npath = \"m.urdf\"\n";
    for rate in [
        "[loop]\nrate_hz = 1000.0\n",
        "[loop]\nrate_hz = 100.0\nexpected_command_delay_s = 0.005\n",
    ] {
        let text = format!("{model}{rate}");
        assert!(
            LoadedConfig::from_str(&text, "/etc/wbc/ctrl.toml").is_ok(),
            "{text}"
        );
    }
    let (line, _, key, message, _) = invalid(&format!("{model}[loop]\nrate_hz = 20.0\n"));
    assert_eq!(key, "control.sequence.swing_gains.position_damping");
    assert_eq!(line, 0, "a default, not a line of the file");
    assert!(message.contains("at most 20 s⁻¹"), "{message}");
    let (line, _, key, _, _) = invalid(&format!("{model}[control.gains]\nposture_damping = 80.0\n[loop]\nrate_hz = 100.0\nexpected_command_delay_s = 0.005\n"));
    assert_eq!((line, key.as_str()), (4, "control.gains.posture_damping"));
    // A joint's own posture gains are loops too.
    let (line, _, key, _, _) = invalid(&format!("{model}[control.gains]\nposture_joint_gains = {{ l_knee = [100.0, 80.0] }}\n[loop]\nrate_hz = 100.0\nexpected_command_delay_s = 0.005\n"));
    assert_eq!(
        (line, key.as_str()),
        (4, "control.gains.posture_joint_gains.l_knee[1]")
    );
    let (_, _, key, _, _) = invalid(&format!("{model}[control.gains]\nposture_joint_gains = {{ l_knee = [4000.0, 20.0] }}\n[loop]\nrate_hz = 100.0\nexpected_command_delay_s = 0.005\n"));
    assert_eq!(key, "control.gains.posture_joint_gains.l_knee[0]");
}

/// Every number of every shipped file, and of the whole schema with its defaults written
/// out, set outside its declared range (just outside, ±1e300, ±inf, NaN) is refused by
/// the loader naming that key; a number the schema has without a declared range fails
/// here (`wbc_config::walk_every_key`).
#[test]
fn every_key_outside_its_range_is_refused() {
    let load = |text: &str| LoadedConfig::from_str(text, "/etc/wbc/ctrl.toml").map(|_| ());
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config");
    let mut files = Vec::new();
    for name in [
        "controller.toml",
        "controller-icub.toml",
        "one-foot.toml",
        "walk.toml",
        "walk-icub.toml",
        "walk-fast.toml",
        "recovery.toml",
        "walk-recovery.toml",
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
        // Each file with every default written out, and the keys no shipped file has.
        let mut c = LoadedConfig::from_str(&text, "/etc/wbc/ctrl.toml")
            .unwrap()
            .config;
        c.model.locked_positions.insert("neck_pitch".into(), 0.1);
        c.realtime.cpu = Some(1);
        c.control.torque_limits.insert("l_knee".into(), 30.0);
        c.control.gains.posture_weights.insert("torso_roll".into(), 3.0);
        c.control
            .gains
            .posture_joint_gains
            .insert("l_knee".into(), [100.0, 20.0]);
        files.push((name, toml::to_string(&c).unwrap()));
    }
    let mut tried = 0;
    for (name, text) in &files {
        match wbc_config::walk_every_key(text, wbc_controller::config::TABLES, load) {
            Ok(n) => tried += n,
            Err(faults) => panic!("{name}: {} cases failed:\n{}", faults.len(), faults.join("\n")),
        }
    }
    assert!(tried > 500, "{tried}");
}
