//! Nothing allocates after `Data::new`: every algorithm runs under a counting allocator.

mod common;

use nalgebra::DMatrix;
use wbc_dynamics::cholesky::{ltl_solve, ltl_solve_transposed, mass_matrix_ltl};
use wbc_dynamics::*;
use wbc_testkit::alloc::all_threads;

// Counted over every thread of the process.
wbc_testkit::count_allocations!();

fn count<F: FnMut()>(mut f: F) -> u64 {
    let before = all_threads();
    f();
    all_threads() - before
}

// One test function only: the counter is global and test threads would disturb it.
#[test]
fn no_algorithm_allocates_after_data_new() {
    for model in [common::icub(), common::icub_reduced()] {
        let mut data = Data::new(&model);
        let (q, v, a) = common::random_state(&model, &mut common::rng(11));
        let tau = vec![0.1; model.njoints()];
        let ext = vec![0.0; model.nv()];
        let mut jac = DMatrix::zeros(6, model.nv());
        let sole = model.frame_id("l_sole").unwrap();
        let mut q_out = vec![0.0; model.nq()];
        let mut checks: Vec<(&str, u64)> = Vec::new();
        checks.push((
            "forward_kinematics",
            count(|| forward_kinematics(&model, &mut data, &q)),
        ));
        checks.push((
            "forward_kinematics_velocity",
            count(|| forward_kinematics_velocity(&model, &mut data, &q, &v)),
        ));
        checks.push((
            "update_frame_placement",
            count(|| {
                std::hint::black_box(update_frame_placement(&model, &mut data, sole));
            }),
        ));
        checks.push((
            "frame_jacobian",
            count(|| frame_jacobian(&model, &data, sole, &mut jac)),
        ));
        checks.push((
            "frame_velocity",
            count(|| {
                std::hint::black_box(frame_velocity(&model, &data, sole));
            }),
        ));
        checks.push((
            "frame_classical_acceleration_bias",
            count(|| {
                std::hint::black_box(frame_classical_acceleration_bias(&model, &data, sole));
            }),
        ));
        checks.push((
            "center_of_mass",
            count(|| {
                std::hint::black_box(center_of_mass(&model, &mut data));
            }),
        ));
        checks.push((
            "com_velocity",
            count(|| {
                std::hint::black_box(com_velocity(&model, &mut data));
            }),
        ));
        checks.push(("com_jacobian", count(|| com_jacobian(&model, &mut data))));
        checks.push(("crba", count(|| crba(&model, &mut data, &q))));
        checks.push((
            "crba_from_kinematics",
            count(|| crba_from_kinematics(&model, &mut data)),
        ));
        checks.push((
            "nonlinear_effects_from_kinematics",
            count(|| {
                std::hint::black_box(nonlinear_effects_from_kinematics(&model, &mut data, &v));
            }),
        ));
        checks.push((
            "cholesky::mass_matrix_ltl",
            count(|| mass_matrix_ltl(&model, &mut data).unwrap()),
        ));
        let mut blocks = vec![[1.0; 12]; model.nv()];
        checks.push((
            "cholesky::ltl_solve_transposed + ltl_solve (12 wide)",
            count(|| {
                ltl_solve_transposed(&data.mass_ltl, &mut blocks);
                ltl_solve(&data.mass_ltl, &mut blocks);
            }),
        ));
        checks.push((
            "forward_kinematics_chain",
            count(|| forward_kinematics_chain(&model, &mut data, &q, sole)),
        ));
        checks.push((
            "rnea",
            count(|| {
                std::hint::black_box(rnea(&model, &mut data, &q, &v, &a));
            }),
        ));
        checks.push((
            "nonlinear_effects",
            count(|| {
                std::hint::black_box(nonlinear_effects(&model, &mut data, &q, &v));
            }),
        ));
        checks.push((
            "generalized_gravity",
            count(|| {
                std::hint::black_box(generalized_gravity(&model, &mut data, &q));
            }),
        ));
        checks.push(("ccrba", count(|| ccrba(&model, &mut data, &q, &v))));
        checks.push((
            "centroidal_momentum_bias",
            count(|| {
                std::hint::black_box(centroidal_momentum_bias(&model, &mut data));
            }),
        ));
        checks.push((
            "forward_dynamics",
            count(|| {
                std::hint::black_box(forward_dynamics(&model, &mut data, &q, &v, &tau, Some(&ext)).unwrap());
            }),
        ));
        checks.push((
            "integrate",
            count(|| configuration::integrate(&model, &q, &v, 1e-3, &mut q_out)),
        ));
        let offenders: Vec<_> = checks.iter().filter(|(_, n)| *n > 0).collect();
        assert!(offenders.is_empty(), "allocating algorithms: {offenders:?}");
        // The counter does count: a deliberate allocation is seen.
        assert_eq!(
            count(|| {
                std::hint::black_box(vec![1u8; 16]);
            }),
            1
        );
    }
}
