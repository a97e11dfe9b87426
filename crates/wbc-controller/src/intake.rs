//! Intake: what the supervisor accepts of the robot's messages, and how long it has not
//! heard from it.
//!
//! A state is accepted when it validates against the advertised joint description
//! (`validate_joint_state`) and both foot F/T samples of the same `seq` are there and
//! valid; the head IMU's sample is used when present and valid, never required. Rejects
//! are counted by kind (`RejectCounters`) and in a row; ticks without a new state are
//! counted for the staleness rule. Allocation-free after [`Intake::new`].

use wbc_control::ImuSample;
use wbc_ipc::{
    validate_ft, validate_imu, validate_joint_state, FtMeasure, ImuMeasure, JointInfo, JointState, Reject,
    RejectCounters,
};

use crate::robot_map::RobotMap;

/// Interval of the warning that the robot publishes no state, ns.
pub const SILENT_ROBOT_WARN_NS: u64 = 5_000_000_000;

/// The accepted readings (law order) and the counters of what was not accepted.
#[derive(Debug)]
pub struct Intake {
    /// Joint positions, velocities and measured torques of the controlled joints.
    pub s: Vec<f64>,
    pub ds: Vec<f64>,
    pub tau_meas: Vec<f64>,
    /// Foot F/T wrenches of the accepted state, left then right (sensor frames).
    pub ft_feet: [[f64; 6]; 2],
    /// The IMU sample of the state being served, if the robot sent a valid one.
    pub imu_sample: Option<ImuSample>,
    last_state_seq: Option<u64>,
    last_ft_seq: [Option<u64>; 2],
    last_imu_seq: Option<u64>,
    /// Counted rejections of robot messages (states, F/T, IMU).
    pub rejects: RejectCounters,
    /// States dropped because their F/T samples were missing.
    pub ft_missing: u64,
    /// Rejected states since the last accepted one.
    pub consecutive_rejects: u32,
    /// Ticks without a new state since the last one.
    pub no_state_ticks: u64,
    /// Ticks without a new state, in all.
    pub stale_ticks: u64,
    /// While the robot advertises its joints but has published no state yet: since when
    /// (monotonic ns) and when to warn next.
    pub silent_robot: Option<(u64, u64)>,
}

impl Intake {
    /// For `n` controlled joints.
    pub fn new(n: usize) -> Self {
        Self {
            s: vec![0.0; n],
            ds: vec![0.0; n],
            tau_meas: vec![0.0; n],
            ft_feet: [[0.0; 6]; 2],
            imu_sample: None,
            last_state_seq: None,
            last_ft_seq: [None; 2],
            last_imu_seq: None,
            rejects: RejectCounters::default(),
            ft_missing: 0,
            consecutive_rejects: 0,
            no_state_ticks: 0,
            stale_ticks: 0,
            silent_robot: None,
        }
    }

    /// Whether a state has been accepted since the start (or the last [`Intake::forget`]).
    pub fn has_state(&self) -> bool {
        self.last_state_seq.is_some()
    }

    /// Forgets the sequence numbers seen: the robot may have restarted.
    pub fn forget(&mut self) {
        self.last_state_seq = None;
        self.last_ft_seq = [None; 2];
        self.last_imu_seq = None;
    }

    /// Validates `state` against `info` (None: no joint description yet) with the foot F/T
    /// samples `ft` and the IMU sample `imu` found for its `seq`. `Err(answerable)`: a
    /// rejection; `answerable` tells whether lock-step should still answer it (it is not
    /// an old state).
    ///
    /// `started`: a state has been answered already. A state that is incomplete here
    /// (joint description or F/T samples not arrived yet) is left unanswered while nothing
    /// has been answered: a lock-step robot republishes its first state until it is
    /// answered, so the controller starts from that state, F/T included, whatever the
    /// order in which its subscribers connected. Answering it instead would let the robot
    /// step and start the law one tick later in some runs.
    pub fn accept(
        &mut self,
        state: &JointState,
        info: Option<&JointInfo>,
        ft: &[Option<FtMeasure>; 2],
        imu: Option<&ImuMeasure>,
        started: bool,
    ) -> Result<(), bool> {
        let Some(info) = info else {
            // Cannot be checked yet; not counted, the robot just came up.
            return Err(started);
        };
        if let Err(r) = self.rejects.check(validate_joint_state(
            state,
            info.len(),
            info.names_checksum,
            self.last_state_seq,
        )) {
            return Err(!matches!(r, Reject::StaleSeq { .. }));
        }
        let seq = state.header.seq;
        for (k, sample) in ft.iter().enumerate() {
            let Some(m) = sample else {
                self.ft_missing += 1;
                return Err(started);
            };
            if self.rejects.check(validate_ft(m, self.last_ft_seq[k])).is_err() {
                return Err(true);
            }
            self.ft_feet[k] = m.wrench;
        }
        self.last_ft_seq = [Some(seq); 2];
        self.accept_imu(seq, imu);
        self.last_state_seq = Some(seq);
        self.consecutive_rejects = 0;
        Ok(())
    }

    /// The IMU sample of state `seq`, if there is a valid one: the law runs on leg
    /// odometry alone without it (a robot without an IMU, a sample lost or rejected).
    fn accept_imu(&mut self, seq: u64, imu: Option<&ImuMeasure>) {
        self.imu_sample = None;
        let Some(m) = imu else {
            return;
        };
        if self.rejects.check(validate_imu(m, self.last_imu_seq)).is_ok() {
            self.last_imu_seq = Some(seq);
            self.imu_sample = Some(ImuSample {
                orientation_xyzw: m.orientation_xyzw,
                angular_velocity: m.angular_velocity,
                linear_acceleration: m.linear_acceleration,
            });
        }
    }

    /// Takes the controlled joints' readings of the accepted `state`.
    pub fn gather(&mut self, map: &RobotMap, state: &JointState) {
        map.gather(state, &mut self.s, &mut self.ds, &mut self.tau_meas);
    }

    /// A tick without a new state.
    pub fn no_state(&mut self) {
        self.stale_ticks += 1;
        self.no_state_ticks += 1;
    }

    /// While no state came yet: whether to warn now that the robot is silent, and for
    /// how long it has been (s). Every [`SILENT_ROBOT_WARN_NS`].
    pub fn silent_warning(&mut self, now: u64) -> Option<f64> {
        let (since, next) = *self
            .silent_robot
            .get_or_insert((now, now.saturating_add(SILENT_ROBOT_WARN_NS)));
        if now < next {
            return None;
        }
        self.silent_robot = Some((since, now.saturating_add(SILENT_ROBOT_WARN_NS)));
        Some((now - since) as f64 * 1e-9)
    }
}
