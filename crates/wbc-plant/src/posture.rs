//! The initial configuration: the configured joint positions, both soles level on the
//! floor, the robot facing +x, the left sole at the world origin.

use nalgebra::{DMatrix, Matrix3x2, Vector2};
use wbc_dynamics::spatial::{rotation_to_quaternion_xyzw, Mat3, Vec3};
use wbc_dynamics::{forward_kinematics, frame_jacobian, frame_placement, Data, Model};

use crate::config::{KeyError, PostureConfig};
use crate::contact::Foot;

/// What [`initial_configuration`] computed, for the log and the docs.
#[derive(Debug, Clone)]
pub struct InitialPosture {
    /// Full configuration `q` (base position, quaternion xyzw, joints).
    pub q: Vec<f64>,
    /// Joints that leveling the soles changed: (name, configured, used).
    pub adjusted: Vec<(String, f64, f64)>,
    /// Height of the right sole origin above the left one, m (0 for a symmetric posture).
    pub right_sole_height: f64,
    /// Base yaw that makes the soles face +x, rad.
    pub base_yaw: f64,
}

fn rot_z(yaw: f64) -> Mat3 {
    let (s, c) = yaw.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn set_base(q: &mut [f64], r: &Mat3, p: &Vec3) {
    q[..3].copy_from_slice(p.as_slice());
    q[3..7].copy_from_slice(&rotation_to_quaternion_xyzw(r));
}

/// Builds the initial configuration. `sink` is how far below the floor the soles start
/// (the static penetration of the contact springs), m.
pub fn initial_configuration(
    model: &Model,
    posture: &PostureConfig,
    feet: &[Foot; 2],
    sink: f64,
) -> Result<InitialPosture, KeyError> {
    let mut q = model.neutral();
    for (name, value) in &posture.joints {
        let key = format!("initial_posture.joints.{name}");
        let j = model
            .joint_index(name)
            .ok_or_else(|| KeyError::new(&key, format!("the model has no joint `{name}`")))?;
        let l = model.joint_limits(j);
        if *value < l.lower || *value > l.upper {
            return Err(KeyError::new(
                &key,
                format!(
                    "{value} rad is outside the joint's limits [{}, {}]",
                    l.lower, l.upper
                ),
            ));
        }
        q[7 + j] = *value;
    }
    let mut data = Data::new(model);

    // Face +x: the base stays upright and turns so that the soles' mean x axis points
    // along world +x (the iCub's root link points backwards, so this is a half turn).
    set_base(&mut q, &Mat3::identity(), &Vec3::zeros());
    forward_kinematics(model, &mut data, &q);
    let heading: Vec3 = feet
        .iter()
        .map(|f| {
            frame_placement(model, &data, f.sole_frame)
                .rotation
                .column(0)
                .into_owned()
        })
        .sum();
    let base_yaw = -heading.y.atan2(heading.x);
    let r_base = rot_z(base_yaw);
    set_base(&mut q, &r_base, &Vec3::zeros());

    let mut adjusted = Vec::new();
    if posture.level_soles {
        for foot in feet {
            level_sole(model, &mut data, &mut q, foot, &mut adjusted)?;
        }
    }

    forward_kinematics(model, &mut data, &q);
    let left = frame_placement(model, &data, feet[0].sole_frame);
    let right = frame_placement(model, &data, feet[1].sole_frame);
    let p_base = Vec3::new(
        -left.translation.x,
        -left.translation.y,
        -left.translation.z - sink,
    );
    set_base(&mut q, &r_base, &p_base);
    Ok(InitialPosture {
        q,
        adjusted,
        right_sole_height: right.translation.z - left.translation.z,
        base_yaw,
    })
}

/// Turns the last two joints before the sole (ankle pitch and roll) until the sole's z
/// axis is vertical, by Gauss–Newton on the angular rows of the sole Jacobian.
fn level_sole(
    model: &Model,
    data: &mut Data,
    q: &mut [f64],
    foot: &Foot,
    adjusted: &mut Vec<(String, f64, f64)>,
) -> Result<(), KeyError> {
    let key = "initial_posture.level_soles";
    let chain: Vec<usize> = foot.columns.iter().filter(|&&c| c >= 6).map(|&c| c - 6).collect();
    let [.., ja, jb] = chain.as_slice() else {
        return Err(KeyError::new(
            key,
            format!(
                "`{}` has fewer than two joints above it to level it with",
                foot.sole_name
            ),
        ));
    };
    let (ja, jb) = (*ja, *jb);
    let before = (q[7 + ja], q[7 + jb]);
    let mut jac = DMatrix::zeros(6, model.nv());
    for _ in 0..50 {
        forward_kinematics(model, data, q);
        let x = frame_placement(model, data, foot.sole_frame);
        let z = x.rotation.column(2).into_owned();
        // The rotation that takes the sole's z onto the vertical, for small angles.
        let err = z.cross(&Vec3::z());
        if err.norm() < 1e-14 && z.z > 0.0 {
            break;
        }
        frame_jacobian(model, data, foot.sole_frame, &mut jac);
        let mut a = Matrix3x2::zeros();
        for r in 0..3 {
            a[(r, 0)] = jac[(3 + r, 6 + ja)];
            a[(r, 1)] = jac[(3 + r, 6 + jb)];
        }
        let ata = a.transpose() * a;
        let Some(inv) = ata.try_inverse() else {
            return Err(KeyError::new(
                key,
                format!(
                    "the joints `{}` and `{}` cannot level `{}` (their axes are parallel)",
                    model.joint_names()[ja],
                    model.joint_names()[jb],
                    foot.sole_name
                ),
            ));
        };
        let err = if z.z > 0.0 { err } else { Vec3::x() };
        let dq: Vector2<f64> = inv * a.transpose() * err;
        q[7 + ja] += dq[0];
        q[7 + jb] += dq[1];
    }
    forward_kinematics(model, data, q);
    let z = frame_placement(model, data, foot.sole_frame)
        .rotation
        .column(2)
        .into_owned();
    if z.cross(&Vec3::z()).norm() > 1e-9 {
        return Err(KeyError::new(
            key,
            format!(
                "could not level `{}` with `{}` and `{}`",
                foot.sole_name,
                model.joint_names()[ja],
                model.joint_names()[jb]
            ),
        ));
    }
    for (j, old) in [(ja, before.0), (jb, before.1)] {
        let l = model.joint_limits(j);
        let new = q[7 + j];
        if new < l.lower || new > l.upper {
            return Err(KeyError::new(
                key,
                format!(
                    "leveling `{}` needs `{}` = {new:.4} rad, outside its limits [{}, {}]",
                    foot.sole_name,
                    model.joint_names()[j],
                    l.lower,
                    l.upper
                ),
            ));
        }
        if (new - old).abs() > 1e-12 {
            adjusted.push((model.joint_names()[j].clone(), old, new));
        }
    }
    Ok(())
}
