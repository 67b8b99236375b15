//! Step response and stop time.

// Per-joint quantities live in parallel arrays indexed by joint.
#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use dujd_otg::DOF;

/// Arrival time (error < 1e-6 rad and at rest), overshoot, velocity sign changes (all, and
/// those between speeds above 1e-12 rad/s), worst |FD j|/J.
fn step(dt: f64, dist: f64, v: f64, a: f64, j: f64, range: f64) -> (f64, f64, (usize, usize), f64) {
    let lim = limits(v, a, j, -range, range);
    let mut g = generator(lim, dt);
    let start = *g.state();
    let mut ck = GeneratorCheck::new(lim, dt, &start);
    let target = [dist; DOF];
    let mut arrival = None;
    let mut overshoot = 0.0f64;
    let mut sign_changes = 0;
    let mut last_sign = 0.0;
    let mut big_changes = 0;
    let mut last_big = 0.0;
    for k in 1..=((10.0 / dt) as usize) {
        let s = *g.track(&target);
        ck.push(&s).unwrap();
        let p = s.position[0];
        overshoot = overshoot.max(p - dist);
        let sg = s.velocity[0].signum() * (s.velocity[0] != 0.0) as i32 as f64;
        if sg != 0.0 {
            if last_sign != 0.0 && sg != last_sign {
                sign_changes += 1;
            }
            last_sign = sg;
        }
        if s.velocity[0].abs() > 1e-12 {
            if last_big != 0.0 && sg != last_big {
                big_changes += 1;
            }
            last_big = sg;
        }
        if arrival.is_none() && (p - dist).abs() < 1e-6 && g.at_rest() {
            arrival = Some(k as f64 * dt);
        }
        if arrival.is_some() && k as f64 * dt > arrival.unwrap() + 1.0 {
            break;
        }
    }
    let t = arrival.expect("arrives");
    (t, overshoot, (sign_changes, big_changes), ck.worst[2])
}

#[test]
fn step_of_one_rad_arrives_near_time_optimal_without_overshoot() {
    for dt in [1e-3, 1e-4] {
        let (t, over, changes, wj) = step(dt, 1.0, 3.0, 10.0, 100.0, 3.0);
        let opt = optimal_rest_to_rest(1.0, 3.0, 10.0, 100.0);
        eprintln!(
            "dt {dt}: arrival {t} s, optimum {opt} s, ratio {:.5}, overshoot {over:e} rad, velocity sign changes {} ({} above 1e-12 rad/s), worst |FD j|/J {wj:.9}",
            t / opt,
            changes.0,
            changes.1
        );
        assert!(t <= 1.3 * opt);
        assert!(over <= 1e-6);
        assert!(changes.0 <= 1 && changes.1 == 0);
    }
}

/// Ticks of `stop` from (v, a) until at rest.
fn stop_ticks(dt: f64, v: f64, a: f64, lim: [dujd_otg::JointLimits; DOF]) -> (usize, f64) {
    let mut g = generator(lim, dt);
    let mut s = *g.state();
    s.velocity = [v; DOF];
    s.acceleration = [a; DOF];
    let clamped = g.reset(s);
    assert!(!clamped, "start state inside the safe set");
    let bound = g.stop_time_bound_s();
    let mut ck = GeneratorCheck::new(lim, dt, &s);
    for k in 1..10_000_000 {
        let s = *g.stop();
        ck.push(&s).unwrap();
        if g.at_rest() {
            for _ in 0..10 {
                let s2 = *g.stop();
                assert_eq!(s2, s, "stays at rest");
            }
            return (k, bound);
        }
    }
    unreachable!()
}

#[test]
fn stop_from_full_speed_takes_the_continuous_optimum_within_two_ticks_and_half_a_percent() {
    for (v, a, j) in
        [(3.0, 10.0, 100.0), (3.0, 4.0, 100.0), (5.0, 50.0, 1000.0), (0.5, 1.0, 10.0), (0.5, 50.0, 10.0)]
    {
        for dt in [1e-3, 1e-4] {
            let lim = limits(v, a, j, f64::NEG_INFINITY, f64::INFINITY);
            let (n, bound) = stop_ticks(dt, v * (1.0 - 1e-6), 0.0, lim);
            let opt = optimal_stop(v, a, j);
            let t = n as f64 * dt;
            eprintln!("v{v} a{a} j{j} dt {dt}: stop {t} s ({n} ticks), optimum {opt} s, ratio {:.6}, excess {:.2} ticks, bound {bound} s", t / opt, (t - opt) / dt);
            assert!(t <= opt * 1.005 + 2.0 * dt, "{t} vs {opt}");
            assert!(bound >= t);
        }
    }
}

#[test]
fn a_target_beyond_the_range_is_approached_as_fast_and_parks_on_the_bound_at_rest() {
    for dt in [1e-3, 1e-4] {
        let (v, a, j) = (3.0, 10.0, 100.0);
        let lim = limits(v, a, j, -1.0, 1.0);
        let mut g = generator(lim, dt);
        let mut ck = GeneratorCheck::new(lim, dt, g.state());
        let mut arrival = None;
        for k in 1..=(3.0 / dt) as usize {
            let s = *g.track(&[5.0; DOF]);
            ck.push(&s).unwrap();
            assert!(g.limited(), "the target is outside the range");
            if arrival.is_none() && (s.position[0] - 1.0).abs() < 1e-6 && g.at_rest() {
                arrival = Some(k as f64 * dt);
            }
        }
        let t = arrival.expect("arrives");
        let opt = optimal_rest_to_rest(1.0, v, a, j);
        let p = g.state().position[0];
        eprintln!(
            "dt {dt}: onto the bound in {t} s, optimum {opt} s, ratio {:.5}, parked {:e} rad inside",
            t / opt,
            1.0 - p
        );
        assert!(t <= 1.3 * opt && p <= 1.0 && 1.0 - p < 1e-8);
        // A target on the bound itself (inside the 1e-9 planning margin) is not "limited".
        let s = *g.track(&[1.0; DOF]);
        ck.push(&s).unwrap();
        assert!(!g.limited() && g.at_rest());
    }
}

/// `stop_travel` is the path length of the stop that `stop` then runs, joint by joint, and
/// `stop_position` where it ends: from
/// states moving either way, accelerating or decelerating (so that some stops reverse), at
/// 1 and 10 kHz.
#[test]
fn stop_travel_is_the_path_length_of_the_stop() {
    use dujd_otg::MotionState;
    for dt in [1e-3, 1e-4] {
        let lim = limits(3.0, 10.0, 100.0, -50.0, 50.0);
        let mut worst = 0.0f64;
        for k in 0..400 {
            let t = k as f64 * 0.613;
            let mut g = generator(lim, dt);
            let mut s = MotionState::default();
            for i in 0..DOF {
                s.velocity[i] = 2.5 * (t + i as f64).sin();
                s.acceleration[i] = 9.0 * (1.7 * t + 0.5 * i as f64).cos();
            }
            g.reset(s);
            let predicted = g.stop_travel();
            let end = g.stop_position();
            let mut walked = [0.0; DOF];
            let mut last = g.state().position;
            while !g.at_rest() {
                let now = g.stop().position;
                for i in 0..DOF {
                    walked[i] += (now[i] - last[i]).abs();
                }
                last = now;
            }
            for i in 0..DOF {
                let err = (predicted[i] - walked[i]).abs();
                worst = worst.max(err / walked[i].max(1e-12));
                assert!(
                    err <= 1e-9 * walked[i].max(1.0),
                    "dt {dt} state {k} joint {i}: {} vs {}",
                    predicted[i],
                    walked[i]
                );
            }
            for i in 0..DOF {
                let (at, scale) = (g.state().position[i], walked[i].max(1.0));
                assert!(
                    (end[i] - at).abs() <= 1e-9 * scale,
                    "dt {dt} state {k} joint {i}: ends at {at}, not {}",
                    end[i]
                );
            }
            assert_eq!(g.stop_travel(), [0.0; DOF], "at rest nothing is left to travel");
        }
        eprintln!("dt {dt}: stop_travel within {worst:.1e} (relative) of the stepped stop's path length");
    }
}

/// Limits changed under way (a filter that follows the arm's capacity): the state is kept, and
/// from then on the new limits hold, checked as a drive would.
#[test]
fn set_limits_keeps_the_state_and_the_new_limits_hold_from_then_on() {
    let dt = 1e-3;
    let fast = limits(3.0, 10.0, 100.0, -5.0, 5.0);
    let slow = limits(1.0, 2.0, 20.0, -5.0, 5.0);
    let mut g = generator(fast, dt);
    for _ in 0..300 {
        g.track(&[2.0; DOF]);
    }
    let before = *g.state();
    let clamped = g.set_limits(slow).unwrap();
    assert_eq!(g.state().position, before.position, "the position is kept");
    assert!(clamped, "moving at up to 3 rad/s is outside the slow set");
    // Braking back into the slow set (from 3 rad/s to 1) takes a while; from then on the slow
    // limits hold on every tick.
    for _ in 0..2000 {
        g.track(&[-1.0; DOF]);
    }
    let mut ck = GeneratorCheck::new(slow, dt, g.state());
    for _ in 0..8000 {
        ck.push(g.track(&[-1.0; DOF])).unwrap();
    }
    assert!(g.at_rest() && (g.state().position[0] + 1.0).abs() < 1e-9);
    assert!(g.set_limits(limits(-1.0, 2.0, 20.0, -5.0, 5.0)).is_err());
    assert!(g.at_rest(), "unchanged on an error");
}
