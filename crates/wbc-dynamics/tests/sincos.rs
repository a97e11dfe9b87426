//! The kinematics' `sin_cos` against the standard library's (glibc's, correctly rounded in
//! practice) on many random angles: the joint range and beyond, the points where the
//! reduction changes quadrant, tiny angles and the special values.

mod common;

use rand::Rng;
use wbc_dynamics::sincos::{sin_cos, REDUCTION_LIMIT};

/// Distance in units in the last place of `want`: the gap from `|want|` to the next
/// larger double.
fn ulps(got: f64, want: f64) -> f64 {
    let a = want.abs();
    (got - want).abs() / (f64::from_bits(a.to_bits() + 1) - a)
}

fn check(x: f64, worst: &mut (f64, f64)) {
    let (s, c) = sin_cos(x);
    let (ws, wc) = x.sin_cos();
    // Within an ulp of each value where it is not tiny; near a zero of sin or cos the
    // reduction's absolute error (below 10⁻¹⁸ of the angle's size) is what is left.
    for (got, want) in [(s, ws), (c, wc)] {
        let abs = (got - want).abs();
        assert!(
            ulps(got, want) <= 1.0 || abs <= 1e-19 * x.abs().max(1.0),
            "sin_cos({x:e}) = ({s:e}, {c:e}), the standard library ({ws:e}, {wc:e})"
        );
        worst.0 = worst.0.max(ulps(got, want).min(1e3));
        worst.1 = worst.1.max(abs);
    }
    assert!(
        (s * s + c * c - 1.0).abs() <= 4.0 * f64::EPSILON,
        "s² + c² at {x:e}"
    );
}

#[test]
fn sin_cos_is_the_standard_librarys_to_an_ulp() {
    let mut rng = common::rng(31);
    let mut worst = (0.0, 0.0);
    for _ in 0..2_000_000 {
        check(rng.random_range(-7.0..7.0), &mut worst);
    }
    println!("joint range worst: {:.3} ulp, {:e} absolute", worst.0, worst.1);
    for _ in 0..200_000 {
        check(rng.random_range(-REDUCTION_LIMIT..REDUCTION_LIMIT), &mut worst);
    }
    // Around every quadrant boundary of the joint range, and exactly on them.
    for k in -8..=8 {
        let edge = k as f64 * std::f64::consts::FRAC_PI_4;
        for d in [0.0, 1e-15, -1e-15, 1e-9, -1e-9, 1e-6, -1e-6] {
            check(edge + d, &mut worst);
        }
    }
    for x in [
        0.0,
        -0.0,
        1e-300,
        -1e-300,
        1e-20,
        1e-8,
        f64::MIN_POSITIVE,
        REDUCTION_LIMIT,
        -REDUCTION_LIMIT,
    ] {
        check(x, &mut worst);
    }
    println!("worst: {:.3} ulp, {:e} absolute", worst.0, worst.1);
}

#[test]
fn beyond_the_reduction_and_for_special_values_it_is_the_standard_library() {
    for x in [1.5e5, -2.0e7, 1e300, f64::MAX] {
        assert_eq!(sin_cos(x), x.sin_cos());
    }
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let (s, c) = sin_cos(x);
        assert!(s.is_nan() && c.is_nan(), "{x}");
    }
    // Signed zero kept, as the standard library keeps it.
    assert!(sin_cos(-0.0).0.is_sign_negative());
}
