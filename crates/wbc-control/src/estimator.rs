//! Floating-base state estimation from leg kinematics, the foot loads and the head IMU.
//!
//! Pure (no I/O), allocation-free per tick: [`Estimator::new`] resolves the frames, the
//! ticks only do fixed-size arithmetic on the caller's `Data`.
//!
//! * **Orientation.** With the IMU: the base orientation is the IMU's through the
//!   kinematic chain head ← neck ← torso ← base, `R_b = R_imu R_cᵀ X_bh.Rᵀ`, with the neck
//!   where the reduced model locks it (the controller does not see the neck, like its
//!   model). `R_c` is calibrated at start, when the support sole is taken flat: it absorbs
//!   the sensor's mounting and the neck's sag under the head's weight (a few mrad on the
//!   emulated iCub, whose neck is held by a stiff PD), so the IMU contributes the changes
//!   of tilt since the start.
//!   The IMU has no magnetometer: its yaw is arbitrary and drifts, so only its tilt (roll
//!   and pitch, referenced to gravity) is kept and the heading is the legs': the yaw about
//!   world z that brings `R_b` closest to the anchored foot's kinematic orientation
//!   `R_leg = R_foot X_bfᵀ` is applied (`argmax_ψ tr(Rz(ψ) R_b R_legᵀ)`, closed form). A
//!   pure tilt difference between the two (the foot rolling) leaves that yaw unchanged.
//!   Without the IMU: `R_b = R_leg`, the anchored foot assumed flat and still.
//! * **Position.** Leg odometry from the anchored foot: a point of its sole (the pivot,
//!   its measured centre of pressure clamped onto the sole) is fixed in the world, so
//!   `p_b = P − R_b (X_bf.p + X_bf.R c)` with `c` the pivot in sole coordinates and `P`
//!   its world position. A foot that rolls onto an edge turns about that edge, where its
//!   CoP then is; when the pivot moves along the sole, `P` moves with it through the
//!   foot's current orientation, which leaves the estimate exactly continuous.
//! * **Anchor.** The foot that carries more load (normal force of the F/T-derived contact
//!   wrench), with a hysteresis of `anchor_hysteresis` newtons. On a switch, the new anchor
//!   keeps the world placement the estimate gives it at that tick, so the estimate does
//!   not jump; the other foot's placement is re-estimated every tick.
//! * **Twist.** `ω_b` from the gyroscope (`X_bh.R (ω_imu − b)` minus the joints' share on
//!   the way to the head) when the IMU is used, else from the anchored foot (no rotation),
//!   averaged over two ticks.
//!   Then `v_b` from the pivot's zero velocity: `v_b + ω_b × r + J_r ṡ = 0`. The gyroscope
//!   sees a foot that rolls; the legs alone cannot — not even a foot flat on the floor,
//!   which rocks by micro-radians at the loop rate on the floor's stiffness when the
//!   ankle's torque changes: read through the legs, that rocking is the whole robot
//!   turning, and the momentum task answers it within a tick (before this filter, a
//!   tick-to-tick alternation of the stance ankle's torque in single support). `b`
//!   (sensor axes) is the slow part of the difference between the gyroscope and what the
//!   legs predict it reads, low-passed with `gyro_filter_time_constant_s` (τ) while the
//!   anchored foot is flat: a complementary filter, the legs below `1/(2π τ)` (8 Hz by
//!   default), the gyroscope above. It takes the gyro's bias out, and the slow motions of
//!   the held neck the model does not have (with τ = 1 s those cost the seed sway 2× its
//!   CoM error).
//! * **Flags.** A loaded foot is *not flat* when its orientation from the estimate tilts
//!   beyond `max_foot_tilt` from the vertical (the floor is taken level; without the IMU
//!   the anchored foot is flat by assumption, so only the CoP test applies to it) or its
//!   CoP is within `cop_edge_margin` of an edge of the sole.

use nalgebra::{Matrix3, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use wbc_dynamics::spatial::{
    quaternion_xyzw_to_rotation, rotation_to_quaternion_xyzw, rotation_z, yaw_terms, Placement,
};
use wbc_dynamics::{forward_kinematics_chain, frame_placement, Data, FrameId, Model};

use crate::cwc::SupportRectangle;
use crate::law::center_of_pressure;
use crate::SetupError;

/// What the head IMU gives, as the robot publishes it (`wbc_ipc::ImuMeasure`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Unit quaternion x, y, z, w of the sensor frame in the IMU's world frame (yaw
    /// arbitrary).
    pub orientation_xyzw: [f64; 4],
    /// Angular velocity of the sensor frame, sensor axes, rad/s.
    pub angular_velocity: [f64; 3],
    /// Specific force, sensor axes, m/s² (not used by the estimator: the IMU's
    /// orientation already fuses it).
    pub linear_acceleration: [f64; 3],
}

/// `[control.estimator]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// Use the IMU when the robot gives one; `false`: leg odometry only.
    pub use_imu: bool,
    /// The IMU's sensor frame in the model (the iCub's head IMU).
    pub imu_frame: String,
    /// The anchor moves to the other foot when it carries this many newtons more.
    pub anchor_hysteresis: f64,
    /// Below this normal force a foot is not in contact (no CoP, no flag), N.
    pub contact_force: f64,
    /// A loaded foot tilted more than this from the vertical is not flat, rad.
    pub max_foot_tilt: f64,
    /// A loaded foot whose CoP is this close to an edge of its sole is not flat, m.
    pub cop_edge_margin: f64,
    /// Time constant of the complementary filter of the base's angular velocity, s: the
    /// legs give its changes slower than this, the gyroscope the faster ones.
    pub gyro_filter_time_constant_s: f64,
    /// Time constant of a first-order low-pass of the centroidal momentum the momentum
    /// task feeds back, s; 0: none. The noise of the joint velocities and the gyroscope
    /// reaches the torques through the momentum damping at every tick, so at a high state
    /// rate it keeps the torques at their per-tick rate limit; a fixed bandwidth averages
    /// it there and costs next to nothing at 100 Hz (docs/control-law.md (20)).
    pub momentum_filter_time_constant_s: f64,
    /// The sole, m: x from heel to toe, y of the **left** sole from its inner to its outer
    /// edge (the right sole mirrored), around the sole frame's origin.
    pub sole_x: [f64; 2],
    pub sole_y: [f64; 2],
    /// An IMU sample whose angular velocity exceeds this (rad/s; default 35, the
    /// 2000 °/s full scale of the iCub's head IMUs) or whose acceleration exceeds
    /// `imu_max_acceleration` (m/s², default 160, 16 g) is no measurement: the IMU is
    /// dropped for the run and the estimate goes on from the legs alone.
    pub imu_max_angular_velocity: f64,
    pub imu_max_acceleration: f64,
    /// While the anchored foot is flat (the legs then give the base's orientation exactly),
    /// an IMU whose tilt differs from the legs' by more than this (rad; against the
    /// calibration of the start, which absorbs the mounting and the neck's sag), or whose
    /// gyroscope differs from what the legs predict it reads by more than
    /// `imu_max_gyro_disagreement` (rad/s; bias included, a real one is hundredths), for
    /// longer than `imu_disagreement_s`, disagrees with the robot: it is dropped for the
    /// run, as an implausible sample is.
    pub imu_max_tilt_disagreement: f64,
    pub imu_max_gyro_disagreement: f64,
    pub imu_disagreement_s: f64,
}

/// Why the estimator dropped the IMU: the first implausible sample's magnitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ImuFault {
    /// Angular velocity magnitude, rad/s, beyond `imu_max_angular_velocity`.
    Gyro(f64),
    /// Acceleration magnitude, m/s², beyond `imu_max_acceleration`.
    Accelerometer(f64),
    /// Tilt difference from the legs, rad, beyond `imu_max_tilt_disagreement` for
    /// `imu_disagreement_s`.
    TiltDisagrees(f64),
    /// Gyroscope minus the legs' prediction, rad/s, beyond `imu_max_gyro_disagreement`
    /// for `imu_disagreement_s`.
    GyroDisagrees(f64),
}

impl std::fmt::Display for ImuFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImuFault::Gyro(w) => write!(
                f,
                "an angular velocity of {} rad/s, beyond estimator.imu_max_angular_velocity",
                wbc_config::num(*w)
            ),
            ImuFault::Accelerometer(a) => write!(
                f,
                "an acceleration of {} m/s², beyond estimator.imu_max_acceleration",
                wbc_config::num(*a)
            ),
            ImuFault::TiltDisagrees(t) => write!(
                f,
                "a tilt {} rad from the legs' with the stance foot flat, beyond estimator.imu_max_tilt_disagreement \
                 for estimator.imu_disagreement_s",
                wbc_config::num(*t)
            ),
            ImuFault::GyroDisagrees(w) => write!(
                f,
                "an angular velocity {} rad/s from what the legs give with the stance foot flat, beyond \
                 estimator.imu_max_gyro_disagreement for estimator.imu_disagreement_s",
                wbc_config::num(*w)
            ),
        }
    }
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            use_imu: true,
            imu_frame: "head_imu_0".into(),
            anchor_hysteresis: 20.0,
            contact_force: 20.0,
            max_foot_tilt: 0.05,
            cop_edge_margin: 0.005,
            gyro_filter_time_constant_s: 0.02,
            momentum_filter_time_constant_s: 0.0,
            // The collision boxes of the shipped iCub model's feet.
            sole_x: [-0.0535, 0.1065],
            sole_y: [-0.031, 0.041],
            imu_max_angular_velocity: 35.0,
            imu_max_acceleration: 160.0,
            imu_max_tilt_disagreement: 0.2,
            imu_max_gyro_disagreement: 3.0,
            imu_disagreement_s: 0.05,
        }
    }
}

/// What the estimator did this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorFlags {
    /// An IMU sample was used this tick (to calibrate it against the legs, or for the
    /// tilt); false: no IMU, or its sample was unusable.
    pub imu_used: bool,
    /// The tilt came from the IMU (the anchored foot's CoP was on an edge of its sole);
    /// else from the anchored foot's kinematics. (The angular velocity comes from the
    /// gyroscope whenever `imu_used`.)
    pub tilt_from_imu: bool,
    /// Foot the odometry is anchored to (0 left, 1 right), for this tick's estimate.
    pub anchor: usize,
    /// Each foot's normal force is above `contact_force` (left, right).
    pub in_contact: [bool; 2],
    /// A foot in contact that is not flat on the ground: tilted, or its CoP on an edge.
    pub foot_not_flat: [bool; 2],
    /// The IMU was dropped (for the run) and why: an implausible sample.
    pub imu_fault: Option<ImuFault>,
}

/// The estimator's state between ticks.
#[derive(Debug, Clone)]
pub struct Estimator {
    cfg: EstimatorConfig,
    soles: [FrameId; 2],
    imu: Option<FrameId>,
    anchor: usize,
    /// World placement of each sole: the anchor's as it was when anchored (its heading is
    /// the yaw reference), the other's as last estimated.
    feet: [Placement; 2],
    /// The IMU's frame in the kinematic sensor frame, `R_c`, calibrated at start: the
    /// sensor's mounting and the neck's static deflection under the head's weight (the
    /// controller assumes the neck locked where its model locks it).
    imu_offset: Matrix3<f64>,
    /// `imu_offset` as the start calibrated it: what the IMU's tilt is judged against.
    imu_offset_start: Matrix3<f64>,
    /// How long the IMU has disagreed with the legs without a break, s.
    disagreeing_s: f64,
    /// The anchor's pivot, in its sole frame and in the world.
    pivot: Vector3<f64>,
    pivot_world: Vector3<f64>,
    /// The pivot for the next tick (the clamped CoP of the last contact wrenches).
    next_pivot: Vector3<f64>,
    /// The anchored foot's CoP is inside its sole (or nothing was observed yet).
    anchor_flat: bool,
    /// The cosine of each sole's tilt from the vertical in this tick's estimate (its z
    /// axis's world z): compared with `cos_max_foot_tilt`, no arccosine in the tick.
    up: [f64; 2],
    cos_max_foot_tilt: f64,
    /// `cos(imu_max_tilt_disagreement)`.
    cos_max_tilt_disagreement: f64,
    /// The feet the anchor may move to: those in the law's contact set.
    candidates: [bool; 2],
    /// The complementary filter's state: the slow difference between the gyroscope and
    /// the legs (its bias, and what the model's locked neck does not have), sensor axes,
    /// rad/s; `None` before the first sample taken while the anchored foot was flat.
    gyro_bias: Option<Vector3<f64>>,
    /// The legs' angular velocity of the last tick (the two-tick mean without the IMU).
    w_legs_prev: Option<Vector3<f64>>,
    flags: EstimatorFlags,
}

impl Estimator {
    /// The estimator on `model` with the given sole frames; `support` is the first anchor.
    pub fn new(
        model: &Model,
        cfg: &EstimatorConfig,
        soles: [FrameId; 2],
        support: usize,
    ) -> Result<Self, SetupError> {
        let imu = if cfg.use_imu {
            Some(model.frame_id(&cfg.imu_frame).map_err(|_| {
                SetupError::Invalid(format!(
                    "estimator.imu_frame: the controlled model has no frame `{}`",
                    cfg.imu_frame
                ))
            })?)
        } else {
            None
        };
        let ordered = |r: [f64; 2]| r[0].is_finite() && r[1].is_finite() && r[0] < 0.0 && 0.0 < r[1];
        if !ordered(cfg.sole_x) || !ordered(cfg.sole_y) {
            return Err(SetupError::Invalid(format!(
                "estimator.sole_x {:?}, sole_y {:?}: each must be [lower, upper] around the sole origin",
                cfg.sole_x, cfg.sole_y
            )));
        }
        wbc_config::positive(
            "estimator.gyro_filter_time_constant_s",
            cfg.gyro_filter_time_constant_s,
        )
        .map_err(|e| SetupError::Invalid(e.to_string()))?;
        for (key, v, max) in [
            (
                "estimator.imu_max_angular_velocity",
                cfg.imu_max_angular_velocity,
                1e3,
            ),
            ("estimator.imu_max_acceleration", cfg.imu_max_acceleration, 1e4),
        ] {
            wbc_config::positive(key, v)
                .and_then(|()| wbc_config::at_most(key, v, max, ""))
                .map_err(|e| SetupError::Invalid(e.to_string()))?;
        }
        Ok(Self {
            cfg: cfg.clone(),
            soles,
            imu,
            anchor: support,
            feet: [Placement::IDENTITY; 2],
            imu_offset: Matrix3::identity(),
            imu_offset_start: Matrix3::identity(),
            disagreeing_s: 0.0,
            pivot: Vector3::zeros(),
            pivot_world: Vector3::zeros(),
            next_pivot: Vector3::zeros(),
            // A sole flat until estimated (cos 0 = 1).
            up: [1.0; 2],
            cos_max_foot_tilt: cfg.max_foot_tilt.cos(),
            cos_max_tilt_disagreement: cfg.imu_max_tilt_disagreement.cos(),
            candidates: [true; 2],
            anchor_flat: true,
            gyro_bias: None,
            w_legs_prev: None,
            flags: EstimatorFlags {
                anchor: support,
                ..Default::default()
            },
        })
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    /// The flags of the last tick.
    pub fn flags(&self) -> EstimatorFlags {
        self.flags
    }

    /// World placements of the soles: the anchor's as when anchored, the other as last
    /// estimated.
    pub fn feet(&self) -> &[Placement; 2] {
        &self.feet
    }

    /// Puts the world frame at sole `support` (origin and axes; the sole is taken flat on
    /// a level floor, as leg odometry always did) and calibrates the IMU against it: the
    /// rotation `R_c` between the kinematic sensor frame and the IMU's is what the IMU's
    /// tilt then is corrected by, so that only changes of tilt since the start come from
    /// it (a neck that sags under the head's weight would otherwise tilt the whole
    /// estimate). `q` receives the joints; call [`Estimator::estimate`] next.
    pub fn start(
        &mut self,
        model: &Model,
        data: &mut Data,
        support: usize,
        s: &[f64],
        imu: Option<&ImuSample>,
        q: &mut [f64],
    ) {
        // A dropped IMU stays dropped across the restart.
        let imu = self.screen_imu(imu);
        let fault = self.flags.imu_fault;
        self.anchor = support;
        let x = self.base_frame_kinematics(model, data, s, q);
        self.feet[support] = Placement::IDENTITY;
        self.imu_offset = Matrix3::identity();
        if let (Some(h), Some(measured)) = (x.imu, imu.and_then(imu_rotation)) {
            self.imu_offset =
                imu_calibration(&measured, &(x.soles[support].rotation.transpose() * h.rotation));
        }
        self.imu_offset_start = self.imu_offset;
        self.disagreeing_s = 0.0;
        self.anchor_flat = true;
        self.pivot = Vector3::zeros();
        self.pivot_world = Vector3::zeros();
        self.next_pivot = Vector3::zeros();
        self.gyro_bias = None;
        self.w_legs_prev = None;
        self.flags = EstimatorFlags {
            anchor: support,
            imu_fault: fault,
            ..Default::default()
        };
    }

    /// The IMU calibration of the last start: the IMU's frame in the kinematic sensor
    /// frame.
    pub fn imu_offset(&self) -> &Matrix3<f64> {
        &self.imu_offset
    }

    /// The slow gyroscope-minus-legs difference the twist is corrected by, sensor axes,
    /// rad/s (`None` before the first IMU sample with the anchored foot flat).
    pub fn gyro_bias(&self) -> Option<Vector3<f64>> {
        self.gyro_bias
    }

    /// The base pose into `q[..7]` and the base twist (body convention) into `v[..6]`;
    /// the joints are copied from `s`, `ds`. `dt` is the time since the last estimate, s
    /// (for the gyroscope's complementary filter). `data` is scratch (base-frame kinematics).
    pub fn estimate(
        &mut self,
        model: &Model,
        data: &mut Data,
        s: &[f64],
        ds: &[f64],
        imu: Option<&ImuSample>,
        dt: f64,
        q: &mut [f64],
        v: &mut [f64],
    ) {
        let imu = self.screen_imu(imu);
        let a = self.anchor;
        let x = self.base_frame_kinematics(model, data, s, q);
        let foot = x.soles[a];
        let r_leg = self.feet[a].rotation * foot.rotation.transpose();
        let sample = match (x.imu, imu) {
            (Some(h), Some(m)) => imu_rotation(m).map(|r| (h, r, m)),
            _ => None,
        };
        // While the anchored foot's CoP is inside its sole the foot cannot turn: the legs
        // give its orientation exactly and the IMU is calibrated against them. When the CoP
        // is on an edge the foot may roll about it: the IMU's tilt (calibrated up to the
        // tick before) takes over, continuous at the hand-over.
        let imu_tilt = sample.as_ref().filter(|_| !self.anchor_flat);
        let r_base = match imu_tilt {
            Some((h, r_imu, _)) => {
                let tilted = r_imu * self.imu_offset.transpose() * h.rotation.transpose();
                yaw_alignment_rotation(&tilted, &r_leg) * tilted
            }
            None => r_leg,
        };
        // The legs are trusted here: judge the IMU's tilt against theirs.
        let mut disagreement = None;
        if let (Some((h, r_imu, _)), None) = (&sample, imu_tilt) {
            // The base's vertical as the IMU gives it: the third row of
            // `r_imu · imu_offset_startᵀ · h_rotationᵀ`, as a row times two matrices.
            let up_imu = r_imu.row(2) * self.imu_offset_start.transpose() * h.rotation.transpose();
            // tilt > max ⇔ cos(tilt) < cos(max) (both in [0, π]): the angle itself only
            // for the report.
            let cos_tilt = up_imu.dot(&r_leg.row(2)).clamp(-1.0, 1.0);
            if cos_tilt.is_nan() || cos_tilt < self.cos_max_tilt_disagreement {
                disagreement = Some(ImuFault::TiltDisagrees(cos_tilt.acos()));
            }
            self.imu_offset = imu_calibration(r_imu, &(r_leg * h.rotation));
        }
        // The pivot follows the CoP along the sole through the foot's present orientation.
        let r_foot = r_base * foot.rotation;
        self.pivot_world += r_foot * (self.next_pivot - self.pivot);
        self.pivot = self.next_pivot;
        let r_pivot = foot.translation + foot.rotation * self.pivot;
        let p_base = self.pivot_world - r_base * r_pivot;
        let x_world_base = Placement::new(r_base, p_base);
        let other = 1 - a;
        self.feet[other] = x_world_base.compose(&x.soles[other]);
        for (i, sole) in x.soles.iter().enumerate() {
            // World z of the sole's z axis: the third row of r_base times its third column.
            self.up[i] = r_base
                .row(2)
                .dot(&sole.rotation.column(2).transpose())
                .clamp(-1.0, 1.0);
        }

        // ω_b: the gyroscope less its bias and less what the joints add on the way to the
        // head, or the anchored foot's (none) less the joints on the way to it.
        let w_legs = -chain_angular_velocity(model, data, self.soles[a], ds);
        let w_base = match &sample {
            Some((h, _, m)) => {
                let to_base = h.rotation * self.imu_offset;
                let w_chain = chain_angular_velocity(model, data, self.imu.expect("IMU frame"), ds);
                let gyro = Vector3::from(m.angular_velocity);
                if imu_tilt.is_none() {
                    // What the gyroscope reads if the legs are right, sensor axes; the
                    // first flat sample starts the filter at its difference.
                    let innovation = gyro - to_base.transpose() * (w_legs + w_chain);
                    // Squared against squared: the norm itself only for the report.
                    let off2 = innovation.norm_squared();
                    let max = self.cfg.imu_max_gyro_disagreement;
                    if disagreement.is_none() && (off2.is_nan() || off2 > max * max) {
                        disagreement = Some(ImuFault::GyroDisagrees(off2.sqrt()));
                    }
                    let tau = self.cfg.gyro_filter_time_constant_s;
                    self.gyro_bias = Some(match self.gyro_bias {
                        // Forward Euler; no step for a repeated time stamp (dt = 0).
                        Some(b) if dt > 0.0 => b + (dt / tau).min(1.0) * (innovation - b),
                        Some(b) => b,
                        None => innovation,
                    });
                }
                to_base * (gyro - self.gyro_bias.unwrap_or_default()) - w_chain
            }
            // Without the gyroscope nothing tells the body's rotation from the foot's; the
            // mean of two ticks has a zero at the loop's Nyquist frequency, where the rocking
            // foot's loop through the momentum task oscillated, for half a tick of delay.
            // Not across an anchor switch: the last tick's came through the other leg.
            None => {
                let prev = self.w_legs_prev.filter(|_| self.flags.anchor == a);
                0.5 * (w_legs + prev.unwrap_or(w_legs))
            }
        };
        self.w_legs_prev = Some(w_legs);
        let v_joints = chain_point_velocity(model, data, self.soles[a], &r_pivot, ds);
        let v_base = -(w_base.cross(&r_pivot) + v_joints);

        q[..3].copy_from_slice(p_base.as_slice());
        q[3..7].copy_from_slice(&rotation_to_quaternion_xyzw(&r_base));
        v[..3].copy_from_slice(v_base.as_slice());
        v[3..6].copy_from_slice(w_base.as_slice());
        v[6..].copy_from_slice(ds);
        self.flags.imu_used = sample.is_some();
        self.flags.tilt_from_imu = imu_tilt.is_some();
        self.flags.anchor = a;
        // A disagreement that lasts drops the IMU from the next tick on; a moment's (an
        // impact, the neck ringing) does not.
        match disagreement {
            Some(f) => {
                self.disagreeing_s += dt.max(0.0);
                if self.disagreeing_s > self.cfg.imu_disagreement_s {
                    self.flags.imu_fault = Some(f);
                }
            }
            None => self.disagreeing_s = 0.0,
        }
    }

    /// `imu` unless the IMU is dropped. A sample beyond the sensor's physical range drops
    /// it for the run (`flags.imu_fault`): it is never followed (a finite 1e300 rad/s gyro
    /// made the robot fall).
    fn screen_imu<'a>(&mut self, imu: Option<&'a ImuSample>) -> Option<&'a ImuSample> {
        let m = imu.filter(|_| self.flags.imu_fault.is_none())?;
        match self.implausible(m) {
            Some(f) => {
                self.flags.imu_fault = Some(f);
                None
            }
            None => Some(m),
        }
    }

    /// Why `m` is no measurement, if it is not: beyond the IMU's physical range.
    fn implausible(&self, m: &ImuSample) -> Option<ImuFault> {
        let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let (w, acc) = (norm(&m.angular_velocity), norm(&m.linear_acceleration));
        if w.is_nan() || w > self.cfg.imu_max_angular_velocity {
            Some(ImuFault::Gyro(w))
        } else if acc.is_nan() || acc > self.cfg.imu_max_acceleration {
            Some(ImuFault::Accelerometer(acc))
        } else {
            None
        }
    }

    /// The feet the anchor may move to from now on (the law's contact set): a foot in the
    /// air is never anchored to, however its F/T sensor reads. Both by default.
    pub fn set_anchor_candidates(&mut self, in_contact: [bool; 2]) {
        self.candidates = in_contact;
    }

    /// Reads this tick's contact wrenches (at the sole origins, world axes, computed with
    /// this tick's estimate; `soles` their world placements): contact and flatness flags,
    /// the pivot and the anchor of the next tick.
    pub fn observe_contacts(&mut self, wrenches: &[Vector6<f64>; 2], soles: &[Placement; 2]) {
        let c = &self.cfg;
        let mut load = [0.0; 2];
        let mut cop = [[0.0; 2]; 2];
        let mut edge = [false; 2];
        for foot in 0..2 {
            let (fz, p) = center_of_pressure(&wrenches[foot], &soles[foot]);
            load[foot] = if fz.is_finite() { fz } else { 0.0 };
            cop[foot] = p;
            let contact = load[foot] > c.contact_force;
            let (x, y) = self.sole_rectangle(foot);
            let at_edge = !SupportRectangle { x, y }.holds_inside(p, c.cop_edge_margin);
            // Without the IMU the anchor's tilt is its stored one, flat by assumption.
            let tilted = self.up[foot] < self.cos_max_foot_tilt;
            edge[foot] = at_edge;
            self.flags.in_contact[foot] = contact;
            self.flags.foot_not_flat[foot] = contact && (at_edge || tilted);
        }
        let a = self.anchor;
        let other = 1 - a;
        let next = if self.candidates[other]
            && (load[other] > load[a] + c.anchor_hysteresis || !self.candidates[a])
        {
            other
        } else {
            a
        };
        let pivot = if load[next] > c.contact_force {
            let (x, y) = self.sole_rectangle(next);
            Vector3::new(
                cop[next][0].clamp(x[0], x[1]),
                cop[next][1].clamp(y[0], y[1]),
                0.0,
            )
        } else {
            Vector3::zeros()
        };
        if next != a {
            // Re-anchor where the estimate puts the new foot now: no jump.
            self.anchor = next;
            self.pivot = pivot;
            self.pivot_world = self.feet[next].transform_point(&pivot);
        }
        self.next_pivot = pivot;
        self.anchor_flat = load[next] > c.contact_force && !edge[next];
    }

    fn sole_rectangle(&self, foot: usize) -> ([f64; 2], [f64; 2]) {
        let y = self.cfg.sole_y;
        (self.cfg.sole_x, if foot == 0 { y } else { [-y[1], -y[0]] })
    }

    /// Base at the origin, joints `s`: the soles' and the IMU's placements in the base
    /// frame, and the motion subspaces of their chains in `data`.
    fn base_frame_kinematics(&self, model: &Model, data: &mut Data, s: &[f64], q: &mut [f64]) -> BaseFrame {
        q[..7].copy_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        q[7..].copy_from_slice(s);
        // Only the three chains: the base to each sole and to the head.
        let mut soles = [Placement::IDENTITY; 2];
        for (x, &frame) in soles.iter_mut().zip(&self.soles) {
            forward_kinematics_chain(model, data, q, frame);
            *x = frame_placement(model, data, frame);
        }
        let imu = self.imu.map(|frame| {
            forward_kinematics_chain(model, data, q, frame);
            frame_placement(model, data, frame)
        });
        BaseFrame { soles, imu }
    }
}

struct BaseFrame {
    soles: [Placement; 2],
    imu: Option<Placement>,
}

/// The IMU's rotation, normalised; `None` for a quaternion that is not one.
fn imu_rotation(m: &ImuSample) -> Option<Matrix3<f64>> {
    let q = m.orientation_xyzw;
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let ok = q.iter().chain(&m.angular_velocity).all(|x| x.is_finite()) && (norm - 1.0).abs() < 0.1;
    ok.then(|| quaternion_xyzw_to_rotation([q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm]))
}

/// `R_c` with `Rz(ψ) R_measured = R_kinematic R_c` for the yaw `ψ` that best aligns the
/// two: the IMU's frame in its kinematic frame, up to the IMU's unreferenced yaw.
fn imu_calibration(measured: &Matrix3<f64>, kinematic: &Matrix3<f64>) -> Matrix3<f64> {
    kinematic.transpose() * yaw_alignment_rotation(measured, kinematic) * measured
}

/// The yaw `ψ` about world z maximising `tr(Rz(ψ) R Refᵀ)`: `Rz(ψ) R` is then as close to
/// `reference` as a turn about gravity can make it, whatever their tilts.
pub fn yaw_alignment(r: &Matrix3<f64>, reference: &Matrix3<f64>) -> f64 {
    let (s, c) = yaw_alignment_terms(r, reference);
    s.atan2(c)
}

/// `(a, b)` with `ψ = atan2(a, b)` in [`yaw_alignment`]: `a = m₀₁ − m₁₀`, `b = m₀₀ + m₁₁`
/// of `m = R Refᵀ`.
fn yaw_alignment_terms(r: &Matrix3<f64>, reference: &Matrix3<f64>) -> (f64, f64) {
    // The turn that undoes the one from `reference` to `r`.
    let (s, c) = yaw_terms(r, reference);
    (-s, c)
}

/// `Rz(ψ)` of [`yaw_alignment`], built without the angle (no arctangent and no sine in the
/// tick). Undefined alignment (`a = b = 0`) gives no turn, as `atan2(0, 0) = 0` does.
fn yaw_alignment_rotation(r: &Matrix3<f64>, reference: &Matrix3<f64>) -> Matrix3<f64> {
    let (a, b) = yaw_alignment_terms(r, reference);
    rotation_z(a, b)
}

/// Angular velocity that the joints between the base and `frame` give it (base frame;
/// needs the chain's kinematics in `data`).
fn chain_angular_velocity(model: &Model, data: &Data, frame: FrameId, ds: &[f64]) -> Vector3<f64> {
    let mut w = Vector3::zeros();
    let mut b = model.frame(frame).body;
    while b != 0 {
        w += data.s[b].ang * ds[b - 1];
        b = model.parent(b);
    }
    w
}

/// Velocity that the joints between the base and `frame`'s body give the point `p` of
/// that body (base frame).
fn chain_point_velocity(
    model: &Model,
    data: &Data,
    frame: FrameId,
    p: &Vector3<f64>,
    ds: &[f64],
) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    let mut b = model.frame(frame).body;
    while b != 0 {
        v += data.s[b].at_point(p).lin * ds[b - 1];
        b = model.parent(b);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use wbc_dynamics::spatial::axis_angle;

    /// The trigonometry-free `Rz(ψ)` is the turn by the angle `yaw_alignment` gives, on
    /// random pairs of orientations (and none for an undefined alignment).
    #[test]
    fn the_alignment_rotation_is_the_turn_by_the_alignment_angle() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut random_rotation = || {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            axis_angle(&axis.normalize(), rng.random_range(-3.0..3.0))
        };
        for _ in 0..1000 {
            let (r, reference) = (random_rotation(), random_rotation());
            let by_angle = axis_angle(&Vector3::z(), yaw_alignment(&r, &reference));
            assert!((yaw_alignment_rotation(&r, &reference) - by_angle).abs().max() < 1e-14);
        }
        // A = B = 0: R Refᵀ turns z to −z about a horizontal axis (a half turn about x).
        let flip = axis_angle(&Vector3::x(), std::f64::consts::PI);
        let (a, b) = yaw_alignment_terms(&flip, &Matrix3::identity());
        assert!(a.abs() < 1e-15 && b.abs() < 1e-15);
    }
}
