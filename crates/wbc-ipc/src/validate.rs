//! Validation of received messages. Another process can send anything (a bug, an old
//! build that slipped past the type check, a half-initialised struct from a tool), so a
//! reader checks each sample before use. Nothing here allocates: [`Reject`] holds only
//! `Copy` data and `&'static str` field names.

use core::fmt;

use crate::msg::{
    ControlMode, FtMeasure, ImuMeasure, JointState, TorqueCommand, WalkRequest, WALK_GOAL, WALK_STOP,
    WALK_VELOCITY,
};
use crate::MAX_JOINTS;

/// Why a received message was rejected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Reject {
    /// A value is NaN or ±infinity.
    #[error("{field}[{index}] is not finite")]
    NonFinite {
        /// Field name, e.g. `"velocity"`.
        field: &'static str,
        /// Array index.
        index: usize,
    },
    /// `n` differs from the expected joint count (or exceeds [`MAX_JOINTS`]).
    #[error("joint count {got}, expected {expected}")]
    WrongJointCount {
        /// Expected count.
        expected: usize,
        /// Count in the message.
        got: u32,
    },
    /// `names_checksum` differs: the sender uses another joint order or set.
    #[error("names checksum {got:#018x}, expected {expected:#018x}")]
    WrongNamesChecksum {
        /// Expected checksum.
        expected: u64,
        /// Checksum in the message.
        got: u64,
    },
    /// `header.seq` is not newer than the last accepted one (duplicate, reordering or a
    /// restarted sender).
    #[error("sequence {got} not newer than last accepted {last}")]
    StaleSeq {
        /// Last accepted sequence.
        last: u64,
        /// Sequence in the message.
        got: u64,
    },
    /// A torque command answers a state that was not published yet (`state_seq` beyond
    /// the newest state): a forged or corrupted echo, which must not count as the answer
    /// to the states in between.
    #[error("answers state {got}, but the newest state published is {newest}")]
    FutureSeq {
        /// The newest state published.
        newest: u64,
        /// `state_seq` in the message.
        got: u64,
    },
    /// `mode` is not a [`ControlMode`].
    #[error("mode {got} is not a ControlMode")]
    InvalidMode {
        /// Value in the message.
        got: u32,
    },
    /// An orientation quaternion is not of unit length (beyond [`UNIT_QUATERNION_TOLERANCE`]).
    #[error("{field} has norm {norm}, not 1")]
    NotUnitQuaternion {
        /// Field name, e.g. `"orientation_xyzw"`.
        field: &'static str,
        /// Its Euclidean norm.
        norm: f64,
    },
}

/// How far from 1 the norm of a received quaternion may be. A sender normalises in
/// `f64` (error ~1e-16) or, from an `f32` filter, to ~1e-7; 1e-3 catches a quaternion
/// that is not one (zeroed, unnormalised, a vector) without rejecting rounding.
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-3;

fn check_count(n: u32, expected: usize) -> Result<(), Reject> {
    if n as usize != expected || n as usize > MAX_JOINTS {
        return Err(Reject::WrongJointCount { expected, got: n });
    }
    Ok(())
}

fn check_checksum(got: u64, expected: u64) -> Result<(), Reject> {
    if got != expected {
        return Err(Reject::WrongNamesChecksum { expected, got });
    }
    Ok(())
}

/// The joint-vector messages' common head: count first, then the names checksum.
fn check_joints(n: u32, checksum: u64, expected_n: usize, expected_checksum: u64) -> Result<(), Reject> {
    check_count(n, expected_n)?;
    check_checksum(checksum, expected_checksum)
}

fn check_seq(got: u64, last: Option<u64>) -> Result<(), Reject> {
    match last {
        Some(last) if got <= last => Err(Reject::StaleSeq { last, got }),
        _ => Ok(()),
    }
}

fn check_finite(field: &'static str, values: &[f64]) -> Result<(), Reject> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Reject::NonFinite { field, index }),
        None => Ok(()),
    }
}

/// Why a [`WalkRequest`] was not taken. Kept apart from [`Reject`]: a bad command from a
/// tool says nothing about the robot's state, and must not count towards the rejected
/// states that take the controller to safe.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WalkReject {
    /// `header.seq` not newer than the last taken request.
    #[error("sequence {got} not newer than last taken {last}")]
    StaleSeq {
        /// The last taken request's sequence.
        last: u64,
        /// This one's.
        got: u64,
    },
    /// `kind` is not [`WALK_GOAL`], [`WALK_VELOCITY`] or [`WALK_STOP`].
    #[error("kind {got} is not 1 (goal), 2 (velocity) or 3 (stop)")]
    InvalidKind {
        /// Value in the message.
        got: u32,
    },
    /// `values[index]` is NaN or ±infinity.
    #[error("values[{index}] is not finite")]
    NonFinite {
        /// Index into `values`.
        index: usize,
    },
}

/// Checks a received [`WalkRequest`]: sequence (newer than `last_seq`), `kind`, and the
/// values finite. How far a goal lies or how fast a velocity is the walk's planner decides
/// (it clips to its steps' reach and says so).
pub fn validate_walk_request(msg: &WalkRequest, last_seq: Option<u64>) -> Result<(), WalkReject> {
    let got = msg.header.seq;
    if let Some(last) = last_seq.filter(|&l| got <= l) {
        return Err(WalkReject::StaleSeq { last, got });
    }
    if !matches!(msg.kind, WALK_GOAL | WALK_VELOCITY | WALK_STOP) {
        return Err(WalkReject::InvalidKind { got: msg.kind });
    }
    match msg.values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(WalkReject::NonFinite { index }),
        None => Ok(()),
    }
}

/// Checks a received [`JointState`]: joint count, names checksum, mode, sequence (must be
/// newer than `last_seq`, `None` before the first accepted one) and finiteness of
/// `position`, `velocity`, `torque` over the first `n` entries. Checks run in that order
/// and the first failure is returned.
pub fn validate_joint_state(
    msg: &JointState,
    expected_n: usize,
    expected_checksum: u64,
    last_seq: Option<u64>,
) -> Result<(), Reject> {
    check_joints(msg.n, msg.names_checksum, expected_n, expected_checksum)?;
    if ControlMode::try_from(msg.mode).is_err() {
        return Err(Reject::InvalidMode { got: msg.mode });
    }
    check_seq(msg.header.seq, last_seq)?;
    let n = expected_n;
    check_finite("position", &msg.position[..n])?;
    check_finite("velocity", &msg.velocity[..n])?;
    check_finite("torque", &msg.torque[..n])
}

/// Checks a received [`FtMeasure`]: sequence newer than `last_seq`, finite wrench.
pub fn validate_ft(msg: &FtMeasure, last_seq: Option<u64>) -> Result<(), Reject> {
    check_seq(msg.header.seq, last_seq)?;
    check_finite("wrench", &msg.wrench)
}

/// Checks a received [`ImuMeasure`]: sequence newer than `last_seq`, every value finite
/// (`orientation_xyzw`, `angular_velocity`, `linear_acceleration`, in that order), and a
/// unit quaternion.
pub fn validate_imu(msg: &ImuMeasure, last_seq: Option<u64>) -> Result<(), Reject> {
    check_seq(msg.header.seq, last_seq)?;
    check_finite("orientation_xyzw", &msg.orientation_xyzw)?;
    check_finite("angular_velocity", &msg.angular_velocity)?;
    check_finite("linear_acceleration", &msg.linear_acceleration)?;
    let norm = msg.orientation_xyzw.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
        return Err(Reject::NotUnitQuaternion {
            field: "orientation_xyzw",
            norm,
        });
    }
    Ok(())
}

/// Checks a received [`TorqueCommand`]: joint count, names checksum, sequence (the
/// controller's own `header.seq`) newer than `last_seq`, finite `tau[..n]`. Whether
/// `state_seq` matches the state the plant expects is lock-step policy, left to the plant.
pub fn validate_torque_command(
    msg: &TorqueCommand,
    expected_n: usize,
    expected_checksum: u64,
    last_seq: Option<u64>,
) -> Result<(), Reject> {
    check_joints(msg.n, msg.names_checksum, expected_n, expected_checksum)?;
    check_seq(msg.header.seq, last_seq)?;
    check_finite("tau", &msg.tau[..expected_n])
}

/// A robot side's freshness rule for torque commands (docs/channels.md, the "no torque"
/// answer, rule 1), the same for the plant and a bridge. Judged on `state_seq`, the echo
/// of the robot side's own counter, not on the controller's `header.seq`: a controller
/// restarted after a crash numbers its own `seq` from 1 again, and its commands must not
/// all be taken for stale ones. A second command for the same state with a newer `seq`
/// replaces the first (a bridge whose robot delivers references in parts, or late,
/// forwards each); the same `seq` again is a duplicate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CommandFreshness {
    /// `state_seq` and `header.seq` of the last command taken.
    last: Option<(u64, u64)>,
}

impl CommandFreshness {
    /// Takes `cmd` as the latest (whatever it then turns out to be: "no torque", valid
    /// or malformed), or refuses it as [`Reject::StaleSeq`].
    pub fn take(&mut self, cmd: &TorqueCommand) -> Result<(), Reject> {
        if let Some((state_seq, seq)) = self.last {
            let replaces = cmd.state_seq == state_seq && cmd.header.seq > seq;
            if cmd.state_seq <= state_seq && !replaces {
                return Err(Reject::StaleSeq {
                    last: state_seq,
                    got: cmd.state_seq,
                });
            }
        }
        self.last = Some((cmd.state_seq, cmd.header.seq));
        Ok(())
    }
}

/// Counts rejections per reason, for telemetry and logs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RejectCounters {
    /// [`Reject::NonFinite`].
    pub non_finite: u64,
    /// [`Reject::WrongJointCount`].
    pub wrong_joint_count: u64,
    /// [`Reject::WrongNamesChecksum`].
    pub wrong_names_checksum: u64,
    /// [`Reject::StaleSeq`].
    pub stale_seq: u64,
    /// [`Reject::InvalidMode`].
    pub invalid_mode: u64,
    /// [`Reject::NotUnitQuaternion`].
    pub not_unit_quaternion: u64,
    /// [`Reject::FutureSeq`].
    pub future_seq: u64,
    /// The most recent rejection, for the log line.
    pub last: Option<Reject>,
}

impl RejectCounters {
    /// Counts one rejection.
    pub fn record(&mut self, r: Reject) {
        let c = match r {
            Reject::NonFinite { .. } => &mut self.non_finite,
            Reject::WrongJointCount { .. } => &mut self.wrong_joint_count,
            Reject::WrongNamesChecksum { .. } => &mut self.wrong_names_checksum,
            Reject::StaleSeq { .. } => &mut self.stale_seq,
            Reject::InvalidMode { .. } => &mut self.invalid_mode,
            Reject::NotUnitQuaternion { .. } => &mut self.not_unit_quaternion,
            Reject::FutureSeq { .. } => &mut self.future_seq,
        };
        *c = c.saturating_add(1);
        self.last = Some(r);
    }

    /// Passes `result` through, counting it if it is a rejection. Lets a reader write
    /// `if counters.check(validate_ft(&m, last)).is_ok() { … }`.
    pub fn check(&mut self, result: Result<(), Reject>) -> Result<(), Reject> {
        if let Err(r) = result {
            self.record(r);
        }
        result
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        self.non_finite
            .saturating_add(self.wrong_joint_count)
            .saturating_add(self.wrong_names_checksum)
            .saturating_add(self.stale_seq)
            .saturating_add(self.invalid_mode)
            .saturating_add(self.not_unit_quaternion)
            .saturating_add(self.future_seq)
    }
}

impl fmt::Display for RejectCounters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "rejected {} (non_finite {}, wrong_joint_count {}, wrong_names_checksum {}, \
             stale_seq {}, invalid_mode {}, not_unit_quaternion {}, future_seq {})",
            self.total(),
            self.non_finite,
            self.wrong_joint_count,
            self.wrong_names_checksum,
            self.stale_seq,
            self.invalid_mode,
            self.not_unit_quaternion,
            self.future_seq
        )?;
        if let Some(last) = &self.last {
            write!(f, "; last: {last}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walk_requests_are_checked_for_sequence_kind_and_finite_values() {
        let req = |seq: u64, kind: u32, values: [f64; 3]| WalkRequest {
            header: crate::msg::Header {
                seq,
                ..Default::default()
            },
            kind,
            _pad: 0,
            values,
        };
        assert_eq!(
            validate_walk_request(&req(1, WALK_GOAL, [1.0, 0.0, 0.5]), None),
            Ok(())
        );
        assert_eq!(
            validate_walk_request(&req(3, WALK_STOP, [0.0; 3]), Some(2)),
            Ok(())
        );
        assert_eq!(
            validate_walk_request(&req(2, WALK_VELOCITY, [0.1; 3]), Some(2)),
            Err(WalkReject::StaleSeq { last: 2, got: 2 })
        );
        for kind in [0, 4, u32::MAX] {
            assert_eq!(
                validate_walk_request(&req(5, kind, [0.0; 3]), Some(2)),
                Err(WalkReject::InvalidKind { got: kind })
            );
        }
        for (i, bad) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
            .into_iter()
            .enumerate()
        {
            let mut v = [0.1, 0.2, 0.3];
            v[i] = bad;
            assert_eq!(
                validate_walk_request(&req(5, WALK_VELOCITY, v), None),
                Err(WalkReject::NonFinite { index: i })
            );
        }
    }
    use crate::msg::Header;

    fn state(n: u32, seq: u64) -> JointState {
        JointState {
            header: Header::new(seq, 1, 0),
            n,
            names_checksum: 42,
            ..JointState::zeroed()
        }
    }

    #[test]
    fn accepts_good_state() {
        assert_eq!(validate_joint_state(&state(32, 5), 32, 42, Some(4)), Ok(()));
        assert_eq!(validate_joint_state(&state(32, 0), 32, 42, None), Ok(()));
    }

    #[test]
    fn rejects_each_reason_precisely() {
        let mut c = RejectCounters::default();
        let mut s = state(32, 5);
        s.velocity[7] = f64::NAN;
        assert_eq!(
            c.check(validate_joint_state(&s, 32, 42, Some(4))),
            Err(Reject::NonFinite {
                field: "velocity",
                index: 7
            })
        );
        // Entries beyond n are not looked at.
        let mut s = state(32, 5);
        s.torque[33] = f64::INFINITY;
        assert_eq!(validate_joint_state(&s, 32, 42, Some(4)), Ok(()));
        s.position[31] = f64::NEG_INFINITY;
        assert_eq!(
            c.check(validate_joint_state(&s, 32, 42, Some(4))),
            Err(Reject::NonFinite {
                field: "position",
                index: 31
            })
        );
        assert_eq!(
            c.check(validate_joint_state(&state(31, 5), 32, 42, Some(4))),
            Err(Reject::WrongJointCount {
                expected: 32,
                got: 31
            })
        );
        // A huge n must not index out of bounds even if the reader expects it.
        assert_eq!(
            c.check(validate_joint_state(&state(1000, 5), 1000, 42, None)),
            Err(Reject::WrongJointCount {
                expected: 1000,
                got: 1000
            })
        );
        assert_eq!(
            c.check(validate_joint_state(&state(32, 5), 32, 43, Some(4))),
            Err(Reject::WrongNamesChecksum {
                expected: 43,
                got: 42
            })
        );
        assert_eq!(
            c.check(validate_joint_state(&state(32, 4), 32, 42, Some(4))),
            Err(Reject::StaleSeq { last: 4, got: 4 })
        );
        let mut s = state(32, 5);
        s.mode = 7;
        assert_eq!(
            c.check(validate_joint_state(&s, 32, 42, Some(4))),
            Err(Reject::InvalidMode { got: 7 })
        );
        assert_eq!(c.non_finite, 2);
        assert_eq!(c.wrong_joint_count, 2);
        assert_eq!(c.wrong_names_checksum, 1);
        assert_eq!(c.stale_seq, 1);
        assert_eq!(c.invalid_mode, 1);
        assert_eq!(c.total(), 7);
        assert_eq!(c.last, Some(Reject::InvalidMode { got: 7 }));
        let text = c.to_string();
        assert!(text.starts_with("rejected 7"), "{text}");
        assert!(text.contains("last: mode 7"), "{text}");
    }

    #[test]
    fn validates_ft_and_torque() {
        let mut ft = FtMeasure::zeroed();
        ft.header.seq = 3;
        assert_eq!(validate_ft(&ft, Some(2)), Ok(()));
        assert_eq!(
            validate_ft(&ft, Some(3)),
            Err(Reject::StaleSeq { last: 3, got: 3 })
        );
        ft.wrench[5] = f64::NAN;
        assert_eq!(
            validate_ft(&ft, None),
            Err(Reject::NonFinite {
                field: "wrench",
                index: 5
            })
        );

        let mut t = TorqueCommand {
            header: Header::new(10, 1, 0),
            n: 2,
            names_checksum: 9,
            ..TorqueCommand::zeroed()
        };
        assert_eq!(validate_torque_command(&t, 2, 9, Some(9)), Ok(()));
        t.tau[1] = f64::INFINITY;
        assert_eq!(
            validate_torque_command(&t, 2, 9, Some(9)),
            Err(Reject::NonFinite {
                field: "tau",
                index: 1
            })
        );
        assert_eq!(
            validate_torque_command(&t, 3, 9, None),
            Err(Reject::WrongJointCount { expected: 3, got: 2 })
        );
        assert_eq!(
            validate_torque_command(&t, 2, 9, Some(10)),
            Err(Reject::StaleSeq { last: 10, got: 10 })
        );
    }

    #[test]
    fn validates_imu() {
        let mut m = ImuMeasure::zeroed();
        m.header.seq = 8;
        m.orientation_xyzw = [0.0, 0.0, 0.6, 0.8];
        assert_eq!(validate_imu(&m, Some(7)), Ok(()));
        assert_eq!(
            validate_imu(&m, Some(8)),
            Err(Reject::StaleSeq { last: 8, got: 8 })
        );
        let mut bad = m;
        bad.angular_velocity[2] = f64::NAN;
        assert_eq!(
            validate_imu(&bad, None),
            Err(Reject::NonFinite {
                field: "angular_velocity",
                index: 2
            })
        );
        let mut bad = m;
        bad.linear_acceleration[0] = f64::INFINITY;
        assert_eq!(
            validate_imu(&bad, None),
            Err(Reject::NonFinite {
                field: "linear_acceleration",
                index: 0
            })
        );
        // A zeroed quaternion (a sender that never set it) and an unnormalised one.
        let mut c = RejectCounters::default();
        let zero = ImuMeasure::zeroed();
        assert_eq!(
            c.check(validate_imu(&zero, None)),
            Err(Reject::NotUnitQuaternion {
                field: "orientation_xyzw",
                norm: 0.0
            })
        );
        let mut bad = m;
        bad.orientation_xyzw = [0.0, 0.0, 0.6, 0.81];
        assert!(matches!(
            c.check(validate_imu(&bad, None)),
            Err(Reject::NotUnitQuaternion { norm, .. }) if (norm - 1.0161f64.sqrt()).abs() < 1e-12
        ));
        assert_eq!(c.not_unit_quaternion, 2);
        assert_eq!(c.total(), 2);
        // Rounding of an f32 filter's output passes.
        bad.orientation_xyzw = [0.0, 0.0, 0.6, 0.8 + 1e-6];
        assert_eq!(validate_imu(&bad, None), Ok(()));
    }

    #[test]
    fn freshness_is_judged_on_state_seq_and_a_newer_seq_replaces() {
        let cmd = |state_seq, seq| {
            let mut c = TorqueCommand::zeroed();
            c.state_seq = state_seq;
            c.header.seq = seq;
            c
        };
        let mut f = CommandFreshness::default();
        assert_eq!(f.take(&cmd(5, 10)), Ok(()));
        // The same state with a newer seq replaces; with the same or an older one it is stale.
        assert_eq!(f.take(&cmd(5, 11)), Ok(()));
        assert_eq!(f.take(&cmd(5, 11)), Err(Reject::StaleSeq { last: 5, got: 5 }));
        assert_eq!(f.take(&cmd(5, 3)), Err(Reject::StaleSeq { last: 5, got: 5 }));
        // An older state is stale whatever its seq; a newer one is taken even with seq 1
        // (a restarted controller).
        assert_eq!(f.take(&cmd(4, 99)), Err(Reject::StaleSeq { last: 5, got: 4 }));
        assert_eq!(f.take(&cmd(6, 1)), Ok(()));
        assert_eq!(f.take(&cmd(6, 1)), Err(Reject::StaleSeq { last: 6, got: 6 }));
    }
}
