//! A bounded bracketing root search (regula falsi, Illinois variant) for the two places where
//! the generator needs the boundary of a monotone scalar condition: the position bound of the
//! safety layer and the landing point of the tracking law.
//!
//! It keeps a bracket `[good, bad]` with `f(good) ≤ 0 < f(bad)` and returns the last `good`,
//! so the answer always satisfies the condition it was asked for even if `f` is not monotone
//! or the iteration cap is hit. At most [`MAX_ITER`] evaluations of `f`.

/// Most evaluations of `f` in one search.
pub(crate) const MAX_ITER: usize = 40;

/// The last point with `f ≤ 0` found between `good` (`fg ≤ 0`) and `bad` (`fb > 0`); stops when
/// the bracket is narrower than `tol_x` or `f(good) ≥ −tol_f`.
pub(crate) fn boundary(
    f: impl Fn(f64) -> f64,
    mut good: f64,
    mut fg: f64,
    mut bad: f64,
    mut fb: f64,
    tol_x: f64,
    tol_f: f64,
) -> f64 {
    let mut last_good = None;
    for _ in 0..MAX_ITER {
        if (bad - good).abs() <= tol_x || fg >= -tol_f {
            break;
        }
        let (lo, hi) = (good.min(bad), good.max(bad));
        let mut x = good - fg * (bad - good) / (fb - fg);
        if !(x > lo && x < hi) {
            x = 0.5 * (good + bad);
        }
        let fx = f(x);
        if fx <= 0.0 {
            good = x;
            fg = fx;
            if last_good == Some(true) {
                fb *= 0.5;
            }
            last_good = Some(true);
        } else {
            bad = x;
            fb = fx;
            if last_good == Some(false) {
                fg *= 0.5;
            }
            last_good = Some(false);
        }
    }
    good
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_boundary_from_either_side_and_stays_feasible() {
        let f = |x: f64| x * x * x - 2.0;
        let r = boundary(f, 0.0, f(0.0), 3.0, f(3.0), 1e-15, 1e-14);
        assert!(f(r) <= 0.0 && (r - 2f64.cbrt()).abs() < 1e-12, "{r}");
        let g = |x: f64| 1.0 - x; // decreasing: good end on the right
        let r = boundary(g, 5.0, g(5.0), -1.0, g(-1.0), 1e-15, 1e-14);
        assert!(g(r) <= 0.0 && (r - 1.0).abs() < 1e-12, "{r}");
        // A step: never converges in f, but the bracket shrinks and the answer is feasible.
        let h = |x: f64| if x < 0.3 { -1.0 } else { 1.0 };
        let r = boundary(h, 0.0, -1.0, 1.0, 1.0, 1e-9, 0.0);
        assert!(h(r) <= 0.0 && r > 0.29, "{r}");
    }
}
