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

use nalgebra::{Matrix6, Vector6};
use wbc_dynamics::spatial::Placement;

use crate::config::Distribution;
use crate::cwc::{self, SupportRectangle, CWC_ROWS};
use crate::qp::{QpError, QpProblem, QpSolver};

/// ε of stage 2, relative to the unit weight of the forces.
pub const REGULARISATION: f64 = 1e-9;

const NV: usize = 12;
/// Inequality rows per foot: the cone, the floor, the ceiling.
const ROWS_PER_FOOT: usize = CWC_ROWS + 2;
const FLOOR_ROW: usize = CWC_ROWS;
const CEILING_ROW: usize = CWC_ROWS + 1;
const MAX_EQ: usize = 18;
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
}

/// The two-stage QP and its memory, built once.
pub struct ContactDistribution {
    stage: [QpSolver; 2],
    h: [[f64; NV * NV]; 2],
    /// Gradients of the stages (stage 1's is `−Wf₀ = 0`).
    g: [[f64; NV]; 2],
    ce: [f64; MAX_EQ * NV],
    de: [f64; MAX_EQ],
    ci: [f64; MAX_IN * NV],
    di: [f64; MAX_IN],
    /// Foot and row-within-foot of each inequality row of the last problem.
    kind: [(usize, usize); MAX_IN],
    bounds: [[f64; 2]; 2],
    /// Each sole's support rectangle (the right one mirrors the left's).
    rect: [SupportRectangle; 2],
    mu: f64,
    moment_weight: f64,
    angular_weight: f64,
    status: DistributionStatus,
}

impl ContactDistribution {
    pub fn new(cfg: &Distribution) -> Self {
        let mut h1 = [0.0; NV * NV];
        for i in 0..NV {
            h1[i * NV + i] = if i % 6 < 3 { 1.0 } else { cfg.moment_weight };
        }
        Self {
            stage: [
                QpSolver::new(NV, MAX_EQ, MAX_IN),
                QpSolver::new(NV, MAX_EQ, MAX_IN),
            ],
            h: [h1, [0.0; NV * NV]],
            g: [[0.0; NV]; 2],
            ce: [0.0; MAX_EQ * NV],
            de: [0.0; MAX_EQ],
            ci: [0.0; MAX_IN * NV],
            di: [0.0; MAX_IN],
            kind: [(0, 0); MAX_IN],
            bounds: [[cfg.min_normal_force, cfg.max_normal_force]; 2],
            rect: [0, 1].map(|foot| cfg.support_rectangle(foot)),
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

    /// Distributes `Ḣ*` with the wrench map `a` (`Ḣ = A f + f_g`) over feet at `soles`.
    /// Warm-started from the previous tick's active sets.
    pub fn solve(
        &mut self,
        a: &[Matrix6<f64>; 2],
        soles: &[Placement; 2],
        momentum_rate: &Vector6<f64>,
        gravity_wrench: &Vector6<f64>,
    ) -> Result<&DistributionStatus, DistributionError> {
        let b = momentum_rate - gravity_wrench;
        let (me, mi) = self.build_rows(a, soles, &b);
        let mut iterations = 0;
        let p1 = QpProblem {
            hessian: &self.h[0],
            gradient: &self.g[0],
            eq_matrix: &self.ce[..me * NV],
            eq_rhs: &self.de[..me],
            ineq_matrix: &self.ci[..mi * NV],
            ineq_rhs: &self.di[..mi],
        };
        let infeasible = match self.stage[0].solve(&p1, true) {
            Ok(s) => {
                iterations += s.iterations;
                false
            }
            Err(QpError::Infeasible { .. }) => true,
            Err(error) => return Err(DistributionError::Qp { stage: 1, error }),
        };
        let k = if infeasible {
            self.build_stage2(a, &b);
            // The momentum rows leave the equalities; the zero-foot rows stay.
            let p2 = QpProblem {
                hessian: &self.h[1],
                gradient: &self.g[1],
                eq_matrix: &self.ce[6 * NV..me * NV],
                eq_rhs: &self.de[6..me],
                ineq_matrix: &self.ci[..mi * NV],
                ineq_rhs: &self.di[..mi],
            };
            let s = self.stage[1]
                .solve(&p2, true)
                .map_err(|error| DistributionError::Qp { stage: 2, error })?;
            iterations += s.iterations;
            1
        } else {
            0
        };
        let x = self.stage[k].solution();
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
                st.wrenches[foot] = Vector6::from_column_slice(&x[6 * foot..6 * foot + 6]);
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

    /// Stage-1 rows: `A f = b` and the zero rows of unloaded feet (equalities), the cone,
    /// floor and ceiling rows of the others. Returns the row counts.
    fn build_rows(
        &mut self,
        a: &[Matrix6<f64>; 2],
        soles: &[Placement; 2],
        b: &Vector6<f64>,
    ) -> (usize, usize) {
        self.ce.fill(0.0);
        for r in 0..6 {
            for foot in 0..2 {
                for c in 0..6 {
                    self.ce[r * NV + 6 * foot + c] = a[foot][(r, c)];
                }
            }
            self.de[r] = b[r];
        }
        let (mut me, mut mi) = (6, 0);
        for foot in 0..2 {
            let [floor, ceiling] = self.bounds[foot];
            if ceiling <= 0.0 {
                for c in 0..6 {
                    self.ce[me * NV + 6 * foot + c] = 1.0;
                    self.de[me] = 0.0;
                    me += 1;
                }
                continue;
            }
            let cone = cwc::rows_world(&soles[foot], &self.rect[foot], self.mu);
            let normal = soles[foot].rotation.column(2);
            for (k, row) in cone.iter().enumerate() {
                self.set_in_row(mi, foot, k, row, 0.0);
                mi += 1;
            }
            let up = [normal.x, normal.y, normal.z, 0.0, 0.0, 0.0];
            let down = up.map(|v| -v);
            self.set_in_row(mi, foot, FLOOR_ROW, &down, -floor.min(ceiling));
            self.set_in_row(mi + 1, foot, CEILING_ROW, &up, ceiling);
            mi += 2;
        }
        (me, mi)
    }

    fn set_in_row(&mut self, i: usize, foot: usize, kind: usize, row: &[f64; 6], rhs: f64) {
        let out = &mut self.ci[i * NV..(i + 1) * NV];
        out.fill(0.0);
        out[6 * foot..6 * foot + 6].copy_from_slice(row);
        self.di[i] = rhs;
        self.kind[i] = (foot, kind);
    }

    /// `H₂ = AᵀQA + εW`, `g₂ = −AᵀQb` (the rows of `A` are `ce`'s first six).
    fn build_stage2(&mut self, a: &[Matrix6<f64>; 2], b: &Vector6<f64>) {
        let rho = self.angular_weight;
        let q = |r: usize| if r < 3 { 1.0 } else { rho };
        let col = |c: usize, r: usize| a[c / 6][(r, c % 6)];
        for i in 0..NV {
            for j in 0..NV {
                let s: f64 = (0..6).map(|r| col(i, r) * q(r) * col(j, r)).sum();
                self.h[1][i * NV + j] = s;
            }
            let w = if i % 6 < 3 { 1.0 } else { self.moment_weight };
            self.h[1][i * NV + i] += REGULARISATION * w;
            self.g[1][i] = -(0..6).map(|r| col(i, r) * q(r) * b[r]).sum::<f64>();
        }
    }

    /// Forgets the warm starts (after a restart of the law).
    pub fn reset(&mut self) {
        for s in &mut self.stage {
            s.reset_warm_start();
        }
    }
}
