//! Angle helpers: wrapping to (−π, π] and choosing 2π-equivalents.

use std::f64::consts::{PI, TAU};

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    // `rem_euclid` is `a % TAU`, plus TAU when negative; for |a| < TAU the `%` (a libm `fmod`
    // call) is exactly `a`, so this skips it with a bit-identical result.
    let mut w = if a.abs() < TAU {
        if a < 0.0 {
            a + TAU
        } else {
            a
        }
    } else {
        a.rem_euclid(TAU)
    };
    if w > PI {
        w -= TAU;
    }
    w
}

/// The 2π-equivalent of `a` nearest to `reference` (for unwrapping a joint trajectory).
#[inline]
pub fn unwrap_near(a: f64, reference: f64) -> f64 {
    reference + wrap_pi(a - reference)
}

/// The distance between two angles modulo 2π, in [0, π].
#[inline]
pub fn angle_distance(a: f64, b: f64) -> f64 {
    wrap_pi(a - b).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_pi_maps_into_half_open_interval() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(255.6f64.to_radians()) - (-104.4f64).to_radians()).abs() < 1e-12);
    }

    #[test]
    fn unwrap_near_picks_the_nearest_equivalent() {
        let r = unwrap_near(-3.1, 3.1);
        assert!((r - (TAU - 3.1)).abs() < 1e-12);
        assert!(angle_distance(r, 3.1) < 0.1);
    }
}
