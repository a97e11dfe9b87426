//! The contact wrenches `f* = (f_l, f_r)` (at the sole origins, world axes, force first)
//! that realise `Ḣ*` inside each foot's contact wrench cone ([`crate::cwc`]).
//!
//! Stage 1, while `Ḣ*` is feasible: `f*` closest to `f₀ = 0` in the seed's weighted norm,
//!
//! minimise ½ fᵀW f  subject to  A f + f_g = Ḣ*, the cone rows, `f_min ≤ f_z ≤ f_max`,
//!
//! `W = diag(1, 1, 1, w, w, w)` per foot: the seed's weighted minimum norm whenever that
//! one is inside the cones, so nothing changes while the robot stands comfortably.
//!
//! Stage 2, when stage 1 is infeasible: the feasible `f` whose momentum rate is closest to
//! `Ḣ*` in the norm `Q = diag(1, 1, 1, ρ, ρ, ρ)` (ρ = `residual_angular_weight`, small:
//! the linear momentum, i.e. the CoM, before the angular),
//!
//! minimise ½‖A f + f_g − Ḣ*‖²_Q + ½ε fᵀW f  subject to the same rows,
//!
//! ε = [`REGULARISATION`] makes it strictly convex (`AᵀQA` has rank 6 of 12) and picks
//! the small-norm `f` among the minimisers; it raises `½‖r‖²_Q` above its least value by
//! at most `ε · ½f*ᵀWf*` (≈ 1e-4 N² for the iCub's weight: `‖r‖` within a few 10⁻⁵ N of the
//! least), at a condition number of `H` of about 1e10, which the dual method's Cholesky
//! factor and Givens updates carry without loss in the constrained directions. The residual `Ḣ − Ḣ*` is reported. Nothing is clipped after the solve.
//!
//! A foot whose normal-force ceiling is 0 has its wrench fixed to zero by six equality
//! rows (its cone rows are dropped: they would all be active at the apex).
//!
//! **Stage 1 in six variables.** `A = [X_l X_r]` with `X_k = [[I, 0], [D_k, I]]`,
//! `D_k = [p_k − c]×` (wrenches at the sole origins, [`crate::law::wrench_map`]), so the six
//! momentum rows give the right foot's wrench in closed form from the left one's:
//!
//! `f_r = u − T f_l`,  `u = X_r⁻¹ b = (b_f, b_τ − D_r b_f)`,  `T = X_r⁻¹X_l = [[I, 0], [S, I]]`,
//! `S = D_l − D_r = [p_l − p_r]×`,
//!
//! and stage 1 is solved over `x = f_l` alone: `H = W + TᵀWT`, `g = −TᵀWu`, each right-foot
//! row `a · f_r ≤ d` becomes `−(aT) · x ≤ d − a · u`. It is the same strictly convex problem
//! (the same optimum, to rounding), without the six equality rows that the dual method
//! would otherwise add from scratch on every solve, warm or cold, and with 6-long rows:
//! a quarter of the work per iteration. Stage 2 has no momentum rows to eliminate and
//! stays in the twelve wrench components.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use wbc_dynamics::spatial::Placement;

use crate::config::Distribution;
use crate::cwc::{self, CWC_ROWS};
use crate::qp::{QpError, QpProblem, QpSolver};

/// ε of stage 2, relative to the unit weight of the forces.
pub const REGULARISATION: f64 = 1e-9;

/// Both feet's wrenches (stage 2).
const NV: usize = 12;
/// The left foot's wrench (stage 1).
const NL: usize = 6;
/// Inequality rows per foot: the cone, the floor, the ceiling.
const ROWS_PER_FOOT: usize = CWC_ROWS + 2;
const FLOOR_ROW: usize = CWC_ROWS;
const CEILING_ROW: usize = CWC_ROWS + 1;
/// Six zero rows per unloaded foot.
const MAX_EQ: usize = 12;
const MAX_IN: usize = 2 * ROWS_PER_FOOT;

/// What the QP tells about a tick's `f*`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DistributionStatus {
    /// `f*`, left then right, at the sole origins, world axes.
    pub wrenches: [Vector6<f64>; 2],
    /// `Ḣ − Ḣ* = A f* + f_g − Ḣ*` (rounding only while `Ḣ*` is feasible).
    pub residual: Vector6<f64>,
    /// Whether `Ḣ*` was infeasible (stage 2 ran).
    pub infeasible: bool,
    /// Per foot: normal force at its floor.
    pub at_floor: [bool; 2],
    /// Per foot: normal force at its ceiling (or the wrench fixed to zero).
    pub at_ceiling: [bool; 2],
    /// Per foot: the CoP on an edge of the support rectangle.
    pub cop_at_edge: [bool; 2],
    /// Per foot: a friction row (tangential or yaw) active.
    pub friction_active: [bool; 2],
    /// QP iterations of the tick (both stages).
    pub iterations: usize,
}

/// Why the distribution produced no wrenches.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DistributionError {
    #[error("momentum-rate QP (stage {stage}): {error}")]
    Qp { stage: u8, error: QpError },
    #[error("normal-force bounds of foot {foot} are not finite numbers with a ceiling ≥ 0")]
    Bounds { foot: usize },
    #[error("wrench map of foot {foot} is not [[I, 0], [D, I]] (wrenches at the sole origins, world axes)")]
    WrenchMap { foot: usize },
}

/// The two-stage QP and its memory, built once.
pub struct ContactDistribution {
    stage: [QpSolver; 2],
    /// Stage 1 over the left foot's wrench: `H`, `g`, zero rows of unloaded feet, the
    /// rows of both feet (row-major, 6 columns).
    h1: [f64; NL * NL],
    g1: [f64; NL],
    ce1: [f64; MAX_EQ * NL],
    de1: [f64; MAX_EQ],
    ci1: [f64; MAX_IN * NL],
    di1: [f64; MAX_IN],
    /// Stage 2 over both wrenches (12 columns).
    h2: [f64; NV * NV],
    g2: [f64; NV],
    ce2: [f64; MAX_EQ * NV],
    de2: [f64; MAX_EQ],
    ci2: [f64; MAX_IN * NV],
    di2: [f64; MAX_IN],
    /// This tick's inequality rows of each foot on its own wrench, and their bounds.
    rows: [[[f64; 6]; ROWS_PER_FOOT]; 2],
    rhs: [[f64; ROWS_PER_FOOT]; 2],
    /// The elimination of this tick: `f_r = u − T f_l`, `T = [[I, 0], [S, I]]`.
    u: Vector6<f64>,
    s: Matrix3<f64>,
    /// Foot and row-within-foot of each inequality row of the last problem.
    kind: [(usize, usize); MAX_IN],
    bounds: [[f64; 2]; 2],
    /// The cone rows of each sole on a wrench at its origin in the sole frame (constant;
    /// the right sole's rectangle mirrors the left's).
    sole_rows: [[[f64; 6]; CWC_ROWS]; 2],
    mu: f64,
    moment_weight: f64,
    angular_weight: f64,
    status: DistributionStatus,
}

impl ContactDistribution {
    pub fn new(cfg: &Distribution) -> Self {
        Self {
            stage: [
                QpSolver::new(NL, MAX_EQ, MAX_IN),
                QpSolver::new(NV, MAX_EQ, MAX_IN),
            ],
            h1: [0.0; NL * NL],
            g1: [0.0; NL],
            ce1: [0.0; MAX_EQ * NL],
            de1: [0.0; MAX_EQ],
            ci1: [0.0; MAX_IN * NL],
            di1: [0.0; MAX_IN],
            h2: [0.0; NV * NV],
            g2: [0.0; NV],
            ce2: [0.0; MAX_EQ * NV],
            de2: [0.0; MAX_EQ],
            ci2: [0.0; MAX_IN * NV],
            di2: [0.0; MAX_IN],
            rows: [[[0.0; 6]; ROWS_PER_FOOT]; 2],
            rhs: [[0.0; ROWS_PER_FOOT]; 2],
            u: Vector6::zeros(),
            s: Matrix3::zeros(),
            kind: [(0, 0); MAX_IN],
            bounds: [[cfg.min_normal_force, cfg.max_normal_force]; 2],
            sole_rows: [0, 1]
                .map(|foot| cwc::rows_at_sole(&cfg.support_rectangle(foot), cfg.pyramid_friction())),
            mu: cfg.pyramid_friction(),
            moment_weight: cfg.moment_weight,
            angular_weight: cfg.residual_angular_weight,
            status: DistributionStatus::default(),
        }
    }

    /// Floor and ceiling of `foot`'s normal force from now on, N (0 left, 1 right). The
    /// floor in force is `min(floor, ceiling)`; a ceiling of 0 makes the wrench zero.
    pub fn set_normal_force_bounds(
        &mut self,
        foot: usize,
        floor: f64,
        ceiling: f64,
    ) -> Result<(), DistributionError> {
        if foot > 1 || !floor.is_finite() || !(ceiling.is_finite() && ceiling >= 0.0) {
            return Err(DistributionError::Bounds { foot });
        }
        self.bounds[foot] = [floor, ceiling];
        Ok(())
    }

    /// Floor and ceiling of each foot, N.
    pub fn normal_force_bounds(&self) -> [[f64; 2]; 2] {
        self.bounds
    }

    /// The μ of the pyramid enforced.
    pub fn pyramid_friction(&self) -> f64 {
        self.mu
    }

    pub fn status(&self) -> &DistributionStatus {
        &self.status
    }

    /// Distributes `Ḣ*` with the wrench map `a` (`Ḣ = A f + f_g`, each block
    /// `[[I, 0], [[p_k − c]×, I]]` as [`crate::law::wrench_map`] makes it) over feet at
    /// `soles`. Warm-started from the previous tick's active sets.
    pub fn solve(
        &mut self,
        a: &[Matrix6<f64>; 2],
        soles: &[Placement; 2],
        momentum_rate: &Vector6<f64>,
        gravity_wrench: &Vector6<f64>,
    ) -> Result<&DistributionStatus, DistributionError> {
        let b = momentum_rate - gravity_wrench;
        for (foot, x) in a.iter().enumerate() {
            if !is_wrench_map_block(x) {
                return Err(DistributionError::WrenchMap { foot });
            }
        }
        self.build_foot_rows(soles);
        let (me, mi) = self.build_stage1(a, &b);
        let mut iterations = 0;
        let p1 = QpProblem {
            hessian: &self.h1,
            gradient: &self.g1,
            eq_matrix: &self.ce1[..me * NL],
            eq_rhs: &self.de1[..me],
            ineq_matrix: &self.ci1[..mi * NL],
            ineq_rhs: &self.di1[..mi],
        };
        let infeasible = match self.stage[0].solve(&p1, true) {
            Ok(s) => {
                iterations += s.iterations;
                false
            }
            Err(QpError::Infeasible { .. }) => true,
            Err(error) => return Err(DistributionError::Qp { stage: 1, error }),
        };
        let mut wrenches = [Vector6::zeros(); 2];
        let k = if infeasible {
            let (me, mi) = self.build_stage2(a, &b);
            let p2 = QpProblem {
                hessian: &self.h2,
                gradient: &self.g2,
                eq_matrix: &self.ce2[..me * NV],
                eq_rhs: &self.de2[..me],
                ineq_matrix: &self.ci2[..mi * NV],
                ineq_rhs: &self.di2[..mi],
            };
            let s = self.stage[1]
                .solve(&p2, true)
                .map_err(|error| DistributionError::Qp { stage: 2, error })?;
            iterations += s.iterations;
            let x = self.stage[1].solution();
            for foot in 0..2 {
                wrenches[foot] = Vector6::from_column_slice(&x[6 * foot..6 * foot + 6]);
            }
            1
        } else {
            let x = Vector6::from_column_slice(self.stage[0].solution());
            wrenches[0] = x;
            wrenches[1] = self.u - self.times_t(&x);
            0
        };
        let st = &mut self.status;
        *st = DistributionStatus {
            infeasible,
            iterations,
            ..DistributionStatus::default()
        };
        for foot in 0..2 {
            st.at_ceiling[foot] = self.bounds[foot][1] <= 0.0;
            // An unloaded foot's equality rows f = 0 hold to rounding (1e-11 N): give
            // their exact value.
            if !st.at_ceiling[foot] {
                st.wrenches[foot] = wrenches[foot];
            }
        }
        st.residual = a[0] * st.wrenches[0] + a[1] * st.wrenches[1] - b;
        for &row in self.stage[k].active_inequalities() {
            let (foot, r) = self.kind[row];
            match r {
                FLOOR_ROW => st.at_floor[foot] = true,
                CEILING_ROW => st.at_ceiling[foot] = true,
                r if cwc::rows::CENTER_OF_PRESSURE.contains(&r) => st.cop_at_edge[foot] = true,
                _ => st.friction_active[foot] = true,
            }
        }
        Ok(&self.status)
    }

    /// The cone, floor and ceiling rows of each foot on its own wrench, `a · f_k ≤ d`.
    fn build_foot_rows(&mut self, soles: &[Placement; 2]) {
        for foot in 0..2 {
            let [floor, ceiling] = self.bounds[foot];
            if ceiling <= 0.0 {
                continue;
            }
            let rows = &mut self.rows[foot];
            cwc::rotate_rows(
                &self.sole_rows[foot],
                &soles[foot].rotation,
                &mut rows[..CWC_ROWS],
            );
            self.rhs[foot][..CWC_ROWS].fill(0.0);
            let n = soles[foot].rotation.column(2);
            rows[FLOOR_ROW] = [-n.x, -n.y, -n.z, 0.0, 0.0, 0.0];
            rows[CEILING_ROW] = [n.x, n.y, n.z, 0.0, 0.0, 0.0];
            self.rhs[foot][FLOOR_ROW] = -floor.min(ceiling);
            self.rhs[foot][CEILING_ROW] = ceiling;
        }
    }

    /// `T x` for `T = [[I, 0], [S, I]]`.
    fn times_t(&self, x: &Vector6<f64>) -> Vector6<f64> {
        let (xf, xt) = (x.fixed_rows::<3>(0), x.fixed_rows::<3>(3));
        let t = self.s * xf + xt;
        Vector6::new(xf.x, xf.y, xf.z, t.x, t.y, t.z)
    }

    /// Stage 1 over `x = f_l` (module docs): `H = W + TᵀWT`, `g = −TᵀWu`, the zero rows
    /// of unloaded feet as equalities (`x = 0`; `T x = u`), every loaded foot's rows.
    /// Returns the row counts.
    fn build_stage1(&mut self, a: &[Matrix6<f64>; 2], b: &Vector6<f64>) -> (usize, usize) {
        let dl: Matrix3<f64> = a[0].fixed_view::<3, 3>(3, 0).into_owned();
        let dr: Matrix3<f64> = a[1].fixed_view::<3, 3>(3, 0).into_owned();
        let s = dl - dr;
        let bf = b.fixed_rows::<3>(0).into_owned();
        let ut = b.fixed_rows::<3>(3) - dr * bf;
        self.s = s;
        self.u = Vector6::new(bf.x, bf.y, bf.z, ut.x, ut.y, ut.z);
        let w = self.moment_weight;
        // H = [[2I + w SᵀS, w Sᵀ], [w S, 2w I]].
        let sts = s.transpose() * s;
        for r in 0..3 {
            for c in 0..3 {
                let diag = if r == c { 2.0 } else { 0.0 };
                self.h1[r * NL + c] = diag + w * sts[(r, c)];
                self.h1[r * NL + 3 + c] = w * s[(c, r)];
                self.h1[(3 + r) * NL + c] = w * s[(r, c)];
                self.h1[(3 + r) * NL + 3 + c] = diag * w;
            }
        }
        // g = −[u_f + w Sᵀu_τ; w u_τ].
        let gf = bf + w * s.tr_mul(&ut);
        for r in 0..3 {
            self.g1[r] = -gf[r];
            self.g1[3 + r] = -w * ut[r];
        }
        let (mut me, mut mi) = (0, 0);
        for foot in 0..2 {
            if self.bounds[foot][1] <= 0.0 {
                for r in 0..6 {
                    let row = &mut self.ce1[me * NL..(me + 1) * NL];
                    row.fill(0.0);
                    if foot == 0 {
                        // x = 0.
                        row[r] = 1.0;
                        self.de1[me] = 0.0;
                    } else {
                        // T x = u.
                        row[r] = 1.0;
                        if r >= 3 {
                            row[..3].copy_from_slice(s.row(r - 3).transpose().as_slice());
                        }
                        self.de1[me] = self.u[r];
                    }
                    me += 1;
                }
                continue;
            }
            for k in 0..ROWS_PER_FOOT {
                let row = &self.rows[foot][k];
                let out = &mut self.ci1[mi * NL..(mi + 1) * NL];
                if foot == 0 {
                    out.copy_from_slice(row);
                    self.di1[mi] = self.rhs[0][k];
                } else {
                    // a T = (a_f + Sᵀa_τ, a_τ); a · f_r = a · u − (a T) · x.
                    let af = Vector3::new(row[0], row[1], row[2]);
                    let at = Vector3::new(row[3], row[4], row[5]);
                    let atf = af + s.tr_mul(&at);
                    out.copy_from_slice(&[-atf.x, -atf.y, -atf.z, -at.x, -at.y, -at.z]);
                    let au: f64 = row.iter().zip(self.u.iter()).map(|(p, q)| p * q).sum();
                    self.di1[mi] = self.rhs[1][k] - au;
                }
                self.kind[mi] = (foot, k);
                mi += 1;
            }
        }
        (me, mi)
    }

    /// Stage 2 over both wrenches: `H₂ = AᵀQA + εW`, `g₂ = −AᵀQb`, the zero rows of
    /// unloaded feet (equalities) and the loaded feet's rows, in the order of stage 1.
    fn build_stage2(&mut self, a: &[Matrix6<f64>; 2], b: &Vector6<f64>) -> (usize, usize) {
        let rho = self.angular_weight;
        let q = |r: usize| if r < 3 { 1.0 } else { rho };
        let col = |c: usize, r: usize| a[c / 6][(r, c % 6)];
        for i in 0..NV {
            for j in 0..NV {
                let s: f64 = (0..6).map(|r| col(i, r) * q(r) * col(j, r)).sum();
                self.h2[i * NV + j] = s;
            }
            let w = if i % 6 < 3 { 1.0 } else { self.moment_weight };
            self.h2[i * NV + i] += REGULARISATION * w;
            self.g2[i] = -(0..6).map(|r| col(i, r) * q(r) * b[r]).sum::<f64>();
        }
        let (mut me, mut mi) = (0, 0);
        for foot in 0..2 {
            if self.bounds[foot][1] <= 0.0 {
                for r in 0..6 {
                    let row = &mut self.ce2[me * NV..(me + 1) * NV];
                    row.fill(0.0);
                    row[6 * foot + r] = 1.0;
                    self.de2[me] = 0.0;
                    me += 1;
                }
                continue;
            }
            for k in 0..ROWS_PER_FOOT {
                let out = &mut self.ci2[mi * NV..(mi + 1) * NV];
                out.fill(0.0);
                out[6 * foot..6 * foot + 6].copy_from_slice(&self.rows[foot][k]);
                self.di2[mi] = self.rhs[foot][k];
                mi += 1;
            }
        }
        (me, mi)
    }

    /// Forgets the warm starts (after a restart of the law).
    pub fn reset(&mut self) {
        for s in &mut self.stage {
            s.reset_warm_start();
        }
    }
}

/// `[[I, 0], [D, I]]`: what the elimination of stage 1 relies on (exact: the wrench map
/// writes these entries as constants).
fn is_wrench_map_block(x: &Matrix6<f64>) -> bool {
    let i = Matrix3::identity();
    x.fixed_view::<3, 3>(0, 0) == i
        && x.fixed_view::<3, 3>(3, 3) == i
        && x.fixed_view::<3, 3>(0, 3).iter().all(|v| *v == 0.0)
        && x.fixed_view::<3, 3>(3, 0).iter().all(|v| v.is_finite())
}
