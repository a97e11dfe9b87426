//! The sensors besides the encoders: the six-axis F/T sensors and the head IMU.

use super::*;

/// One six-axis force/torque sample. One service per sensor
/// (`{robot}/{l,r}_{foot,leg}_ft/measures:o`); published before the [`JointState`] of the
/// same tick, with the same `header.seq`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
#[type_name("wbc.FtMeasure.v1")]
pub struct FtMeasure {
    /// `seq` equals the plant tick (the `JointState::header.seq` of the same tick).
    pub header: Header,
    /// Force (N) then torque (N·m) in the sensor frame, measured child to parent
    /// (the wrench the child link exerts on the parent), as iCub F/T sensors.
    pub wrench: [f64; 6],
}

impl_message!(FtMeasure, type_names::FT_MEASURE);

/// One sample of the head IMU (the iCub's `head_imu_0`), on
/// `{robot}/head/inertials/measures:o`; published before the [`JointState`] of the same
/// tick, with the same `header.seq`. Like the iCub's IMU (an orientation filter without a
/// magnetometer), its roll and pitch are referenced to gravity but its yaw is not: the
/// yaw of `orientation_xyzw` may start anywhere and drift.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
#[type_name("wbc.ImuMeasure.v1")]
pub struct ImuMeasure {
    /// `seq` equals the plant tick (the `JointState::header.seq` of the same tick).
    pub header: Header,
    /// Unit quaternion x, y, z, w of the sensor frame in the IMU's world frame (z up
    /// against gravity, yaw arbitrary and drifting).
    pub orientation_xyzw: [f64; 4],
    /// Angular velocity of the sensor frame, sensor axes, rad/s (the gyroscope).
    pub angular_velocity: [f64; 3],
    /// Proper acceleration (specific force: acceleration minus gravity), sensor axes,
    /// m/s²; reads 9.81 upwards at rest (the accelerometer).
    pub linear_acceleration: [f64; 3],
}

impl_message!(ImuMeasure, type_names::IMU_MEASURE);
