//! Scalar helpers for the tick: `max`/`min` as single compare-selects (the values on the tick
//! are finite by construction, so `f64::max`'s NaN handling is not needed) and `floor`/`ceil`
//! without a libm call (the workspace builds for baseline x86-64, without `roundsd`).

/// `max(a, b)` for non-NaN operands.
#[inline(always)]
pub(crate) fn fmax(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

/// `min(a, b)` for non-NaN operands.
#[inline(always)]
pub(crate) fn fmin(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// 2^52: from here on every f64 is an integer (below it, one may end in .5 up to 2^52 itself).
const INTEGERS_FROM: f64 = 4_503_599_627_370_496.0;

/// `x` truncated toward zero, exactly; `None` for NaN and for |x| ≥ 2^52, integers already,
/// which [`floor`] and [`ceil`] return as they are.
#[inline(always)]
fn truncated(x: f64) -> Option<f64> {
    if x.is_nan() || x.abs() >= INTEGERS_FROM {
        None
    } else {
        Some(x as i64 as f64)
    }
}

/// `⌊x⌋`: exact for |x| < 2^52, and every f64 beyond is an integer already.
#[inline(always)]
pub(crate) fn floor(x: f64) -> f64 {
    match truncated(x) {
        Some(t) if t > x => t - 1.0,
        Some(t) => t,
        None => x,
    }
}

/// `⌈x⌉`, see [`floor`].
#[inline(always)]
pub(crate) fn ceil(x: f64) -> f64 {
    match truncated(x) {
        Some(t) if t < x => t + 1.0,
        Some(t) => t,
        None => x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_and_ceil_agree_with_std() {
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.5,
            -2.5,
            1e15 + 0.5,
            -1e15 - 0.5,
            4e15,
            // Between 4e15 and 2^52 an f64 can still end in .5 (the cut-off was 4e15 once).
            4.2e15 + 0.5,
            -4.2e15 - 0.5,
            INTEGERS_FROM - 0.5,
            -(INTEGERS_FROM - 0.5),
            INTEGERS_FROM,
            1e300,
            -1e300,
            3.0 - 1e-15,
        ] {
            assert_eq!(floor(x), x.floor(), "floor {x}");
            assert_eq!(ceil(x), x.ceil(), "ceil {x}");
        }
        assert_eq!(fmax(1.0, 2.0), 2.0);
        assert_eq!(fmin(1.0, 2.0), 1.0);
    }
}
