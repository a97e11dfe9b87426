//! `small_cholesky` (the hierarchy's Gram factor and solve) against faer's dense Cholesky
//! factor and solve on random symmetric positive definite matrices of every size it
//! serves (1 to 12), well and badly conditioned, with garbage where it must not look.

use faer::linalg::solvers::Solve;
use faer::Mat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wbc_control::small_cholesky::{factor_in_place, solve_in_place, NotPositiveDefinite};

const N: usize = 12;

/// A random n × n SPD matrix `A = B Bᵀ + δ I` with B n × (n + 3), scaled by `scale` per
/// column of B so that the condition number ranges widely.
fn random_spd(rng: &mut ChaCha8Rng, n: usize, spread: f64) -> Mat<f64> {
    let m = n + 3;
    let b = Mat::from_fn(n, m, |_, j| {
        let s = spread.powf(j as f64 / m as f64);
        s * (rng.random::<f64>() * 2.0 - 1.0)
    });
    let mut a = &b * b.transpose();
    for i in 0..n {
        a[(i, i)] += 1e-6;
    }
    a
}

/// faer's factor L and solution x of `A x = rhs`.
fn faer_reference(a: &Mat<f64>, rhs: &[f64]) -> (Mat<f64>, Vec<f64>) {
    let n = a.nrows();
    let llt = a.llt(faer::Side::Lower).expect("faer: positive definite");
    let l = llt.L().to_owned();
    let x = llt.solve(Mat::from_fn(n, 1, |i, _| rhs[i]));
    (l, (0..n).map(|i| x[(i, 0)]).collect())
}

/// `a`'s lower triangle into the column-major array, the rest filled with `junk`.
fn packed(a: &Mat<f64>, junk: f64) -> [[f64; N]; N] {
    let n = a.nrows();
    let mut p = [[junk; N]; N];
    for j in 0..n {
        for i in j..n {
            p[j][i] = a[(i, j)];
        }
    }
    p
}

#[test]
fn factor_and_solve_match_faers_on_random_matrices() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut worst = (0.0f64, 0.0f64);
    for case in 0..3000 {
        let n = 1 + case % N;
        // Condition numbers from ~1 to ~1e10.
        let spread = 10f64.powf(rng.random::<f64>() * 5.0);
        let a = random_spd(&mut rng, n, spread);
        let rhs: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
        let (l_ref, x_ref) = faer_reference(&a, &rhs);
        // Whatever the strict upper triangle and the padding hold must not matter.
        let junk = [0.0, 1e300, f64::NAN][case % 3];
        let mut p = packed(&a, junk);
        factor_in_place(&mut p, n).expect("positive definite");
        // ... and is left as it was: only the leading block's lower triangle is written.
        for j in 0..N {
            for i in 0..N {
                if i < j || i >= n || j >= n {
                    assert!(
                        p[j][i].to_bits() == junk.to_bits(),
                        "case {case} (n = {n}): entry ({i}, {j}) written: {}",
                        p[j][i]
                    );
                }
            }
        }
        // The factors agree to rounding where the matrix lets them (its condition number
        // below ~1e4); beyond, each is as good as the other: the reconstruction test below.
        if spread <= 100.0 {
            let scale_l = (0..n).map(|i| l_ref[(i, i)].abs()).fold(0.0, f64::max);
            for j in 0..n {
                for i in j..n {
                    let e = (p[j][i] - l_ref[(i, j)]).abs() / scale_l;
                    worst.0 = worst.0.max(e);
                    assert!(
                        e < 1e-12,
                        "case {case} (n = {n}): L[{i}][{j}] {} vs faer {}",
                        p[j][i],
                        l_ref[(i, j)]
                    );
                }
            }
        }
        // Backward error: L Lᵀ is A to rounding, for faer's factor and this one alike.
        let norm_a = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .fold(0.0f64, |m, (i, j)| m.max(a[(i, j)].abs()));
        for i in 0..n {
            for j in 0..=i {
                let ours: f64 = (0..=j).map(|k| p[k][i] * p[k][j]).sum();
                let theirs: f64 = (0..=j).map(|k| l_ref[(i, k)] * l_ref[(j, k)]).sum();
                let (e, e_ref) = (
                    (ours - a[(i, j)]).abs() / norm_a,
                    (theirs - a[(i, j)]).abs() / norm_a,
                );
                assert!(
                    e <= 1e-14 && e <= 10.0 * e_ref + 1e-15,
                    "case {case} (n = {n}): (L Lᵀ)[{i}][{j}] off by {e:e} (faer {e_ref:e})"
                );
            }
        }
        let mut x = rhs.clone();
        solve_in_place(&p, &mut x);
        // Compare residuals, not solutions: an ill-conditioned system amplifies any
        // rounding difference in x, but both must solve A x = rhs to rounding.
        let norm_x = x_ref.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            let r: f64 = (0..n).map(|j| a[(i, j)] * x[j]).sum::<f64>() - rhs[i];
            let e = r.abs() / (norm_a * norm_x).max(1e-300);
            worst.1 = worst.1.max(e);
            assert!(e < 1e-12, "case {case} (n = {n}): residual {r:e} in row {i}");
        }
    }
    eprintln!(
        "largest factor difference {:e}, largest scaled residual {:e}",
        worst.0, worst.1
    );
}

#[test]
fn a_matrix_that_is_not_positive_definite_is_refused_at_its_pivot() {
    // diag(4, 1, −1): the third pivot.
    let mut p = [[0.0; N]; N];
    p[0][0] = 4.0;
    p[1][1] = 1.0;
    p[2][2] = -1.0;
    assert_eq!(
        factor_in_place(&mut p, 3),
        Err(NotPositiveDefinite {
            pivot: 2,
            value: -1.0
        })
    );
    // A rank-one 2 × 2 (1 1; 1 1): the second pivot is 0.
    let mut p = [[0.0; N]; N];
    p[0] = [1.0; N];
    p[1][1] = 1.0;
    let e = factor_in_place(&mut p, 2).unwrap_err();
    assert_eq!((e.pivot, e.value), (1, 0.0));
    // NaN on the diagonal.
    let mut p = [[0.0; N]; N];
    p[0][0] = f64::NAN;
    assert_eq!(factor_in_place(&mut p, 1).unwrap_err().pivot, 0);
}

#[test]
fn the_factor_reconstructs_the_matrix() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for n in 1..=N {
        let a = random_spd(&mut rng, n, 100.0);
        let mut p = packed(&a, 0.0);
        factor_in_place(&mut p, n).unwrap();
        for i in 0..n {
            for j in 0..=i {
                let llt: f64 = (0..=j).map(|k| p[k][i] * p[k][j]).sum();
                assert!(
                    (llt - a[(i, j)]).abs() <= 1e-13 * a[(i, i)].abs().max(a[(j, j)].abs()),
                    "n = {n}: (L Lᵀ)[{i}][{j}] = {llt}, A = {}",
                    a[(i, j)]
                );
            }
        }
    }
}
