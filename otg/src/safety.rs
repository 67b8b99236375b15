//! The safety layer: per joint per tick, the interval of next accelerations `a'` (jerk
//! `(a' − a)/dt`) from which the brake of [`crate::brake`] still keeps every limit, and the
//! clamp of the desired `a'` into it. It runs last, on every tick of `track`.
//!
//! The interval is the intersection of
//! * the jerk and acceleration limits: `[a − δ, a + δ] ∩ [−A, A]`;
//! * the velocity limit: `|w(v', a')| ≤ V`, i.e. `v + dt·g(a') ∈ [−V, V]`, closed form through
//!   `g⁻¹` (with `|v| ≤ V` this implies `|v'| ≤ V`: `v'` lies between `v` and `w'`);
//! * the position limits: the brake from `(p', v', a')` stays within `[min, max]` all the way
//!   ([`crate::brake::Run`] gives its lowest and highest point). This bound is monotone in `a'`
//!   but not closed form: the desired `a'` is checked first (a cheap excursion bound, then the
//!   closed-form run), and only when it fails is the boundary searched between the brake's own
//!   `a'` (admissible) and the desired one, by [`crate::root::boundary`] (≤ 40 runs).
//!
//! From a state outside the safe set (only after [`crate::Generator::reset`] with such a
//! state) each bound is relaxed to what the brake itself reaches, so the interval is never
//! empty and the state comes back by braking.

use crate::limits::Plan;
use crate::num::{fmax, fmin};
use crate::root;

/// Whether (p, v, a) is in the safe set: the brake from it keeps every limit.
pub(crate) fn in_safe_set(plan: &Plan, p: f64, v: f64, a: f64) -> bool {
    let b = &plan.brake;
    if !(a.abs() <= plan.a && v.abs() <= plan.v && b.w(v, a).abs() <= plan.v) {
        return false;
    }
    let r = b.run(v, a);
    p + r.lo >= plan.min_p && p + r.hi <= plan.max_p
}

/// The acceleration and velocity part of the interval: `[lo, hi]` for `a'`, and a bound of
/// `|w(v', a')|` over it.
pub(crate) fn va_interval(plan: &Plan, v: f64, a: f64) -> (f64, f64, f64) {
    let b = &plan.brake;
    let dt = plan.dt;
    let mut lo = fmax(a - b.d, -b.a_max);
    let mut hi = fmin(a + b.d, b.a_max);
    // w(v', a') = v + dt·g(a') and v' = v + dt·a' are increasing in a': if both ends of the
    // jerk range keep them within ±V, the velocity bound does not cut (the common case: no
    // square root, no division).
    let (w_lo, w_hi) = (v + dt * b.g_odd(lo), v + dt * b.g_odd(hi));
    let (v_lo, v_hi) = (v + dt * lo, v + dt * hi);
    let vm = plan.v;
    if w_hi <= vm && v_hi <= vm && w_lo >= -vm && v_lo >= -vm {
        return (lo, hi, fmax(w_hi.abs(), w_lo.abs()));
    }
    let (vu, vl) = if v.abs() <= vm && b.w(v, a).abs() <= vm {
        (vm, vm)
    } else {
        // Outside: relax to what the brake reaches on this tick.
        let ab = b.step(v, a);
        let vb = v + ab * dt;
        let wb = v + dt * b.g_odd(ab);
        (fmax(fmax(vm, vb), wb), fmax(fmax(vm, -vb), -wb))
    };
    if w_hi > vu || v_hi > vu {
        let up = (vu - v) * plan.inv_dt;
        hi = fmin(fmin(hi, b.g_odd_inv(up)), up);
    }
    if w_lo < -vl || v_lo < -vl {
        let down = (-vl - v) * plan.inv_dt;
        lo = fmax(fmax(lo, b.g_odd_inv(down)), down);
    }
    (lo, hi, fmax(fmax(vu, vl), fmax(w_hi.abs(), w_lo.abs())))
}

/// Clamps the desired next acceleration into the safe interval.
pub(crate) fn clamp(plan: &Plan, p: f64, v: f64, a: f64, desired: f64) -> f64 {
    let (lo, hi, w_max) = va_interval(plan, v, a);
    #[cfg(debug_assertions)]
    debug_check_brake_is_admissible(plan, p, v, a, lo, hi);
    let cand = fmin(fmax(desired, lo), hi);
    position(plan, p, v, a, cand, w_max)
}

/// Debug builds (all tests) check the safety argument on every tick: the brake's own `a'` is
/// inside the velocity/acceleration interval, and from a state in the safe set it also keeps
/// the position bounds without any relaxation (to rounding).
#[cfg(debug_assertions)]
fn debug_check_brake_is_admissible(plan: &Plan, p: f64, v: f64, a: f64, lo: f64, hi: f64) {
    // Not counted as the tick's cost.
    let runs = crate::brake::RUNS.with(|c| c.get());
    check(plan, p, v, a, lo, hi);
    crate::brake::RUNS.with(|c| c.set(runs));
}

#[cfg(debug_assertions)]
fn check(plan: &Plan, p: f64, v: f64, a: f64, lo: f64, hi: f64) {
    let b = &plan.brake;
    let ab = b.step(v, a);
    // The velocity bound's own rounding: ε·(|v| + V)/dt in a' (ε·V in velocity).
    let tol = 1e-12 * b.d + 8.0 * f64::EPSILON * (a.abs() + (v.abs() + plan.v) / plan.dt);
    assert!(
        lo <= hi + tol && ab >= lo - tol && ab <= hi + tol,
        "brake {ab} outside [{lo}, {hi}] at v={v} a={a}"
    );
    if in_safe_set(plan, p, v, a) {
        let vb = v + ab * plan.dt;
        let pb = p + vb * plan.dt;
        let r = b.run(vb, ab);
        let tol = 1e-12 * plan.scale;
        assert!(
            pb + r.lo >= plan.min_p - tol && pb + r.hi <= plan.max_p + tol,
            "brake leaves [{}, {}]: {} {} from p={p} v={v} a={a}",
            plan.min_p,
            plan.max_p,
            pb + r.lo,
            pb + r.hi
        );
    }
}

/// The position part: `cand` if the brake from the state it leads to stays in range, else the
/// admissible `a'` nearest to it on the way to the brake's own. `w_max` bounds `|w|` after
/// the tick.
fn position(plan: &Plan, p: f64, v: f64, a: f64, cand: f64, w_max: f64) -> f64 {
    let b = &plan.brake;
    let dt = plan.dt;
    let next = |ap: f64| {
        let vp = v + ap * dt;
        (p + vp * dt, vp)
    };
    let (pc, vc) = next(cand);
    let e = b.excursion_bound_with(vc, cand, w_max);
    if pc - e >= plan.min_p && pc + e <= plan.max_p {
        return cand;
    }
    let ext = |ap: f64| {
        let (pp, vp) = next(ap);
        let r = b.run(vp, ap);
        (pp + r.lo, pp + r.hi)
    };
    let (lc, hc) = ext(cand);
    if lc >= plan.min_p && hc <= plan.max_p {
        return cand;
    }
    let ab = b.step(v, a);
    let (lb, hb) = ext(ab);
    let (min_e, max_e) = (fmin(plan.min_p, lb), fmax(plan.max_p, hb));
    let viol = |ap: f64| {
        let (l, h) = ext(ap);
        fmax(min_e - l, h - max_e)
    };
    let vc = fmax(min_e - lc, hc - max_e);
    if vc <= 0.0 {
        return cand;
    }
    let vb = fmax(min_e - lb, hb - max_e);
    root::boundary(viol, ab, vb, cand, vc, 1e-10 * b.d, 1e-13 * plan.scale)
}
