//! The dual active-set QP solver against clarabel (an interior-point solver) on random
//! problems, feasible and infeasible, and its own optimality conditions.

mod reference;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reference::{clarabel_solve, Dense, Reference};
use wbc_control::qp::{QpError, QpSolver};

/// A random strictly convex problem of `n` variables; `infeasible` adds rows that a
/// Farkas certificate with a margin proves inconsistent.
fn random_problem(rng: &mut ChaCha8Rng, infeasible: bool) -> Dense {
    let n = rng.random_range(1..=12);
    let me = rng.random_range(0..=(n - 1).min(6));
    let mi = rng.random_range(0..=40);
    let mut m = vec![0.0; n * n];
    for v in &mut m {
        *v = rng.random_range(-1.0..1.0);
    }
    let delta = rng.random_range(0.1..1.0);
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| m[k * n + i] * m[k * n + j]).sum::<f64>();
        }
        h[i * n + i] += delta;
    }
    let g: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let x_feas: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let row = |rng: &mut ChaCha8Rng| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect::<Vec<f64>>();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut p = Dense {
        n,
        h,
        g,
        ce: vec![],
        de: vec![],
        ci: vec![],
        di: vec![],
    };
    for _ in 0..me {
        let c = row(rng);
        p.de.push(dot(&c, &x_feas));
        p.ce.extend(c);
    }
    for _ in 0..mi {
        let c = row(rng);
        // A third of the rows active at x_feas, so that degenerate vertices occur.
        let slack = if rng.random_bool(0.3) {
            0.0
        } else {
            rng.random_range(0.0..1.0)
        };
        p.di.push(dot(&c, &x_feas) + slack);
        p.ci.extend(c);
    }
    if infeasible {
        // Rows c_1..c_k with multipliers λ > 0 (and free μ on the equalities) summing to
        // zero, whose right-hand sides sum (weighted) to −margin < 0: no x satisfies them.
        let k = rng.random_range(1..=4);
        let lambda: Vec<f64> = (0..=k).map(|_| rng.random_range(0.2..1.0)).collect();
        let mut sum = vec![0.0; n];
        let mut rhs = 0.0;
        for l in &lambda[..k] {
            let c = row(rng);
            let d = dot(&c, &x_feas) + rng.random_range(-0.5..0.5);
            for i in 0..n {
                sum[i] += l * c[i];
            }
            rhs += l * d;
            p.ci.extend(c);
            p.di.push(d);
        }
        for e in 0..p.de.len() {
            let mu = rng.random_range(-1.0..1.0);
            for i in 0..n {
                sum[i] += mu * p.ce[e * n + i];
            }
            rhs += mu * p.de[e];
        }
        let lk = lambda[k];
        let margin = rng.random_range(0.1..1.0);
        // λ_k c_k = −sum, λ_k d_k = −rhs − margin.
        p.ci.extend(sum.iter().map(|s| -s / lk));
        p.di.push((-rhs - margin) / lk);
        // Shuffle the rows so the certificate is not always last.
        let mi = p.di.len();
        for i in (1..mi).rev() {
            let j = rng.random_range(0..=i);
            p.di.swap(i, j);
            for c in 0..n {
                p.ci.swap(i * n + c, j * n + c);
            }
        }
    }
    p
}

/// The solver's own certificate: primal feasibility, dual feasibility, complementarity
/// and stationarity of the Lagrangian, to `tol` relative to the problem's scale.
fn check_kkt(p: &Dense, x: &[f64], lambda: &[f64], tol: f64) {
    let n = p.n;
    let me = p.de.len();
    let scale = 1.0 + x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let mut grad: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|k| p.h[i * n + k] * x[k]).sum::<f64>() + p.g[i])
        .collect();
    for e in 0..me {
        let r: f64 = (0..n).map(|k| p.ce[e * n + k] * x[k]).sum::<f64>() - p.de[e];
        assert!(r.abs() <= tol * scale, "equality {e} residual {r:e}");
        for i in 0..n {
            grad[i] += lambda[e] * p.ce[e * n + i];
        }
    }
    for k in 0..p.di.len() {
        let s = p.di[k] - (0..n).map(|c| p.ci[k * n + c] * x[c]).sum::<f64>();
        let l = lambda[me + k];
        assert!(s >= -tol * scale, "inequality {k} violated by {s:e}");
        assert!(l >= -tol, "inequality {k} multiplier {l:e}");
        assert!(
            (l * s).abs() <= tol * scale * (1.0 + l),
            "inequality {k}: λ {l:e}, slack {s:e}"
        );
        for i in 0..n {
            grad[i] += l * p.ci[k * n + i];
        }
    }
    let gmax = grad.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(gmax <= tol * scale * 10.0, "Lagrangian gradient {gmax:e}");
}

#[test]
fn the_solver_agrees_with_clarabel_on_random_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut qp = QpSolver::new(12, 6, 45);
    let (mut feasible, mut infeasible) = (0, 0);
    for case in 0..10_000 {
        let want_infeasible = case % 5 == 4;
        let p = random_problem(&mut rng, want_infeasible);
        let ours = qp.solve(&p.problem(), false);
        match (clarabel_solve(&p), ours) {
            (Reference::Solved { x, objective }, Ok(summary)) => {
                feasible += 1;
                let xs = qp.solution();
                let scale = 1.0 + x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                for i in 0..p.n {
                    assert!(
                        (xs[i] - x[i]).abs() <= 1e-8 * scale,
                        "case {case}: x[{i}] {} vs clarabel {}",
                        xs[i],
                        x[i]
                    );
                }
                assert!(
                    (summary.objective - objective).abs() <= 1e-8 * (1.0 + objective.abs()),
                    "case {case}: objective {} vs clarabel {objective}",
                    summary.objective
                );
                check_kkt(&p, xs, qp.multipliers(), 1e-9);
            }
            (Reference::PrimalInfeasible, Err(QpError::Infeasible { .. })) => infeasible += 1,
            (r, o) => panic!("case {case} (built infeasible: {want_infeasible}): clarabel {r:?}, ours {o:?}"),
        }
    }
    assert!(
        feasible > 7_000 && infeasible >= 2_000,
        "{feasible} feasible, {infeasible} infeasible"
    );
}

#[test]
fn warm_started_solves_equal_cold_ones() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut warm = QpSolver::new(12, 6, 45);
    let mut cold = QpSolver::new(12, 6, 45);
    let mut warm_used = 0;
    let mut solves = 0;
    for _ in 0..300 {
        let mut p = random_problem(&mut rng, false);
        // A sequence of slowly changing problems, like ticks of the controller.
        for step in 0..10 {
            for v in &mut p.g {
                *v += rng.random_range(-0.02..0.02);
            }
            for v in &mut p.di {
                *v += rng.random_range(-0.01..0.01);
            }
            let w = warm.solve(&p.problem(), true);
            let c = cold.solve(&p.problem(), false);
            match (w, c) {
                (Ok(ws), Ok(cs)) => {
                    solves += 1;
                    warm_used += usize::from(ws.warm_started && step > 0);
                    let scale = 1.0 + cs.objective.abs();
                    assert!((ws.objective - cs.objective).abs() <= 1e-10 * scale);
                    for (a, b) in warm.solution().iter().zip(cold.solution()) {
                        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "warm {a} vs cold {b}");
                    }
                }
                (Err(a), Err(b)) => assert_eq!(std::mem::discriminant(&a), std::mem::discriminant(&b)),
                (w, c) => panic!("warm {w:?}, cold {c:?}"),
            }
        }
    }
    // The warm start is used, not always thrown away.
    assert!(
        warm_used * 2 > solves,
        "warm start used in {warm_used} of {solves} solves"
    );
}

#[test]
fn a_warm_set_that_is_no_longer_valid_falls_back_to_a_cold_start() {
    // x ≤ 1 active for g = −2 (optimum x = 1); for g = +2 its multiplier would be
    // negative: the warm start must be refused and the optimum x = −2 found.
    let mut qp = QpSolver::new(1, 0, 2);
    let p = |g: f64| Dense {
        n: 1,
        h: vec![1.0],
        g: vec![g],
        ce: vec![],
        de: vec![],
        ci: vec![1.0, -1.0],
        di: vec![1.0, 3.0],
    };
    let a = p(-2.0);
    let s = qp.solve(&a.problem(), true).unwrap();
    assert!(!s.warm_started);
    assert_eq!(qp.solution(), &[1.0]);
    assert_eq!(qp.active_inequalities(), &[0]);
    let b = p(2.0);
    let s = qp.solve(&b.problem(), true).unwrap();
    assert!(!s.warm_started, "an invalid warm set was used");
    assert_eq!(qp.solution(), &[-2.0]);
    assert!(qp.active_inequalities().is_empty());
}

#[test]
fn bad_problems_are_typed_errors() {
    let mut qp = QpSolver::new(2, 1, 2);
    let mut p = Dense {
        n: 2,
        h: vec![1.0, 0.0, 0.0, -1.0],
        g: vec![0.0, 0.0],
        ce: vec![],
        de: vec![],
        ci: vec![],
        di: vec![],
    };
    assert_eq!(
        qp.solve(&p.problem(), false),
        Err(QpError::NotPositiveDefinite { pivot: 1 })
    );
    p.h[3] = 1.0;
    p.g[1] = f64::NAN;
    assert_eq!(
        qp.solve(&p.problem(), false),
        Err(QpError::NonFinite {
            field: "gradient",
            index: 1
        })
    );
    p.g[1] = 0.0;
    p.ci = vec![1.0; 6];
    p.di = vec![0.0; 3];
    assert!(matches!(
        qp.solve(&p.problem(), false),
        Err(QpError::TooLarge { .. })
    ));
    p.ci = vec![1.0; 3];
    p.di = vec![0.0; 2];
    assert_eq!(
        qp.solve(&p.problem(), false),
        Err(QpError::Dimensions("ineq_matrix"))
    );
    // x₀ + x₁ ≤ −1 and x₀ + x₁ ≥ 1.
    p.ci = vec![1.0, 1.0, -1.0, -1.0];
    p.di = vec![-1.0, -1.0];
    assert!(matches!(
        qp.solve(&p.problem(), false),
        Err(QpError::Infeasible { .. })
    ));
    // Too few iterations allowed.
    let mut tight = QpSolver::new(2, 1, 2).with_max_iterations(0);
    p.di = vec![-1.0, 3.0];
    assert_eq!(tight.solve(&p.problem(), false), Err(QpError::MaxIterations(0)));
    // Dependent equalities.
    let mut qp = QpSolver::new(2, 2, 0);
    p.ce = vec![1.0, 1.0, 2.0, 2.0];
    p.de = vec![1.0, 2.0];
    p.ci.clear();
    p.di.clear();
    assert_eq!(
        qp.solve(&p.problem(), false),
        Err(QpError::DependentEqualities { row: 1 })
    );
}
