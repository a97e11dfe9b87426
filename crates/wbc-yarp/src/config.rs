//! `config/yarp.toml`: which YARP boards and sensor servers the bridge opens, which joints
//! it controls (by name, board by board), and its loop's timing. Read with wbc-config's
//! rules: unknown and duplicate keys refused, every error `FILE:LINE:COLUMN: key: …`.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use serde::{Deserialize, Serialize};
use wbc_config::{ChannelsConfig, ConfigError, KeyError, KeyStyle, Range, RealtimeConfig, Source, Table};
use wbc_ipc::{FtSensor, JOINT_NAME_LEN, MAX_JOINTS};

/// The whole file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeConfig {
    #[serde(default)]
    pub channels: ChannelsConfig,
    #[serde(default)]
    pub yarp: YarpConfig,
    #[serde(default, rename = "loop")]
    pub timing: LoopConfig,
    #[serde(default)]
    pub joints: JointsConfig,
    /// The loop thread's real-time set-up, as the controller's (applied before YARP is
    /// opened, so that YARP's reader threads inherit it).
    #[serde(default)]
    pub realtime: RealtimeConfig,
    /// The control boards, each with the controlled joints it carries. wbc advertises the
    /// joints in the order of this list (boards in order, each board's joints in order).
    pub boards: Vec<BoardConfig>,
    /// The F/T sensors to publish; a robot without some of them lists fewer.
    #[serde(default)]
    pub ft: Vec<FtConfig>,
    /// The head IMU; without the table no IMU channel is made.
    pub imu: Option<ImuConfig>,
}

/// `[yarp]`: how the bridge joins the YARP network.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct YarpConfig {
    /// Prefix of the bridge's own YARP ports (`{local_prefix}/left_leg/command:o`, …).
    pub local_prefix: String,
    /// Carrier of the connections to the boards' state ports.
    pub carrier: String,
    /// How long to wait for the name server on each attempt.
    pub name_server_timeout_s: f64,
    /// Attempts at finding the name server and opening each board and sensor server
    /// (the robot's devices may still be starting).
    pub open_attempts: u32,
    /// Pause between two attempts.
    pub open_retry_delay_s: f64,
    /// Age after which a board's or sensor server's last sample counts as missing (the
    /// remote devices' `timeout`): more than their streaming period.
    pub stream_timeout_s: f64,
}

impl Default for YarpConfig {
    fn default() -> Self {
        Self {
            local_prefix: "/wbc-yarp".into(),
            carrier: "fast_tcp".into(),
            name_server_timeout_s: 2.0,
            open_attempts: 5,
            open_retry_delay_s: 1.0,
            stream_timeout_s: 0.2,
        }
    }
}

/// `[loop]`: the bridge's timing.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// How often the boards are polled for a new state (and commands for arrival).
    pub poll_period_s: f64,
    /// Publication period when the boards give no time stamps (0): a state is then
    /// published every period rather than per new sample.
    pub state_period_s: f64,
    /// Watchdog: in torque mode, longer than this without a valid command → position hold.
    pub command_timeout_s: f64,
    /// How long a mode change may take to be confirmed by the boards (getControlModes)
    /// before the request is refused. Below the controller's `mode_timeout_s` (0.5 s).
    pub mode_confirm_timeout_s: f64,
    /// Reads failing this long (a board lost) end the bridge with an error.
    pub board_lost_timeout_s: f64,
    /// Republication period of the joint description.
    pub joint_info_period_s: f64,
    /// After publishing a state in torque mode, the loop spins this long (or until the
    /// command answering it arrives) instead of sleeping on the command event: a wake-up
    /// through the kernel costs tens of µs on a virtual machine, a spin about one. 0: off.
    /// At the iCub's 100 Hz, 0.5 ms is 5 % of one core.
    pub command_spin_s: f64,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            poll_period_s: 0.001,
            state_period_s: 0.01,
            command_timeout_s: 0.02,
            mode_confirm_timeout_s: 0.3,
            board_lost_timeout_s: 0.5,
            joint_info_period_s: 1.0,
            command_spin_s: 0.0005,
        }
    }
}

/// `[joints]`: effort limits (the boards do not report usable ones).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointsConfig {
    /// Effort limit of every joint not in `effort_limits_nm`, N·m.
    pub effort_limit_nm: f64,
    /// Per-joint effort limits, N·m.
    pub effort_limits_nm: BTreeMap<String, f64>,
}

impl Default for JointsConfig {
    fn default() -> Self {
        Self {
            effort_limit_nm: 37.0,
            effort_limits_nm: BTreeMap::new(),
        }
    }
}

/// `[[boards]]`: one remote control board.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoardConfig {
    /// The board's port prefix (`/icub/left_leg`: its `rpc:i`, `command:i`, `state:o`).
    pub remote: String,
    /// The controlled joints on this board, by axis name (a board's other axes are left
    /// alone).
    pub joints: Vec<String>,
}

/// `[[ft]]`: one six-axis F/T sensor of a multiple-analog-sensors server.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FtConfig {
    /// The wbc channel: `l_foot_ft`, `r_foot_ft`, `l_leg_ft` or `r_leg_ft`.
    pub channel: String,
    /// The server's prefix (`/icub/left_leg/FT`: its `measures:o`).
    pub remote: String,
    /// The sensor's index among the server's six-axis sensors.
    pub index: u32,
    /// When given, the server's name of that sensor must be this.
    pub name: Option<String>,
}

/// `[imu]`: the head IMU of a multiple-analog-sensors server.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ImuConfig {
    /// The server's prefix (`/icub/head/inertials`).
    pub remote: String,
    #[serde(default)]
    pub orientation_index: u32,
    #[serde(default)]
    pub gyro_index: u32,
    #[serde(default)]
    pub accelerometer_index: u32,
}

/// A configuration file's schema with its own checks (the bridge's and the robot side's).
pub trait Checked: serde::de::DeserializeOwned {
    fn check(&self) -> Result<(), KeyError>;
}

impl Checked for BridgeConfig {
    fn check(&self) -> Result<(), KeyError> {
        BridgeConfig::check(self)
    }
}

/// A checked configuration and the text it came from (to locate later problems: a joint
/// the board or the plant lacks).
#[derive(Debug, Clone)]
pub struct LoadedFile<C> {
    pub config: C,
    pub source: Source,
}

/// The bridge's configuration, loaded.
pub type Loaded = LoadedFile<BridgeConfig>;

impl<C: Checked> LoadedFile<C> {
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_source(Source::read(path, KeyStyle::Bare)?)
    }

    pub fn from_text(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_source(Source::new(text, path, KeyStyle::Bare))
    }

    fn from_source(source: Source) -> Result<Self, ConfigError> {
        let config: C = source.parse(&[])?;
        config.check().map_err(|e| source.error(&e))?;
        Ok(Self { config, source })
    }

    /// A problem found later, located at its key.
    pub fn error(&self, e: &KeyError) -> ConfigError {
        self.source.error(e)
    }
}

/// A YARP port name as YARP accepts it and as the bridge composes from it.
pub(crate) fn port_name(key: &str, name: &str) -> Result<(), KeyError> {
    let ok = name.starts_with('/')
        && name.len() > 1
        && !name.ends_with('/')
        && name.chars().all(|c| c.is_ascii_graphic() && c != '@' && c != '"');
    if ok {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("`{name}` is not a YARP port prefix (starts with `/`, no trailing `/`, no spaces)"),
        ))
    }
}

/// The joints of one board or part at `key`: at least one, each a joint name the
/// channels carry, none in `seen` (the joints of the boards before) — added to it.
pub(crate) fn joint_list<'a>(
    key: &str,
    joints: &'a [String],
    seen: &mut HashSet<&'a str>,
) -> Result<(), KeyError> {
    if joints.is_empty() {
        return Err(KeyError::new(key, "lists no joint"));
    }
    for (k, j) in joints.iter().enumerate() {
        let key = format!("{key}[{k}]");
        if j.is_empty() || j.len() > JOINT_NAME_LEN || j.contains('\0') || j.contains(' ') {
            return Err(KeyError::new(
                key,
                format!("`{j}` is not a joint name (1 to {JOINT_NAME_LEN} bytes, no spaces)"),
            ));
        }
        if !seen.insert(j.as_str()) {
            return Err(KeyError::new(key, format!("joint `{j}` is listed twice")));
        }
    }
    Ok(())
}

impl BridgeConfig {
    /// The controlled joints in advertised order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.boards
            .iter()
            .flat_map(|b| b.joints.iter().map(String::as_str))
            .collect()
    }

    /// The effort limit of `joint`, N·m.
    pub fn effort_limit(&self, joint: &str) -> f64 {
        self.joints
            .effort_limits_nm
            .get(joint)
            .copied()
            .unwrap_or(self.joints.effort_limit_nm)
    }

    /// The wbc F/T channel of `[[ft]]` entry `i` (checked by [`BridgeConfig::check`]).
    pub fn ft_channel(&self, i: usize) -> Option<FtSensor> {
        ft_sensor(&self.ft[i].channel)
    }

    /// The ranges of [`TABLES`], then the rules between keys and the names.
    pub fn check(&self) -> Result<(), KeyError> {
        wbc_config::check_config(self, TABLES)?;
        self.channels.check()?;
        self.realtime.check("realtime")?;
        let y = &self.yarp;
        port_name("yarp.local_prefix", &y.local_prefix)?;
        if !["tcp", "fast_tcp", "udp", "shmem"].contains(&y.carrier.as_str()) {
            return Err(KeyError::new(
                "yarp.carrier",
                format!("`{}` is not one of tcp, fast_tcp, udp, shmem", y.carrier),
            ));
        }
        let t = &self.timing;
        if t.command_timeout_s < 2.0 * t.poll_period_s {
            return Err(KeyError::new(
                "loop.command_timeout_s",
                format!(
                    "must be at least two poll periods (loop.poll_period_s = {} s)",
                    t.poll_period_s
                ),
            ));
        }

        let names = self.joint_names();
        for j in self.joints.effort_limits_nm.keys() {
            let key = format!("joints.effort_limits_nm.{j}");
            if !names.contains(&j.as_str()) {
                return Err(KeyError::new(
                    key,
                    format!("`{j}` is not a joint of any [[boards]] entry"),
                ));
            }
        }

        if self.boards.is_empty() {
            return Err(KeyError::new(
                "boards",
                "lists no control board: give at least one [[boards]]",
            ));
        }
        let mut seen = HashSet::new();
        let mut remotes = HashSet::new();
        for (i, b) in self.boards.iter().enumerate() {
            port_name(&format!("boards[{i}].remote"), &b.remote)?;
            if !remotes.insert(b.remote.as_str()) {
                return Err(KeyError::new(
                    format!("boards[{i}].remote"),
                    format!("board {} is listed twice", b.remote),
                ));
            }
            joint_list(&format!("boards[{i}].joints"), &b.joints, &mut seen)?;
        }
        if names.len() > MAX_JOINTS {
            return Err(KeyError::new(
                "boards",
                format!("{} joints, the channels carry at most {MAX_JOINTS}", names.len()),
            ));
        }

        let mut channels = HashSet::new();
        for (i, f) in self.ft.iter().enumerate() {
            let Some(sensor) = ft_sensor(&f.channel) else {
                return Err(KeyError::new(
                    format!("ft[{i}].channel"),
                    format!(
                        "`{}` is not one of l_foot_ft, r_foot_ft, l_leg_ft, r_leg_ft",
                        f.channel
                    ),
                ));
            };
            if !channels.insert(sensor.port_stem()) {
                return Err(KeyError::new(
                    format!("ft[{i}].channel"),
                    format!("channel {} is given twice", f.channel),
                ));
            }
            port_name(&format!("ft[{i}].remote"), &f.remote)?;
        }
        if let Some(imu) = &self.imu {
            port_name("imu.remote", &imu.remote)?;
        }
        Ok(())
    }
}

/// The plausible range of every number of `yarp.toml`.
pub const RANGES: &[Range] = &[
    Range::new("yarp.name_server_timeout_s", 0.0, 60.0, "s").above_min(),
    Range::new("yarp.open_attempts", 1.0, 100.0, ""),
    Range::new("yarp.open_retry_delay_s", 0.0, 60.0, "s").above_min(),
    Range::new("yarp.stream_timeout_s", 0.0, 10.0, "s").above_min(),
    Range::new("loop.poll_period_s", 0.0, 0.1, "s").above_min(),
    Range::new("loop.state_period_s", 0.0, 1.0, "s").above_min(),
    Range::new("loop.command_timeout_s", 0.0, 1.0, "s").above_min(),
    Range::new("loop.mode_confirm_timeout_s", 0.0, 5.0, "s").above_min(),
    Range::new("loop.board_lost_timeout_s", 0.0, 60.0, "s").above_min(),
    Range::new("loop.joint_info_period_s", 0.0, 60.0, "s").above_min(),
    Range::new("loop.command_spin_s", 0.0, 0.005, "s"),
    Range::new("joints.effort_limit_nm", 0.0, 1e3, "N·m").above_min(),
    Range::new("joints.effort_limits_nm.*", 0.0, 1e3, "N·m").above_min(),
    // A multiple-analog-sensors server of a part carries a handful of sensors.
    Range::new("ft[].index", 0.0, 63.0, ""),
    Range::new("imu.orientation_index", 0.0, 63.0, ""),
    Range::new("imu.gyro_index", 0.0, 63.0, ""),
    Range::new("imu.accelerometer_index", 0.0, 63.0, ""),
];

/// The range tables of `yarp.toml`.
pub const TABLES: &[Table] = &[
    Table::new("", RANGES),
    Table::new("realtime", RealtimeConfig::RANGES),
];

/// The wbc F/T channel named `stem` (`l_foot_ft`, …).
pub fn ft_sensor(stem: &str) -> Option<FtSensor> {
    FtSensor::ALL.into_iter().find(|s| s.port_stem() == stem)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "[[boards]]\nremote = \"/r/left_leg\"\njoints = [\"l_knee\", \"l_hip_pitch\"]\n";

    #[test]
    fn the_shipped_icub_file_is_valid_and_lists_the_controlled_joints_in_order() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/yarp.toml");
        let loaded = Loaded::from_file(path).unwrap();
        assert_eq!(loaded.config.joint_names(), wbc_icub::CONTROLLED_JOINTS.to_vec());
        assert_eq!(loaded.config.ft.len(), 4);
        assert!(loaded.config.imu.is_some());
        assert_eq!(loaded.config.timing.command_timeout_s, 0.02);
    }

    #[test]
    fn defaults_and_order() {
        let l = Loaded::from_text(MINIMAL, "t.toml").unwrap();
        assert_eq!(l.config.joint_names(), ["l_knee", "l_hip_pitch"]);
        assert_eq!(l.config.effort_limit("l_knee"), 37.0);
        assert!(l.config.imu.is_none());
    }

    #[test]
    fn errors_name_file_line_and_key() {
        let text = format!("{MINIMAL}[[boards]]\nremote = \"/r/right_leg\"\njoints = [\"l_knee\"]\n");
        let e = Loaded::from_text(&text, "t.toml").unwrap_err().to_string();
        assert!(e.starts_with("t.toml:6:"), "{e}");
        assert!(
            e.contains("boards[1].joints[0]") && e.contains("listed twice"),
            "{e}"
        );

        let text = format!("[loop]\ncommand_timeout_s = -1\n{MINIMAL}");
        let e = Loaded::from_text(&text, "t.toml").unwrap_err().to_string();
        assert!(
            e.contains("t.toml:2:") && e.contains("loop.command_timeout_s"),
            "{e}"
        );

        let text = format!("{MINIMAL}[[ft]]\nchannel = \"l_hand_ft\"\nremote = \"/r/ft\"\nindex = 0\n");
        let e = Loaded::from_text(&text, "t.toml").unwrap_err().to_string();
        assert!(e.contains("ft[0].channel") && e.contains("l_hand_ft"), "{e}");

        let text = format!("[realtime]\npriority = 120\n{MINIMAL}");
        let e = Loaded::from_text(&text, "t.toml").unwrap_err().to_string();
        assert!(e.contains("t.toml:2:") && e.contains("realtime.priority"), "{e}");

        let text = format!("[yarp]\nlocal_prefix = \"no-slash\"\n{MINIMAL}");
        let e = Loaded::from_text(&text, "t.toml").unwrap_err().to_string();
        assert!(e.contains("yarp.local_prefix"), "{e}");

        let e = Loaded::from_text("[yarp]\nbogus = 1\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml:2:") && e.contains("bogus"), "{e}");

        let text = format!("[joints]\neffort_limits_nm = {{ l_elbow = 3.0 }}\n{MINIMAL}");
        let e = Loaded::from_text(&text, "t.toml").unwrap_err().to_string();
        assert!(e.contains("l_elbow") && e.contains("not a joint"), "{e}");
    }
}
