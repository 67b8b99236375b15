//! The tick allocates nothing: a counting global allocator (`alloc_counter`) over 1e5 ticks of
//! mixed `track` (smooth stream, jumps, far alternation, targets outside the range) and `stop`,
//! plus `reset` and the queries. Only the test's own thread is counted (the harness's main
//! thread may still be allocating when the count starts).

use dujd_alloc_counter::{allocs, measured, reset, Counting};
use dujd_otg::{Generator, JointLimits, MotionState, DOF};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The section counting the measured ticks.
const TICKS: usize = 1;

fn mixed_ticks(g: &mut Generator, n: usize, dt: f64) -> f64 {
    let mut sum = 0.0;
    for k in 0..n {
        let t = k as f64 * dt;
        let phase = (k / 2000) % 5;
        let s = match phase {
            0 => *g.track(&std::array::from_fn(|i| 0.8 * (1.3 * t + i as f64).sin())),
            1 => *g.track(&[if (k / 500) % 2 == 0 { 1.5 } else { -1.5 }; DOF]),
            2 => *g.track(&[if k % 2 == 0 { 10.0 } else { -10.0 }; DOF]),
            3 => *g.stop(),
            _ => *g.track(&[f64::MAX; DOF]),
        };
        sum += s.position[0] + g.stop_time_bound_s() + g.limited() as u8 as f64 + g.at_rest() as u8 as f64;
        sum += g.stop_travel().iter().sum::<f64>();
    }
    if g.reset(MotionState::default()) {
        sum += 1.0;
    }
    sum
}

#[test]
fn a_hundred_thousand_mixed_ticks_allocate_nothing() {
    for dt in [1e-3, 1e-4] {
        let lim = [JointLimits { velocity: 3.0, acceleration: 10.0, jerk: 100.0, min: -2.0, max: 2.0 }; DOF];
        let mut g = Generator::new(lim, dt).unwrap();
        std::hint::black_box(mixed_ticks(&mut g, 10_000, dt)); // warm-up
        reset();
        let sum = measured(TICKS, || mixed_ticks(&mut g, 100_000, dt));
        std::hint::black_box(sum);
        assert_eq!(allocs(TICKS), 0, "allocations during 1e5 ticks at dt {dt}");
    }
}
