//! Free flight: no contact, no actuator torque, no friction. The total momentum must obey
//! Newton–Euler exactly and the energy must be conserved to the integrator's order.

mod common;

use nalgebra::DVector;
use wbc_dynamics::{ccrba, crba, Data, Model};

struct Invariants {
    linear: nalgebra::Vector3<f64>,
    angular: nalgebra::Vector3<f64>,
    energy: f64,
}

/// Momentum about the CoM and mechanical energy, computed here from `q`, `ν` alone.
fn invariants(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) -> Invariants {
    ccrba(model, data, q, v);
    let h = data.hg;
    let com_z = data.com.z;
    crba(model, data, q);
    let vv = DVector::from_column_slice(v);
    let kinetic = 0.5 * vv.dot(&(&data.mass_matrix * &vv));
    Invariants {
        linear: h.fixed_rows::<3>(0).into_owned(),
        angular: h.fixed_rows::<3>(3).into_owned(),
        energy: kinetic - model.total_mass() * model.gravity().z * com_z,
    }
}

fn fly(substeps: u32, seconds: f64) -> (Invariants, Invariants, f64, f64) {
    let mut plant = common::tumbling(|c| c.time.step = 1e-3 / f64::from(substeps));
    let model = plant.model().clone();
    let mut data = Data::new(&model);
    let start = invariants(&model, &mut data, plant.q(), plant.v());
    let ticks = (seconds / 1e-3).round() as usize;
    let mut lowest_point = f64::INFINITY;
    for _ in 0..ticks {
        plant.step().expect("free flight steps");
        for foot in plant.truth().sole_position {
            lowest_point = lowest_point.min(foot[2]);
        }
    }
    assert_eq!(
        plant.truth().contact_points_active,
        [0, 0],
        "the robot must not touch the floor"
    );
    let end = invariants(&model, &mut data, plant.q(), plant.v());
    (start, end, plant.sim_time(), lowest_point)
}

#[test]
fn momentum_follows_newton_euler_exactly() {
    let (start, end, t, lowest) = fly(2, 1.0);
    assert!(lowest > 1.0, "the feet came down to {lowest} m");
    let model = common::model();
    let m = model.total_mass();
    let expected = start.linear + m * model.gravity() * t;
    let lin_err = (end.linear - expected).norm() / expected.norm();
    assert!(
        lin_err < 1e-10,
        "linear momentum off m g t by {lin_err:e} (relative)"
    );
    assert!(start.angular.norm() > 0.1, "the test needs a tumbling robot");
    let ang_err = (end.angular - start.angular).norm() / start.angular.norm();
    assert!(
        ang_err < 1e-6,
        "angular momentum about the CoM drifted by {ang_err:e} (relative)"
    );
}

#[test]
fn energy_is_conserved_to_first_order() {
    let (s1, e1, ..) = fly(2, 0.5);
    let (s2, e2, ..) = fly(4, 0.5);
    let err1 = (e1.energy - s1.energy).abs();
    let err2 = (e2.energy - s2.energy).abs();
    // Semi-implicit Euler is first order: halving the step halves the energy error.
    let ratio = err2 / err1;
    assert!(
        err1 / s1.energy.abs() < 1e-3,
        "energy error {err1} J of {} J",
        s1.energy
    );
    assert!(
        (0.35..0.65).contains(&ratio),
        "energy error {err1} J at dt, {err2} J at dt/2 (ratio {ratio})"
    );
}
