//! Inputs outside the normal: a reset state outside the safe set (too fast, about to overshoot
//! the velocity limit, out of the position range), targets far outside the range (up to
//! ±f64::MAX), and (release builds) non-finite targets. Nothing panics, nothing is NaN, the
//! jerk and acceleration limits hold from the first tick, the velocity comes back within its
//! limit by braking, and a position outside the range comes back into it.

// Per-joint quantities live in parallel arrays indexed by joint.
#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use dujd_otg::{JointLimits, MotionState, DOF};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed, TestCaseError, TestRunner};

/// Checks only the a and j finite differences (v may start above its limit).
struct AccelerationJerkCheck {
    lim: [JointLimits; DOF],
    dt: f64,
    p: [[f64; 4]; DOF],
    n: usize,
    range: f64,
}

impl AccelerationJerkCheck {
    fn new(lim: [JointLimits; DOF], dt: f64, s: &MotionState) -> Self {
        let p = std::array::from_fn(|i| {
            let p0 = s.position[i];
            let p1 = p0 - s.velocity[i] * dt;
            let p2 = p1 - (s.velocity[i] - s.acceleration[i] * dt) * dt;
            [0.0, p2, p1, p0]
        });
        AccelerationJerkCheck {
            lim,
            dt,
            p,
            n: 0,
            range: lim.iter().fold(0.0f64, |m, l| m.max(l.min.abs()).max(l.max.abs())),
        }
    }
    fn push(&mut self, s: &MotionState) -> Result<(), String> {
        self.n += 1;
        for i in 0..DOF {
            let h = &mut self.p[i];
            h.rotate_left(1);
            h[3] = s.position[i];
            if !(s.position[i].is_finite() && s.velocity[i].is_finite() && s.acceleration[i].is_finite()) {
                return Err(format!("tick {}: joint {i}: non-finite {s:?}", self.n));
            }
            let dt = self.dt;
            let v = [(h[1] - h[0]) / dt, (h[2] - h[1]) / dt, (h[3] - h[2]) / dt];
            let a = [(v[1] - v[0]) / dt, (v[2] - v[1]) / dt];
            let j = (a[1] - a[0]) / dt;
            let (la, lj) = (self.lim[i].acceleration, self.lim[i].jerk);
            // A brake from far out of the safe set may travel beyond the range, past the
            // position magnitude the rounding margin was sized for: allow the position rounding
            // of that excursion (4·ε·|p|/dt³ in j, 2·ε·|p|/dt² in a; the crate docs).
            let beyond = h.iter().fold(0.0f64, |m, x| m.max(x.abs())) - self.range;
            let (ra, rj) = if beyond > 0.0 {
                (4.0 * f64::EPSILON * beyond / (dt * dt), 8.0 * f64::EPSILON * beyond / (dt * dt * dt))
            } else {
                (0.0, 0.0)
            };
            let (la, lj) = (la + ra, lj + rj);
            if a[1].abs() > la * (1.0 + REL_TOL) {
                return Err(format!("tick {}: joint {i}: |FD a| {} > {la}", self.n, a[1].abs()));
            }
            if self.n >= 2 && j.abs() > lj * (1.0 + REL_TOL) {
                return Err(format!("tick {}: joint {i}: |FD j| {} > {lj}", self.n, j.abs()));
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
struct Case {
    dt: f64,
    v: f64,
    a: f64,
    j: f64,
    half_range: f64,
    /// Per joint: position (fraction of the half range, beyond ±1 is outside), v (× V), a (× A).
    start: Vec<(f64, f64, f64)>,
    /// Target (fraction of the half range) or stop.
    stop: bool,
    target: f64,
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop::bool::ANY,
        (0.5f64.ln()..5f64.ln()).prop_map(f64::exp),
        (1f64.ln()..50f64.ln()).prop_map(f64::exp),
        (10f64.ln()..1000f64.ln()).prop_map(f64::exp),
        0.5..3.0f64,
        prop::collection::vec((-1.5..1.5f64, -3.0..3.0f64, -2.0..2.0f64), DOF),
        prop::bool::ANY,
        -1.5..1.5f64,
    )
        .prop_map(|(fast, v, a, j, half_range, start, stop, target)| Case {
            dt: if fast { 1e-4 } else { 1e-3 },
            v,
            a,
            j,
            half_range,
            start,
            stop,
            target,
        })
}

fn run(c: &Case) -> Result<(), TestCaseError> {
    let lim = limits(c.v, c.a, c.j, -c.half_range, c.half_range);
    let mut g = generator(lim, c.dt);
    let mut s = MotionState::default();
    for i in 0..DOF {
        s.position[i] = c.start[i].0 * c.half_range;
        s.velocity[i] = c.start[i].1 * c.v;
        s.acceleration[i] = c.start[i].2 * c.a;
    }
    g.reset(s);
    let s0 = *g.state();
    for i in 0..DOF {
        prop_assert!(s0.acceleration[i].abs() <= c.a, "reset clamps the acceleration");
        prop_assert_eq!(s0.position[i], s.position[i], "reset keeps the position");
        prop_assert_eq!(s0.velocity[i], s.velocity[i], "reset keeps the velocity");
    }
    let bound = g.stop_time_bound_s();
    let mut ck = AccelerationJerkCheck::new(lim, c.dt, &s0);
    let q = [c.target * c.half_range; DOF];
    // The speed can still rise while the acceleration ramps down (at full jerk), never beyond.
    // (The ramp runs at the planning jerk, a little below the limit.)
    let plan = g.planning_limits();
    let peak: [f64; DOF] = std::array::from_fn(|i| {
        let (v0, a0) = (s0.velocity[i], s0.acceleration[i]);
        c.v.max(v0.abs() + a0 * a0 / (2.0 * plan[i].jerk) + a0.abs() * c.dt) * (1.0 + 1e-9)
    });
    // Long enough to stop, and to come back from wherever the brake ends at speed V.
    let far = peak.iter().fold(0.0f64, |m, &x| m.max(x)) * bound + 2.0 * c.half_range;
    let n = ((bound + 1.2 * far / c.v + 30.0 * (c.v / c.a + c.a / c.j)) / c.dt) as usize;
    for k in 1..=n {
        let st = if c.stop { *g.stop() } else { *g.track(&q) };
        ck.push(&st).map_err(TestCaseError::fail)?;
        let t = k as f64 * c.dt;
        for i in 0..DOF {
            let speed = st.velocity[i].abs();
            prop_assert!(speed <= peak[i], "joint {i}: speed {speed} above the start's peak {}", peak[i]);
            if speed > c.v {
                prop_assert!(
                    t <= bound + c.dt,
                    "joint {i}: above the speed limit after the stop bound {bound} s"
                );
            }
        }
        if c.stop && g.at_rest() {
            prop_assert!(t <= bound + 1e-12, "stop took {t} s > bound {bound} s");
            break;
        }
    }
    if c.stop {
        prop_assert!(g.at_rest(), "not at rest after {n} ticks");
    } else {
        let st = g.state();
        for i in 0..DOF {
            prop_assert!(
                st.position[i].abs() <= c.half_range,
                "joint {i} still out of range: {}",
                st.position[i]
            );
        }
    }
    Ok(())
}

#[test]
fn a_state_outside_the_safe_set_is_braked_back_within_the_limits() {
    let name = "a_state_outside_the_safe_set_is_braked_back_within_the_limits";
    eprintln!("{name}: OTG_SEED={} ({})", run_seed(), replay("robustness", name));
    let cases = std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(96);
    let mut cfg = ProptestConfig { cases, rng_seed: RngSeed::Fixed(run_seed()), ..ProptestConfig::default() };
    cfg.source_file = Some(file!());
    let mut runner = TestRunner::new(cfg);
    if let Err(e) = runner.run(&case(), |c| {
        run(&c).map_err(|e| TestCaseError::fail(format!("{e} [{}]", replay("robustness", name))))
    }) {
        panic!("{e}");
    }
}

#[test]
fn targets_far_outside_the_range_never_give_nan_or_break_a_limit() {
    for dt in [1e-3, 1e-4] {
        for (min, max) in [(-1.0, 1.0), (f64::NEG_INFINITY, f64::INFINITY), (-0.5, f64::INFINITY)] {
            let lim = limits(2.0, 10.0, 100.0, min, max);
            let mut g = generator(lim, dt);
            let mut ck = GeneratorCheck::new(lim, dt, g.state());
            let far = [f64::MAX, -f64::MAX, 1e300, -1e300, 1e12, -1e12, 5.0, -5.0];
            for k in 0..(3.0 / dt) as usize {
                let q: [f64; DOF] = std::array::from_fn(|i| far[(k / (1 + 37 * i) + i) % far.len()]);
                let s = *g.track(&q);
                ck.push(&s).unwrap();
                assert!(g.limited());
                assert!(g.stop_time_bound_s().is_finite());
            }
            for _ in 0..(1.0 / dt) as usize {
                let s = *g.stop();
                ck.push(&s).unwrap();
            }
            assert!(g.at_rest());
        }
    }
}

#[test]
#[cfg(not(debug_assertions))]
fn a_non_finite_target_component_stops_that_joint_in_release_builds() {
    let dt = 1e-3;
    let lim = limits(2.0, 10.0, 100.0, -3.0, 3.0);
    let mut g = generator(lim, dt);
    let mut ck = GeneratorCheck::new(lim, dt, g.state());
    for k in 0..500 {
        let s = *g.track(&[0.001 * k as f64; DOF]);
        ck.push(&s).unwrap();
    }
    let moving = g.state().velocity[2];
    assert!(moving > 0.5);
    for (k, bad) in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY].into_iter().cycle().take(1000).enumerate() {
        let mut q = [0.001 * (500 + k) as f64; DOF];
        q[2] = bad;
        let s = *g.track(&q);
        ck.push(&s).unwrap();
        assert!(g.limited());
    }
    let s = g.state();
    assert_eq!((s.velocity[2], s.acceleration[2]), (0.0, 0.0), "joint 2 stopped");
    assert!(s.velocity[0] > 0.5, "the others keep tracking");
}
