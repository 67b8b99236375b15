//! The complete search by elimination: every root of a pose from the real roots of one
//! polynomial, with fixed work.
//!
//! Per offset sign: build `Φ` ([`super::elimination`], a few hundred flops), isolate its real
//! roots on `[c_min, 1]` ([`super::isolate`], Bernstein subdivision by default), then per root
//! one evaluation of `g` (all branches at once, [`Solver::sample`]) picks the branch whose `g`
//! vanishes there — and rejects the roots the squaring added for the spherical and
//! cylindrical I arms — and a few secant steps on that branch's `g` polish the root to f64
//! precision. `Φ`'s roots are exact to rounding of its coefficients, which is far from f64
//! precision where `w` passes close to the base axis (measured: up to 4e-7 in `c`); `g` is
//! the equation the check judges, so it has the last word. The roots then go through the same
//! bookkeeping as the grid search's ([`super::roots`]).
//!
//! Three places where `Φ` alone is not enough, each measured in the sweep and handled here:
//! where `w` passes the base axis closer than `Φ` resolves (fewer than [`TURNING_DIGITS`]
//! digits at the turning point), `g` is also sampled around it and its sign changes refined
//! ([`Solver::turning_brackets`]); two branches' roots closer than `Φ` resolves show as one
//! root or a touching point, so every branch whose `g` is below [`TOUCHING_G`] there is
//! polished; and within [`FOLD_NEAR`] of an elbow fold, where `g` goes as the square root of
//! the distance (and the two elbows' roots crowd), the fold is located and both elbows' roots
//! are polished in `u`, `c = fold ± u²`, where `g` is smooth ([`Solver::polish_beside_fold`]).
//!
//! Work per sign, at most: `Φ` once; [`MAX_SPLITS`](super::isolate::MAX_SPLITS)
//! subdivisions and one refinement (≤ 60 Newton steps on `Φ`) per root; per root (≤ 12) one
//! `g` to pick the branch (three when a side is past its fold) and, per branch polished (≤ 4),
//! one step and at most [`POLISH_EVALUATIONS`] secant steps, or per side beside its fold one
//! step, ≤ [`FOLD_STEPS`] to locate the fold and ≤ 11 for each of its two elbows: ≤ 61 `g` a
//! root. Where `Φ` is unresolved at the turning point: 17 `g` samples and ≤ 24 brackets refined
//! (≤ 60 each). A pose whose `Φ` vanishes identically (a continuum of solutions) falls back to
//! the grid search ([`super::scan`]) for that sign.

use super::elimination::Elimination;
use super::isolate::{self, Isolation, PolyRoot, PolyRoots};
use super::scan::{hand_axis, Root, RootSet};
use super::Solver;
use crate::pose::Pose;
use crate::ArmKind;

/// Significant digits `Φ` must keep at the turning point for its roots there to be trusted;
/// with fewer, `g` is sampled around it ([`Solver::turning_brackets`]).
pub(super) const TURNING_DIGITS: i32 = 6;

/// Distance in `c` from an elbow fold below which a root is polished in the fold's coordinate
/// (`c = fold ± u²`) rather than in `c` (measured: a root 4e-7 from its fold, where the secant
/// in `c` settled on the fold; two elbows' roots 3e-6 apart beside theirs).
const FOLD_NEAR: f64 = 1e-3;

/// The smallest `u` the fold polish starts from, and its smallest first step: `u² = 1e-12` in
/// `c`, thousands of ulps, so that two starting points differ in `c` and `g` (measured: a root
/// 3.6e-13 from its fold, |det J| = 3.1e-3, lost when both points rounded to the fold itself).
const FOLD_U_MIN: f64 = 1e-6;

/// Secant steps locating an elbow fold, at most.
const FOLD_STEPS: u32 = 6;
/// `|g|` below which a root polished beside a fold is kept (the root's check then decides).
/// Where the root is the fold itself to rounding, the fold is located only to about 1e-15 in
/// `c`, and `g` there to about its square root (measured: 1.5e-9 at a root 2e-15 from its
/// fold, |det J| = 2.5e-2, lost with a bound of 1e-9).
const FOLD_ROOT_G: f64 = 1e-7;

/// At a root of `Φ`, every articulated branch whose `|g|` is below this is polished, not only
/// the one nearest zero (two branches' roots within Φ's resolution of each other, or beside
/// an elbow fold: measured, the generating elbow's root 3e-5 from the other's).
const TOUCHING_G: f64 = 1e-3;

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
        // A root of Φ may stand for two branches' roots closer than Φ resolves (a touching
        // point of Φ; or the two elbows of a side beside their fold, where their g nearly
        // agree): each branch whose g is small there is polished, the one nearest zero first.
        let mut folds_done = [false; 2];
        let mut polish = |arm: usize, g0: f64, evaluations: u32| {
            let side = arm / 2;
            if folds_done[side] {
                return;
            }
            // Clamped beside a fold, so that a step across it still sees a continuous g; a
            // point beyond the fold is no solution, so it never counts as the best.
            let sample = |c: f64| self.sample(target, &y, s, c, Some(side));
            let h = 1e-7 * c0.max(1e-3);
            let c1 = if c0 + h <= 1.0 { c0 + h } else { c0 - h };
            let at1 = sample(c1);
            // Within FOLD_NEAR of an elbow fold g goes as the root of the distance, and a
            // secant on it in c stalls or settles on the fold: there both elbows' roots are
            // polished in the coordinate u, c = fold ± u², in which g is smooth.
            let (m0, m1) = (first.margin[side], at1.margin[side]);
            let fold_distance = (m0 * (c1 - c0) / (m1 - m0)).abs();
            if kind == ArmKind::Articulated && fold_distance < FOLD_NEAR {
                folds_done[side] = true;
                let (found, spent) = self.polish_beside_fold(side, [(c0, m0), (c1, m1)], sample);
                for (c, elbow) in found.into_iter().flatten() {
                    let evaluations = evaluations + 1 + spent;
                    roots.push(Root { c, sign: s, arm: (2 * side + elbow) as u8, evaluations });
                }
                return;
            }
            let admissible = kind != ArmKind::Articulated || at1.margin[side] >= 0.0;
            let (c, spent) = secant([(c0, g0, true), (c1, at1.g[arm], admissible)], self.grid[0], |c| {
                let at = sample(c);
                (at.g[arm], kind != ArmKind::Articulated || at.margin[side] >= 0.0)
            });
            let evaluations = evaluations + 1 + spent;
            roots.push(Root { c, sign: s, arm: arm as u8, evaluations });
            if kind == ArmKind::Spherical {
                roots.push(Root { c, sign: s, arm: 1 - arm as u8, evaluations });
            }
        };
        polish(arm, g0, evaluations);
        if kind == ArmKind::Articulated {
            for other in 0..branches {
                if other != arm && first.valid[other] && first.g[other].abs() < TOUCHING_G {
                    polish(other, first.g[other], 0);
                }
            }
        }
    }
}

impl Solver {
    /// Both elbows' roots of one shoulder side beside its elbow fold: the fold located by the
    /// secant method on the elbow discriminant from two samples `(c, margin)`, then `g` solved
    /// in `u`, `c = fold + d u²` (`d` toward the reachable side; elbow 0 for `u ≥ 0`, elbow 1
    /// below), where it is smooth on each side (in `c` it goes as `√|c − fold|`), from both
    /// sides. Returns the roots found (`c`, elbow) and the evaluations of `g` spent.
    fn polish_beside_fold(
        &self,
        side: usize,
        start: [(f64, f64); 2],
        sample: impl Fn(f64) -> super::scan::Sample,
    ) -> ([Option<(f64, usize)>; 2], u32) {
        let c_min = self.grid[0];
        let [(c0, m0), (c1, m1)] = start;
        let mut spent = 0;
        let (mut a, mut b) = ((c0, m0), (c1, m1));
        for _ in 0..FOLD_STEPS {
            let Some(next) = secant_step(a, b, c_min, 4.0) else {
                break;
            };
            let m = sample(next).margin[side];
            spent += 1;
            (a, b) = (b, (next, m));
        }
        let fold = b.0;
        // The discriminant grows toward the reachable side.
        let toward = if (m1 - m0) * (c1 - c0) > 0.0 { 1.0 } else { -1.0 };
        let at_u = |u: f64| (fold + toward * u * u).clamp(c_min, 1.0);
        // One function of u on the whole line, elbow 0 for u ≥ 0 and elbow 1 below: continuous
        // at the fold (both elbows meet there) and smooth on each side, so a root just past
        // the fold on either elbow is a root of it. Solved from both sides.
        let g = |u: f64| sample(at_u(u)).g[2 * side + usize::from(u < 0.0)];
        let u0 = ((c0 - fold) * toward).max(0.0).sqrt().max(FOLD_U_MIN);
        let mut found = [None; 2];
        for (slot, start) in found.iter_mut().zip([u0, -u0]) {
            let next = start + start.signum() * (start.abs() * 1e-3).max(FOLD_U_MIN);
            let (ga, gb) = (g(start), g(next));
            spent += 2;
            let (u, more) = secant([(start, ga, true), (next, gb, true)], -1.0, |u| (g(u), true));
            spent += more + 1;
            // Kept if it is a root: in u the secant reaches rounding (≈ 1e-16), or the fold's own
            // resolution where the root is the fold (see FOLD_ROOT_G).
            if g(u).abs() < FOLD_ROOT_G {
                *slot = Some((at_u(u), usize::from(u < 0.0)));
            }
        }
        (found, spent)
    }
}

/// The secant method on `f` from two points `(c, f(c), admissible)`, inside `[c_min, 1]`, for
/// at most [`POLISH_EVALUATIONS`] further evaluations: stops when a step is within a few ulps
/// or `f` is zero. `f` also says whether its point is a solution at all (beyond an elbow fold
/// `g`'s is not). Returns the point of smallest `|f|` among the first and the admissible
/// points seen (or the first secant step, unevaluated, when it corrects `c0` by less than
/// 1e-12), and the evaluations spent.
fn secant(start: [(f64, f64, bool); 2], c_min: f64, mut f: impl FnMut(f64) -> (f64, bool)) -> (f64, u32) {
    let [(c0, f0, _), (c1, f1, admissible)] = start;
    let mut best = (c0, f0);
    if f0 == 0.0 {
        return (c0, 0);
    }
    if admissible && f1.abs() < best.1.abs() {
        best = (c1, f1);
    }
    let (mut x0, mut x1) = ((c0, f0), (c1, f1));
    let mut evaluations = 0;
    while evaluations < POLISH_EVALUATIONS && x1.1 != 0.0 {
        let Some(next) = secant_step(x0, x1, c_min, 2.0) else {
            break;
        };
        // The first step from a start already within 1e-12 (Φ's root, well conditioned): the
        // secant's error is the product of the two points' errors (≤ 1e-12 × 1e-7, times
        // g″/2g′), below f64 precision, so the step is taken without evaluating g there.
        if evaluations == 0 && f0.abs() <= f1.abs() && (next - c0).abs() <= 1e-12 * c0.abs().max(1e-3) {
            return (next, 0);
        }
        let (fn_, admissible) = f(next);
        evaluations += 1;
        x0 = x1;
        x1 = (next, fn_);
        if admissible && fn_.abs() < best.1.abs() {
            best = x1;
        }
    }
    (best.0, evaluations)
}

/// The secant step from the points `a` and `b` (`(c, f(c))`, `b` the newer), inside
/// `[c_min, 1]`; `None` where the secant is flat or undefined, or the step moves `b` by at most
/// `ulps` ulps (converged).
#[inline]
fn secant_step(a: (f64, f64), b: (f64, f64), c_min: f64, ulps: f64) -> Option<f64> {
    let slope = (b.1 - a.1) / (b.0 - a.0);
    if !(slope.is_finite() && slope != 0.0) {
        return None;
    }
    let next = (b.0 - b.1 / slope).clamp(c_min, 1.0);
    if (next - b.0).abs() <= ulps * f64::EPSILON * next.abs() {
        return None;
    }
    Some(next)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secant_polishes_a_root_known_to_1e_7_to_f64_precision() {
        let g = |c: f64| (c - 0.61).sin() * (2.0 + c);
        let (a, b) = (0.61 + 1e-7, 0.61 + 2e-7);
        let (c, spent) = secant([(a, g(a), true), (b, g(b), true)], 0.01, |c| (g(c), true));
        assert!((c - 0.61).abs() <= 2.0 * f64::EPSILON, "{c}");
        assert!(spent <= 5, "{spent}");
    }
}
