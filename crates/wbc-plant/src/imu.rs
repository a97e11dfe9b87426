//! The head IMU, as the iCub has it (`head_imu_0`, on the link `head`).
//!
//! The iCub's head IMU is an inertial unit with an orientation filter but no magnetometer
//! in use: its orientation output is referenced to gravity in roll and pitch, while its
//! yaw starts anywhere and drifts. It also gives the gyroscope's angular velocity and the
//! accelerometer's proper acceleration (specific force), both in the sensor frame.
//!
//! The plant reads all three from the simulation:
//!
//! * orientation `R_ws` and angular velocity `R_wsᵀ ω_s` from the state at the end of the
//!   tick (the same state the joint state and the ground truth report);
//! * specific force `R_wsᵀ (p̈_s − g)` from the accelerations of the tick's last
//!   integration step, like the F/T sensors (`p̈_s` is the classical acceleration of the
//!   sensor origin), so at rest it reads `+9.81` m/s² along the sensor's up direction.
//!
//! Then the imperfections of `[imu]`: a small random rotation per sample, the yaw of the
//! IMU's world frame (`yaw_offset + yaw_drift · t` about gravity), white noise and constant
//! biases on the gyroscope and the accelerometer, from a generator of the IMU's own (so the
//! F/T noise does not change when the IMU's settings do).

use wbc_dynamics::spatial::{axis_angle, rotation_to_quaternion_xyzw, Mat3, Motion, Placement, Vec3};
use wbc_dynamics::{Data, FrameId, Model};

use crate::config::{ImuConfig, KeyError};
use crate::noise::Gaussian;

/// One IMU sample, as published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// Unit quaternion x, y, z, w of the sensor frame in the IMU's world frame.
    pub orientation_xyzw: [f64; 4],
    /// Angular velocity of the sensor frame, sensor axes, rad/s.
    pub angular_velocity: [f64; 3],
    /// Specific force (acceleration minus gravity), sensor axes, m/s².
    pub linear_acceleration: [f64; 3],
}

impl Default for ImuReading {
    fn default() -> Self {
        Self {
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            angular_velocity: [0.0; 3],
            linear_acceleration: [0.0; 3],
        }
    }
}

/// The emulated IMU: where it sits, its imperfections, its last readings.
#[derive(Debug, Clone)]
pub struct ImuSensor {
    /// Name of the sensor frame in the model.
    pub frame_name: String,
    pub frame: FrameId,
    /// Body the sensor frame is fixed to, and the frame's placement in it.
    pub body: usize,
    pub placement: Placement,
    config: ImuConfig,
    noise: Gaussian,
    /// Specific force of the last integration step, sensor axes, without imperfections.
    specific_force: Vec3,
    truth: ImuReading,
    reading: ImuReading,
}

impl ImuSensor {
    /// The sensor of `config` on `model`; `imu.frame` must name a frame of the model.
    pub fn new(model: &Model, config: &ImuConfig) -> Result<Self, KeyError> {
        let frame = model.frame_id(&config.frame).map_err(|_| {
            KeyError::new(
                "imu.frame",
                format!(
                    "the model has no frame `{}` (the iCub's head IMU is `head_imu_0`)",
                    config.frame
                ),
            )
        })?;
        let f = model.frame(frame);
        Ok(Self {
            frame_name: config.frame.clone(),
            frame,
            body: f.body,
            placement: f.placement,
            config: config.clone(),
            noise: Gaussian::new(config.seed),
            specific_force: Vec3::zeros(),
            truth: ImuReading::default(),
            reading: ImuReading::default(),
        })
    }

    /// The last published sample (imperfections included).
    pub fn reading(&self) -> &ImuReading {
        &self.reading
    }

    /// The last sample without noise, biases or yaw offset: orientation in the plant's
    /// world frame.
    pub fn truth(&self) -> &ImuReading {
        &self.truth
    }

    /// Specific force from the accelerations of an integration step: `acc` are the body
    /// spatial accelerations (world, about the origin) and `data` holds the placements
    /// and velocities of the step's starting state.
    pub fn sample_acceleration(&mut self, model: &Model, data: &Data, acc: &[Motion]) {
        let x = data.omi[self.body].compose(&self.placement);
        let p = x.translation;
        let a = acc[self.body].at_point(&p).lin;
        let v = data.ov[self.body];
        let vp = v.at_point(&p).lin;
        // Classical acceleration of the point: the spatial one plus ω × ṗ.
        let classical = a + v.ang.cross(&vp);
        self.specific_force = x.rotation.transpose() * (classical - model.gravity());
    }

    /// Orientation and angular velocity of the state `(q, v)` whose body placements and
    /// motion subspaces `data` holds, then the published sample with its imperfections
    /// at simulated time `time` (s).
    pub fn sample_motion(&mut self, model: &Model, data: &Data, v: &[f64], time: f64) {
        let r = data.omi[self.body].rotation * self.placement.rotation;
        // ω of the sensor body, world axes: the base's (body convention) plus every joint
        // on the way from the base.
        let mut w = data.omi[0].rotation * Vec3::new(v[3], v[4], v[5]);
        let mut b = self.body;
        while b != 0 {
            w += data.s[b].ang * v[5 + b];
            b = model.parent(b);
        }
        let w_local = r.transpose() * w;
        self.truth = ImuReading {
            orientation_xyzw: rotation_to_quaternion_xyzw(&r),
            angular_velocity: w_local.into(),
            linear_acceleration: self.specific_force.into(),
        };

        let c = &self.config;
        let noise = &mut self.noise;
        let mut noisy = r;
        let n = gaussian3(noise, c.orientation_noise);
        let angle = n.norm();
        if angle > 0.0 {
            noisy = r * axis_angle(&(n / angle), angle);
        }
        let yaw = c.yaw_offset + c.yaw_drift * time;
        let published: Mat3 = axis_angle(&Vec3::z(), yaw) * noisy;
        let gyro = w_local + Vec3::from(c.gyro_bias) + gaussian3(noise, c.gyro_noise);
        let accel = self.specific_force + Vec3::from(c.accel_bias) + gaussian3(noise, c.accel_noise);
        self.reading = ImuReading {
            orientation_xyzw: rotation_to_quaternion_xyzw(&published),
            angular_velocity: gyro.into(),
            linear_acceleration: accel.into(),
        };
    }
}

/// Three independent samples of N(0, σ²); none drawn when σ is 0.
fn gaussian3(noise: &mut Gaussian, sigma: f64) -> Vec3 {
    if sigma > 0.0 {
        sigma * Vec3::new(noise.sample(), noise.sample(), noise.sample())
    } else {
        Vec3::zeros()
    }
}
