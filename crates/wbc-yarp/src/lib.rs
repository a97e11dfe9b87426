//! # wbc-yarp — wbc's robot side for a YARP robot
//!
//! `wbc-yarp bridge --config config/yarp.toml` takes the place of `wbc-plant` on a robot
//! driven through YARP (the iCub): it reads the joints of the configured control boards
//! (a `remotecontrolboardremapper` over the controlled joints, matched by name), the F/T
//! sensors and the IMU (`multipleanalogsensorsclient`), publishes them on the wbc
//! channels in SI units, and applies the controller's torque commands and mode requests
//! with the plant's safety rules (validation, watchdog, position hold). See
//! docs/real-robot.md.
//!
//! YARP is optional for the workspace: the C++ shim over yarp::dev (`shim/`) is compiled
//! only when `WBC_YARP_PREFIX` names a YARP install at build time (cfg `wbc_yarp`);
//! without it the configuration and the channel loop still build (the loop is generic
//! over [`robot::Robot`]) and the binary says how to build with YARP.

pub mod bridge;
pub mod config;
pub mod emulated_config;
pub mod robot;

#[cfg(wbc_yarp)]
pub mod emulated;
#[cfg(wbc_yarp)]
mod ffi;
#[cfg(wbc_yarp)]
pub mod yarp;

/// Whether this build has the YARP bridge (YARP was found when it was compiled).
pub const HAS_YARP: bool = cfg!(wbc_yarp);

/// What to do to get the bridge, printed by a build without YARP.
pub const BUILD_WITH_YARP: &str = "this wbc-yarp was built without YARP: build YARP and point the build at it with \
     `eval \"$(scripts/yarp --print-env)\"` (sets WBC_YARP_PREFIX; builds YARP 3.5.0 into a cache the first time), \
     then rebuild: `cargo build --release -p wbc-yarp`";
