//! Range checks of configuration values, each naming its key.

use crate::KeyError;

/// A number as a person reads it: scientific notation when huge or tiny (`1e300`, not
/// 301 digits).
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `v` is finite and > 0.
pub fn positive(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a finite number > 0, got {}", num(v)),
        ))
    }
}

/// `v` is finite and ≥ 0.
pub fn non_negative(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a finite number ≥ 0, got {}", num(v)),
        ))
    }
}

/// `v` is finite.
pub fn finite(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(KeyError::new(key, format!("must be finite, got {v}")))
    }
}

/// Upper bound of a quantity already known to be finite and in sign: what no iCub (or any
/// humanoid of its size) would use, so that a typo of a few orders of magnitude is caught
/// when the file is read, with its line, instead of surfacing as a diverging law or
/// simulation, or a start-up that hangs.
pub fn at_most(key: &str, v: f64, max: f64, unit: &str) -> Result<(), KeyError> {
    if v.abs() <= max {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!(
                "{} {unit} is beyond the plausible range (at most {} {unit})",
                num(v),
                num(max)
            ),
        ))
    }
}

/// `check` on every element of the array at `key`, named `key[i]`.
pub fn each(
    key: &str,
    values: &[f64],
    check: impl Fn(&str, f64) -> Result<(), KeyError>,
) -> Result<(), KeyError> {
    for (i, v) in values.iter().enumerate() {
        check(&format!("{key}[{i}]"), *v)?;
    }
    Ok(())
}

/// One side of a sole rectangle in its sole frame (`sole_x` heel to toe, `sole_y` inner to
/// outer edge of the left foot, m): `[lower, upper]` around the frame's origin, as the
/// controller's `sole_x`/`sole_y` and the plant's `contact.sole_x`/`sole_y` are written.
/// At least [`MIN_SOLE_WIDTH`] wide: a sole of a nanometre is a typo, and would hold the
/// centre of pressure at a point.
pub fn sole_interval(key: &str, v: [f64; 2]) -> Result<(), KeyError> {
    if !(v.iter().all(|x| x.is_finite()) && v[0] < 0.0 && v[1] > 0.0) {
        return Err(KeyError::new(
            key,
            format!(
                "must be [lower, upper] with lower < 0 < upper (m, around the sole origin), got [{}, {}]",
                num(v[0]),
                num(v[1])
            ),
        ));
    }
    if v[1] - v[0] < MIN_SOLE_WIDTH {
        return Err(KeyError::new(
            key,
            format!(
                "[{}, {}] is {} m wide: a sole is at least {MIN_SOLE_WIDTH} m wide",
                num(v[0]),
                num(v[1]),
                num(v[1] - v[0])
            ),
        ));
    }
    Ok(())
}

/// The narrowest sole side [`sole_interval`] accepts, m (the iCub's is 7 cm by 16 cm).
pub const MIN_SOLE_WIDTH: f64 = 0.02;
