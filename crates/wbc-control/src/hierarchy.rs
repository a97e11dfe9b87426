//! The torque hierarchy of one tick, (2) and (7) of docs/control-law.md: the joint torques
//! that realise the contact wrenches `f*` (and hold the feet: still in contact, following
//! the swing reference otherwise), and the posture in the null space of that task.
//!
//! It never inverts the mass matrix, and densely factors only its 6 × 6 base block. With
//! `M = LᵀL` Featherstone's tree-sparse factor (`wbc_dynamics::cholesky`: no fill-in, a
//! quarter of a dense factor's work on the iCub), `M⁻¹ = L⁻¹L⁻ᵀ`; with `M_bb`, `M_bj`,
//! `M_jj` the base, coupling and joint blocks of `M` and `G = SᵀM⁻¹S`,
//! `G⁻¹ = M_jj − M_jb M_bb⁻¹ M_bj` (the Schur complement of the base block):
//!
//! * `Λᵀ = SᵀM⁻¹J_cᵀ = Sᵀ L⁻¹P` with `P = L⁻ᵀJ_cᵀ`: two tree-sparse solves with 12
//!   right-hand sides; and `J_c M⁻¹ y = Pᵀ L⁻ᵀy` for any `y`;
//! * force task: `Λ† = Λᵀ(ΛΛᵀ)⁻¹`;
//! * posture task: `N_Λ B†r` with `B = G N_Λ` is the `τ'` that minimises `‖Gτ' − r‖` over
//!   the null space `Λτ' = 0` (G is positive definite, so the minimiser is unique). With
//!   `u = Gτ'` the constraint reads `C u = 0`, `C = ΛG⁻¹`. As `SᵀM⁻¹ = G [−M_jb M_bb⁻¹, I]`,
//!   `Cᵀ = J_jᵀ − M_jb M_bb⁻¹ J_bᵀ`: the contact Jacobian's joint part with the base's
//!   reaction eliminated, a 6 × 6 solve away. So `u = r − Cᵀ(CCᵀ)⁻¹C r` and
//!   `τ' = G⁻¹u = M_jj u − M_jb M_bb⁻¹ M_bj u`. On the standing iCub cond(C) ≈ 40
//!   (cond(Λ) ≈ 670), so this is as accurate as it is cheap: it needs no null-space basis
//!   (a QR of Λᵀ costs more than the rest of the hierarchy in faer at this size).
//!
//! The 12 × 12 Gram matrices `ΛΛᵀ` and `CCᵀ` are faer's products; their Cholesky factors
//! and solves are [`crate::small_cholesky`]'s, which at this size take half the
//! instructions of faer's general ones. Damping, where configured, is Tikhonov's,
//! relative to the mean eigenvalue of the Gram matrix it is added to
//! ([`crate::config::Regularisation`]).
//!
//! [`Hierarchy::new`] allocates every buffer; [`Hierarchy::solve`] allocates nothing.

use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, Par};
use multiversion::multiversion;
use nalgebra::{Cholesky, Const, DMatrix, DVector, SMatrix, Vector6};
use wbc_dynamics::cholesky::{ltl_solve, ltl_solve_transposed, mass_matrix_ltl, TreeCholesky};
use wbc_dynamics::{Data, Model};

use crate::config::Regularisation;
use crate::small_cholesky;
use crate::ControlFault;

/// Rows of the top task with both feet in it.
pub(crate) const C: usize = 12;

/// What the hierarchy realises this tick.
pub(crate) struct Tasks<'a> {
    /// Sole Jacobians (6 × nv, world axes) and `J̇ν`, left then right.
    pub jac: &'a [DMatrix<f64>; 2],
    pub jdv: &'a [Vector6<f64>; 2],
    /// Per foot: `Some(a*)` if the foot is in the top task (0 for a foot in contact, the
    /// swing reference's acceleration for the swing foot), `None` if it is left free.
    pub foot_tasks: &'a [Option<Vector6<f64>>; 2],
    /// `f*`, left then right, at the sole origins.
    pub f_star: &'a [Vector6<f64>; 2],
    /// The posture's desired joint accelerations `s̈*` (n).
    pub posture_acc: &'a [f64],
    /// `√wᵢ` of the posture weights (n).
    pub sqrt_w: &'a [f64],
}

/// The hierarchy's preallocated buffers (nv = n + 6 DOF, c ≤ 12 contact rows).
pub(crate) struct Hierarchy {
    buf: Buffers,
}

/// A task's Gram matrix and then its Cholesky factor: the leading c × c block,
/// column-major (`g[j][i]` is entry `(i, j)`), lower triangle ([`small_cholesky`]).
type Gram = [[f64; C]; C];

struct Buffers {
    /// Rows of `P = L⁻ᵀJ_cᵀ`, then of `Q = L⁻¹P`, one block of c per DOF; Q's blocks
    /// 6.. are the columns of `Λ` (so `Λ` is a c × n column-major matrix from block 6).
    pq: Vec<[f64; C]>,
    /// Rows of `Cᵀ`, one block of c per joint: the columns of `C` (c × n).
    ct: Vec<[f64; C]>,
    /// `ΛΛᵀ (+ δI)` and its Cholesky factor.
    kk: Gram,
    /// `CCᵀ (+ δI)` and its Cholesky factor.
    kc: Gram,
    /// `w = L⁻ᵀ(h − J_cᵀf*)` (nv).
    w: Vec<[f64; 1]>,
    /// nv scratch.
    x: Vec<[f64; 1]>,
    /// c scratch.
    vc: Vec<f64>,
    /// `r`, then `u` (n).
    r: Vec<f64>,
    /// Rows of the top task in the last tick (6 per foot in it).
    rows: usize,
}

/// The dense 6 × 6 factor of the mass matrix's base block `M_bb`.
type BaseFactor = Cholesky<f64, Const<6>>;

impl Hierarchy {
    /// Buffers for a floating-base model of `n` joints and `nv` velocity coordinates.
    pub(crate) fn new(n: usize, nv: usize) -> Self {
        Self {
            buf: Buffers {
                pq: vec![[0.0; C]; nv],
                ct: vec![[0.0; C]; n],
                kk: [[0.0; C]; C],
                kc: [[0.0; C]; C],
                w: vec![[0.0]; nv],
                x: vec![[0.0]; nv],
                vc: vec![0.0; C],
                r: vec![0.0; n],
                rows: C,
            },
        }
    }

    /// Equations (2) and (7): `τ = Λ†(J_c M⁻¹(h − J_cᵀf*) − J̇_cν + a*) + N_Λ τ₀` with
    /// `τ₀ = B†(s̈* − SᵀM⁻¹(Sτ_f + J_cᵀf* − h))`, `B = SᵀM⁻¹S N_Λ`, computed through the
    /// factorisations of the module documentation. `data` holds the mass matrix and `h`
    /// of this tick; the torques go to `tau` (n).
    pub(crate) fn solve(
        &mut self,
        model: &Model,
        data: &mut Data,
        tasks: &Tasks,
        reg: &Regularisation,
        tau: &mut [f64],
    ) -> Result<(), ControlFault> {
        solve(&mut self.buf, model, data, tasks, reg, tau)
    }

    /// `Λ = J M⁻¹ S` of the last tick (c × n): the rows of the feet in the top task.
    pub(crate) fn force_task_matrix(&self) -> faer::MatRef<'_, f64> {
        rows_view(&self.buf.pq[6..], self.buf.rows)
    }
}

/// [`Hierarchy::solve`], compiled also for AVX2 and chosen at run time: the 12-wide rows
/// of its loops then take four values per instruction instead of SSE2's two. The
/// operations and their order are the same (no fused multiply-add), so the torques are
/// the same to the bit. What it calls outside this module is multiversioned on its own
/// (the tree-sparse solves) or not at all (faer's products choose their own kernels).
#[multiversion(targets("x86_64+avx2"))]
fn solve(
    b: &mut Buffers,
    model: &Model,
    data: &mut Data,
    tasks: &Tasks,
    reg: &Regularisation,
    tau: &mut [f64],
) -> Result<(), ControlFault> {
    // The task's feet, packed: rows 6k..6k+6 of every C-block are the k-th of them; the
    // entries past c stay zero and cost only the arithmetic on zeros.
    let mut feet = [0usize; 2];
    let mut nfeet = 0;
    for (foot, task) in tasks.foot_tasks.iter().enumerate() {
        if task.is_some() {
            feet[nfeet] = foot;
            nfeet += 1;
        }
    }
    let feet = &feet[..nfeet];
    if feet.is_empty() {
        return Err(ControlFault::NoContact);
    }
    b.rows = 6 * nfeet;

    mass_matrix_ltl(model, data).map_err(|_| ControlFault::NotPositiveDefinite("mass matrix"))?;
    let (m, l, h) = (&data.mass_matrix, &data.mass_ltl, &data.nle);
    b.force_task(l, h, tasks, feet, reg, tau)?;
    b.posture_residual(l, tasks.posture_acc, tau);
    let base = m
        .fixed_view::<6, 6>(0, 0)
        .into_owned()
        .cholesky()
        .ok_or(ControlFault::NotPositiveDefinite("base block of the mass matrix"))?;
    b.posture_constraint(m, &base, tasks.jac, feet, tasks.sqrt_w);
    b.posture_in_null_space(m, &base, tasks.sqrt_w, reg, tau)
}

impl Buffers {
    /// The force task: `P`, `w`, `Q` (whose joint rows are `Λᵀ`), `ΛΛᵀ` factored with its
    /// rank checked, and `τ_f = Λᵀ(ΛΛᵀ)⁻¹(Pᵀw − J̇ν + a*)` into `tau`.
    #[inline(always)]
    fn force_task(
        &mut self,
        l: &TreeCholesky,
        h: &DVector<f64>,
        tasks: &Tasks,
        feet: &[usize],
        reg: &Regularisation,
        tau: &mut [f64],
    ) -> Result<(), ControlFault> {
        let (jac, c) = (tasks.jac, self.rows);
        // P = L⁻ᵀ J_cᵀ (row k of J_cᵀ is column k of the task feet's sole Jacobians).
        for (k, row) in self.pq.iter_mut().enumerate() {
            row.fill(0.0);
            for (slot, &foot) in feet.iter().enumerate() {
                row[6 * slot..6 * slot + 6].copy_from_slice(&jac[foot].as_slice()[6 * k..6 * k + 6]);
            }
        }
        ltl_solve_transposed(l, &mut self.pq);
        // Force task right-hand side: J_c M⁻¹(h − J_cᵀ f*) − J̇ν = Pᵀw − J̇ν.
        let w = self.w.as_flattened_mut();
        bias_minus_contact_forces(w, h, jac, tasks.f_star);
        ltl_solve_transposed(l, &mut self.w);
        combine_rows(&self.pq, self.w.iter().map(|wk| wk[0]), &mut self.vc);
        // A foot in contact must not accelerate (its task is 0); the swing foot's is its
        // reference's: J ν̇ + J̇ν = a*.
        for (slot, &foot) in feet.iter().enumerate() {
            let target = tasks.foot_tasks[foot].unwrap_or_default();
            for r in 0..6 {
                self.vc[6 * slot + r] += target[r] - tasks.jdv[foot][r];
            }
        }
        // Q = L⁻¹P, whose joint rows are Λᵀ.
        ltl_solve(l, &mut self.pq);
        let lam = rows_view(&self.pq[6..], c);

        // K = ΛΛᵀ. Its Cholesky pivots are Λ's singular-value spread: a small one means a
        // leg at a singularity.
        factor_gram(&mut self.kk, lam, reg.force_task, "force task matrix ΛΛᵀ")?;
        let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
        for i in 0..c {
            let d = self.kk[i][i] * self.kk[i][i];
            dmin = dmin.min(d);
            dmax = dmax.max(d);
        }
        if dmin.is_nan() || dmin < reg.force_task_rank_tolerance * dmax {
            return Err(ControlFault::RankDeficient { ratio: dmin / dmax });
        }
        // τ_f = Λᵀ K⁻¹ rhs.
        small_cholesky::solve_in_place(&self.kk, &mut self.vc[..c]);
        for (t, row) in tau.iter_mut().zip(&self.pq[6..]) {
            *t = dot(row, &self.vc);
        }
        Ok(())
    }

    /// The posture's residual `r = s̈* − SᵀM⁻¹(Sτ_f + J_cᵀf* − h) = s̈* − SᵀL⁻¹(L⁻ᵀSτ_f − w)`
    /// into `self.r`, `tau` holding `τ_f`.
    #[inline(always)]
    fn posture_residual(&mut self, l: &TreeCholesky, posture_acc: &[f64], tau: &[f64]) {
        let x = self.x.as_flattened_mut();
        x[..6].fill(0.0);
        x[6..].copy_from_slice(tau);
        ltl_solve_transposed(l, &mut self.x);
        for (xi, wi) in self.x.iter_mut().zip(&self.w) {
            xi[0] -= wi[0];
        }
        ltl_solve(l, &mut self.x);
        for ((ri, a), xi) in self.r.iter_mut().zip(posture_acc).zip(&self.x[6..]) {
            *ri = a - xi[0];
        }
    }

    /// The weighted constraint `Ĉᵀ = (J_jᵀ − M_jb M_bb⁻¹ J_bᵀ) W^(−1/2)` into `self.ct`,
    /// and `r̂ = W^(1/2) r`: with them the unweighted projection of `r̂` gives `W^(1/2) u`.
    #[inline(always)]
    fn posture_constraint(
        &mut self,
        m: &DMatrix<f64>,
        base: &BaseFactor,
        jac: &[DMatrix<f64>; 2],
        feet: &[usize],
        sqrt_w: &[f64],
    ) {
        let mut jbt = SMatrix::<f64, 6, C>::zeros();
        for (slot, &foot) in feet.iter().enumerate() {
            for r in 0..6 {
                for b in 0..6 {
                    jbt[(b, 6 * slot + r)] = jac[foot][(r, b)];
                }
            }
        }
        let xt = base.solve(&jbt).transpose();
        // Columns of M and of the Jacobians as slices of their column-major storage: at
        // this size a matrix view's construction (its bounds checks) cost as much as the
        // arithmetic on it.
        let nv = m.nrows();
        debug_assert!(jac.iter().all(|j| j.nrows() == 6), "sole Jacobians are 6 × nv");
        for (j, row) in self.ct.iter_mut().enumerate() {
            // M is symmetric: row j of M_jb is the base part of column 6 + j.
            let b_j = Vector6::from_column_slice(&m.as_slice()[(6 + j) * nv..(6 + j) * nv + 6]);
            let v = xt * b_j;
            row.fill(0.0);
            let scale = 1.0 / sqrt_w[j];
            for (slot, &foot) in feet.iter().enumerate() {
                let jcol = &jac[foot].as_slice()[6 * (6 + j)..6 * (6 + j) + 6];
                for r in 0..6 {
                    row[6 * slot + r] = (jcol[r] - v[6 * slot + r]) * scale;
                }
            }
        }
        for (ri, w) in self.r.iter_mut().zip(sqrt_w) {
            *ri *= w;
        }
    }

    /// `u = r − Cᵀ(CCᵀ)⁻¹C r` (weighted), then `τ += τ' = G⁻¹u = M_jj u − M_jb M_bb⁻¹(M_bj u)`.
    #[inline(always)]
    fn posture_in_null_space(
        &mut self,
        m: &DMatrix<f64>,
        base: &BaseFactor,
        sqrt_w: &[f64],
        reg: &Regularisation,
        tau: &mut [f64],
    ) -> Result<(), ControlFault> {
        let c = self.rows;
        let cmat = rows_view(&self.ct, c);
        factor_gram(
            &mut self.kc,
            cmat,
            reg.posture_task,
            "posture constraint matrix CCᵀ",
        )?;
        combine_rows(&self.ct, self.r.iter().copied(), &mut self.vc);
        small_cholesky::solve_in_place(&self.kc, &mut self.vc[..c]);
        for ((uj, row), w) in self.r.iter_mut().zip(&self.ct).zip(sqrt_w) {
            *uj = (*uj - dot(row, &self.vc)) / w;
        }
        let u = &self.r;
        let nv = m.nrows();
        let mut bu = Vector6::zeros();
        for (ui, col) in u.iter().zip(m.as_slice().chunks_exact(nv).skip(6)) {
            for b in 0..6 {
                bu[b] += col[b] * ui;
            }
            axpy(*ui, &col[6..], tau);
        }
        let a_inv_bu = base.solve(&bu);
        for (t, col_j) in tau.iter_mut().zip(m.as_slice().chunks_exact(nv).skip(6)) {
            // Row j of M_jb, by symmetry the base part of column 6 + j.
            let mut s = 0.0;
            for b in 0..6 {
                s += col_j[b] * a_inv_bu[b];
            }
            *t -= s;
        }
        Ok(())
    }
}

/// `out = A Aᵀ (+ δI)` factored in place into its Cholesky factor (lower triangle of the
/// leading c × c block, c = A's rows), `δ` Tikhonov damping relative to the mean
/// eigenvalue (`eps`, see [`damp`]). faer forms the product; the factor is
/// [`small_cholesky`]'s, made for this size.
#[inline(always)]
fn factor_gram(
    out: &mut Gram,
    a: faer::MatRef<'_, f64>,
    eps: f64,
    what: &'static str,
) -> Result<(), ControlFault> {
    use BlockStructure::{Rectangular, TriangularLower};
    let c = a.nrows();
    let view = faer::MatMut::from_column_major_slice_mut(out.as_flattened_mut(), C, C);
    // Only the lower triangle: the factor uses nothing else.
    triangular::matmul(
        view.submatrix_mut(0, 0, c, c),
        TriangularLower,
        Accum::Replace,
        a,
        Rectangular,
        a.transpose(),
        Rectangular,
        1.0,
        Par::Seq,
    );
    clean_upper_vector_state();
    damp(out, c, eps);
    small_cholesky::factor_in_place(out, c).map_err(|_| ControlFault::NotPositiveDefinite(what))
}

/// faer's matrix product runs AVX kernels, chosen when the process starts, that return
/// with the upper halves of the YMM registers dirty. Every SSE instruction after them
/// (this crate is built for plain x86-64: all of the rest of the tick) then pays a
/// transition penalty until something clears that state: on this project's 2-core EPYC
/// machine the whole tick took 18–22 µs instead of 10, the dynamics alone 7.6 µs
/// instead of 3.0 (docs/benchmarks.md). faer's Cholesky solve, which the hierarchy called
/// after the product until it had its own, happened to clear it. `vzeroupper` does,
/// in one instruction.
#[inline]
fn clean_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        #[target_feature(enable = "avx")]
        fn zero_upper() {
            std::arch::x86_64::_mm256_zeroupper();
        }
        // SAFETY: the CPU has AVX (checked above), the one requirement of `vzeroupper`;
        // it only zeroes the registers' upper halves, which no value of this SSE code uses.
        unsafe { zero_upper() }
    }
}

/// `out = Σ_k c_k row_k`.
#[inline(always)]
fn combine_rows(rows: &[[f64; C]], coeffs: impl Iterator<Item = f64>, out: &mut [f64]) {
    out.fill(0.0);
    for (row, c) in rows.iter().zip(coeffs) {
        axpy(c, row, out);
    }
}

/// `y += α x`.
#[inline(always)]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `Σ a_i b_i`.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `out = h − J_cᵀ f*` (nv).
#[inline(always)]
fn bias_minus_contact_forces(
    out: &mut [f64],
    h: &DVector<f64>,
    jac: &[DMatrix<f64>; 2],
    f: &[Vector6<f64>; 2],
) {
    let cols = [0, 1].map(|foot| jac[foot].as_slice().chunks_exact(6));
    let [left, right] = cols;
    for ((o, hc), (jl, jr)) in out.iter_mut().zip(h.iter()).zip(left.zip(right)) {
        let mut s = 0.0;
        for (foot, col) in [jl, jr].into_iter().enumerate() {
            for r in 0..6 {
                s += col[r] * f[foot][r];
            }
        }
        *o = hc - s;
    }
}

/// The first `c` entries of each row block as a c × (rows) matrix: column k is block k.
fn rows_view(rows: &[[f64; C]], c: usize) -> faer::MatRef<'_, f64> {
    faer::MatRef::from_column_major_slice_with_stride(rows.as_flattened(), c, rows.len(), C)
}

/// Adds `ε · mean(diag)` to the diagonal of the leading c × c block (Tikhonov damping
/// relative to the matrix scale).
fn damp(m: &mut Gram, c: usize, eps: f64) {
    if eps == 0.0 {
        return;
    }
    let mean = (0..c).map(|i| m[i][i]).sum::<f64>() / c as f64;
    let d = eps * mean.max(f64::MIN_POSITIVE);
    for (i, col) in m.iter_mut().enumerate().take(c) {
        col[i] += d;
    }
}
