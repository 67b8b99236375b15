#![forbid(unsafe_code)]
//! `dujd-otg`: a per-joint, closed-form, jerk-limited online trajectory generator. It sits
//! between the IK solution and the joint setpoint dujd publishes to the drives every tick
//! (1 kHz or 10 kHz), and makes that setpoint stream one the drives accept: position,
//! velocity, acceleration and jerk within the limits on every tick, as a checker recomputing
//! finite differences from the published positions sees them (Franka checks all four every
//! cycle; RobCo streaming asks ≤ 4 rad/s², ≤ 100 rad/s³).
//!
//! Why our own: `docs/otg-evaluation.md` (rsruckig recalculates every tick at 7–30 µs, allocates
//! on its error paths, and its tracking mode breaks the limits in the published stream). Here
//! a tick is O(1) per joint, closed form (plus a bounded search in rare ticks), fixed size, no
//! heap, no error path, no panic on any finite input.
//!
//! ```
//! use dujd_otg::{Generator, JointLimits, MotionState, DOF};
//! let limits = [JointLimits { velocity: 3.0, acceleration: 10.0, jerk: 100.0, min: -2.9, max: 2.9 }; DOF];
//! let mut g = Generator::new(limits, 1e-3).unwrap();
//! assert!(!g.reset(MotionState::default())); // the measured state: at rest at 0
//! for _ in 0..2000 {
//!     let s = g.track(&[1.0; DOF]); // the IK target of this tick
//!     assert!(s.velocity.iter().all(|v| v.abs() <= 3.0));
//! }
//! assert!(g.at_rest() && !g.limited());
//! assert!(g.state().position.iter().all(|p| (p - 1.0).abs() < 1e-12));
//! g.track(&[-1.0; DOF]);
//! let deadline = g.stop_time_bound_s();
//! let mut ticks = 0;
//! while !g.at_rest() {
//!     g.stop();
//!     ticks += 1;
//! }
//! assert!(ticks as f64 * 1e-3 <= deadline);
//! ```
//!
//! # Model
//! Discrete time, per joint, sampled at the nominal period `dt`; state (p, v, a). Each tick
//! picks a jerk u and updates (semi-implicit):
//!
//! `a_k = a_{k−1} + u_k·dt;  v_k = v_{k−1} + a_k·dt;  p_k = p_{k−1} + v_k·dt`,
//!
//! so the backward differences of the published positions ARE the state:
//! `(p_k − p_{k−1})/dt = v_k`, the second difference over dt² is `a_k`, the third over dt³ is
//! `u_k`. Internally the decision variable is the next acceleration `a'` (`u = (a' − a)/dt`,
//! `|u| ≤ J` ⇔ `|a' − a| ≤ δ = J·dt`). Constraints on every tick: `|u| ≤ J`, `|a| ≤ A`,
//! `|v| ≤ V`, `min ≤ p ≤ max`. Targets are clamped into the range.
//!
//! The joints are independent: six copies of the same scalar machinery.
//!
//! # Safety: the brake and the invariant safe set
//! The brake (module `brake`) is the discrete time-optimal stop of (v, a) to exactly
//! (0, 0), as a feedback law: `a' = clamp(g⁻¹(−v/dt), [a − δ, a + δ] ∩ [−A, A])`, where
//! `w(v, a) = v + dt·S(a)` is the velocity reached after ramping the acceleration to zero at
//! full jerk and `w(v', a') = v + dt·g(a')` with `g` strictly increasing and piecewise linear.
//! Its displacement, lowest and highest point and tick count are closed form (a handful of
//! square roots and integer parts), checked against the stepped law to ~1e-12 relative.
//!
//! The safe set is `S = {|a| ≤ A, |v| ≤ V, |w(v, a)| ≤ V, the brake from (p, v, a) stays within
//! [min, max] all the way}`. Every tick of `track` the safety layer (module `safety`) computes the
//! interval of next accelerations whose next state is in `S` and clamps the desired one into
//! it. It runs last, after the tracking law. The brake's own next acceleration is always in
//! that interval, so the interval is never empty and `S` is invariant:
//!
//! 1. Jerk and acceleration: `|a| ≤ A` makes `[a − δ, a + δ] ∩ [−A, A]` non-empty, and the
//!    brake's `a'` lies in it by construction.
//! 2. Velocity: for `w ≥ 0` the brake's `a'` is at least `g⁻¹(−v/dt)` (where `w' = 0`) and at
//!    most `a − δ`-or-the-ramp (where `w' ≤ w`), and `w'` is increasing in `a'`, so
//!    `0 ≤ w' ≤ w ≤ V` (mirrored for `w < 0`). `v'` lies between `v` and `w'` (`v' ≤ w'` when
//!    `a' ≥ 0`, `v' ≥ v` likewise), so `|v'| ≤ V` too. As a constraint on `a'` both are
//!    monotone, closed form through `g⁻¹`.
//! 3. Position: the brake is a time-invariant feedback law, so the brake from the state after
//!    its own step is the tail of the brake from the current state: its lowest and highest
//!    points can only move inward. The position bound on `a'` is monotone but not closed form:
//!    the desired `a'` is checked (a cheap excursion bound, else the closed-form run); only if
//!    it fails is the boundary searched between the brake's `a'` (admissible) and the desired
//!    one, a bracketing search that always returns an admissible point, at most 40 runs.
//!
//! So the limits hold on every tick by construction, from any state the generator produces.
//! Debug builds (every test) assert on every tick that the brake is inside the computed
//! interval and, from a state in `S`, keeps the unrelaxed position bounds. A state outside
//! `S` can only come from [`Generator::reset`]: then each bound is relaxed to what the brake
//! itself reaches on this tick (so the interval is still never empty), `|w|` does not grow,
//! the jerk and acceleration limits hold from the first tick, and the state brakes back in.
//!
//! # Rounding margin
//! The published positions are f64. Each `p_k` is rounded, `p_k = p_{k−1} + v_k·dt + η_k` with
//! `|η_k| ≤ 2⁻⁵³·|p_k|`; the third difference amplifies that by up to 8/dt³, so a checker's
//! jerk is off by up to `4·ε·P/dt³` (ε = 2⁻⁵², P the largest |position|): 8e-3 rad/s³ for
//! P = 3π at 10 kHz, far more than a relative tolerance of 1e-6 of a 10 rad/s³ limit. The
//! snaps to rest (below) may add up to `2·ε·P/dt³`. So the generator plans with
//!
//! `J_plan = J·(1 − 1e-7) − 16·ε·P'/dt³`, `A_plan = A·(1 − 1e-7) − 16·ε·P'/dt²`,
//! `V_plan = V·(1 − 1e-7) − 16·ε·P'/dt`,
//!
//! `P' = max(P, 1)`, `P = max(|min|, |max|)`, or for a joint with an infinite bound the larger
//! of its finite bound and [`limits::UNBOUNDED_POSITION`] (4π, two turns). Recomputed finite
//! differences then stay within `limit·(1 + 1e-6)` (the proptest measures ≤ 1 − 1e-7).
//! [`Generator::new`] rejects limits whose margin exceeds 1 % of J, A or V (e.g. ±3 rad at
//! 100 kHz). The planning range is `[min + 1e-9·P', max − 1e-9·P']`, so rounding never takes a
//! position outside the given range. Beyond P (an unbounded joint past 4π, or a reset state
//! braking far out of range) the positions' own rounding grows with |p| and is not covered.
//!
//! # Which law runs when
//! | situation (per joint, per tick) | law | cost |
//! |---|---|---|
//! | `track`, following the target's own jerk leaves the error within rounding ("in sync") | `u = j*`: the published point equals the target | no brake run |
//! | `track`, error tiny but above rounding (after a landing, rounding drift) | linear feedback on (p − p*, v − v*, a − a*), triple pole 0.5/tick, plus `j*` | no brake run |
//! | `track`, far: even the extreme `a'` cannot overshoot the landing | push: the largest (smallest) `a'` (approach at the limits) | cheap bound; ≤ 2 runs |
//! | `track`, braking onto the target | the error brake's own step (stays on the landing curve) | 1 run; none while the target is static and the last tick landed on it unclamped |
//! | `track`, turning from push to brake, or the target moved off the curve | root of the landing function `L(a')` | ≤ 40 runs |
//! | target differences beyond the limits (a jump) | target taken as static, then constant velocity, then constant acceleration as the estimates become valid | – |
//! | non-finite target component (a caller bug; `debug_assert!`) | release: that joint makes a brake tick | 0 runs |
//! | `stop` | the brake, time-optimal per joint | no run |
//! | every `track` tick, last | safety clamp: jerk/acceleration/velocity interval in closed form, then the position check | cheap bound; else 1 run; ≤ 40 more at a bound |
//! | static target reached, or the brake's end, v and a within rounding of 0 | snap to exactly (v, a) = (0, 0) | – |
//!
//! The target's velocity, acceleration and jerk are its backward differences (module `target`); a
//! smooth stream is then exactly a trajectory of the model with jerk `j*`, and in sync the
//! generator follows it with zero lag (in the tests the published point is the target to within
//! an ulp: ≤ 1e-19 rad). Out of sync, the landing law
//! (module `law`) works on the error as a triple integrator driven by `u − j*`: push as hard as
//! allowed while braking the error to zero (with the limits the target's own motion leaves)
//! still ends on the target, then brake onto it. That is the time-optimal structure (a 1 rad
//! step arrives within 0.1 % of the continuous rest-to-rest optimum, without overshoot), and it
//! is a nested braking law, not saturated linear feedback: far from the target it never relies
//! on a linear region (the linear law only takes the rounding-level residue of a landing).
//!
//! # Stop
//! `stop` runs the brake on each joint: each joint comes to rest as fast as its limits allow,
//! exactly at (0, 0) — the brake's last tick lands there to rounding and the residue is
//! snapped (a snap within the rounding budget above). The joints are not synchronised: they
//! arrive at rest at different ticks, so the joint-space path is not kept. From v = V, a = 0 a
//! stop takes the continuous optimum (V/A + A/J, or 2·√(V/J) if A is not reached) within one
//! tick, plus the share of the planning margin (e.g. 11 ticks = 0.24 % for j = 10 rad/s³ at
//! 10 kHz on an unbounded joint, whose jerk margin is 0.45 %).
//! [`Generator::stop_time_bound_s`] is the closed-form tick count of the slowest joint plus two.
//!
//! # Limitations
//! - The position part of the safe set uses the velocity-time-optimal brake. For a state
//!   decelerating hard just below a bound (v toward the bound, a away from it) that brake
//!   ramps the deceleration off and goes a little further than holding it would, so such a
//!   state is treated as slightly less safe than it is: a target turning around right at a
//!   bound is followed a little inside it.
//! - The landing law plans the error brake with `A − |a*|` and `J − |j*|` (at least 10 % of
//!   each) and with the target extrapolated at constant acceleration; a target that uses
//!   nearly all of a limit is caught more slowly, and the safety layer has the last word.
//! - The feed-forward is used only while the target's differences are within the planning
//!   limits, which are a hair (the margin) below the given ones.
//! - Cost is bounded, not constant: ≤ 2 × 40 extra closed-form runs per joint in the worst
//!   tick (the tests report the largest seen).

mod brake;
mod generator;
mod law;
pub mod limits;
mod num;
mod root;
mod safety;
pub mod stream_check;
mod target;

pub use generator::{Generator, MotionState};
pub use limits::{JointLimits, LimitsError};
pub use stream_check::{StreamCheck, StreamReport};

/// Joints per generator.
pub const DOF: usize = 6;

/// Debug builds only: closed-form brake runs evaluated so far on this thread (the tests use it
/// to report the cost per tick). Not part of the API.
#[cfg(debug_assertions)]
#[doc(hidden)]
pub fn debug_brake_runs() -> u64 {
    brake::RUNS.with(|c| c.get())
}
