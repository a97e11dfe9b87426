//! # wbc-plant — the emulated iCub
//!
//! A floating-base simulation of the whole iCub standing on a flat floor, behind the same
//! channels as the real robot (`wbc-ipc`): encoders, joint torques, four six-axis F/T
//! sensors and the head IMU out; torque commands, control-mode requests and pushes in.
//!
//! * [`Plant`]: the deterministic simulation core (no I/O): dynamics from
//!   `wbc-dynamics`, soft stick–slip contacts at the sole corners integrated implicitly,
//!   the control boards' `idle`/`position`/`torque` modes with a watchdog, F/T sensors
//!   from the Newton–Euler equations of the links below each sensor, the head IMU
//!   ([`imu`]).
//! * [`config`]: `config/plant.toml`, with errors located by file, line and key.
//! * [`run`]: the process around the core: iceoryx2 channels, real-time, lock-step and
//!   fast pacing, signals, the run summary.
//!
//! `docs/plant.md` describes the models, the parameters and the lock-step protocol.

pub mod config;
pub mod contact;
mod data;
pub mod ft;
pub mod imu;
pub mod joints;
mod model;
pub mod noise;
pub mod plant;
pub mod posture;
pub mod run;
mod step;

pub use config::{ImuConfig, LoadedConfig, PlantConfig, TimeMode};
pub use ft::FT_SENSOR_NAMES;
pub use plant::{CommandError, ModeAnswer, ModeRefusal, Plant, PlantError, PushError, StepError, Truth};
