//! Errors that end the daemon.

use wbc_ipc::IpcError;

/// Errors that end the daemon.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(
        "the robot does not advertise the controlled joint(s) [{}]; it advertises [{}]: \
         fix model.controlled_joints or the robot's joint set",
        missing.join(", "),
        advertised.join(", ")
    )]
    JointMismatch {
        missing: Vec<String>,
        advertised: Vec<String>,
    },
    #[error("the robot's joint description is unusable: {0}")]
    JointInfo(String),
    #[error("cannot build the controller: {0}")]
    Setup(String),
}
