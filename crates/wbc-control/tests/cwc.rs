//! Properties of the contact wrench cone rows (Caron et al. 2015) of a rectangular sole.

use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wbc_control::cwc::{self, max_violation, rows_world, wrench_at_center, SupportRectangle};
use wbc_dynamics::spatial::Placement;

const SOLE: SupportRectangle = SupportRectangle {
    x: [-0.07, 0.12],
    y: [-0.045, 0.045],
};

fn random_sole(rng: &mut ChaCha8Rng) -> Placement {
    let r = Rotation3::from_euler_angles(
        rng.random_range(-0.3..0.3),
        rng.random_range(-0.3..0.3),
        rng.random_range(-3.0..3.0),
    );
    let p = Vector3::new(
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.1..0.1),
    );
    Placement::new(*r.matrix(), p)
}

/// The wrench at the sole origin, world axes, of point forces at sole-frame points `(x, y)`
/// with sole-frame force vectors.
fn wrench_of_point_forces(sole: &Placement, forces: &[([f64; 2], Vector3<f64>)]) -> Vector6<f64> {
    let mut w = Vector6::zeros();
    for (p, f_sole) in forces {
        let f = sole.rotation * f_sole;
        let r = sole.rotation * Vector3::new(p[0], p[1], 0.0);
        let t = r.cross(&f);
        for k in 0..3 {
            w[k] += f[k];
            w[3 + k] += t[k];
        }
    }
    w
}

/// A force inside the friction pyramid of μ in the sole frame, `f_z` in (0, 100].
fn force_in_pyramid(rng: &mut ChaCha8Rng, mu: f64) -> Vector3<f64> {
    let fz = rng.random_range(0.0..100.0);
    Vector3::new(
        rng.random_range(-1.0..1.0) * mu * fz,
        rng.random_range(-1.0..1.0) * mu * fz,
        fz,
    )
}

#[test]
fn forces_at_the_corners_inside_their_friction_pyramids_satisfy_every_row() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mu = 0.35;
    for _ in 0..2000 {
        let sole = random_sole(&mut rng);
        let rows = rows_world(&sole, &SOLE, mu);
        let corners = [
            [SOLE.x[0], SOLE.y[0]],
            [SOLE.x[0], SOLE.y[1]],
            [SOLE.x[1], SOLE.y[0]],
            [SOLE.x[1], SOLE.y[1]],
        ];
        // Corners, and points anywhere on the sole (the cone is the same: a point force
        // inside the rectangle is a combination of corner forces).
        let mut forces: Vec<_> = corners
            .iter()
            .map(|c| (*c, force_in_pyramid(&mut rng, mu)))
            .collect();
        for _ in 0..3 {
            let p = [
                rng.random_range(SOLE.x[0]..SOLE.x[1]),
                rng.random_range(SOLE.y[0]..SOLE.y[1]),
            ];
            forces.push((p, force_in_pyramid(&mut rng, mu)));
        }
        let w = wrench_of_point_forces(&sole, &forces);
        let scale: f64 = forces.iter().map(|(_, f)| f.z).sum();
        let (v, row) = max_violation(&rows, &w);
        assert!(v <= 1e-12 * scale.max(1.0), "row {row} violated by {v:e} ({w:?})");
    }
}

#[test]
fn a_cop_outside_the_sole_or_too_much_friction_violates_a_row() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mu = 0.35;
    for _ in 0..2000 {
        let sole = random_sole(&mut rng);
        let rows = rows_world(&sole, &SOLE, mu);
        let fz = rng.random_range(10.0..300.0);
        // A vertical force at a point outside the rectangle, by 2 mm at least.
        let outside = match rng.random_range(0..4) {
            0 => [
                SOLE.x[0] - rng.random_range(0.002..0.1),
                rng.random_range(-0.04..0.04),
            ],
            1 => [
                SOLE.x[1] + rng.random_range(0.002..0.1),
                rng.random_range(-0.04..0.04),
            ],
            2 => [
                rng.random_range(-0.06..0.11),
                SOLE.y[0] - rng.random_range(0.002..0.1),
            ],
            _ => [
                rng.random_range(-0.06..0.11),
                SOLE.y[1] + rng.random_range(0.002..0.1),
            ],
        };
        let w = wrench_of_point_forces(&sole, &[(outside, Vector3::new(0.0, 0.0, fz))]);
        let (v, row) = max_violation(&rows, &w);
        assert!(v > 0.0, "CoP {outside:?} outside, yet no row violated");
        assert!(cwc::rows::CENTER_OF_PRESSURE.contains(&row), "row {row}");
        // Tangential force beyond μ f_z at the centre.
        let c = SOLE.center();
        let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let ft = mu * fz * rng.random_range(1.01..2.0);
        // Along an axis of the pyramid or a diagonal: beyond the pyramid in both cases.
        let dir = if rng.random_bool(0.5) {
            Vector3::new(angle.cos().signum(), 0.0, 0.0)
        } else {
            Vector3::new(angle.cos().signum(), angle.sin().signum(), 0.0)
        };
        let f = dir * ft + Vector3::new(0.0, 0.0, fz);
        let w = wrench_of_point_forces(&sole, &[([c.x, c.y], f)]);
        let (v, row) = max_violation(&rows, &w);
        assert!(v > 0.0, "friction exceeded, yet no row violated");
        assert!(cwc::rows::FRICTION.contains(&row), "row {row}");
        // A pure yaw moment with too little normal force: the yaw rows.
        let w = wrench_of_point_forces(&sole, &[([c.x, c.y], Vector3::new(0.0, 0.0, fz))]);
        let mut twisted = w;
        let normal = sole.rotation.column(2).into_owned();
        let (hx, hy) = SOLE.half_lengths();
        let tz = mu * (hx + hy) * fz * rng.random_range(1.01..2.0);
        for k in 0..3 {
            twisted[3 + k] += normal[k] * tz * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        }
        let (v, row) = max_violation(&rows, &twisted);
        assert!(v > 0.0 && cwc::rows::YAW.contains(&row), "yaw: row {row}, {v:e}");
        // A pull: every normal-force row involved.
        let pull = -w;
        assert!(max_violation(&rows, &pull).0 > 0.0);
    }
}

#[test]
fn the_rows_follow_the_sole_frame_and_the_centre_offset() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mu = 0.4;
    let (hx, hy) = SOLE.half_lengths();
    assert!((hx - 0.095).abs() < 1e-15 && (hy - 0.045).abs() < 1e-15);
    assert!((SOLE.center() - Vector3::new(0.025, 0.0, 0.0)).norm() < 1e-15);
    let at_center = cwc::rows_at_center(mu, hx, hy);
    for _ in 0..500 {
        let sole = random_sole(&mut rng);
        let rows = rows_world(&sole, &SOLE, mu);
        let w = Vector6::from_fn(|_, _| rng.random_range(-50.0..50.0));
        let wc = wrench_at_center(&w, &sole, &SOLE);
        for k in 0..cwc::CWC_ROWS {
            let a: f64 = rows[k].iter().zip(w.iter()).map(|(a, b)| a * b).sum();
            let b: f64 = at_center[k].iter().zip(wc.iter()).map(|(a, b)| a * b).sum();
            assert!((a - b).abs() <= 1e-11 * (1.0 + w.norm()), "row {k}: {a} vs {b}");
        }
        // wrench_at_center by hand: the moment about the centre point in world axes.
        let centre = sole.translation + sole.rotation * SOLE.center();
        let f = w.fixed_rows::<3>(0).into_owned();
        let t = w.fixed_rows::<3>(3) + (sole.translation - centre).cross(&f);
        let rt: Matrix3<f64> = sole.rotation.transpose();
        assert!((rt * f - wc.fixed_rows::<3>(0)).norm() < 1e-12 * (1.0 + f.norm()));
        assert!((rt * t - wc.fixed_rows::<3>(3)).norm() < 1e-12 * (1.0 + t.norm()));
    }
    // The closed form at the centre: the edge values are on the boundary. A vertical
    // force at the front edge's middle gives τ_y = −X f_z at the centre: row 7 is zero.
    let fz = 100.0;
    let w = Vector6::new(0.0, 0.0, fz, 0.0, -hx * fz, 0.0);
    let v: f64 = at_center[7].iter().zip(w.iter()).map(|(a, b)| a * b).sum();
    assert!(v.abs() < 1e-12);
}
