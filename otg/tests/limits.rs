//! The limits hold in the published stream, checked the way an outside checker does: finite
//! differences of the f64 positions at the nominal period, `|FD v| ≤ V(1+1e-6)`,
//! `|FD a| ≤ A(1+1e-6)`, `|FD j| ≤ J(1+1e-6)`, `min ≤ p ≤ max`, and the state's v and a equal
//! to the FDs. Random limits in realistic ranges (v 0.5–5 rad/s, a 1–50 rad/s², j 10–1000
//! rad/s³, ranges ±0.5–±3π rad, some unbounded; 1 kHz and 10 kHz), random start states in the
//! safe set, random target streams mixing smooth segments (some beyond the limits), holds,
//! jumps, far alternation, targets outside the range, ramps, stops and resumes.
//!
//! Seeds: every run draws fresh cases from `OTG_SEED` (decimal or 0x-hex) if set, else from the
//! clock; each test prints it to stderr (`-- --nocapture` shows it; libtest shows it for a
//! failed test), and every failure carries it with the command that replays the run. A failing
//! run also appends its shrunk case to `limits.proptest-regressions`, which later runs replay
//! first. `PROPTEST_CASES` overrides the number of cases.

// Per-joint quantities live in parallel arrays indexed by joint.
#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use dujd_otg::{JointLimits, MotionState, DOF};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use std::f64::consts::PI;

fn config(name: &str, cases: u32) -> ProptestConfig {
    eprintln!("{name}: OTG_SEED={} ({})", run_seed(), replay("limits", name));
    let cases = std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(cases);
    ProptestConfig { cases, rng_seed: RngSeed::Fixed(run_seed()), ..ProptestConfig::default() }
}

#[derive(Debug, Clone)]
struct Joint {
    v: f64,
    a: f64,
    j: f64,
    min: f64,
    max: f64,
    /// Start state as fractions: position in the range, v of V, a of A.
    start: (f64, f64, f64),
}

#[derive(Debug, Clone)]
enum Segment {
    /// Sinusoid around `center` (fraction of the range), amplitude `amp` (fraction of the
    /// half range), frequency `w` rad/s; `gain` > 1 takes it beyond the limits.
    Smooth { center: f64, amp: f64, w: f64, ticks: usize },
    /// A fixed target (a jump if it is elsewhere).
    Hold { at: f64, ticks: usize },
    /// Alternates every tick between two far targets.
    Alternate { a: f64, b: f64, ticks: usize },
    /// Constant-velocity ramp at `speed` × V (beyond 1: faster than the limit).
    Ramp { speed: f64, ticks: usize },
    /// Controlled stop, then the stream resumes.
    Stop { ticks: usize },
}

#[derive(Debug, Clone)]
struct Case {
    dt: f64,
    joints: Vec<Joint>,
    segments: Vec<Segment>,
}

fn joint() -> impl Strategy<Value = Joint> {
    (
        (0.5f64.ln()..5f64.ln()).prop_map(f64::exp),
        (1f64.ln()..50f64.ln()).prop_map(f64::exp),
        (10f64.ln()..1000f64.ln()).prop_map(f64::exp),
        0.5..3.0 * PI,
        0.5..3.0 * PI,
        0u8..8,
        (0.0..1.0, -1.0..1.0f64, -1.0..1.0f64),
    )
        .prop_map(|(v, a, j, lo, hi, inf, start)| Joint {
            v,
            a,
            j,
            min: if inf == 0 { f64::NEG_INFINITY } else { -lo },
            max: if inf == 1 { f64::INFINITY } else { hi },
            start,
        })
}

/// Segment lengths are in ms of the 1 kHz base; scaled by the period later.
fn segment() -> impl Strategy<Value = Segment> {
    prop_oneof![
        3 => (-1.2..1.2f64, 0.0..1.5f64, (0.3f64.ln()..30f64.ln()).prop_map(f64::exp), 20usize..800)
            .prop_map(|(center, amp, w, ticks)| Segment::Smooth { center, amp, w, ticks }),
        2 => (-1.5..1.5f64, 1usize..600).prop_map(|(at, ticks)| Segment::Hold { at, ticks }),
        1 => (-1.5..1.5f64, -1.5..1.5f64, 1usize..200).prop_map(|(a, b, ticks)| Segment::Alternate { a, b, ticks }),
        1 => (-1.5..1.5f64, 10usize..600).prop_map(|(speed, ticks)| Segment::Ramp { speed, ticks }),
        1 => (1usize..600).prop_map(|ticks| Segment::Stop { ticks }),
    ]
}

fn case() -> impl Strategy<Value = Case> {
    (prop::bool::ANY, prop::collection::vec(joint(), DOF), prop::collection::vec(segment(), 1..8))
        .prop_map(|(fast, joints, segments)| Case { dt: if fast { 1e-4 } else { 1e-3 }, joints, segments })
}

/// A point of the range: -1 is min, 1 is max, beyond is outside (a finite stand-in of ±3 rad
/// around 0 for an infinite bound).
fn point(j: &Joint, x: f64) -> f64 {
    let lo = if j.min.is_finite() { j.min } else { -3.0 };
    let hi = if j.max.is_finite() { j.max } else { 3.0 };
    0.5 * (lo + hi) + 0.5 * x * (hi - lo)
}

/// Brake runs per tick (6 joints): the largest seen and a histogram (≤ 6, ≤ 12, ≤ 24, ≤ 48,
/// ≤ 96, more).
#[derive(Debug, Default, Clone, Copy)]
struct Cost {
    max: u64,
    hist: [u64; 6],
}

/// Closed-form brake runs so far on this thread (debug builds count them; release: 0).
fn runs() -> u64 {
    #[cfg(debug_assertions)]
    return dujd_otg::debug_brake_runs();
    #[cfg(not(debug_assertions))]
    return 0;
}

fn run_case(c: &Case, cost: &mut Cost) -> Result<(usize, [f64; 3]), TestCaseError> {
    let lim: [JointLimits; DOF] = std::array::from_fn(|i| {
        let j = &c.joints[i];
        JointLimits { velocity: j.v, acceleration: j.a, jerk: j.j, min: j.min, max: j.max }
    });
    let mut g = dujd_otg::Generator::new(lim, c.dt).map_err(|e| TestCaseError::fail(e.to_string()))?;
    // A start state in the safe set: shrink v and a until reset accepts it unchanged.
    let mut s = MotionState::default();
    for i in 0..DOF {
        let j = &c.joints[i];
        s.position[i] = point(j, 2.0 * j.start.0 - 1.0) * 0.999;
        s.velocity[i] = j.start.1 * j.v;
        s.acceleration[i] = j.start.2 * j.a;
    }
    let mut tries = 0;
    while g.reset(s) {
        tries += 1;
        for i in 0..DOF {
            s.velocity[i] *= 0.5;
            s.acceleration[i] *= 0.5;
            if tries > 30 {
                s.velocity[i] = 0.0;
                s.acceleration[i] = 0.0;
            }
        }
        prop_assert!(tries < 40, "no start state accepted: {s:?}");
    }
    let mut ck = GeneratorCheck::new(lim, c.dt, &s);
    let scale = (1e-3 / c.dt).round() as usize;
    let mut t = 0.0;
    let mut ramp_q = [0.0; DOF];
    for seg in &c.segments {
        let ticks = match seg {
            Segment::Smooth { ticks, .. }
            | Segment::Hold { ticks, .. }
            | Segment::Alternate { ticks, .. }
            | Segment::Ramp { ticks, .. }
            | Segment::Stop { ticks } => ticks * scale,
        };
        if let Segment::Ramp { .. } = seg {
            ramp_q = g.state().position;
        }
        for k in 0..ticks {
            t += c.dt;
            let runs0 = runs();
            let s = if let Segment::Stop { .. } = seg {
                *g.stop()
            } else {
                let q: [f64; DOF] = std::array::from_fn(|i| {
                    let j = &c.joints[i];
                    match *seg {
                        Segment::Smooth { center, amp, w, .. } => {
                            point(j, center + amp * (w * t + i as f64).sin())
                        }
                        Segment::Hold { at, .. } => point(j, at + 0.1 * i as f64),
                        Segment::Alternate { a, b, .. } => point(j, if k % 2 == 0 { a } else { b }),
                        Segment::Ramp { speed, .. } => ramp_q[i] + speed * j.v * (k + 1) as f64 * c.dt,
                        Segment::Stop { .. } => unreachable!(),
                    }
                });
                *g.track(&q)
            };
            let runs = runs() - runs0;
            cost.max = cost.max.max(runs);
            cost.hist[[6, 12, 24, 48, 96].iter().position(|&b| runs <= b).unwrap_or(5)] += 1;
            ck.push(&s).map_err(|e| TestCaseError::fail(format!("{e} [segment {seg:?}]")))?;
            prop_assert!(g.stop_time_bound_s().is_finite());
        }
    }
    Ok((ck.ticks, ck.worst))
}

#[test]
fn finite_differences_of_published_positions_stay_within_the_limits() {
    let name = "finite_differences_of_published_positions_stay_within_the_limits";
    let mut cfg = config(name, 192);
    cfg.source_file = Some(file!());
    let mut runner = proptest::test_runner::TestRunner::new(cfg);
    let stats = std::cell::RefCell::new((0usize, 0usize, [0.0f64; 3], Cost::default()));
    let result = runner.run(&case(), |c| {
        let mut cost = stats.borrow().3;
        let (ticks, worst) = run_case(&c, &mut cost)
            .map_err(|e| TestCaseError::fail(format!("{e} [{}]", replay("limits", name))))?;
        let mut s = stats.borrow_mut();
        s.3 = cost;
        s.0 += 1;
        s.1 += ticks;
        for k in 0..3 {
            s.2[k] = s.2[k].max(worst[k]);
        }
        Ok(())
    });
    let s = stats.borrow();
    eprintln!(
        "{name}: {} cases (incl. shrinking), {} ticks; worst |FD|/limit: v {:.9}, a {:.9}, j {:.9}",
        s.0, s.1, s.2[0], s.2[1], s.2[2]
    );
    if cfg!(debug_assertions) {
        eprintln!(
            "{name}: closed-form brake runs per tick (6 joints): max {}, ticks with ≤6/≤12/≤24/≤48/≤96/more: {:?}",
            s.3.max, s.3.hist
        );
    }
    if let Err(e) = result {
        panic!("{e}");
    }
}
