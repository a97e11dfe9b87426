//! The steps of the balancing law, each a free function named after the paper's equation.
//!
//! Six-vectors are linear first: momentum `H = (m ẋ_com, L_com)`, wrenches `(force, moment)`.
//! Contact wrenches are at the sole origin with world axes.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use wbc_dynamics::spatial::{rotation_z, skew, yaw_terms, Placement};
use wbc_dynamics::Model;

use crate::config::{ComReference, Distribution, Gains};

/// CoM reference at time `t` (s since the controller started): position, velocity,
/// acceleration.
pub fn com_reference(reference: &ComReference, x0: &Vector3<f64>, t: f64) -> [Vector3<f64>; 3] {
    match reference {
        ComReference::Hold => [*x0, Vector3::zeros(), Vector3::zeros()],
        ComReference::Sinusoid {
            amplitude,
            frequency,
            axis,
            ramp_s,
            start_s,
        } => {
            let t = t - start_s;
            if t <= 0.0 {
                return [*x0, Vector3::zeros(), Vector3::zeros()];
            }
            let e = Vector3::from(*axis);
            let w = 2.0 * std::f64::consts::PI * frequency;
            let (s, c) = (w * t).sin_cos();
            let (sig, dsig, ddsig) = (s, w * c, -w * w * s);
            // Quintic ramp 10τ³ − 15τ⁴ + 6τ⁵: zero slope and curvature at both ends.
            let (r, dr, ddr) = if *ramp_s > 0.0 && t < *ramp_s {
                let tau = t / ramp_s;
                (
                    tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau),
                    30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / ramp_s,
                    60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (ramp_s * ramp_s),
                )
            } else {
                (1.0, 0.0, 0.0)
            };
            let x = amplitude * r * sig;
            let dx = amplitude * (dr * sig + r * dsig);
            let ddx = amplitude * (ddr * sig + 2.0 * dr * dsig + r * ddsig);
            [x0 + e * x, e * dx, e * ddx]
        }
    }
}

/// Equation (3): the desired rate of change of the centroidal momentum,
/// `Ḣ* = [m ẍ_d; 0] − K_d (H − H_d) − [K_p (x − x_d); K_i ∫L dt]`.
pub fn momentum_rate_reference(
    gains: &Gains,
    mass: f64,
    com: &Vector3<f64>,
    momentum: &Vector6<f64>,
    angular_momentum_integral: &Vector3<f64>,
    com_ref: &[Vector3<f64>; 3],
) -> Vector6<f64> {
    let [xd, dxd, ddxd] = com_ref;
    let mut out = Vector6::zeros();
    for k in 0..3 {
        let lin_err = momentum[k] - mass * dxd[k];
        out[k] = mass * ddxd[k]
            - gains.linear_momentum_damping[k] * lin_err
            - gains.com_stiffness[k] * (com[k] - xd[k]);
        out[3 + k] = -gains.angular_momentum_damping[k] * momentum[3 + k]
            - gains.angular_momentum_integral[k] * angular_momentum_integral[k];
    }
    out
}

/// The orientation error of `r` from `r_ref` in world axes, `e = sin θ · k` for `r = exp(θ k̂)
/// r_ref`: the vector of the skew part of `r r_refᵀ`. Exact direction, magnitude `sin θ`
/// (the error the orientation feedback of `Ḣ*` needs, without the logarithm's trigonometry).
pub fn orientation_error(r: &Matrix3<f64>, r_ref: &Matrix3<f64>) -> Vector3<f64> {
    let m = r * r_ref.transpose();
    0.5 * Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    )
}

/// The reference of the base's orientation: its orientation at take-over `r0`, turned about
/// the vertical by the feet's mean yaw since then (`soles0` their orientations at
/// take-over): the trunk faces where the walk goes, upright as it stood.
pub fn heading_reference(
    r0: &Matrix3<f64>,
    soles: &[Placement; 2],
    soles0: &[Matrix3<f64>; 2],
) -> Matrix3<f64> {
    // Summed over the feet, the yaw terms are their mean yaw change (as unit vectors
    // summed).
    let (mut s, mut c) = (0.0, 0.0);
    for (sole, r0_sole) in soles.iter().zip(soles0) {
        let (ds, dc) = yaw_terms(&sole.rotation, r0_sole);
        s += ds;
        c += dc;
    }
    rotation_z(s, c) * r0
}

/// Equation (4): `Ḣ = A f + f_g` with `A = [X_l X_r]`, `X_i = [I 0; S(p_i − x_com) I]`.
/// Returns the two 6×6 blocks.
pub fn wrench_map(p_left: &Vector3<f64>, p_right: &Vector3<f64>, com: &Vector3<f64>) -> [Matrix6<f64>; 2] {
    let block = |p: &Vector3<f64>| {
        let mut x = Matrix6::identity();
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&(p - com)));
        x
    };
    [block(p_left), block(p_right)]
}

/// Equation (6) with the weighted minimum norm: `f* = W⁻¹Aᵀ(AW⁻¹Aᵀ)⁻¹(Ḣ* − f_g)`,
/// `W = diag(1, 1, 1, w, w, w)` per foot. `None` if `AW⁻¹Aᵀ` is singular (feet at the same
/// place). It knows no contact constraint: the controller uses it only with
/// `distribution.solver = "pseudoinverse"` (the benchmarks' baseline); the law's own
/// distribution is [`crate::distribution`], which equals this while it is inside the
/// contact wrench cones.
pub fn distribute_wrenches(
    a: &[Matrix6<f64>; 2],
    moment_weight: f64,
    momentum_rate: &Vector6<f64>,
    gravity_wrench: &Vector6<f64>,
) -> Option<[Vector6<f64>; 2]> {
    let winv = Matrix6::from_diagonal(&Vector6::new(
        1.0,
        1.0,
        1.0,
        1.0 / moment_weight,
        1.0 / moment_weight,
        1.0 / moment_weight,
    ));
    let awa = a[0] * winv * a[0].transpose() + a[1] * winv * a[1].transpose();
    let chol = awa.cholesky()?;
    let y = chol.solve(&(momentum_rate - gravity_wrench));
    Some([winv * a[0].transpose() * y, winv * a[1].transpose() * y])
}

/// Centre of pressure of a wrench at the sole origin in world axes, in sole coordinates,
/// and the normal force. The CoP is meaningless (NaN-free but large) when the normal
/// force is near zero; callers check the force first.
pub fn center_of_pressure(wrench: &Vector6<f64>, sole: &Placement) -> (f64, [f64; 2]) {
    let rt = sole.rotation.transpose();
    let f = rt * wrench.fixed_rows::<3>(0);
    let n = rt * wrench.fixed_rows::<3>(3);
    let fz = f.z;
    let d = if fz.abs() > 1e-9 { fz } else { 1e-9 };
    (fz, [-n.y / d, n.x / d])
}

/// Which contact constraint a wrench breaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactViolation {
    /// The foot would have to pull, or push less than the configured floor (N).
    NormalForce { foot: usize, force: f64 },
    /// The centre of pressure leaves the support rectangle (m, sole frame).
    CenterOfPressure { foot: usize, cop: [f64; 2] },
}

/// The check every tick: each foot pushes at least the floor and keeps its CoP inside the
/// support rectangle.
pub fn check_contact_wrenches(
    wrenches: &[Vector6<f64>; 2],
    soles: &[Placement; 2],
    limits: &Distribution,
) -> (Result<(), ContactViolation>, [f64; 4]) {
    let mut cops = [0.0; 4];
    let mut verdict = Ok(());
    for foot in 0..2 {
        let (fz, cop) = center_of_pressure(&wrenches[foot], &soles[foot]);
        cops[2 * foot] = cop[0];
        cops[2 * foot + 1] = cop[1];
        if verdict.is_err() {
            continue;
        }
        if fz.is_nan() || fz < limits.min_normal_force {
            verdict = Err(ContactViolation::NormalForce { foot, force: fz });
        } else if !{
            let r = limits.support_rectangle(foot);
            (r.x[0]..=r.x[1]).contains(&cop[0]) && (r.y[0]..=r.y[1]).contains(&cop[1])
        } {
            verdict = Err(ContactViolation::CenterOfPressure { foot, cop });
        }
    }
    (verdict, cops)
}

/// The contact wrench a foot receives from the ground, at the sole origin in world axes,
/// from its F/T sensor's reading.
///
/// The sensor measures the wrench the foot (child side) exerts on the leg, in the sensor
/// frame. The foot below the sensor is taken as static: ground wrench + its weight − the
/// measured wrench = 0, so the ground wrench is the measurement minus the foot's weight.
pub fn contact_wrench_from_ft(
    measured: &[f64; 6],
    sensor: &Placement,
    sole: &Placement,
    foot_mass: f64,
    foot_com_world: &Vector3<f64>,
    gravity: &Vector3<f64>,
) -> Vector6<f64> {
    let r = &sensor.rotation;
    let f = r * Vector3::new(measured[0], measured[1], measured[2]);
    let n_sensor = r * Vector3::new(measured[3], measured[4], measured[5]);
    // Moment about the sole origin.
    let n = n_sensor + (sensor.translation - sole.translation).cross(&f);
    let w = gravity * foot_mass;
    let nw = (foot_com_world - sole.translation).cross(&w);
    let fc = f - w;
    let nc = n - nw;
    Vector6::new(fc.x, fc.y, fc.z, nc.x, nc.y, nc.z)
}

/// The inverse of [`contact_wrench_from_ft`]: what the F/T sensor reads (sensor frame,
/// child on parent) when the ground exerts `contact` (at the sole origin, world axes) on a
/// static foot. The F/T calibration's expected reading (docs/control-law.md (19)).
pub fn ft_reading_from_contact_wrench(
    contact: &Vector6<f64>,
    sensor: &Placement,
    sole: &Placement,
    foot_mass: f64,
    foot_com_world: &Vector3<f64>,
    gravity: &Vector3<f64>,
) -> [f64; 6] {
    let w = gravity * foot_mass;
    let f = contact.fixed_rows::<3>(0) + w;
    let n = contact.fixed_rows::<3>(3) + (foot_com_world - sole.translation).cross(&w);
    let n_sensor = n - (sensor.translation - sole.translation).cross(&f);
    let rt = sensor.rotation.transpose();
    let (fm, nm) = (rt * f, rt * n_sensor);
    [fm.x, fm.y, fm.z, nm.x, nm.y, nm.z]
}

/// Equation (7): posture reference accelerations `s̈*ᵢ = −K_d,ᵢ ṡᵢ − K_p,ᵢ (sᵢ − s_d,ᵢ)` (the
/// seed's posture reference is constant); `gains[i]` is joint i's `[K_p, K_d]`
/// ([`posture_gains`]).
pub fn posture_reference(gains: &[[f64; 2]], s: &[f64], ds: &[f64], s_d: &[f64], out: &mut [f64]) {
    for i in 0..s.len() {
        let [kp, kd] = gains[i];
        out[i] = -kd * ds[i] - kp * (s[i] - s_d[i]);
    }
}

/// Each joint's posture `[K_p, K_d]` in model joint order: `gains.posture_joint_gains` for
/// the joints it names, `posture_stiffness` / `posture_damping` for the others. `Err`
/// carries a name the model does not have.
pub fn posture_gains(gains: &Gains, model: &Model) -> Result<Vec<[f64; 2]>, String> {
    let mut out = vec![[gains.posture_stiffness, gains.posture_damping]; model.njoints()];
    for (name, g) in &gains.posture_joint_gains {
        let i = model.joint_index(name).ok_or_else(|| name.clone())?;
        out[i] = *g;
    }
    Ok(out)
}

/// Saturation to `±limit` and to a rate `±rate·dt` around the previous output.
pub fn saturate(tau: &mut [f64], previous: &[f64], limits: &[f64], rate: f64, dt: f64) -> bool {
    let mut clipped = false;
    for i in 0..tau.len() {
        let step = rate * dt;
        let lo = (previous[i] - step).max(-limits[i]);
        let hi = (previous[i] + step).min(limits[i]);
        let t = tau[i].clamp(lo.min(hi), hi.max(lo));
        clipped |= t != tau[i];
        tau[i] = t;
    }
    clipped
}

/// Gravity wrench on the whole robot, `f_g = [m g; 0]`.
pub fn gravity_wrench(mass: f64, gravity: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(
        mass * gravity.x,
        mass * gravity.y,
        mass * gravity.z,
        0.0,
        0.0,
        0.0,
    )
}

/// Identity-rotation helper for callers that build placements from world positions.
pub fn translation(p: Vector3<f64>) -> Placement {
    Placement::new(Matrix3::identity(), p)
}
