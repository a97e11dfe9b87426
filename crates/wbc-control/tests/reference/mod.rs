#![allow(dead_code)]
//! A dense QP in the solver's convention and clarabel's answer to it (the reference the
//! QP tests compare against).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use nalgebra::Matrix6;
use nalgebra::Vector6;
use wbc_control::config::Distribution;
use wbc_control::cwc;
use wbc_control::distribution::REGULARISATION;
use wbc_control::qp::QpProblem;
use wbc_dynamics::spatial::Placement;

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

pub fn clarabel_at(p: &Dense, tol: f64) -> Reference {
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

/// A distribution problem: wrench map, sole placements, `Ḣ*`, gravity wrench.
pub struct Case {
    pub a: [Matrix6<f64>; 2],
    pub soles: [Placement; 2],
    pub hdot: Vector6<f64>,
    pub fg: Vector6<f64>,
}

/// Stage 1 and stage 2 of the distribution, built from the documented formulation.
pub fn dense_problems(c: &Case, cfg: &Distribution, bounds: [[f64; 2]; 2]) -> (Dense, Dense) {
    let b = c.hdot - c.fg;
    let mut h = vec![0.0; 144];
    for i in 0..12 {
        h[i * 12 + i] = if i % 6 < 3 { 1.0 } else { cfg.moment_weight };
    }
    let (mut ce, mut de, mut ci, mut di) = (vec![], vec![], vec![], vec![]);
    for r in 0..6 {
        for foot in 0..2 {
            ce.extend((0..6).map(|k| c.a[foot][(r, k)]));
        }
        de.push(b[r]);
    }
    let mut zero_rows = (vec![], vec![]);
    for foot in 0..2 {
        let [floor, ceiling] = bounds[foot];
        let push = |row: [f64; 6], rhs: f64, ci: &mut Vec<f64>, di: &mut Vec<f64>| {
            let mut full = [0.0; 12];
            full[6 * foot..6 * foot + 6].copy_from_slice(&row);
            ci.extend(full);
            di.push(rhs);
        };
        if ceiling <= 0.0 {
            for k in 0..6 {
                let mut row = [0.0; 6];
                row[k] = 1.0;
                push(row, 0.0, &mut zero_rows.0, &mut zero_rows.1);
            }
            continue;
        }
        for row in cwc::rows_world(
            &c.soles[foot],
            &cfg.support_rectangle(foot),
            cfg.pyramid_friction(),
        ) {
            push(row, 0.0, &mut ci, &mut di);
        }
        let n = c.soles[foot].rotation.column(2);
        push(
            [-n.x, -n.y, -n.z, 0.0, 0.0, 0.0],
            -floor.min(ceiling),
            &mut ci,
            &mut di,
        );
        push([n.x, n.y, n.z, 0.0, 0.0, 0.0], ceiling, &mut ci, &mut di);
    }
    let stage1 = Dense {
        n: 12,
        h: h.clone(),
        g: vec![0.0; 12],
        ce: [ce.clone(), zero_rows.0.clone()].concat(),
        de: [de.clone(), zero_rows.1.clone()].concat(),
        ci: ci.clone(),
        di: di.clone(),
    };
    // Stage 2: ½‖Af − b‖²_Q + ½ε fᵀWf.
    let rho = cfg.residual_angular_weight;
    let q = |r: usize| if r < 3 { 1.0 } else { rho };
    let mut h2 = vec![0.0; 144];
    let mut g2 = vec![0.0; 12];
    for i in 0..12 {
        for j in 0..12 {
            h2[i * 12 + j] = (0..6)
                .map(|r| ce[r * 12 + i] * q(r) * ce[r * 12 + j])
                .sum::<f64>();
        }
        h2[i * 12 + i] += REGULARISATION * h[i * 12 + i];
        g2[i] = -(0..6).map(|r| ce[r * 12 + i] * q(r) * b[r]).sum::<f64>();
    }
    let stage2 = Dense {
        n: 12,
        h: h2,
        g: g2,
        ce: zero_rows.0,
        de: zero_rows.1,
        ci,
        di,
    };
    (stage1, stage2)
}
