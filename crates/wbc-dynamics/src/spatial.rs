//! Spatial algebra on fixed-size nalgebra types.
//!
//! Six-vectors are stored linear part first (as Pinocchio does): a motion is
//! `(v, ω)`, a force is `(f, n)`. Every algorithm of this crate works with
//! quantities expressed in the **world frame about the world origin**, which
//! makes the motion subspace of a joint a fixed world vector per tick and keeps
//! the recursions free of frame changes.

use nalgebra::{Matrix3, Vector3, Vector6};

pub type Vec3 = Vector3<f64>;
pub type Mat3 = Matrix3<f64>;
pub type Vec6 = Vector6<f64>;

/// Skew-symmetric matrix: `skew(a) * b == a × b`.
#[inline]
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// `a b` for 3 × 3 matrices, written out.
///
/// Why not nalgebra's `Mul`: with `Matrix3 * Matrix3` written inline in
/// [`Placement::compose`] and the body update of the kinematics, the workspace's
/// `release` profile (`codegen-units = 1`, thin LTO; rustc 1.95.0, nalgebra 0.35.0)
/// returns one wrong entry — 0.0 in place of −0.1494 — in the sole's frame placement of
/// `tests/properties.rs::chain_kinematics_give_the_frames_of_full_kinematics`,
/// reproducibly, while the `ci` profile (16 codegen units) and Miri find nothing. The
/// reproduction, what was tried and what is not known yet are in docs/upstream-nalgebra.md;
/// CI runs the wbc-dynamics tests in `release` so that removing this function shows it.
#[inline]
pub fn mat3_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    Mat3::from_fn(|r, c| a[(r, 0)] * b[(0, c)] + a[(r, 1)] * b[(1, c)] + a[(r, 2)] * b[(2, c)])
}

/// A rigid transform `(R, p)`: maps coordinates in the child frame to the parent frame,
/// `x_parent = R x_child + p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub rotation: Mat3,
    pub translation: Vec3,
}

impl Default for Placement {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Placement {
    pub const IDENTITY: Placement = Placement {
        rotation: Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vec3::new(0.0, 0.0, 0.0),
    };

    pub fn new(rotation: Mat3, translation: Vec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// URDF `<origin xyz rpy>`: R = Rz(yaw) Ry(pitch) Rx(roll).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self::new(rpy_to_rotation(rpy), Vec3::new(xyz[0], xyz[1], xyz[2]))
    }

    /// `self ∘ other` (the rotation through [`mat3_mul`]: docs/upstream-nalgebra.md).
    #[inline]
    pub fn compose(&self, other: &Placement) -> Placement {
        Placement {
            rotation: mat3_mul(&self.rotation, &other.rotation),
            translation: self.rotation * other.translation + self.translation,
        }
    }

    #[inline]
    pub fn inverse(&self) -> Placement {
        let rt = self.rotation.transpose();
        Placement {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    #[inline]
    pub fn transform_point(&self, x: &Vec3) -> Vec3 {
        self.rotation * x + self.translation
    }

    /// Motion expressed in the child frame → the same motion in the parent frame.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let ang = self.rotation * m.ang;
        Motion {
            lin: self.rotation * m.lin + self.translation.cross(&ang),
            ang,
        }
    }

    /// Force expressed in the child frame → the same force in the parent frame.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.rotation * f.lin;
        Force {
            lin,
            ang: self.rotation * f.ang + self.translation.cross(&lin),
        }
    }

    /// Force expressed in the parent frame → in the child frame (the dual, `Adᵀ`).
    #[inline]
    pub fn act_inv_force(&self, f: &Force) -> Force {
        let rt = self.rotation.transpose();
        Force {
            lin: rt * f.lin,
            ang: rt * (f.ang - self.translation.cross(&f.lin)),
        }
    }

    /// The first moment `m c` of inertia `y` (child frame) in the parent frame, `m p + R h`:
    /// all of an inertia that gravity and the CoM need.
    #[inline]
    pub fn act_first_moment(&self, y: &Inertia) -> Vec3 {
        y.mass * self.translation + self.rotation * y.h
    }

    /// Inertia expressed in the child frame → in the parent frame.
    ///
    /// `I' = R I Rᵀ − m [p]×² − [p]×[Rh]× − [Rh]×[p]×`, written with `[a]×[b]× = b aᵀ −
    /// (a·b) 1` as `R I Rᵀ + (m|p|² + 2 p·c) 1 − m p pᵀ − (c pᵀ + p cᵀ)`, `c = R h`, and
    /// only its upper triangle computed (the result is symmetric): about a third of the
    /// products of the three skew-matrix products it replaces. `I` is taken symmetric, as
    /// every inertia of this crate is.
    #[inline]
    pub fn act_inertia(&self, y: &Inertia) -> Inertia {
        let (r, p, m) = (&self.rotation, &self.translation, y.mass);
        // Scalars throughout: nalgebra's generic small products cost twice the
        // arithmetic here (callgrind, docs/benchmarks.md). `R I Rᵀ = R (I − i₂₂ 1) Rᵀ +
        // i₂₂ 1` (R is orthonormal): the shifted inertia has a zero corner, three
        // products fewer.
        let (r00, r01, r02) = (r[(0, 0)], r[(0, 1)], r[(0, 2)]);
        let (r10, r11, r12) = (r[(1, 0)], r[(1, 1)], r[(1, 2)]);
        let (r20, r21, r22) = (r[(2, 0)], r[(2, 1)], r[(2, 2)]);
        let i = &y.rot;
        let shift = i[(2, 2)];
        let (a, b, c) = (i[(0, 0)] - shift, i[(0, 1)], i[(1, 1)] - shift);
        let (d, e) = (i[(0, 2)], i[(1, 2)]);
        // T = R (I − i₂₂ 1), row by row.
        let t0 = [
            r00 * a + r01 * b + r02 * d,
            r00 * b + r01 * c + r02 * e,
            r00 * d + r01 * e,
        ];
        let t1 = [
            r10 * a + r11 * b + r12 * d,
            r10 * b + r11 * c + r12 * e,
            r10 * d + r11 * e,
        ];
        let t2 = [
            r20 * a + r21 * b + r22 * d,
            r20 * b + r21 * c + r22 * e,
            r20 * d + r21 * e,
        ];
        let (hx, hy, hz) = (y.h.x, y.h.y, y.h.z);
        let (cx, cy, cz) = (
            r00 * hx + r01 * hy + r02 * hz,
            r10 * hx + r11 * hy + r12 * hz,
            r20 * hx + r21 * hy + r22 * hz,
        );
        let (px, py, pz) = (p.x, p.y, p.z);
        let diag = shift + m * (px * px + py * py + pz * pz) + 2.0 * (px * cx + py * cy + pz * cz);
        let (mpx, mpy, mpz) = (m * px, m * py, m * pz);
        let xx = t0[0] * r00 + t0[1] * r01 + t0[2] * r02 - mpx * px - 2.0 * cx * px + diag;
        let yy = t1[0] * r10 + t1[1] * r11 + t1[2] * r12 - mpy * py - 2.0 * cy * py + diag;
        let zz = t2[0] * r20 + t2[1] * r21 + t2[2] * r22 - mpz * pz - 2.0 * cz * pz + diag;
        let xy = t0[0] * r10 + t0[1] * r11 + t0[2] * r12 - mpx * py - (cx * py + px * cy);
        let xz = t0[0] * r20 + t0[1] * r21 + t0[2] * r22 - mpx * pz - (cx * pz + px * cz);
        let yz = t1[0] * r20 + t1[1] * r21 + t1[2] * r22 - mpy * pz - (cy * pz + py * cz);
        Inertia {
            mass: m,
            h: Vec3::new(mpx + cx, mpy + cy, mpz + cz),
            rot: Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
    }
}

/// URDF roll-pitch-yaw (fixed axes X, Y, Z): R = Rz(y) Ry(p) Rx(r).
pub fn rpy_to_rotation(rpy: [f64; 3]) -> Mat3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Mat3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
#[inline]
pub fn axis_angle(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let k = skew(axis);
    Mat3::identity() + s * k + (1.0 - c) * (k * k)
}

/// Rotation about z by the angle whose sine and cosine are proportional to `s` and `c`
/// (`atan2(s, c)`), built without the angle: no trigonometry, for the control tick. `s =
/// c = 0` (no direction) gives the identity, as `atan2(0, 0) = 0` does.
#[inline]
pub fn rotation_z(s: f64, c: f64) -> Mat3 {
    let n = (s * s + c * c).sqrt();
    let (s, c) = if n > 0.0 { (s / n, c / n) } else { (0.0, 1.0) };
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The turn about z from `reference` to `r`, as its sine and cosine up to a common positive
/// factor, `(m₁₀ − m₀₁, m₀₀ + m₁₁)` of `m = r referenceᵀ`: exact (factor 2) for a pure turn
/// about z, the turn that best aligns the horizontal axes otherwise. With [`rotation_z`],
/// a yaw without trigonometry; such terms of several rotations add to their mean turn.
#[inline]
pub fn yaw_terms(r: &Mat3, reference: &Mat3) -> (f64, f64) {
    let m = r * reference.transpose();
    (m[(1, 0)] - m[(0, 1)], m[(0, 0)] + m[(1, 1)])
}

/// Rotation matrix of a unit quaternion given as `(x, y, z, w)`.
pub fn quaternion_xyzw_to_rotation(q: [f64; 4]) -> Mat3 {
    let [x, y, z, w] = q;
    Mat3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - z * w),
        2.0 * (x * z + y * w),
        2.0 * (x * y + z * w),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - x * w),
        2.0 * (x * z - y * w),
        2.0 * (y * z + x * w),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// Unit quaternion `(x, y, z, w)` of a rotation matrix, with `w ≥ 0`, normalised.
///
/// The normalisation is what keeps an integrator that goes quaternion → matrix →
/// quaternion each step stable: the extraction does not remove a matrix's departure from
/// orthogonality, and in some orientations (the trace near 0, e.g. a yaw of about ±120°)
/// it amplifies the departure of the quaternion it came from — measured: three times per
/// step, round-off to 1 % of norm in 30 steps, the emulated robot's base turned by 58° in
/// 4 ms of a turning walk.
pub fn rotation_to_quaternion_xyzw(r: &Mat3) -> [f64; 4] {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot).into_inner();
    let q = if q.w < 0.0 { -q } else { q };
    let q = q / q.norm();
    [q.i, q.j, q.k, q.w]
}

/// A spatial motion vector (twist or spatial acceleration), `(v, ω)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub lin: Vec3,
    pub ang: Vec3,
}

impl Motion {
    pub const ZERO: Motion = Motion {
        lin: Vec3::new(0.0, 0.0, 0.0),
        ang: Vec3::new(0.0, 0.0, 0.0),
    };

    pub fn new(lin: Vec3, ang: Vec3) -> Self {
        Self { lin, ang }
    }

    pub fn from_vec6(v: &Vec6) -> Self {
        Self {
            lin: Vec3::new(v[0], v[1], v[2]),
            ang: Vec3::new(v[3], v[4], v[5]),
        }
    }

    pub fn to_vec6(&self) -> Vec6 {
        Vec6::new(
            self.lin.x, self.lin.y, self.lin.z, self.ang.x, self.ang.y, self.ang.z,
        )
    }

    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            lin: self.lin * s,
            ang: self.ang * s,
        }
    }

    #[inline]
    pub fn add(&self, o: &Motion) -> Motion {
        Motion {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }

    /// Motion cross product `self ×ₘ m`.
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
            ang: self.ang.cross(&m.ang),
        }
    }

    /// Force cross product `self ×* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            lin: self.ang.cross(&f.lin),
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
        }
    }

    /// Power pairing `m · f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.lin.dot(&f.lin) + self.ang.dot(&f.ang)
    }

    /// The velocity field at `point` (world-aligned axes): `(v + ω × p, ω)`.
    #[inline]
    pub fn at_point(&self, point: &Vec3) -> Motion {
        Motion {
            lin: self.lin + self.ang.cross(point),
            ang: self.ang,
        }
    }
}

/// A spatial force vector (wrench or momentum), `(f, n)` with `n` about the frame origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    pub lin: Vec3,
    pub ang: Vec3,
}

impl Force {
    pub const ZERO: Force = Force {
        lin: Vec3::new(0.0, 0.0, 0.0),
        ang: Vec3::new(0.0, 0.0, 0.0),
    };

    pub fn new(lin: Vec3, ang: Vec3) -> Self {
        Self { lin, ang }
    }

    pub fn to_vec6(&self) -> Vec6 {
        Vec6::new(
            self.lin.x, self.lin.y, self.lin.z, self.ang.x, self.ang.y, self.ang.z,
        )
    }

    #[inline]
    pub fn add(&self, o: &Force) -> Force {
        Force {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }

    #[inline]
    pub fn sub(&self, o: &Force) -> Force {
        Force {
            lin: self.lin - o.lin,
            ang: self.ang - o.ang,
        }
    }

    /// The same force with its moment taken about `point` instead of the origin.
    #[inline]
    pub fn about_point(&self, point: &Vec3) -> Force {
        Force {
            lin: self.lin,
            ang: self.ang - point.cross(&self.lin),
        }
    }
}

/// Spatial inertia in compact form about the origin of the frame it is expressed in:
/// mass `m`, first moment `h = m c` and rotational inertia `rot` about the origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inertia {
    pub mass: f64,
    pub h: Vec3,
    pub rot: Mat3,
}

impl Inertia {
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        h: Vec3::new(0.0, 0.0, 0.0),
        rot: Mat3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From mass, centre of mass and rotational inertia about the centre of mass.
    pub fn from_com(mass: f64, com: Vec3, inertia_at_com: Mat3) -> Self {
        let s = skew(&com);
        Self {
            mass,
            h: mass * com,
            rot: inertia_at_com - mass * s * s,
        }
    }

    /// Centre of mass; the origin for a massless inertia.
    pub fn com(&self) -> Vec3 {
        if self.mass > 0.0 {
            self.h / self.mass
        } else {
            Vec3::zeros()
        }
    }

    /// Rotational inertia about the centre of mass.
    pub fn inertia_at_com(&self) -> Mat3 {
        if self.mass > 0.0 {
            let c = self.h / self.mass;
            let s = skew(&c);
            self.rot + self.mass * s * s
        } else {
            self.rot
        }
    }

    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            rot: self.rot + o.rot,
        }
    }

    #[inline]
    pub fn add_assign(&mut self, o: &Inertia) {
        self.mass += o.mass;
        self.h += o.h;
        self.rot += o.rot;
    }

    /// Momentum `I v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            lin: self.mass * v.lin - self.h.cross(&v.ang),
            ang: self.rot * v.ang + self.h.cross(&v.lin),
        }
    }

    /// Kinetic energy `½ vᵀ I v`.
    pub fn kinetic_energy(&self, v: &Motion) -> f64 {
        0.5 * v.dot(&self.mul_motion(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inertia_transform_matches_point_masses() {
        // Two point masses, moved by a placement, summed directly and via act_inertia.
        let pts = [
            (1.5, Vec3::new(0.1, -0.2, 0.3)),
            (0.7, Vec3::new(-0.4, 0.05, 0.2)),
        ];
        let x = Placement::new(
            axis_angle(&Vec3::new(0.0, 0.6, 0.8), 0.7),
            Vec3::new(0.3, 1.0, -2.0),
        );
        let local = pts.iter().fold(Inertia::ZERO, |acc, (m, c)| {
            acc.add(&Inertia::from_com(*m, *c, Mat3::zeros()))
        });
        let world_direct = pts.iter().fold(Inertia::ZERO, |acc, (m, c)| {
            acc.add(&Inertia::from_com(*m, x.transform_point(c), Mat3::zeros()))
        });
        let world = x.act_inertia(&local);
        assert!((world.mass - world_direct.mass).abs() < 1e-14);
        assert!((world.h - world_direct.h).norm() < 1e-13);
        assert!((world.rot - world_direct.rot).norm() < 1e-12);
    }

    #[test]
    fn force_transform_is_dual_of_motion_transform() {
        let x = Placement::new(
            axis_angle(&Vec3::new(1.0, 0.0, 0.0), 0.3),
            Vec3::new(0.1, 0.2, 0.3),
        );
        let m = Motion::new(Vec3::new(0.1, 0.5, -0.2), Vec3::new(1.0, -2.0, 0.4));
        let f = Force::new(Vec3::new(3.0, 1.0, 2.0), Vec3::new(-0.5, 0.2, 0.9));
        // Power is frame-independent.
        let p_child = m.dot(&f);
        let p_parent = x.act_motion(&m).dot(&x.act_force(&f));
        assert!((p_child - p_parent).abs() < 1e-12);
        let back = x.act_inv_force(&x.act_force(&f));
        assert!((back.lin - f.lin).norm() < 1e-12 && (back.ang - f.ang).norm() < 1e-12);
    }

    #[test]
    fn quaternion_round_trip() {
        let r = axis_angle(&Vec3::new(0.48, -0.6, 0.64), 2.1);
        let q = rotation_to_quaternion_xyzw(&r);
        assert!((quaternion_xyzw_to_rotation(q) - r).norm() < 1e-12);
    }
}
