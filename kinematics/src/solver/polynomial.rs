//! The complete search by elimination: every root of a pose from the real roots of one
//! polynomial, with fixed work.
//!
//! Per offset sign: build `Φ` ([`super::elimination`], a few hundred flops), isolate its real
//! roots on `[c_min, 1]` ([`super::isolate`], Bernstein subdivision by default), then per root
//! one evaluation of `g` (all branches at once, [`Solver::sample`]) picks the branch whose `g`
//! vanishes there — and rejects the roots the squaring added for the spherical and
//! cylindrical I arms — and a few secant steps on that branch's `g` polish the root to f64
//! precision. `Φ`'s roots are exact to rounding of its coefficients, which is far from f64
//! precision where `w` passes close to the base axis (measured: up to 1e-8 in `c`); `g` is
//! the equation the check judges, so it has the last word. The roots then go through the same
//! bookkeeping as the grid search's ([`super::roots`]).
//!
//! Work per sign, at most: `Φ` once; [`MAX_SPLITS`](super::isolate::MAX_SPLITS)
//! subdivisions and one Illinois refinement (≤ 60 Horner evaluations) per root; per root
//! (≤ 12) one `g` to pick the branch (three beside a fold) and [`POLISH_EVALUATIONS`] to
//! polish. A pose whose `Φ` vanishes identically (a continuum of solutions) falls back to the
//! grid search ([`super::scan`]) for that sign.

use super::elimination::Elimination;
use super::isolate::{self, Isolation, PolyRoot, PolyRoots};
use super::scan::{hand_axis, Root, RootSet};
use super::Solver;
use crate::pose::Pose;
use crate::ArmKind;

/// Significant digits `Φ` must keep at the turning point for its roots there to be trusted;
/// with fewer, `g` is sampled around it ([`Solver::turning_brackets`]).
pub(super) const TURNING_DIGITS: i32 = 6;

/// `g` evaluations of a root's secant polish, at most.
pub(super) const POLISH_EVALUATIONS: u32 = 8;

impl Solver {
    /// Builds `Φ` for sign `s` and isolates its roots on `[c_min, 1]` into `out`; false when `Φ`
    /// vanishes identically (the grid search must take this sign) or the arm has no `Φ`.
    pub(super) fn eliminate(&self, target: &Pose, s: f64, method: Isolation, out: &mut PolyRoots) -> bool {
        out.len = 0;
        let y = hand_axis(target);
        let m = &self.manipulator;
        let Some(phi) = Elimination::of(m.arm(), &target.position, &y, m.wrist().offset) else {
            return false;
        };
        if phi.degenerate() {
            return false;
        }
        let phi = if s > 0.0 { phi } else { phi.mirrored() };
        *out = isolate::roots(method, &phi.coefficients, phi.degree, self.grid[0], 1.0);
        out.unresolved_turning =
            self.turning_c(target, s).is_some_and(|c| phi.unresolved_at(c, TURNING_DIGITS));
        true
    }

    /// The `c` of sign `s` where the forearm point passes closest to the base axis (see
    /// [`crate::Arm::turning_point`]), if the arm has one there.
    fn turning_c(&self, target: &Pose, s: f64) -> Option<f64> {
        let y = hand_axis(target);
        let (k0, _) = self.manipulator.arm().turning_point(&target.position, &y)?;
        (k0 * s > 0.0).then(|| 0.5 * self.manipulator.wrist().offset / k0.abs())
    }

    /// Picks the branch of one root of `Φ` by one `g` evaluation, polishes it on that branch's
    /// `g` and adds it to `roots` (for the spherical arm, whose two branches share `z_F`, on
    /// both); a root of the squared equation that is not one of `g` is dropped.
    pub(super) fn polish_root(&self, target: &Pose, s: f64, root: &PolyRoot, roots: &mut RootSet) {
        let y = hand_axis(target);
        let kind = self.manipulator.arm().kind();
        let branches = kind.branch_count();
        let c0 = root.c.clamp(self.grid[0], 1.0);
        let first = self.sample(target, &y, s, c0, None);
        let mut evaluations = 1;
        // The branch whose g is nearest zero; a side beyond its elbow fold (the root on the
        // fold, rounded to the unreachable side) with its discriminant clamped to zero.
        let mut pick: Option<(usize, f64)> = None;
        let mut consider = |b: usize, g: f64| {
            if pick.is_none_or(|(_, best)| g.abs() < best.abs()) {
                pick = Some((b, g));
            }
        };
        for b in 0..branches {
            if first.valid[b] {
                consider(b, first.g[b]);
            }
        }
        if kind == ArmKind::Articulated {
            for side in 0..2 {
                if !first.valid[2 * side] {
                    let clamped = self.sample(target, &y, s, c0, Some(side));
                    evaluations += 1;
                    consider(2 * side, clamped.g[2 * side]);
                    consider(2 * side + 1, clamped.g[2 * side + 1]);
                }
            }
        }
        let Some((arm, g0)) = pick else {
            return;
        };
        // Squaring (spherical, cylindrical I) added the roots of (1 − z_F·y)/2 − c² = 0,
        // where g = 1 − 2c² − that: nearer to the mirrored equation than to g's.
        if matches!(kind, ArmKind::Spherical | ArmKind::CylindricalI) {
            let mirrored = 1.0 - 2.0 * c0 * c0 - g0;
            if mirrored.abs() < g0.abs() {
                return;
            }
        }
        let side = arm / 2;
        // Clamped beside a fold, so that a step across it still sees a continuous g; a point
        // beyond the fold is no solution, so it never counts as the best.
        let g = |c: f64| {
            let sample = self.sample(target, &y, s, c, Some(side));
            (sample.g[arm], kind != ArmKind::Articulated || sample.margin[side] >= 0.0)
        };
        let (c, spent) = secant(c0, g0, self.grid[0], g);
        evaluations += spent;
        roots.push(Root { c, sign: s, arm: arm as u8, evaluations });
        if kind == ArmKind::Spherical {
            roots.push(Root { c, sign: s, arm: 1 - arm as u8, evaluations });
        }
    }
}

/// The secant method on `g` from `(c0, g0)`, inside `[c_min, 1]`, for at most
/// [`POLISH_EVALUATIONS`] evaluations: stops when a step is within a few ulps or `g` is zero.
/// `g` also says whether its point is a solution at all (beyond an elbow fold it is not).
/// Returns the point of smallest `|g|` among `c0` and the admissible points seen, and the
/// evaluations spent.
fn secant(c0: f64, g0: f64, c_min: f64, mut g: impl FnMut(f64) -> (f64, bool)) -> (f64, u32) {
    let mut best = (c0, g0);
    if g0 == 0.0 {
        return (c0, 0);
    }
    // A first step small against any feature of g (the base axis and the folds are ≥ 1e-6
    // away in c at the roots it has to polish) and large against Φ's error at the root.
    let h = 1e-7 * c0.max(1e-3);
    let mut x0 = (c0, g0);
    let c1 = if c0 + h <= 1.0 { c0 + h } else { c0 - h };
    let (g1, admissible) = g(c1);
    let mut x1 = (c1, g1);
    let mut evaluations = 1;
    if admissible && g1.abs() < best.1.abs() {
        best = x1;
    }
    while evaluations < POLISH_EVALUATIONS && x1.1 != 0.0 {
        let slope = (x1.1 - x0.1) / (x1.0 - x0.0);
        if !(slope.is_finite() && slope != 0.0) {
            break;
        }
        let next = (x1.0 - x1.1 / slope).clamp(c_min, 1.0);
        if (next - x1.0).abs() <= 2.0 * f64::EPSILON * next.abs() {
            break;
        }
        let (gn, admissible) = g(next);
        evaluations += 1;
        x0 = x1;
        x1 = (next, gn);
        if admissible && gn.abs() < best.1.abs() {
            best = x1;
        }
    }
    (best.0, evaluations)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secant_polishes_a_root_known_to_1e_7_to_f64_precision() {
        let g = |c: f64| (c - 0.61).sin() * (2.0 + c);
        let (c, spent) = secant(0.61 + 1e-7, g(0.61 + 1e-7), 0.01, |c| (g(c), true));
        assert!((c - 0.61).abs() <= 2.0 * f64::EPSILON, "{c}");
        assert!(spent <= 5, "{spent}");
    }
}
