//! Properties of the algorithms that hold whatever the reference: symmetry and positive
//! definiteness, consistency between algorithms, and derivatives against finite differences.

mod common;

use nalgebra::{DMatrix, DVector};
use wbc_dynamics::cholesky::{dof_parent, ltl_solve, ltl_solve_transposed, mass_matrix_ltl};
use wbc_dynamics::configuration::*;
use wbc_dynamics::spatial::{Force, Vec3};
use wbc_dynamics::*;

fn models() -> Vec<Model> {
    vec![common::icub(), common::icub_reduced()]
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for model in models() {
        let mut data = Data::new(&model);
        let mut rng = common::rng(1);
        for _ in 0..20 {
            let (q, _, _) = common::random_state(&model, &mut rng);
            crba(&model, &mut data, &q);
            let m = data.mass_matrix.clone();
            assert!((&m - m.transpose()).norm() <= 1e-14 * m.norm());
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 0.0, "smallest eigenvalue {}", eig.min());
            assert!(m.clone().cholesky().is_some(), "nalgebra's Cholesky fails");
        }
    }
}

/// Whether DOF `j` is `i` or one of its ancestors.
fn on_path_to_root(model: &Model, i: usize, j: usize) -> bool {
    let mut k = Some(i);
    while let Some(d) = k {
        if d == j {
            return true;
        }
        k = dof_parent(model, d);
    }
    false
}

/// Featherstone's factor reproduces M, has the tree's sparsity (no fill-in), and its two
/// solves give M⁻¹ for vectors and for blocks of right-hand sides alike.
#[test]
fn tree_sparse_factor_reproduces_the_mass_matrix_and_solves_with_it() {
    for model in models() {
        let nv = model.nv();
        let mut data = Data::new(&model);
        let mut rng = common::rng(11);
        for _ in 0..10 {
            let (q, v, _) = common::random_state(&model, &mut rng);
            crba(&model, &mut data, &q);
            mass_matrix_ltl(&model, &mut data).expect("positive definite");
            let m = &data.mass_matrix;
            // The factor stores only (DOF, ancestor) entries: that is exact only if M is
            // zero between DOFs of which neither is an ancestor of the other.
            for i in 0..nv {
                for j in 0..nv {
                    if !on_path_to_root(&model, i, j) && !on_path_to_root(&model, j, i) {
                        assert_eq!(m[(i, j)], 0.0, "M({i}, {j}) links two branches");
                    }
                }
            }
            let l = data.mass_ltl.to_dense();
            let err = (l.transpose() * &l - m).norm() / m.norm();
            assert!(err < 1e-14, "‖LᵀL − M‖/‖M‖ = {err:e}");

            // M⁻¹ b = L⁻¹ L⁻ᵀ b, against nalgebra's dense factor.
            let b = DVector::from_column_slice(&v);
            let dense = m.clone().cholesky().expect("positive definite");
            let reference = dense.solve(&b);
            let mut x: Vec<[f64; 1]> = v.iter().map(|&e| [e]).collect();
            ltl_solve_transposed(&data.mass_ltl, &mut x);
            let after_transposed = DVector::from_iterator(nv, x.iter().map(|e| e[0]));
            assert!((l.transpose() * &after_transposed - &b).norm() < 1e-12 * b.norm());
            ltl_solve(&data.mass_ltl, &mut x);
            let x = DVector::from_iterator(nv, x.iter().map(|e| e[0]));
            assert!(
                (&x - &reference).norm() < 1e-10 * reference.norm(),
                "M⁻¹b differs"
            );

            // Blocks: three right-hand sides at once, row k of X in block k.
            const WIDTH: usize = 3;
            let width = WIDTH;
            let rhs = DMatrix::from_fn(nv, width, |r, c| ((r * 7 + c * 3) % 11) as f64 - 5.0);
            let mut blocks: Vec<[f64; WIDTH]> =
                (0..nv).map(|r| std::array::from_fn(|c| rhs[(r, c)])).collect();
            ltl_solve_transposed(&data.mass_ltl, &mut blocks);
            ltl_solve(&data.mass_ltl, &mut blocks);
            let expected = dense.solve(&rhs);
            for r in 0..nv {
                for c in 0..width {
                    let (got, want) = (blocks[r][c], expected[(r, c)]);
                    assert!(
                        (got - want).abs() < 1e-10 * expected.norm(),
                        "({r}, {c}): {got} vs {want}"
                    );
                }
            }
        }
    }
}

/// A right-hand side that is zero on whole branches (a sole Jacobian's transpose: zero on
/// the arms, the torso and the other leg) is solved as the dense factor solves it; the
/// transposed solve skips such rows.
#[test]
fn tree_sparse_solves_of_a_jacobian_transpose_match_the_dense_factor() {
    for model in models() {
        let nv = model.nv();
        let mut data = Data::new(&model);
        let sole = model.frame_id("l_sole").unwrap();
        let mut jac = DMatrix::zeros(6, nv);
        let mut rng = common::rng(5);
        for _ in 0..5 {
            let (q, _, _) = common::random_state(&model, &mut rng);
            crba(&model, &mut data, &q);
            frame_jacobian(&model, &data, sole, &mut jac);
            mass_matrix_ltl(&model, &mut data).unwrap();
            let zero_rows = (0..nv)
                .filter(|&k| jac.column(k).iter().all(|&v| v == 0.0))
                .count();
            assert!(zero_rows >= nv / 3, "only {zero_rows} zero rows in l_sole's Jᵀ");
            let mut blocks: Vec<[f64; 6]> = (0..nv).map(|k| std::array::from_fn(|r| jac[(r, k)])).collect();
            ltl_solve_transposed(&data.mass_ltl, &mut blocks);
            ltl_solve(&data.mass_ltl, &mut blocks);
            let dense = data.mass_matrix.clone().cholesky().unwrap();
            for r in 0..6 {
                let col = dense.solve(&DVector::from_iterator(nv, jac.row(r).iter().copied()));
                for k in 0..nv {
                    let (got, want) = (blocks[k][r], col[k]);
                    assert!(
                        (got - want).abs() <= 1e-10 * col.norm(),
                        "({k}, {r}): {got} vs {want}"
                    );
                }
            }
        }
    }
}

/// A block solve is its columns' solves: the same operations in the same order, whatever
/// the width. From four right-hand sides on, the solves run a second compilation of the
/// same code (AVX2, chosen at run time where the CPU has it; `W = 1` never does), so on
/// such a machine this checks that the two compilations agree exactly, zero rows (the
/// Jacobian's, skipped only when the whole row is zero) included.
#[test]
fn a_block_solve_equals_its_columns_solved_one_by_one_exactly() {
    use rand::Rng;
    const WIDTH: usize = 12;
    for model in models() {
        let nv = model.nv();
        let mut data = Data::new(&model);
        let sole = model.frame_id("r_sole").unwrap();
        let mut jac = DMatrix::zeros(6, nv);
        let mut rng = common::rng(9);
        for _ in 0..10 {
            let (q, _, _) = common::random_state(&model, &mut rng);
            crba(&model, &mut data, &q);
            frame_jacobian(&model, &data, sole, &mut jac);
            mass_matrix_ltl(&model, &mut data).unwrap();
            // Six columns of the sole's Jᵀ (whole rows of zeros on the other branches),
            // six random ones.
            let blocks: Vec<[f64; WIDTH]> = (0..nv)
                .map(|k| {
                    std::array::from_fn(|c| {
                        if c < 6 {
                            jac[(c, k)]
                        } else {
                            rng.random_range(-2.0..2.0)
                        }
                    })
                })
                .collect();
            for solve in [Solve::Transposed, Solve::Both] {
                let mut wide = blocks.clone();
                solve.run(&data, &mut wide);
                for c in 0..WIDTH {
                    let mut column: Vec<[f64; 1]> = blocks.iter().map(|row| [row[c]]).collect();
                    solve.run(&data, &mut column);
                    for k in 0..nv {
                        assert!(
                            wide[k][c] == column[k][0],
                            "{solve:?}, row {k}, column {c}: {:e} in the block, {:e} alone",
                            wide[k][c],
                            column[k][0]
                        );
                    }
                }
            }
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Solve {
    Transposed,
    Both,
}

impl Solve {
    fn run<const W: usize>(self, data: &Data, x: &mut [[f64; W]]) {
        ltl_solve_transposed(&data.mass_ltl, x);
        if let Solve::Both = self {
            ltl_solve(&data.mass_ltl, x);
        }
    }
}

#[test]
fn the_tree_sparse_factor_refuses_a_matrix_that_is_not_positive_definite() {
    let model = common::icub_reduced();
    let mut data = Data::new(&model);
    let (q, _, _) = common::random_state(&model, &mut common::rng(3));
    crba(&model, &mut data, &q);
    let last = model.nv() - 1;
    data.mass_matrix[(last, last)] = -1.0;
    let err = mass_matrix_ltl(&model, &mut data).unwrap_err();
    assert_eq!(err.pivot, last);
    data.mass_matrix[(last, last)] = f64::NAN;
    assert!(mass_matrix_ltl(&model, &mut data).is_err());
}

/// The kinematics `ccrba` leaves behind are the ones `crba` and RNEA compute themselves, so
/// the mass matrix and the bias forces from them are the same, bit for bit.
#[test]
fn crba_and_rnea_from_the_kinematics_of_ccrba_are_crba_and_rnea() {
    for model in models() {
        let mut data = Data::new(&model);
        let mut rng = common::rng(7);
        for _ in 0..10 {
            let (q, v, _) = common::random_state(&model, &mut rng);
            crba(&model, &mut data, &q);
            let reference = data.mass_matrix.clone();
            // Another state's matrix and kinematics in data first, so stale values show.
            let (q2, _, _) = common::random_state(&model, &mut rng);
            crba(&model, &mut data, &q2);
            ccrba(&model, &mut data, &q, &v);
            crba_from_kinematics(&model, &mut data);
            assert_eq!(data.mass_matrix, reference);
            // ... and from the composite inertias ccrba computed (the stale matrix first).
            crba(&model, &mut data, &q2);
            ccrba(&model, &mut data, &q, &v);
            crba_from_composite_inertias(&model, &mut data);
            assert_eq!(data.mass_matrix, reference);
            nonlinear_effects(&model, &mut data, &q, &v);
            let h = data.nle.clone();
            crba(&model, &mut data, &q2);
            ccrba(&model, &mut data, &q, &v);
            nonlinear_effects_from_kinematics(&model, &mut data, &v);
            assert_eq!(data.nle, h);
        }
    }
}

/// The chain-only kinematics give the same placement and Jacobian, bit for bit, for every
/// frame of the chain, even when `data` holds another state's kinematics.
#[test]
fn chain_kinematics_give_the_frames_of_full_kinematics() {
    for model in models() {
        let mut full = Data::new(&model);
        let mut chain = Data::new(&model);
        let mut rng = common::rng(8);
        let (mut jf, mut jc) = (DMatrix::zeros(6, model.nv()), DMatrix::zeros(6, model.nv()));
        for name in ["l_sole", "r_sole", "l_foot_ft_sensor", "r_hand"] {
            let Some(frame) = model.frame_id(name).ok() else {
                continue;
            };
            for _ in 0..5 {
                let (q, _, _) = common::random_state(&model, &mut rng);
                let (other, _, _) = common::random_state(&model, &mut rng);
                forward_kinematics(&model, &mut chain, &other);
                forward_kinematics(&model, &mut full, &q);
                forward_kinematics_chain(&model, &mut chain, &q, frame);
                assert_eq!(
                    frame_placement(&model, &full, frame),
                    frame_placement(&model, &chain, frame),
                    "{name}"
                );
                frame_jacobian(&model, &full, frame, &mut jf);
                frame_jacobian(&model, &chain, frame, &mut jc);
                assert_eq!(jf, jc, "{name}");
            }
        }
    }
}

#[test]
fn rnea_is_mass_matrix_times_acceleration_plus_bias() {
    for model in models() {
        let mut data = Data::new(&model);
        let mut rng = common::rng(2);
        for _ in 0..20 {
            let (q, v, a) = common::random_state(&model, &mut rng);
            crba(&model, &mut data, &q);
            nonlinear_effects(&model, &mut data, &q, &v);
            let expect = &data.mass_matrix * DVector::from_column_slice(&a) + &data.nle;
            let tau = rnea(&model, &mut data, &q, &v, &a).clone();
            assert!((&tau - &expect).norm() <= 1e-11 * expect.norm());
            // h(q, 0) is gravity alone.
            let zero = vec![0.0; model.nv()];
            let h0 = nonlinear_effects(&model, &mut data, &q, &zero).clone();
            let g = generalized_gravity(&model, &mut data, &q).clone();
            assert!((&h0 - &g).norm() <= 1e-12 * g.norm());
        }
    }
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    for model in models() {
        let mut data = Data::new(&model);
        let mut rng = common::rng(3);
        for _ in 0..20 {
            let (q, v, a) = common::random_state(&model, &mut rng);
            let tau = rnea(&model, &mut data, &q, &v, &a).clone();
            // The base is unactuated: its generalised force enters as an external force.
            let mut ext = vec![0.0; model.nv()];
            ext[..6].copy_from_slice(&tau.as_slice()[..6]);
            let ddq = forward_dynamics(&model, &mut data, &q, &v, &tau.as_slice()[6..], Some(&ext)).unwrap();
            let a = DVector::from_column_slice(&a);
            assert!(
                (ddq - &a).norm() <= 1e-9 * a.norm(),
                "error {}",
                (ddq - &a).norm()
            );
        }
    }
}

fn frame_position(model: &Model, data: &mut Data, q: &[f64], f: FrameId) -> Vec3 {
    forward_kinematics(model, data, q);
    frame_placement(model, data, f).translation
}

fn displaced(model: &Model, q: &[f64], v: &[f64], eps: f64) -> Vec<f64> {
    let mut out = vec![0.0; model.nq()];
    integrate(model, q, v, eps, &mut out);
    out
}

#[test]
fn jacobians_match_finite_differences() {
    let model = common::icub();
    let mut data = Data::new(&model);
    let mut rng = common::rng(4);
    let eps = 1e-6;
    let mut jac = DMatrix::zeros(6, model.nv());
    for frame in ["l_sole", "r_sole", "l_foot_ft_sensor", "l_elbow", "head_imu_0"] {
        let f = model.frame_id(frame).unwrap();
        for _ in 0..5 {
            let (q, v, _) = common::random_state(&model, &mut rng);
            let qp = displaced(&model, &q, &v, eps);
            let qm = displaced(&model, &q, &v, -eps);
            let dp = (frame_position(&model, &mut data, &qp, f) - frame_position(&model, &mut data, &qm, f))
                / (2.0 * eps);
            forward_kinematics(&model, &mut data, &q);
            frame_jacobian(&model, &data, f, &mut jac);
            let jv = &jac * DVector::from_column_slice(&v);
            let lin = Vec3::new(jv[0], jv[1], jv[2]);
            assert!(
                (lin - dp).norm() <= 1e-7 * dp.norm().max(1.0),
                "{frame}: {} vs {}",
                lin,
                dp
            );
            // Angular part: R(q + εv) ≈ (I + ε[ω]) R(q).
            let r = |q: &[f64], d: &mut Data| {
                forward_kinematics(&model, d, q);
                frame_placement(&model, d, f).rotation
            };
            let dr = (r(&qp, &mut data) - r(&qm, &mut data)) / (2.0 * eps) * r(&q, &mut data).transpose();
            let w = Vec3::new(dr[(2, 1)], dr[(0, 2)], dr[(1, 0)]);
            let ang = Vec3::new(jv[3], jv[4], jv[5]);
            assert!(
                (ang - w).norm() <= 1e-7 * w.norm().max(1.0),
                "{frame}: {} vs {}",
                ang,
                w
            );
        }
    }
}

#[test]
fn classical_acceleration_bias_is_derivative_of_jacobian_times_velocity() {
    let model = common::icub();
    let mut data = Data::new(&model);
    let mut rng = common::rng(5);
    let eps = 1e-6;
    let mut jac = DMatrix::zeros(6, model.nv());
    let f = model.frame_id("r_sole").unwrap();
    for _ in 0..5 {
        let (q, v, _) = common::random_state(&model, &mut rng);
        let vv = DVector::from_column_slice(&v);
        let mut jv_at = |q: &[f64]| {
            forward_kinematics(&model, &mut data, q);
            frame_jacobian(&model, &data, f, &mut jac);
            &jac * &vv
        };
        let fd =
            (jv_at(&displaced(&model, &q, &v, eps)) - jv_at(&displaced(&model, &q, &v, -eps))) / (2.0 * eps);
        forward_kinematics_velocity(&model, &mut data, &q, &v);
        let jdv = frame_classical_acceleration_bias(&model, &data, f).to_vec6();
        let fd6 = fd.fixed_rows::<6>(0).into_owned();
        assert!((jdv - fd6).norm() <= 1e-6 * fd6.norm().max(1.0), "{jdv} vs {fd6}");
    }
}

#[test]
fn centroidal_momentum_is_the_sum_of_body_momenta_and_its_rate_matches_finite_differences() {
    for model in models() {
        let mut data = Data::new(&model);
        let mut rng = common::rng(6);
        let eps = 1e-6;
        for _ in 0..5 {
            let (q, v, _) = common::random_state(&model, &mut rng);
            ccrba(&model, &mut data, &q, &v);
            let hg = data.hg;
            // Body by body: Σ I_i v_i about the world origin, then moved to the CoM.
            let mut h = Force::ZERO;
            for b in 0..model.nbodies() {
                h = h.add(&data.oinertia[b].mul_motion(&data.ov[b]));
            }
            let h = h.about_point(&data.com).to_vec6();
            assert!((h - hg).norm() <= 1e-12 * hg.norm().max(1.0));
            // Linear momentum is m ċ, and ċ is J_com ν.
            com_jacobian(&model, &mut data);
            let vcom = &data.jcom * DVector::from_column_slice(&v);
            for k in 0..3 {
                assert!((hg[k] - model.total_mass() * vcom[k]).abs() <= 1e-12 * hg.norm().max(1.0));
            }
            let dh = centroidal_momentum_bias(&model, &mut data);
            ccrba(&model, &mut data, &displaced(&model, &q, &v, eps), &v);
            let hp = data.hg;
            ccrba(&model, &mut data, &displaced(&model, &q, &v, -eps), &v);
            let hm = data.hg;
            let fd = (hp - hm) / (2.0 * eps);
            assert!((dh - fd).norm() <= 1e-6 * fd.norm().max(1.0), "{dh} vs {fd}");
        }
    }
}

#[test]
fn velocity_conventions_round_trip_and_preserve_kinetic_energy() {
    let model = common::icub();
    let mut data = Data::new(&model);
    let mut rng = common::rng(7);
    let mut jac = DMatrix::zeros(6, model.nv());
    let f = model.frame_id("l_sole").unwrap();
    for _ in 0..10 {
        let (q, v, _) = common::random_state(&model, &mut rng);
        let mut vm = v.clone();
        base_velocity_body_to_mixed(&q, &mut vm);
        // The mixed linear velocity is the world velocity of the base origin: ṗ.
        let p = |q: &[f64]| Vec3::new(q[0], q[1], q[2]);
        let eps = 1e-6;
        let dp = (p(&displaced(&model, &q, &v, eps)) - p(&displaced(&model, &q, &v, -eps))) / (2.0 * eps);
        assert!((Vec3::new(vm[0], vm[1], vm[2]) - dp).norm() < 1e-8);
        let mut back = vm.clone();
        base_velocity_mixed_to_body(&q, &mut back);
        assert!(back.iter().zip(&v).all(|(a, b)| (a - b).abs() < 1e-14));
        crba(&model, &mut data, &q);
        let mb = data.mass_matrix.clone();
        let mut mm = mb.clone();
        mass_matrix_body_to_mixed(&q, &mut mm);
        let (vb, vmix) = (DVector::from_column_slice(&v), DVector::from_column_slice(&vm));
        let eb = vb.dot(&(&mb * &vb));
        let em = vmix.dot(&(&mm * &vmix));
        assert!((eb - em).abs() <= 1e-12 * eb);
        // A frame velocity does not depend on the convention.
        frame_jacobian(&model, &data, f, &mut jac);
        let tb = &jac * &vb;
        jacobian_body_to_mixed(&q, &mut jac);
        let tm = &jac * &vmix;
        assert!((tb - tm).norm() <= 1e-12 * jac.norm());
    }
}

#[test]
fn reduced_model_keeps_mass_and_locks_joints() {
    let full = common::icub();
    let red = common::icub_reduced();
    assert_eq!(red.njoints(), 23);
    assert_eq!(red.locked_joints().len(), 9);
    assert!((full.total_mass() - red.total_mass()).abs() < 1e-12);
    // Same CoM when the full model's locked joints sit where the reduced model locked them.
    let mut rng = common::rng(9);
    let (qr, _, _) = common::random_state(&red, &mut rng);
    let mut qf = full.neutral();
    qf[..7].copy_from_slice(&qr[..7]);
    for (i, n) in red.joint_names().iter().enumerate() {
        qf[7 + full.joint_index(n).unwrap()] = qr[7 + i];
    }
    let (mut df, mut dr) = (Data::new(&full), Data::new(&red));
    forward_kinematics(&full, &mut df, &qf);
    forward_kinematics(&red, &mut dr, &qr);
    let (cf, cr) = (center_of_mass(&full, &mut df), center_of_mass(&red, &mut dr));
    assert!((cf - cr).norm() < 1e-12);
    for frame in ["l_sole", "r_sole", "head_imu_0", "l_hand"] {
        let (a, b) = (full.frame_id(frame).unwrap(), red.frame_id(frame).unwrap());
        let (xa, xb) = (frame_placement(&full, &df, a), frame_placement(&red, &dr, b));
        assert!((xa.translation - xb.translation).norm() < 1e-12, "{frame}");
    }
}

/// `integrate` step after step, as a simulator does, keeps the base quaternion a unit one
/// and follows the exact rotation of a constant body angular velocity, all the way round:
/// a yaw through ±120° (the matrix's trace near 0) once made each step triple the
/// quaternion's norm error, and the emulated robot's base turned 58° in 4 ms.
#[test]
fn integration_step_after_step_keeps_the_rotation_exact_all_the_way_round() {
    use wbc_dynamics::spatial::{axis_angle, quaternion_xyzw_to_rotation};
    let model = common::icub_reduced();
    let (dt, steps) = (1e-3, 14_000);
    // Yaw at 0.5 rad/s (7 rad in all, more than a turn) with a little roll and pitch, from
    // the iCub's own start: turned half a turn about z, slightly tilted.
    let w = Vec3::new(0.01, -0.02, 0.5);
    let mut q = vec![0.0; model.nq()];
    let r0 = axis_angle(&Vec3::new(0.0, 0.0, 1.0), std::f64::consts::PI)
        * axis_angle(&Vec3::new(1.0, 0.0, 0.0), 0.03);
    q[3..7].copy_from_slice(&wbc_dynamics::spatial::rotation_to_quaternion_xyzw(&r0));
    let mut v = vec![0.0; model.nv()];
    v[3..6].copy_from_slice(w.as_slice());
    let mut next = q.clone();
    let mut worst_norm = 0.0f64;
    for _ in 0..steps {
        integrate(&model, &q, &v, dt, &mut next);
        std::mem::swap(&mut q, &mut next);
        let n: f64 = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        worst_norm = worst_norm.max((n - 1.0).abs());
    }
    assert!(worst_norm < 1e-13, "quaternion norm off by {worst_norm}");
    let t = dt * steps as f64;
    let exact = r0 * axis_angle(&w.normalize(), w.norm() * t);
    let r = quaternion_xyzw_to_rotation([q[3], q[4], q[5], q[6]]);
    assert!((r - exact).abs().max() < 1e-9, "{}", (r - exact).abs().max());
}
