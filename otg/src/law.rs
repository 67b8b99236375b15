//! The tracking law: the desired next acceleration of one joint, before the safety layer.
//!
//! In error coordinates `e = x − x*` (the target seen as a trajectory of the same model, see
//! [`crate::target`]) the error is again a triple integrator, driven by `u − j*`. The law is
//! "land on the target": pick the `a'` after which braking the error (the brake of
//! [`crate::brake`], with the limits left over by the target's own motion) ends exactly at
//! zero error, i.e. the root of `L(a') = e_p' + D(e_v', e_a')`, where `D` is the brake's
//! displacement. `L` is increasing in `a'`. Cases, cheapest first:
//!
//! 1. In sync: following the target's jerk leaves the error within rounding → `a' = a + j*·dt`.
//! 2. Near (tiny errors, hysteresis flag per joint): linear feedback on the error with all
//!    three poles at 0.5 per tick, while each of its jerk terms stays below 3 % of the jerk
//!    left over (it starts below 0.3 %; its transient growth is at most 1.9×). It takes over
//!    the rounding-level residue of a landing, which the landing itself would chase forever.
//! 3. Far: even the largest (smallest) `a'` leaves `L` negative (positive) by more than the
//!    brake's excursion bound → that extreme, without evaluating a brake (the approach).
//! 4. On the landing curve: the error brake's own next step keeps `L` (consistency of the
//!    brake), so if `L` is zero within rounding there, take it (the landing itself). If the
//!    last tick already landed onto the same static target and the safety layer did not clamp
//!    it, the step is taken without evaluating `L` (the brake is a feedback law: v and a are
//!    re-solved every tick; the position residue is left to case 2 at the end).
//! 5. Otherwise the root in the bracket between that step and the extreme, or the extreme if
//!    the root lies beyond (≤ 40 brake evaluations; this happens on the tick where the
//!    approach turns into the landing, or when the target moves off the landing curve).
//!
//! Far away this is the time-optimal-style "accelerate as hard as allowed while a stop onto the
//! target remains possible, then brake onto it" (a nested braking law, not saturated linear
//! feedback). It lands exactly (to rounding), with no oscillation or chattering; the linear
//! law then removes the residue and the state stays in case 1.

use crate::brake::Brake;
use crate::limits::Plan;
use crate::num::fmax;
use crate::root;
use crate::target::{Mode, Target};

/// The error brake never plans with less than this fraction of a limit, even when the target's
/// own motion uses more (the safety layer has the last word anyway).
const REL_FLOOR: f64 = 0.1;

/// The triple pole of the linear law near the target (per tick; 0 would be deadbeat).
const POLE: f64 = 0.5;
/// The linear law runs while each of its three jerk terms is below this fraction of the jerk
/// left over by the target, and starts only below a tenth of it (hysteresis: its transient
/// growth stays inside).
const LINEAR_STAY: f64 = 0.03;
const LINEAR_ENTER: f64 = 0.003;

/// Which case of the law produced the desired acceleration (for tests and statistics).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Case {
    InSync,
    Linear,
    Far,
    Landing,
    Root,
}

/// The desired next acceleration toward `t` from (p, v, a). `mode` is the joint's memory of
/// the last tick, updated here (the caller clears `landing_q` if the safety layer clamps).
pub(crate) fn desired(plan: &Plan, p: f64, v: f64, a: f64, t: &Target, mode: &mut Mode) -> (f64, Case) {
    let (ap, case) = choose(plan, p, v, a, t, mode);
    mode.linear = match case {
        Case::Linear => true,
        Case::InSync => mode.linear,
        _ => false,
    };
    mode.landing_q = if matches!(case, Case::Landing | Case::Root) && t.is_static() { t.q } else { f64::NAN };
    (ap, case)
}

fn choose(plan: &Plan, p: f64, v: f64, a: f64, t: &Target, mode: &Mode) -> (f64, Case) {
    let dt = plan.dt;
    let a0 = a + t.j * dt;
    let v0 = v + a0 * dt;
    let p0 = p + v0 * dt;
    let (ep, ev, ea) = (p0 - t.q, v0 - t.v, a0 - t.a);
    let (sp, sv, sa) = plan.tau_sync(t.q, !t.is_static());
    if ep.abs() <= sp && ev.abs() <= sv && ea.abs() <= sa {
        return (a0, Case::InSync);
    }
    // Near: linear error feedback with all three poles at POLE, on the previous error
    // e_prev = Φ⁻¹·e0: Δ³ε = s·dt³ with characteristic polynomial (z − POLE)³.
    let jr = fmax(plan.j - t.j.abs(), REL_FLOOR * plan.j);
    {
        let (xp, xv, xa) = (ep - ev * dt, ev - ea * dt, ea);
        let c = 1.0 - POLE;
        let tp = c * c * c * xp * plan.inv_dt * plan.inv_dt * plan.inv_dt;
        let tv = c * c * (1.0 + 2.0 * POLE) * xv * plan.inv_dt * plan.inv_dt;
        let ta = (1.0 - POLE * POLE * POLE) * xa * plan.inv_dt;
        let size = fmax(fmax(tp.abs(), tv.abs()), ta.abs());
        let bound = if mode.linear { LINEAR_STAY } else { LINEAR_ENTER } * jr;
        if size <= bound {
            return (a0 - (tp + tv + ta) * dt, Case::Linear);
        }
    }
    let rb = if t.a == 0.0 && t.j == 0.0 && ea.abs() <= plan.a {
        plan.brake
    } else {
        Brake::new(fmax(fmax(plan.a - t.a.abs(), REL_FLOOR * plan.a), ea.abs()), jr * dt, dt, plan.inv_dt)
    };
    let err = |ap: f64| {
        let vp = v + ap * dt;
        (p + vp * dt - t.q, vp - t.v, ap - t.a)
    };
    let land = |ap: f64| {
        let (e_p, e_v, e_a) = err(ap);
        e_p + rb.displacement(e_v, e_a)
    };
    let (lo, hi) = (a0 - rb.d, a0 + rb.d);
    let (hp, hv, ha) = err(hi);
    if hp + rb.excursion_bound(hv, ha) < 0.0 {
        return (hi, Case::Far);
    }
    let (lp, lv, la) = err(lo);
    if lp - rb.excursion_bound(lv, la) > 0.0 {
        return (lo, Case::Far);
    }
    // The error brake's step from the previous error (e_prev = Φ⁻¹·e0).
    let ab = t.a + rb.step(ev - ea * dt, ea);
    if mode.landing_q == t.q && t.is_static() {
        // Landed onto this same static target last tick, unclamped: the brake's step keeps
        // the landing (it is a feedback law, so rounding does not accumulate in v and a).
        return (ab, Case::Landing);
    }
    let fb = land(ab);
    // The closed-form run's own rounding over thousands of ticks reaches ~50 ε of these.
    let tol = 128.0 * f64::EPSILON * (1.0 + p.abs() + t.q.abs() + ep.abs());
    if fb.abs() <= tol {
        return (ab, Case::Landing);
    }
    let tol_x = 1e-12 * rb.d;
    if fb < 0.0 {
        let fh = land(hi);
        if fh <= 0.0 {
            return (hi, Case::Far);
        }
        (root::boundary(land, ab, fb, hi, fh, tol_x, tol), Case::Root)
    } else {
        let fl = land(lo);
        if fl >= 0.0 {
            return (lo, Case::Far);
        }
        (root::boundary(land, lo, fl, ab, fb, tol_x, tol), Case::Root)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The linear law's error, in jerk units (e_p/dt³, e_v/dt², e_a/dt), and its three terms.
    fn terms(x: [f64; 3]) -> [f64; 3] {
        let c = 1.0 - POLE;
        [c * c * c * x[0], c * c * (1.0 + 2.0 * POLE) * x[1], (1.0 - POLE * POLE * POLE) * x[2]]
    }

    #[test]
    fn the_linear_law_has_its_three_poles_at_pole_and_stays_inside_its_hysteresis_box() {
        // From every corner of the entry box (each term ≤ 1), the largest term over time.
        let mut worst = 0.0f64;
        for corner in 0..8 {
            let t: Vec<f64> = (0..3).map(|k| if corner >> k & 1 == 1 { 1.0 } else { -1.0 }).collect();
            let c = 1.0 - POLE;
            let mut x =
                [t[0] / (c * c * c), t[1] / (c * c * (1.0 + 2.0 * POLE)), t[2] / (1.0 - POLE.powi(3))];
            for _ in 0..200 {
                let s = -terms(x).iter().sum::<f64>();
                x = [x[0] + x[1] + x[2] + s, x[1] + x[2] + s, x[2] + s];
                worst = worst.max(terms(x).iter().fold(0.0f64, |m, v| m.max(v.abs())));
            }
            assert!(terms(x).iter().all(|v| v.abs() < 1e-40), "converges: {x:?}");
        }
        eprintln!("largest term over time from the entry box: {worst:.3} × the entry bound");
        assert!(worst * LINEAR_ENTER < LINEAR_STAY, "{worst}");
        // And the characteristic polynomial is (z − POLE)³: three steps of the error recurrence.
        let (l, c) = (POLE, 1.0 - POLE);
        let k = [c * c * c, c * c * (1.0 + 2.0 * l), 1.0 - l * l * l];
        // x' = A x with A = Φ − B·k (jerk units): compare its trace and determinant.
        let a = [
            [1.0 - k[0], 1.0 - k[1], 1.0 - k[2]],
            [-k[0], 1.0 - k[1], 1.0 - k[2]],
            [-k[0], -k[1], 1.0 - k[2]],
        ];
        let trace = a[0][0] + a[1][1] + a[2][2];
        let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
        let minors = (a[0][0] * a[1][1] - a[0][1] * a[1][0])
            + (a[0][0] * a[2][2] - a[0][2] * a[2][0])
            + (a[1][1] * a[2][2] - a[1][2] * a[2][1]);
        assert!((trace - 3.0 * l).abs() < 1e-12 && (minors - 3.0 * l * l).abs() < 1e-12, "{trace} {minors}");
        assert!((det - l * l * l).abs() < 1e-12, "{det}");
    }
}
