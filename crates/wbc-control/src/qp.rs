//! A small dense strictly convex QP solver: Goldfarb and Idnani's dual active-set method
//! ("A numerically stable dual method for solving strictly convex quadratic programs",
//! Math. Programming 27, 1983), the method of quadprog and of eiquadprog (which TSID uses).
//!
//! minimise ½ xᵀH x + gᵀx  subject to  C_e x = d_e,  C_i x ≤ d_i,
//!
//! with `H` symmetric positive definite. The method starts at the unconstrained minimum
//! `−H⁻¹g` and adds violated constraints one at a time, dropping those whose multiplier
//! would turn negative, so every iterate is optimal for the constraints it holds: the
//! first one found satisfied is the optimum, and a violated constraint that no step can
//! reach proves the problem infeasible. It keeps `J = L⁻ᵀQ` and the upper triangle `R` of
//! the QR factors of the active normals in the `H⁻¹` metric (`H = LLᵀ`), updated by Givens
//! rotations.
//!
//! Sizes are fixed at construction: [`QpSolver::solve`] allocates nothing. A warm start
//! takes the previous solve's active inequalities as equalities first; if that set is
//! dependent or its multipliers are not all non-negative (not a dual-feasible start) the
//! solve starts cold instead. A solve that proves the problem infeasible keeps the active
//! set it had reached (dual feasible, like any iterate) for the next warm start: a
//! controller whose `Ḣ*` stays beyond the cones for a few ticks proves it again in a
//! step or two instead of from scratch.

/// Why a solve returned no point. A solve never returns a non-finite point.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum QpError {
    #[error("problem of {n} variables, {eq} equality and {ineq} inequality rows exceeds the solver's {n_max}, {eq_max}, {ineq_max}")]
    TooLarge {
        n: usize,
        eq: usize,
        ineq: usize,
        n_max: usize,
        eq_max: usize,
        ineq_max: usize,
    },
    #[error("`{0}` has the wrong length for the problem's sizes")]
    Dimensions(&'static str),
    #[error("`{field}` entry {index} is not finite")]
    NonFinite { field: &'static str, index: usize },
    #[error("the Hessian is not positive definite (pivot {pivot} of its Cholesky factor)")]
    NotPositiveDefinite { pivot: usize },
    #[error("equality row {row} depends on the rows before it")]
    DependentEqualities { row: usize },
    #[error("the constraints are infeasible (inequality row {row} cannot be satisfied)")]
    Infeasible { row: usize },
    #[error("no optimum after {0} iterations")]
    MaxIterations(usize),
    #[error("inequality row {row} is numerically dependent on the active set")]
    Degenerate { row: usize },
}

/// One problem, every matrix row-major. `eq_rhs.len()` and `ineq_rhs.len()` give the
/// row counts.
#[derive(Debug, Clone, Copy)]
pub struct QpProblem<'a> {
    /// `H`, n × n, symmetric positive definite (both triangles are read: the lower one).
    pub hessian: &'a [f64],
    /// `g`, n.
    pub gradient: &'a [f64],
    /// `C_e`, m_e × n.
    pub eq_matrix: &'a [f64],
    /// `d_e`, m_e.
    pub eq_rhs: &'a [f64],
    /// `C_i`, m_i × n.
    pub ineq_matrix: &'a [f64],
    /// `d_i`, m_i.
    pub ineq_rhs: &'a [f64],
}

impl QpProblem<'_> {
    fn n(&self) -> usize {
        self.gradient.len()
    }
}

/// What a successful solve reports (the point itself is [`QpSolver::solution`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSummary {
    /// `½ xᵀHx + gᵀx` at the optimum.
    pub objective: f64,
    /// Constraint additions and removals.
    pub iterations: usize,
    /// Whether the previous active set was a valid start (false: started cold).
    pub warm_started: bool,
}

/// The solver and all its memory.
pub struct QpSolver {
    n_max: usize,
    eq_max: usize,
    ineq_max: usize,
    max_iterations: usize,
    l: Vec<f64>,
    /// `J` by columns: `jt[c n + i] = J[i, c]`, so that the Givens rotations (on column
    /// pairs) and `d = Jᵀn` run over contiguous memory.
    jt: Vec<f64>,
    r: Vec<f64>,
    x0: Vec<f64>,
    x: Vec<f64>,
    np: Vec<f64>,
    d: Vec<f64>,
    z: Vec<f64>,
    rv: Vec<f64>,
    /// Multipliers by active position; position `iq` holds the candidate's.
    u: Vec<f64>,
    /// Constraint index by active position: `k < m_e` equality k, else inequality `k − m_e`.
    active: Vec<usize>,
    iq: usize,
    r_norm: f64,
    in_active: Vec<bool>,
    warm: Vec<usize>,
    warm_len: usize,
    multipliers: Vec<f64>,
    /// Sizes of the last problem.
    n: usize,
    m: usize,
}

/// A violation below `FEAS_TOL · (1 + ‖C_i‖‖x‖∞ + |d_i|)` counts as satisfied.
const FEAS_TOL: f64 = 1e-11;
/// A candidate normal whose part outside the active span is below this fraction of its
/// norm (in the `H⁻¹` metric) is taken as dependent on the active set.
const DEP_TOL: f64 = 1e-11;

impl QpSolver {
    /// A solver for up to `n_max` variables, `eq_max` equality and `ineq_max` inequality
    /// rows. All allocation happens here.
    pub fn new(n_max: usize, eq_max: usize, ineq_max: usize) -> Self {
        let nn = n_max * n_max;
        Self {
            n_max,
            eq_max,
            ineq_max,
            max_iterations: 4 * (n_max + eq_max + ineq_max) + 20,
            l: vec![0.0; nn],
            jt: vec![0.0; nn],
            r: vec![0.0; nn],
            x0: vec![0.0; n_max],
            x: vec![0.0; n_max],
            np: vec![0.0; n_max],
            d: vec![0.0; n_max],
            z: vec![0.0; n_max],
            rv: vec![0.0; n_max],
            u: vec![0.0; n_max + 1],
            active: vec![0; n_max + 1],
            iq: 0,
            r_norm: 1.0,
            in_active: vec![false; ineq_max],
            warm: vec![0; n_max],
            warm_len: 0,
            multipliers: vec![0.0; eq_max + ineq_max],
            n: 0,
            m: 0,
        }
    }

    /// Sets the iteration bound (additions plus removals of constraints).
    pub fn with_max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations;
        self
    }

    /// Forgets the active set, so that the next warm solve starts cold.
    pub fn reset_warm_start(&mut self) {
        self.warm_len = 0;
    }

    /// The optimum of the last successful solve.
    pub fn solution(&self) -> &[f64] {
        &self.x[..self.n]
    }

    /// Inequality rows active at the last optimum (ascending order not guaranteed).
    pub fn active_inequalities(&self) -> &[usize] {
        &self.warm[..self.warm_len]
    }

    /// Multipliers of the last optimum: the m_e equality ones (sign free), then the m_i
    /// inequality ones (≥ 0, zero for inactive rows), with the Lagrangian
    /// `½xᵀHx + gᵀx + λ_eᵀ(C_e x − d_e) + λ_iᵀ(C_i x − d_i)`.
    pub fn multipliers(&self) -> &[f64] {
        &self.multipliers[..self.m]
    }

    /// Solves `p`, from the previous active set if `warm`.
    pub fn solve(&mut self, p: &QpProblem, warm: bool) -> Result<QpSummary, QpError> {
        self.check(p)?;
        // The contact distribution's sizes (6 variables in stage 1, 12 in stage 2) get
        // copies of the method compiled for them: every loop then has a known length
        // and is unrolled, which halves a solve's instructions at these sizes.
        match p.n() {
            6 => self.solve_sized::<6>(p, warm),
            12 => self.solve_sized::<12>(p, warm),
            _ => self.solve_sized::<0>(p, warm),
        }
    }

    /// [`Self::solve`] after the checks, for `N` variables (`N = 0`: any number).
    fn solve_sized<const N: usize>(&mut self, p: &QpProblem, warm: bool) -> Result<QpSummary, QpError> {
        let (n, me, mi) = (dim::<N>(p), p.eq_rhs.len(), p.ineq_rhs.len());
        self.n = n;
        self.m = me + mi;
        self.factor::<N>(p)?;
        let mut iterations = 0;
        let mut warm_started = false;
        if warm && self.warm_len > 0 && self.warm.iter().take(self.warm_len).all(|&k| k < mi) {
            warm_started = self.run::<N>(p, true, &mut iterations).is_ok();
        }
        if !warm_started {
            self.run::<N>(p, false, &mut iterations).map_err(dependent)?;
        }
        let result = self.main_loop::<N>(p, &mut iterations);
        let result = match result {
            Err(QpError::MaxIterations(_) | QpError::Degenerate { .. }) if warm_started => {
                warm_started = false;
                self.run::<N>(p, false, &mut iterations).map_err(dependent)?;
                self.main_loop::<N>(p, &mut iterations)
            }
            other => other,
        };
        if let Err(e) = result {
            self.warm_len = 0;
            if matches!(e, QpError::Infeasible { .. }) {
                self.keep_active_inequalities(me);
            }
            return Err(e);
        }
        if let Some(index) = self.x[..n].iter().position(|v| !v.is_finite()) {
            self.warm_len = 0;
            return Err(QpError::NonFinite {
                field: "solution",
                index,
            });
        }
        // Keep the active inequalities for the next warm start, and the multipliers.
        self.multipliers[..me + mi].fill(0.0);
        for pos in 0..self.iq {
            let k = self.active[pos];
            // Internally n_kᵀx ≥ b_k with n = C_e rows for equalities, −C_i rows else.
            self.multipliers[k] = if k < me { -self.u[pos] } else { self.u[pos] };
        }
        self.keep_active_inequalities(me);
        let mut objective = 0.0;
        for i in 0..n {
            let hx: f64 = (0..n).map(|k| p.hessian[i * n + k] * self.x[k]).sum();
            objective += self.x[i] * (0.5 * hx + p.gradient[i]);
        }
        Ok(QpSummary {
            objective,
            iterations,
            warm_started,
        })
    }

    /// The active inequalities become the next warm start.
    fn keep_active_inequalities(&mut self, me: usize) {
        self.warm_len = 0;
        for pos in 0..self.iq {
            let k = self.active[pos];
            if k >= me {
                self.warm[self.warm_len] = k - me;
                self.warm_len += 1;
            }
        }
    }

    fn check(&self, p: &QpProblem) -> Result<(), QpError> {
        let (n, me, mi) = (p.n(), p.eq_rhs.len(), p.ineq_rhs.len());
        if n > self.n_max || me > self.eq_max || mi > self.ineq_max {
            return Err(QpError::TooLarge {
                n,
                eq: me,
                ineq: mi,
                n_max: self.n_max,
                eq_max: self.eq_max,
                ineq_max: self.ineq_max,
            });
        }
        let fields: [(&'static str, &[f64], usize); 6] = [
            ("hessian", p.hessian, n * n),
            ("gradient", p.gradient, n),
            ("eq_matrix", p.eq_matrix, me * n),
            ("eq_rhs", p.eq_rhs, me),
            ("ineq_matrix", p.ineq_matrix, mi * n),
            ("ineq_rhs", p.ineq_rhs, mi),
        ];
        for (field, values, len) in fields {
            if values.len() != len {
                return Err(QpError::Dimensions(field));
            }
            if !all_finite(values) {
                let index = values.iter().position(|v| !v.is_finite()).unwrap_or(0);
                return Err(QpError::NonFinite { field, index });
            }
        }
        Ok(())
    }

    /// `H = LLᵀ`, the unconstrained minimum `x₀ = −H⁻¹g`.
    fn factor<const N: usize>(&mut self, p: &QpProblem) -> Result<(), QpError> {
        let n = dim::<N>(p);
        let (l, h) = (&mut self.l, p.hessian);
        let scale = (0..n).map(|i| h[i * n + i].abs()).fold(0.0, f64::max);
        for i in 0..n {
            for k in 0..=i {
                let mut s = h[i * n + k];
                for m in 0..k {
                    s -= l[i * n + m] * l[k * n + m];
                }
                if i == k {
                    if s.is_nan() || s <= 1e-14 * scale {
                        return Err(QpError::NotPositiveDefinite { pivot: i });
                    }
                    l[i * n + i] = s.sqrt();
                } else {
                    l[i * n + k] = s / l[k * n + k];
                }
            }
        }
        // x₀: L y = −g, Lᵀ x = y.
        let x0 = &mut self.x0;
        for i in 0..n {
            let s: f64 = (0..i).map(|k| l[i * n + k] * x0[k]).sum();
            x0[i] = (-p.gradient[i] - s) / l[i * n + i];
        }
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|k| l[k * n + i] * x0[k]).sum();
            x0[i] = (x0[i] - s) / l[i * n + i];
        }
        Ok(())
    }

    /// Resets to `x₀`, `J = L⁻ᵀ`, no active constraint, then adds the equalities and, if
    /// `warm`, the previous active inequalities, each by a full step.
    fn run<const N: usize>(
        &mut self,
        p: &QpProblem,
        warm: bool,
        iterations: &mut usize,
    ) -> Result<(), AddFailed> {
        let n = dim::<N>(p);
        let me = p.eq_rhs.len();
        self.x[..n].copy_from_slice(&self.x0[..n]);
        // J = L⁻ᵀ: upper triangular, column c solves Lᵀ y = e_c.
        let (l, jt) = (&self.l, &mut self.jt);
        jt[..n * n].fill(0.0);
        for c in 0..n {
            let col = &mut jt[c * n..(c + 1) * n];
            col[c] = 1.0 / l[c * n + c];
            for i in (0..c).rev() {
                let s: f64 = (i + 1..=c).map(|k| l[k * n + i] * col[k]).sum();
                col[i] = -s / l[i * n + i];
            }
        }
        self.iq = 0;
        self.r_norm = 1.0;
        self.in_active[..p.ineq_rhs.len()].fill(false);
        for k in 0..me {
            *iterations += 1;
            self.add_by_full_step::<N>(p, k)?;
        }
        if warm {
            for w in 0..self.warm_len {
                let k = me + self.warm[w];
                if self.in_active[k - me] || self.iq >= n {
                    return Err(AddFailed(k));
                }
                *iterations += 1;
                self.add_by_full_step::<N>(p, k)?;
                self.in_active[k - me] = true;
            }
            if let Some(pos) = (me..self.iq).find(|&pos| self.u[pos] < 0.0) {
                return Err(AddFailed(self.active[pos]));
            }
        }
        Ok(())
    }

    /// Adds constraint `k` (as an equality) by the step that makes it active.
    fn add_by_full_step<const N: usize>(&mut self, p: &QpProblem, k: usize) -> Result<(), AddFailed> {
        let n = dim::<N>(p);
        if self.iq >= n {
            return Err(AddFailed(k));
        }
        self.load_normal::<N>(p, k);
        self.directions::<N>(n);
        let (zn, dn) = self.split_norms::<N>(n);
        if zn <= DEP_TOL * DEP_TOL * dn {
            return Err(AddFailed(k));
        }
        let t = (self.rhs(p, k) - dot(&self.np[..n], &self.x[..n])) / zn;
        for i in 0..n {
            self.x[i] += t * self.z[i];
        }
        for pos in 0..self.iq {
            self.u[pos] -= t * self.rv[pos];
        }
        self.u[self.iq] = t;
        if !self.add_constraint::<N>(n) {
            return Err(AddFailed(k));
        }
        self.active[self.iq - 1] = k;
        Ok(())
    }

    /// The dual iterations from the current (dual-feasible) start.
    fn main_loop<const N: usize>(&mut self, p: &QpProblem, iterations: &mut usize) -> Result<(), QpError> {
        let n = dim::<N>(p);
        let me = p.eq_rhs.len();
        if me > 0 && self.iq < me {
            // Cannot happen: run() added every equality or failed.
            return Err(QpError::DependentEqualities { row: self.iq });
        }
        loop {
            let Some(ip) = self.most_violated::<N>(p) else {
                return Ok(());
            };
            let k = me + ip;
            self.u[self.iq] = 0.0;
            loop {
                *iterations += 1;
                if *iterations > self.max_iterations {
                    return Err(QpError::MaxIterations(self.max_iterations));
                }
                self.load_normal::<N>(p, k);
                self.directions::<N>(n);
                // Partial step: the largest dual step keeping the active multipliers ≥ 0.
                let (mut t1, mut drop) = (f64::INFINITY, usize::MAX);
                for pos in me..self.iq {
                    if self.rv[pos] > 0.0 {
                        let t = self.u[pos] / self.rv[pos];
                        if t < t1 {
                            t1 = t;
                            drop = pos;
                        }
                    }
                }
                let (zn, dn) = self.split_norms::<N>(n);
                let violation = dot(&self.np[..n], &self.x[..n]) - self.rhs(p, k);
                let t2 = if zn > DEP_TOL * DEP_TOL * dn {
                    -violation / zn
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if t == f64::INFINITY {
                    return Err(QpError::Infeasible { row: ip });
                }
                if t2 < f64::INFINITY {
                    for i in 0..n {
                        self.x[i] += t * self.z[i];
                    }
                }
                for pos in 0..self.iq {
                    self.u[pos] -= t * self.rv[pos];
                }
                self.u[self.iq] += t;
                if t2 <= t1 {
                    if !self.add_constraint::<N>(n) {
                        return Err(QpError::Degenerate { row: ip });
                    }
                    self.active[self.iq - 1] = k;
                    self.in_active[ip] = true;
                    break;
                }
                let dropped = self.active[drop];
                self.in_active[dropped - me] = false;
                self.delete_constraint::<N>(n, drop);
            }
        }
    }

    /// The inequality most violated (relative to its row norm) at `x`, if any.
    fn most_violated<const N: usize>(&self, p: &QpProblem) -> Option<usize> {
        let n = dim::<N>(p);
        let x = &self.x[..n];
        let xinf = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut best = None;
        let mut worst = 0.0;
        for (i, &d) in p.ineq_rhs.iter().enumerate() {
            let row = &p.ineq_matrix[i * n..(i + 1) * n];
            let s = d - dot(row, x);
            // Most rows hold with a margin: their norms are never needed.
            if s >= 0.0 || self.in_active[i] {
                continue;
            }
            let row_norm = norm(row);
            let tol = FEAS_TOL * (1.0 + row_norm * xinf + d.abs());
            if s < -tol {
                let rel = s / row_norm.max(f64::MIN_POSITIVE);
                if rel < worst {
                    worst = rel;
                    best = Some(i);
                }
            }
        }
        best
    }

    /// `n_k` in the internal form `n_kᵀx ≥ b_k` (equalities: `n_kᵀx = b_k`).
    fn load_normal<const N: usize>(&mut self, p: &QpProblem, k: usize) {
        let n = dim::<N>(p);
        let me = p.eq_rhs.len();
        if k < me {
            self.np[..n].copy_from_slice(&p.eq_matrix[k * n..(k + 1) * n]);
        } else {
            let i = k - me;
            for (o, c) in self.np[..n].iter_mut().zip(&p.ineq_matrix[i * n..(i + 1) * n]) {
                *o = -c;
            }
        }
    }

    fn rhs(&self, p: &QpProblem, k: usize) -> f64 {
        let me = p.eq_rhs.len();
        if k < me {
            p.eq_rhs[k]
        } else {
            -p.ineq_rhs[k - me]
        }
    }

    /// `d = Jᵀn_p`, the primal step direction `z = J₂d₂` and the dual one `r = R⁻¹d₁`.
    fn directions<const N: usize>(&mut self, n: usize) {
        let n = if N > 0 { N } else { n };
        let (jt, iq) = (&self.jt, self.iq);
        let np = &self.np[..n];
        for c in 0..n {
            self.d[c] = dot(&jt[c * n..(c + 1) * n], np);
        }
        // z = Σ_{c ≥ iq} d_c J[:, c], accumulated in the order of c as a sum per entry.
        let z = &mut self.z[..n];
        z.fill(0.0);
        for c in iq..n {
            let dc = self.d[c];
            for (zi, jic) in z.iter_mut().zip(&jt[c * n..(c + 1) * n]) {
                *zi += jic * dc;
            }
        }
        for i in (0..iq).rev() {
            let s: f64 = (i + 1..iq).map(|c| self.r[i * n + c] * self.rv[c]).sum();
            self.rv[i] = (self.d[i] - s) / self.r[i * n + i];
        }
    }

    /// `(‖d₂‖², ‖d‖²)`: `‖d₂‖² = zᵀn_p`.
    fn split_norms<const N: usize>(&self, n: usize) -> (f64, f64) {
        let n = if N > 0 { N } else { n };
        let d2: f64 = self.d[self.iq..n].iter().map(|v| v * v).sum();
        let d1: f64 = self.d[..self.iq].iter().map(|v| v * v).sum();
        (d2, d1 + d2)
    }

    /// Appends the constraint whose `d = Jᵀn` is loaded: Givens rotations fold `d₂` into
    /// its first entry (updating `J`), and `d₁` becomes the new column of `R`.
    fn add_constraint<const N: usize>(&mut self, n: usize) -> bool {
        let n = if N > 0 { N } else { n };
        let (jt, d) = (&mut self.jt, &mut self.d);
        for c in (self.iq + 1..n).rev() {
            let (mut cc, mut ss) = (d[c - 1], d[c]);
            let h = hypot(cc, ss);
            if h == 0.0 {
                continue;
            }
            d[c] = 0.0;
            ss /= h;
            cc /= h;
            if cc < 0.0 {
                cc = -cc;
                ss = -ss;
                d[c - 1] = -h;
            } else {
                d[c - 1] = h;
            }
            let xny = ss / (1.0 + cc);
            let (left, right) = jt[(c - 1) * n..(c + 1) * n].split_at_mut(n);
            for (ja, jb) in left.iter_mut().zip(right.iter_mut()) {
                let (a, b) = (*ja, *jb);
                let na = a * cc + b * ss;
                *ja = na;
                *jb = xny * (a + na) - b;
            }
        }
        self.iq += 1;
        let col = self.iq - 1;
        for i in 0..self.iq {
            self.r[i * n + col] = d[i];
        }
        let diag = d[col].abs();
        if diag <= f64::EPSILON * self.r_norm {
            // Undo: the constraint is dependent.
            self.iq -= 1;
            return false;
        }
        self.r_norm = self.r_norm.max(diag);
        true
    }

    /// Removes the constraint at active position `pos` and restores `R`'s triangle.
    fn delete_constraint<const N: usize>(&mut self, n: usize, pos: usize) {
        let n = if N > 0 { N } else { n };
        let iq = self.iq;
        for i in pos..iq - 1 {
            self.active[i] = self.active[i + 1];
            self.u[i] = self.u[i + 1];
            for row in 0..n {
                self.r[row * n + i] = self.r[row * n + i + 1];
            }
        }
        self.active[iq - 1] = self.active[iq];
        self.u[iq - 1] = self.u[iq];
        self.u[iq] = 0.0;
        for row in 0..n {
            self.r[row * n + iq - 1] = 0.0;
        }
        self.iq -= 1;
        let iq = self.iq;
        let (r, jt) = (&mut self.r, &mut self.jt);
        for c in pos..iq {
            let (mut cc, mut ss) = (r[c * n + c], r[(c + 1) * n + c]);
            let h = hypot(cc, ss);
            if h == 0.0 {
                continue;
            }
            cc /= h;
            ss /= h;
            r[(c + 1) * n + c] = 0.0;
            if cc < 0.0 {
                r[c * n + c] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                r[c * n + c] = h;
            }
            let xny = ss / (1.0 + cc);
            for k in c + 1..iq {
                let (a, b) = (r[c * n + k], r[(c + 1) * n + k]);
                let na = a * cc + b * ss;
                r[c * n + k] = na;
                r[(c + 1) * n + k] = xny * (a + na) - b;
            }
            let (left, right) = jt[c * n..(c + 2) * n].split_at_mut(n);
            for (ja, jb) in left.iter_mut().zip(right.iter_mut()) {
                let (a, b) = (*ja, *jb);
                let na = a * cc + b * ss;
                *ja = na;
                *jb = xny * (na + a) - b;
            }
        }
    }
}

/// Constraint `k` (an equality, or a warm-start inequality) could not be added.
struct AddFailed(usize);

/// A cold start fails only on a dependent equality.
fn dependent(e: AddFailed) -> QpError {
    QpError::DependentEqualities { row: e.0 }
}

/// The number of variables: `N` when the solve was compiled for it, else the problem's.
#[inline(always)]
fn dim<const N: usize>(p: &QpProblem) -> usize {
    if N > 0 {
        N
    } else {
        p.n()
    }
}

/// `√(a² + b²)` without libm's `hypot` (a fifth of a warm solve's instructions went to
/// it): the squares cannot overflow or lose precision to underflow for the magnitudes in
/// range; outside it, `hypot`.
#[inline]
fn hypot(a: f64, b: f64) -> f64 {
    let s = a * a + b * b;
    if (1e-290..1e290).contains(&s) {
        s.sqrt()
    } else {
        a.hypot(b)
    }
}

/// Whether no entry is infinite or NaN: `v · 0` is 0 for a finite `v` and NaN otherwise,
/// summed in four independent lanes (a branch-free pass that vectorises, where
/// `position(!is_finite)` tests and branches per entry).
fn all_finite(values: &[f64]) -> bool {
    let mut lanes = [0.0f64; 4];
    let mut chunks = values.chunks_exact(4);
    for c in &mut chunks {
        for k in 0..4 {
            lanes[k] += c[k] * 0.0;
        }
    }
    let rest: f64 = chunks.remainder().iter().map(|v| v * 0.0).sum();
    (lanes[0] + lanes[1] + lanes[2] + lanes[3] + rest) == 0.0
}

/// `aᵀb`, summed in order, two products per loop step (the rows here are 6 or 12 long:
/// the loop's own instructions were half of it).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = 0.0;
    let mut pairs_a = a.chunks_exact(2);
    for (pa, pb) in (&mut pairs_a).zip(b.chunks_exact(2)) {
        s += pa[0] * pb[0];
        s += pa[1] * pb[1];
    }
    if n % 2 == 1 {
        s += a[n - 1] * b[n - 1];
    }
    s
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}
