#![allow(dead_code)]
//! A dense QP in the solver's convention and clarabel's answer to it (the reference the
//! QP tests compare against).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use wbc_control::qp::QpProblem;

/// minimise ½xᵀHx + gᵀx subject to C_e x = d_e, C_i x ≤ d_i (row-major matrices).
#[derive(Debug, Clone)]
pub struct Dense {
    pub n: usize,
    pub h: Vec<f64>,
    pub g: Vec<f64>,
    pub ce: Vec<f64>,
    pub de: Vec<f64>,
    pub ci: Vec<f64>,
    pub di: Vec<f64>,
}

impl Dense {
    /// `½xᵀHx + gᵀx`.
    pub fn objective(&self, x: &[f64]) -> f64 {
        let n = self.n;
        (0..n)
            .map(|i| x[i] * (0.5 * (0..n).map(|k| self.h[i * n + k] * x[k]).sum::<f64>() + self.g[i]))
            .sum()
    }

    pub fn problem(&self) -> QpProblem<'_> {
        QpProblem {
            hessian: &self.h,
            gradient: &self.g,
            eq_matrix: &self.ce,
            eq_rhs: &self.de,
            ineq_matrix: &self.ci,
            ineq_rhs: &self.di,
        }
    }
}

#[derive(Debug)]
pub enum Reference {
    Solved { x: Vec<f64>, objective: f64 },
    PrimalInfeasible,
    Other(SolverStatus),
}

/// Column-compressed copy of a row-major `rows × cols` matrix (upper triangle only if
/// `upper`).
fn csc(a: &[f64], rows: usize, cols: usize, upper: bool) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], vec![], vec![]);
    for c in 0..cols {
        for r in 0..rows {
            let v = a[r * cols + c];
            if v != 0.0 && (!upper || r <= c) {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// Clarabel with tight tolerances: `C x + s = d`, `s` in the zero cone for the equalities
/// and the non-negative one for the inequalities.
pub fn clarabel_solve(p: &Dense) -> Reference {
    // The tightest tolerance first; clarabel sometimes stalls there (InsufficientProgress)
    // and then gets a slightly looser one.
    let mut last = Reference::Other(SolverStatus::Unsolved);
    for tol in [1e-12, 1e-11, 1e-10] {
        last = clarabel_at(p, tol);
        if !matches!(last, Reference::Other(_)) {
            break;
        }
    }
    last
}

fn clarabel_at(p: &Dense, tol: f64) -> Reference {
    let n = p.n;
    let (me, mi) = (p.de.len(), p.di.len());
    let hp = csc(&p.h, n, n, true);
    let mut a = p.ce.clone();
    a.extend_from_slice(&p.ci);
    let mut b = p.de.clone();
    b.extend_from_slice(&p.di);
    let am = csc(&a, me + mi, n, false);
    let mut cones = vec![];
    if me > 0 {
        cones.push(ZeroConeT(me));
    }
    if mi > 0 {
        cones.push(NonnegativeConeT(mi));
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_ktratio(tol * 100.0)
        .max_iter(200)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&hp, &p.g, &am, &b, &cones, settings).unwrap();
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Reference::Solved {
            x: solver.solution.x.clone(),
            objective: solver.solution.obj_val,
        },
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => Reference::PrimalInfeasible,
        s => Reference::Other(s),
    }
}
