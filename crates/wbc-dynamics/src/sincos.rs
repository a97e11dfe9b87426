//! `sin` and `cos` of one angle together, for the kinematics' revolute joints.
//!
//! Every kinematics pass takes one sine and one cosine per revolute joint; on the iCub
//! (32 joints) glibc's `sincos` was a third of a placements-only pass (about 110
//! instructions a joint, callgrind). Joint angles are small, so a reduction by `π/2` and
//! two short polynomials do the same for about half of that:
//!
//! * **Reduction.** `k = round(x · 2/π)`, `r = x − k π/2` with `π/2` split in three parts
//!   (Cody–Waite): the first two have 33 significant bits, so `k · part` is exact for
//!   `|k| < 2²⁰`, and `r ∈ [−π/4, π/4]` carries the rounding of the last part only.
//!   Angles beyond [`REDUCTION_LIMIT`] (never a joint's) go to the standard library.
//! * **Polynomials.** The Taylor series of `sin` to `r¹⁷` and of `cos` to `r¹⁸`: on
//!   `|r| ≤ π/4` the first term left out is below 10⁻¹⁹, a thousandth of the last bit.
//!   `cos` adds its `1 − r²/2` so that the rounding of that difference is kept
//!   (`(1 − w) − r²/2` is exact for `w = fl(1 − r²/2)`).
//!
//! Cross-checked against the standard library on random angles (`tests/sincos.rs`): within
//! one unit in the last place, and the identity `s² + c² = 1` to rounding.

/// Angles with a magnitude above this are reduced by the standard library instead (the
/// products `k · π/2` stay exact to well beyond it: `|k| < 2²⁰`).
pub const REDUCTION_LIMIT: f64 = 1.0e5;

/// `2⁻²⁷`: below it `x³/6` and `x²/2` are under half an ulp of `x` and of 1.
const TINY: f64 = 7.450580596923828e-9;

/// `π/2` in three parts, each the rounding of what the ones before leave: the first two
/// with 33 significant bits (their products with `k` are exact).
const PIO2_1: f64 = 1.5707963267341256;
const PIO2_2: f64 = 6.077100506303966e-11;
const PIO2_3: f64 = 2.0222662487959506e-21;

/// `1.5 · 2⁵²`: adding and subtracting it rounds to the nearest integer (ties to even) for
/// magnitudes below 2⁵¹, without the `round` call baseline x86-64 lacks an instruction for.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// `(−1)ⁿ / (2n + 1)!` for n = 1 … 8: `sin r = r + r³ Σ S[n] r^(2n−2)`.
const S: [f64; 8] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
];

/// `(−1)ⁿ / (2n)!` for n = 2 … 9: `cos r = 1 − r²/2 + r⁴ Σ C[n] r^(2n−4)`.
const C: [f64; 8] = [
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
    -1.0 / 6_402_373_705_728_000.0,
];

/// `(sin x, cos x)`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > REDUCTION_LIMIT || x.is_nan() {
        // Large or not a number: the standard library (NaN in, NaN out).
        return x.sin_cos();
    }
    if x.abs() < TINY {
        // sin x = x and cos x = 1 to rounding; and −0 stays −0.
        return (x, 1.0);
    }
    let k = (x * std::f64::consts::FRAC_2_PI + ROUND) - ROUND;
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let z = r * r;
    let ps = S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * (S[5] + z * (S[6] + z * S[7]))))));
    let s = r + r * z * ps;
    let pc = C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * (C[5] + z * (C[6] + z * C[7]))))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c = w + (((1.0 - w) - hz) + z * z * pc);
    // The quadrant: k mod 4 (exact: |k| < 2²⁰).
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}
