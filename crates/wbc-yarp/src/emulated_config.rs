//! `config/yarp-robot.toml`: how `wbc-yarp robot` presents the plant on YARP — the robot's
//! port prefix, the control board parts with their joints (iCub board order), the F/T
//! servers and the IMU. Read with wbc-config's rules, like `config/yarp.toml`.

use std::collections::HashSet;

use serde::{Deserialize, Serialize};
use wbc_config::{ChannelsConfig, KeyError, Range, Table};
use wbc_ipc::MAX_JOINTS;

use crate::config::{ft_sensor, joint_list, port_name};

/// The whole file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// The plant's channels: `robot_prefix` is the plant's `--prefix`, `controller_prefix`
    /// its `--controller-prefix` (the robot side publishes the torque commands there).
    #[serde(default)]
    pub channels: ChannelsConfig,
    #[serde(default)]
    pub yarp: RobotYarpConfig,
    #[serde(default, rename = "loop")]
    pub timing: RobotLoopConfig,
    /// The control board parts, each served as `{yarp.robot}/{name}`.
    pub parts: Vec<PartConfig>,
    /// The F/T sensor servers.
    #[serde(default)]
    pub ft_servers: Vec<FtServerConfig>,
    /// The IMU server; without the table none is served.
    pub imu: Option<ImuServerConfig>,
}

/// `[yarp]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotYarpConfig {
    /// The robot's YARP port prefix (`/icub`: `/icub/left_leg/rpc:i`, …).
    pub robot: String,
    pub name_server_timeout_s: f64,
    /// Period of each `controlBoard_nws_yarp` (its `state:o`, `stateExt:o`).
    pub board_period_s: f64,
    /// Period of each `multipleanalogsensorsserver`, ms (YARP takes an integer).
    pub sensors_period_ms: u32,
    /// How long a YARP mode change waits for the plant's answer before failing.
    pub mode_answer_timeout_s: f64,
}

impl Default for RobotYarpConfig {
    fn default() -> Self {
        Self {
            robot: "/icub".into(),
            name_server_timeout_s: 2.0,
            board_period_s: 0.001,
            sensors_period_ms: 1,
            mode_answer_timeout_s: 1.0,
        }
    }
}

/// `[loop]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotLoopConfig {
    /// Robot time (the plant's simulated time) after the latest torque reference from
    /// YARP at which, still in torque mode, the robot side asks the plant for position
    /// hold — a board's own torque timeout, for a controller (or bridge) that died.
    pub torque_timeout_s: f64,
    /// How long the robot side waits, after the first part's fresh torque reference, for
    /// the other parts' before it hands the plant one command. A YARP controller's
    /// `setRefTorques` over a remapper reaches each board's `command:i` port separately;
    /// the plant takes one command per state for all joints, so a command sent at the
    /// first board's reference would carry the other boards' previous ones and block
    /// their fresh ones until the next state (a period late). All parts fresh: sent at
    /// once, without waiting.
    pub torque_gather_s: f64,
    /// How long to wait at start for the plant's joint description.
    pub plant_timeout_s: f64,
    /// How long the plant may publish no state before the robot side gives up.
    pub plant_lost_timeout_s: f64,
}

impl Default for RobotLoopConfig {
    fn default() -> Self {
        Self {
            torque_timeout_s: 0.02,
            torque_gather_s: 0.002,
            plant_timeout_s: 10.0,
            plant_lost_timeout_s: 2.0,
        }
    }
}

/// `[[parts]]`: one control board.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartConfig {
    /// `torso`, `left_arm`, … (ports `{yarp.robot}/{name}/…`).
    pub name: String,
    /// The board's axes in order, by the plant's joint names.
    pub joints: Vec<String>,
}

/// `[[ft_servers]]`: one multiple-analog-sensors server of six-axis F/T sensors.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FtServerConfig {
    /// `left_leg/FT` (ports `{yarp.robot}/left_leg/FT/measures:o`, …).
    pub name: String,
    /// Its sensors in index order, by wbc channel name (`l_leg_ft`, `l_foot_ft`).
    pub sensors: Vec<String>,
}

/// `[imu]`: the head IMU server.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ImuServerConfig {
    /// `head/inertials`.
    pub name: String,
    /// The sensor name the server reports.
    #[serde(default = "default_imu_sensor")]
    pub sensor: String,
}

fn default_imu_sensor() -> String {
    "head_imu_0".into()
}

/// The plausible range of every number of `yarp-robot.toml`.
pub const RANGES: &[Range] = &[
    Range::new("yarp.name_server_timeout_s", 0.0, 60.0, "s").above_min(),
    Range::new("yarp.board_period_s", 0.0, 1.0, "s").above_min(),
    Range::new("yarp.sensors_period_ms", 1.0, 1000.0, "ms"),
    Range::new("yarp.mode_answer_timeout_s", 0.0, 10.0, "s").above_min(),
    Range::new("loop.torque_timeout_s", 0.0, 1.0, "s").above_min(),
    Range::new("loop.torque_gather_s", 0.0, 0.1, "s").above_min(),
    Range::new("loop.plant_timeout_s", 0.0, 600.0, "s").above_min(),
    Range::new("loop.plant_lost_timeout_s", 0.0, 60.0, "s").above_min(),
];

/// The range tables of `yarp-robot.toml`.
pub const TABLES: &[Table] = &[Table::new("", RANGES)];

impl crate::config::Checked for RobotConfig {
    fn check(&self) -> Result<(), KeyError> {
        RobotConfig::check(self)
    }
}

/// A checked robot-side configuration and the text it came from.
pub type LoadedRobot = crate::config::LoadedFile<RobotConfig>;

/// A YARP name component: no spaces, no leading or trailing `/`.
fn name_part(key: &str, name: &str) -> Result<(), KeyError> {
    let ok = !name.is_empty()
        && !name.starts_with('/')
        && !name.ends_with('/')
        && name.chars().all(|c| c.is_ascii_graphic() && c != '@' && c != '"');
    if ok {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("`{name}` is not a YARP port name part (no spaces, no leading or trailing `/`)"),
        ))
    }
}

impl RobotConfig {
    /// The YARP port prefix of part or server `name`.
    pub fn port(&self, name: &str) -> String {
        format!("{}/{name}", self.yarp.robot)
    }

    /// The ranges of [`TABLES`], then the rules between keys and the names.
    pub fn check(&self) -> Result<(), KeyError> {
        wbc_config::check_config(self, TABLES)?;
        self.channels.check()?;
        let y = &self.yarp;
        port_name("yarp.robot", &y.robot)?;
        if self.parts.is_empty() {
            return Err(KeyError::new(
                "parts",
                "lists no part: give at least one [[parts]]",
            ));
        }
        let mut names = HashSet::new();
        let mut joints = HashSet::new();
        let mut total = 0;
        for (i, p) in self.parts.iter().enumerate() {
            name_part(&format!("parts[{i}].name"), &p.name)?;
            if !names.insert(p.name.as_str()) {
                return Err(KeyError::new(
                    format!("parts[{i}].name"),
                    format!("part {} is listed twice", p.name),
                ));
            }
            joint_list(&format!("parts[{i}].joints"), &p.joints, &mut joints)?;
            total += p.joints.len();
        }
        if total > MAX_JOINTS {
            return Err(KeyError::new(
                "parts",
                format!("{total} joints, the channels carry at most {MAX_JOINTS}"),
            ));
        }
        let mut sensors = HashSet::new();
        for (i, s) in self.ft_servers.iter().enumerate() {
            name_part(&format!("ft_servers[{i}].name"), &s.name)?;
            if !names.insert(s.name.as_str()) {
                return Err(KeyError::new(
                    format!("ft_servers[{i}].name"),
                    format!("{} is already a part or server", s.name),
                ));
            }
            if s.sensors.is_empty() {
                return Err(KeyError::new(
                    format!("ft_servers[{i}].sensors"),
                    "lists no sensor",
                ));
            }
            for (k, c) in s.sensors.iter().enumerate() {
                let key = format!("ft_servers[{i}].sensors[{k}]");
                if ft_sensor(c).is_none() {
                    return Err(KeyError::new(
                        key,
                        format!("`{c}` is not one of l_foot_ft, r_foot_ft, l_leg_ft, r_leg_ft"),
                    ));
                }
                if !sensors.insert(c.as_str()) {
                    return Err(KeyError::new(key, format!("sensor {c} is served twice")));
                }
            }
        }
        if let Some(imu) = &self.imu {
            name_part("imu.name", &imu.name)?;
            if !names.insert(imu.name.as_str()) {
                return Err(KeyError::new(
                    "imu.name",
                    format!("{} is already a part or server", imu.name),
                ));
            }
            if imu.sensor.is_empty() || imu.sensor.contains(' ') {
                return Err(KeyError::new(
                    "imu.sensor",
                    "is not a sensor name (non-empty, no spaces)",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_is_valid_and_covers_the_controlled_joints() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/yarp-robot.toml");
        let l = LoadedRobot::from_file(path).unwrap();
        let mut joints: Vec<&str> = l
            .config
            .parts
            .iter()
            .flat_map(|p| p.joints.iter().map(String::as_str))
            .collect();
        joints.sort_unstable();
        let mut expected = wbc_icub::CONTROLLED_JOINTS.to_vec();
        expected.sort_unstable();
        assert_eq!(joints, expected);
        assert_eq!(l.config.port("left_leg"), "/icub/left_leg");
        assert_eq!(l.config.ft_servers.len(), 2);
        assert_eq!(l.config.ft_servers[0].sensors, ["l_leg_ft", "l_foot_ft"]);
        assert_eq!(l.config.imu.as_ref().unwrap().name, "head/inertials");
    }

    #[test]
    fn errors_name_file_line_and_key() {
        let base = "[[parts]]\nname = \"left_leg\"\njoints = [\"l_knee\"]\n";
        let e = LoadedRobot::from_text(
            &format!("{base}[[parts]]\nname = \"torso\"\njoints = [\"l_knee\"]\n"),
            "t.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("t.toml:6:") && e.contains("parts[1].joints[0]"),
            "{e}"
        );
        let e = LoadedRobot::from_text(
            &format!("{base}[[ft_servers]]\nname = \"left_leg/FT\"\nsensors = [\"l_hand_ft\"]\n"),
            "t.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("ft_servers[0].sensors[0]") && e.contains("l_hand_ft"),
            "{e}"
        );
        let e = LoadedRobot::from_text(&format!("[yarp]\nrobot = \"icub\"\n{base}"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml:2:") && e.contains("yarp.robot"), "{e}");
        let e = LoadedRobot::from_text(&format!("{base}[loop]\ntorque_timeout_s = 0\n"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("loop.torque_timeout_s"), "{e}");
    }
}
