//! Criterion benchmarks of one generator tick for 6 joints (v 3 rad/s, a 10 rad/s², j 100
//! rad/s³, range ±3 rad), at 1 kHz and 10 kHz. One iteration is ONE call.
//!
//! * `track_smooth`: in sync with a smooth stream (the normal tick; a periodic sinusoid whose
//!   period is a whole number of ticks, so the ring of samples wraps smoothly).
//! * `track_after_jump`: the first tick after the target jumps by 1 rad (every joint).
//! * `track_approach`: a tick 50 ms after such a jump (accelerating toward the target).
//! * `track_landing`: a tick in the braking phase onto the target (0.6 s after the jump).
//! * `stop_first_tick`: the first `stop` tick from the smooth stream at speed.
//! * `stop_braking`: a `stop` tick 0.1 s into the stop.
//!
//! The cases that need a particular state restore a prepared generator (`clone_from`, in L1
//! cache, untimed) before each call and time that one call with a pair of `Instant::now()`;
//! `timer_pair` is the cost of that pair alone (an empty timed region), included in those
//! cases' numbers. `track_smooth` is a plain loop (no restore, no timer pair per call).
//! Run: `taskset -c 0 cargo bench -p dujd-otg` (see BENCHMARKS.md).

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Bencher, Criterion};
use dujd_otg::{Generator, JointLimits, MotionState, DOF};

const LIMITS: JointLimits =
    JointLimits { velocity: 3.0, acceleration: 10.0, jerk: 100.0, min: -3.0, max: 3.0 };

/// Ticks per period of the smooth stream.
fn ring(dt: f64) -> Vec<[f64; DOF]> {
    let n = (2.0 / dt) as usize; // 2 s
    (0..n)
        .map(|k| {
            let x = 2.0 * PI * k as f64 / n as f64;
            std::array::from_fn(|i| {
                0.2 * i as f64 - 0.5 + 0.5 * (x + i as f64).sin() + 0.02 * (3.0 * x).cos()
            })
        })
        .collect()
}

/// A generator in sync with the ring (started on its discrete state, then one full period).
fn in_sync(dt: f64, ring: &[[f64; DOF]]) -> Generator {
    let mut g = Generator::new([LIMITS; DOF], dt).expect("valid limits");
    let n = ring.len();
    let (q0, q1, q2) = (ring[0], ring[n - 1], ring[n - 2]);
    let v0: [f64; DOF] = std::array::from_fn(|i| (q0[i] - q1[i]) / dt);
    let v1: [f64; DOF] = std::array::from_fn(|i| (q1[i] - q2[i]) / dt);
    let s = MotionState {
        position: q0,
        velocity: v0,
        acceleration: std::array::from_fn(|i| (v0[i] - v1[i]) / dt),
    };
    assert!(!g.reset(s), "the ring's state is in the safe set");
    for q in ring.iter().skip(1) {
        g.track(q);
    }
    g.track(&ring[0]);
    g
}

/// Times `f` on a fresh copy of `base` per call (the copy untimed).
fn one_call(b: &mut Bencher<'_>, base: &Generator, f: impl Fn(&mut Generator) -> f64) {
    let mut slot = base.clone();
    b.iter_custom(|iters| {
        let mut total = Duration::ZERO;
        for _ in 0..iters {
            slot.clone_from(black_box(base));
            let t0 = Instant::now();
            black_box(f(&mut slot));
            total += t0.elapsed();
        }
        total
    })
}

fn benches(c: &mut Criterion) {
    for (rate, dt) in [("1kHz", 1e-3), ("10kHz", 1e-4)] {
        let ring = ring(dt);
        let base = in_sync(dt, &ring);
        let mut g = c.benchmark_group(format!("otg_{rate}"));

        let mut gen = base.clone();
        let mut k = 1;
        g.bench_function("track_smooth", |b| {
            b.iter(|| {
                let s = gen.track(black_box(&ring[k]));
                k = if k + 1 == ring.len() { 0 } else { k + 1 };
                black_box(s.position[0])
            })
        });

        let jump: [f64; DOF] = std::array::from_fn(|i| ring[1][i] + 1.0);
        g.bench_function("timer_pair", |b| one_call(b, &base, |gen| gen.period_s()));
        g.bench_function("track_after_jump", |b| {
            one_call(b, &base, |gen| gen.track(black_box(&jump)).position[0])
        });

        let after = |secs: f64| {
            let mut gen = base.clone();
            for _ in 0..(secs / dt) as usize {
                gen.track(&jump);
            }
            gen
        };
        let approach = after(0.05);
        g.bench_function("track_approach", |b| {
            one_call(b, &approach, |gen| gen.track(black_box(&jump)).position[0])
        });
        let landing = after(0.6);
        assert!(!landing.at_rest() && landing.limited(), "still landing");
        g.bench_function("track_landing", |b| {
            one_call(b, &landing, |gen| gen.track(black_box(&jump)).position[0])
        });

        g.bench_function("stop_first_tick", |b| one_call(b, &base, |gen| gen.stop().position[0]));
        let mut braking = base.clone();
        for _ in 0..(0.1 / dt) as usize {
            braking.stop();
        }
        assert!(!braking.at_rest(), "still braking");
        g.bench_function("stop_braking", |b| one_call(b, &braking, |gen| gen.stop().position[0]));
        g.finish();
    }
}

criterion_group!(generator, benches);
criterion_main!(generator);
