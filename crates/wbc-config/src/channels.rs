//! `[channels]`, the one table both binaries' files have: the prefixes the channel names
//! are built from. The plant and the controller must agree on them to see each other, so
//! they read it with one schema, one default and one check.

use serde::{Deserialize, Serialize};

use crate::KeyError;

/// `[channels]`: the prefixes of the channel names (`{robot}/joints/state:o`, …); both
/// binaries' `--prefix` and `--controller-prefix` override them.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelsConfig {
    /// The robot's prefix: what the plant publishes under.
    pub robot_prefix: String,
    /// Where the torque commands come from (`{controller}/torques:o`).
    pub controller_prefix: String,
}

impl Default for ChannelsConfig {
    fn default() -> Self {
        Self {
            robot_prefix: wbc_ipc::DEFAULT_ROBOT_PREFIX.into(),
            controller_prefix: wbc_ipc::DEFAULT_CONTROLLER_PREFIX.into(),
        }
    }
}

impl ChannelsConfig {
    /// Both prefixes make valid channel names; the error names the first bad one's key.
    pub fn check(&self) -> Result<(), KeyError> {
        wbc_ipc::ChannelNames::new(&self.robot_prefix, &self.controller_prefix)
            .map(|_| ())
            .map_err(|e| {
                // The robot prefix is judged alone (with a valid controller prefix).
                let robot_bad = wbc_ipc::ChannelNames::new(&self.robot_prefix, "/x").is_err();
                let key = ["channels.controller_prefix", "channels.robot_prefix"][usize::from(robot_bad)];
                KeyError::new(key, e.to_string())
            })
    }
}
