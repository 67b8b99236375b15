//! Tracking a smooth target stream within 90 % of the limits: exact when started in sync,
//! exact after a transient when started at rest elsewhere.

// Per-joint quantities live in parallel arrays indexed by joint.
#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use dujd_otg::{MotionState, DOF};

/// A smooth target: per joint a sinusoid (plus a slow second one) whose speed, acceleration
/// and jerk stay within `frac` of the limits (v, a, j), inside ±1.8 rad.
fn sinusoid(i: usize, t: f64, (v, a, j): (f64, f64, f64), frac: f64) -> f64 {
    let w1 = 1.0 + 0.7 * i as f64; // rad/s
    let w2 = 0.31 * w1;
    // amplitudes: each term gets half of the budget
    let amp = |w: f64| (0.5 * frac * (v / w).min(a / (w * w)).min(j / (w * w * w))).min(0.6);
    0.2 * i as f64 - 0.5 + amp(w1) * (w1 * t + 0.3 * i as f64).sin() + amp(w2) * (w2 * t).cos()
}

/// The target's discrete state at tick 0 by backward differences of its samples.
fn discrete_state(f: impl Fn(f64) -> [f64; DOF], dt: f64) -> MotionState {
    let (q0, q1, q2) = (f(0.0), f(-dt), f(-2.0 * dt));
    let mut s = MotionState::default();
    for i in 0..DOF {
        let v0 = (q0[i] - q1[i]) / dt;
        let v1 = (q1[i] - q2[i]) / dt;
        s.position[i] = q0[i];
        s.velocity[i] = v0;
        s.acceleration[i] = (v0 - v1) / dt;
    }
    s
}

struct Outcome {
    /// Largest |p − q*| after `settle` s.
    max_err: f64,
    /// Last tick with an error above 1e-9 rad, s.
    last_bad_s: f64,
    limited_ticks: usize,
}

fn run(
    dt: f64,
    lim3: (f64, f64, f64),
    frac: f64,
    start: Option<MotionState>,
    secs: f64,
    settle: f64,
) -> Outcome {
    let (v, a, j) = lim3;
    let lim = limits(v, a, j, -3.0, 3.0);
    let f = |t: f64| std::array::from_fn(|i| sinusoid(i, t, lim3, frac));
    let mut g = generator(lim, dt);
    let s0 = start.unwrap_or_else(|| discrete_state(f, dt));
    assert!(!g.reset(s0), "start state within the safe set");
    let mut ck = GeneratorCheck::new(lim, dt, &s0);
    let mut out = Outcome { max_err: 0.0, last_bad_s: 0.0, limited_ticks: 0 };
    let n = (secs / dt).round() as usize;
    for k in 1..=n {
        let t = k as f64 * dt;
        let q = f(t);
        let s = *g.track(&q);
        ck.push(&s).unwrap();
        out.limited_ticks += g.limited() as usize;
        for i in 0..DOF {
            let e = (s.position[i] - q[i]).abs();
            if e > 1e-9 {
                out.last_bad_s = t;
            }
            if t >= settle {
                out.max_err = out.max_err.max(e);
            }
        }
    }
    out
}

const LIMITS: [(f64, f64, f64); 3] = [(3.0, 10.0, 100.0), (3.0, 4.0, 100.0), (1.0, 20.0, 50.0)];

#[test]
fn a_smooth_target_within_90_percent_of_the_limits_is_followed_exactly_from_sync() {
    for dt in [1e-3, 1e-4] {
        for lim in LIMITS {
            let o = run(dt, lim, 0.9, None, 10.0, 0.0);
            eprintln!(
                "in sync, dt {dt}, limits {lim:?}: max error {:e} rad, limited ticks {}",
                o.max_err, o.limited_ticks
            );
            assert!(o.max_err <= 1e-9, "{}", o.max_err);
            assert_eq!(o.limited_ticks, 0);
        }
    }
}

#[test]
fn a_smooth_target_is_caught_from_rest_elsewhere_and_then_followed_exactly() {
    for dt in [1e-3, 1e-4] {
        for lim in LIMITS {
            let mut s = MotionState::default();
            for i in 0..DOF {
                s.position[i] = 1.5 - 0.4 * i as f64;
            }
            let o = run(dt, lim, 0.9, Some(s), 20.0, 10.0);
            eprintln!(
                "from rest, dt {dt}, limits {lim:?}: error ≤ 1e-9 rad from {} s on, max error after 10 s {:e} rad",
                o.last_bad_s, o.max_err
            );
            assert!(o.max_err <= 1e-9, "{}", o.max_err);
        }
    }
}

#[test]
fn a_quintic_point_to_point_move_within_90_percent_is_followed_exactly_and_ends_at_rest() {
    // q(t) = q0 + Δ·s(t/T), s(τ) = 10τ³ − 15τ⁴ + 6τ⁵: max s' = 1.875, s'' = 10/√3, s''' = 60.
    for dt in [1e-3, 1e-4] {
        for (v, a, j) in LIMITS {
            let lim = limits(v, a, j, -3.0, 3.0);
            let delta = 1.5;
            let t_move = (delta * 1.875 / (0.9 * v))
                .max((delta * 10.0 / 3f64.sqrt() / (0.9 * a)).sqrt())
                .max((delta * 60.0 / (0.9 * j)).cbrt());
            let q = |t: f64| {
                let tau = (t / t_move).clamp(0.0, 1.0);
                -0.75 + delta * tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
            };
            let mut g = generator(lim, dt);
            let s0 = MotionState { position: [q(0.0); DOF], ..Default::default() };
            assert!(!g.reset(s0));
            let mut ck = GeneratorCheck::new(lim, dt, &s0);
            let mut max_err = 0.0f64;
            let n = ((t_move + 0.5) / dt) as usize;
            for k in 1..=n {
                let qk = q(k as f64 * dt);
                let s = *g.track(&[qk; DOF]);
                ck.push(&s).unwrap();
                max_err = max_err.max((s.position[0] - qk).abs());
                assert!(!g.limited(), "tick {k}");
            }
            eprintln!(
                "quintic, dt {dt}, limits {:?}: T {t_move:.3} s, max error {max_err:e} rad, at rest {}",
                (v, a, j),
                g.at_rest()
            );
            assert!(max_err <= 1e-9);
            assert!(g.at_rest());
        }
    }
}
