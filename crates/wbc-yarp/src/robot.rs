//! What the bridge needs from a robot, in wbc's units (SI): the YARP implementation is
//! [`crate::yarp::YarpRobot`]; the trait keeps the channel loop independent of YARP, so
//! that it builds (and is linted) without YARP, and can be tested on its own.

use wbc_ipc::ControlMode;

/// A robot-side failure, with the port, board or joint named in `0`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct RobotError(pub String);

/// The control mode a joint reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointMode {
    Idle,
    Position,
    Torque,
    /// Any other mode (velocity, PWM, hardware fault, …): the raw code, for messages.
    Other(i32),
}

impl JointMode {
    /// Whether the joint is in the wbc mode `mode`.
    pub fn is(self, mode: ControlMode) -> bool {
        matches!(
            (self, mode),
            (JointMode::Idle, ControlMode::Idle)
                | (JointMode::Position, ControlMode::Position)
                | (JointMode::Torque, ControlMode::Torque)
        )
    }
}

/// One IMU sample in wbc's units.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImuSample {
    pub orientation_xyzw: [f64; 4],
    /// rad/s, sensor axes.
    pub angular_velocity: [f64; 3],
    /// m/s², sensor axes.
    pub linear_acceleration: [f64; 3],
}

/// A sample's time: `Some(seconds)` in the robot's clock (YARP's), `None` when the
/// robot gave no stamp.
pub type RobotStamp = Option<f64>;

/// The robot as the bridge drives it. Joint arrays are in the advertised order.
pub trait Robot {
    /// The robot clock's now (s), in which the stamps are given.
    fn now(&self) -> f64;
    /// Positions (rad), velocities (rad/s), torques (N·m).
    fn read_joints(
        &mut self,
        q: &mut [f64],
        dq: &mut [f64],
        tau: &mut [f64],
    ) -> Result<RobotStamp, RobotError>;
    fn read_modes(&mut self, out: &mut [JointMode]) -> Result<(), RobotError>;
    /// Asks every joint for `mode` (not confirmed: see [`Robot::read_modes`]).
    fn set_mode(&mut self, mode: ControlMode) -> Result<(), RobotError>;
    /// Torque references, N·m.
    fn set_torques(&mut self, tau: &[f64]) -> Result<(), RobotError>;
    /// Position mode holding `q` (rad).
    fn hold(&mut self, q: &[f64]) -> Result<(), RobotError>;
    /// The `k`-th configured F/T sensor: force N then torque N·m.
    fn read_ft(&mut self, k: usize, out: &mut [f64; 6]) -> Result<RobotStamp, RobotError>;
    /// The IMU, when configured.
    fn read_imu(&mut self, out: &mut ImuSample) -> Result<RobotStamp, RobotError>;
    /// After reads failed: the board that is gone, if one can be named.
    fn lost_board(&mut self) -> Option<String>;
    /// A descriptor that becomes readable when a joint sample arrives, for the bridge's
    /// loop to wait on beside the torque event (`None`: the loop polls).
    fn wake_fd(&self) -> Option<std::os::fd::RawFd>;
    /// Takes [`Robot::wake_fd`]'s pending wake-ups without blocking: whether a sample
    /// was announced since the last take (`false` without a descriptor).
    fn take_wake(&mut self) -> bool;
    /// `CLOCK_MONOTONIC` ns at which the newest sample of the last
    /// [`Robot::read_joints`] arrived in the bridge (`None`: not known).
    fn joints_arrival_ns(&self) -> Option<u64>;
}

pub const DEG: f64 = std::f64::consts::PI / 180.0;

/// Unit quaternion (x, y, z, w) of the rotation `Rz(yaw) Ry(pitch) Rx(roll)`, angles in
/// rad: YARP's roll-pitch-yaw convention of `IOrientationSensors`.
pub fn rpy_to_quaternion(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (0.5 * roll).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    let (sy, cy) = (0.5 * yaw).sin_cos();
    [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ]
}

/// Roll, pitch, yaw (rad) of the unit quaternion (x, y, z, w): the inverse of
/// [`rpy_to_quaternion`] (`Rz(yaw) Ry(pitch) Rx(roll)`), what `wbc-yarp robot` serves as
/// the IMU's orientation. Pitch is clamped to ±90° against round-off.
pub fn quaternion_to_rpy(q: [f64; 4]) -> (f64, f64, f64) {
    let [x, y, z, w] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    (roll, pitch, yaw)
}

/// The `CLOCK_MONOTONIC` time (ns) of a sample stamped `stamp` in the robot's clock,
/// given both clocks' now: the sample's age is carried over to the monotonic clock. A
/// missing stamp, or one in the future or older than a second (another machine's clock,
/// a replayed stream), falls back to the arrival time `mono_now_ns`.
pub fn monotonic_stamp(stamp: RobotStamp, robot_now: f64, mono_now_ns: u64) -> u64 {
    match stamp {
        Some(s) if s > 0.0 => {
            let age = robot_now - s;
            if (0.0..1.0).contains(&age) {
                mono_now_ns.saturating_sub((age * 1e9) as u64)
            } else {
                mono_now_ns
            }
        }
        _ => mono_now_ns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        // v' = v + 2w (u × v) + 2 u × (u × v)
        let u = [q[0], q[1], q[2]];
        let w = q[3];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let t = cross(u, v);
        let t2 = cross(u, t);
        [0, 1, 2].map(|i| v[i] + 2.0 * w * t[i] + 2.0 * t2[i])
    }

    #[test]
    fn rpy_follows_yarps_zyx_convention() {
        let (r, p, y) = (0.3, -0.4, 1.1);
        let q = rpy_to_quaternion(r, p, y);
        let norm: f64 = q.iter().map(|x| x * x).sum();
        assert!((norm - 1.0).abs() < 1e-12);
        // R = Rz Ry Rx applied to e_x: its first column.
        let c = rotate(q, [1.0, 0.0, 0.0]);
        let expected = [y.cos() * p.cos(), y.sin() * p.cos(), -p.sin()];
        for i in 0..3 {
            assert!((c[i] - expected[i]).abs() < 1e-12, "{c:?} {expected:?}");
        }
        // Third row of R: (-sp, cp sr, cp cr) is R^T e_z, i.e. gravity seen in the sensor.
        let z = rotate([-q[0], -q[1], -q[2], q[3]], [0.0, 0.0, 1.0]);
        let expected = [-p.sin(), p.cos() * r.sin(), p.cos() * r.cos()];
        for i in 0..3 {
            assert!((z[i] - expected[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn quaternion_to_rpy_inverts_rpy_to_quaternion() {
        for (r, p, y) in [
            (0.3, -0.4, 1.1),
            (-2.9, 1.2, -3.0),
            (0.0, 0.0, 0.0),
            (0.01, -0.02, 0.7),
        ] {
            let (r2, p2, y2) = quaternion_to_rpy(rpy_to_quaternion(r, p, y));
            assert!(
                (r - r2).abs() < 1e-12 && (p - p2).abs() < 1e-12 && (y - y2).abs() < 1e-12,
                "{r2} {p2} {y2}"
            );
        }
    }

    #[test]
    fn stamps_carry_the_age_over_or_fall_back_to_arrival() {
        assert_eq!(monotonic_stamp(None, 100.0, 5_000_000_000), 5_000_000_000);
        assert_eq!(monotonic_stamp(Some(0.0), 100.0, 5_000_000_000), 5_000_000_000);
        let s = monotonic_stamp(Some(99.996), 100.0, 5_000_000_000);
        assert!((s as i64 - 4_996_000_000).abs() < 1000, "{s}");
        assert_eq!(monotonic_stamp(Some(101.0), 100.0, 5_000_000_000), 5_000_000_000);
        assert_eq!(monotonic_stamp(Some(10.0), 100.0, 5_000_000_000), 5_000_000_000);
    }
}
