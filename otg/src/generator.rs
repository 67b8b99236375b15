//! [`Generator`]: six independent joints, each one tick at a time: the target estimate, the
//! tracking law, the safety clamp, the integration, the snap to rest. Fixed size, no heap, no
//! error path on the tick.

use crate::law;
use crate::limits::{JointLimits, LimitsError, Plan, SANE_POSITION};
use crate::num::{fmax, fmin};
use crate::safety;
use crate::target::History;
use crate::DOF;

/// The state the generator publishes: position, velocity and acceleration per joint.
/// Units: rad, rad/s, rad/s².
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotionState {
    /// Joint positions, rad.
    pub position: [f64; DOF],
    /// Joint velocities, rad/s (the backward difference of the positions / period).
    pub velocity: [f64; DOF],
    /// Joint accelerations, rad/s² (the backward difference of the velocities / period).
    pub acceleration: [f64; DOF],
}

/// The jerk-limited online trajectory generator. See the crate docs.
#[derive(Debug, Clone)]
pub struct Generator {
    limits: [JointLimits; DOF],
    plans: [Plan; DOF],
    state: MotionState,
    history: [History; DOF],
    limited: bool,
}

/// Largest |velocity| accepted by [`Generator::reset`], as a multiple of the limit.
const RESET_SPEED_FACTOR: f64 = 1e3;

impl Generator {
    /// Validates the limits (finite positive v/a/j, `min < max`, finite period > 0, the rounding
    /// margin at most 1 % of each limit) and starts at rest at position 0 clamped into range.
    pub fn new(limits: [JointLimits; DOF], period_s: f64) -> Result<Self, LimitsError> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(LimitsError::Period { value: period_s });
        }
        let mut plans = [Plan::new(0, &limits[0], period_s)?; DOF];
        for (i, l) in limits.iter().enumerate().skip(1) {
            plans[i] = Plan::new(i, l, period_s)?;
        }
        let mut g = Generator {
            limits,
            plans,
            state: MotionState::default(),
            history: [History::default(); DOF],
            limited: false,
        };
        let mut start = MotionState::default();
        for (i, plan) in plans.iter().enumerate() {
            start.position[i] = 0.0f64.max(plan.min_p).min(plan.max_p);
        }
        g.reset(start);
        Ok(g)
    }

    /// New limits from the current state on (a filter whose capacity changes with the arm's
    /// configuration): validated as by [`Generator::new`], then the state is kept as
    /// [`Generator::reset`] keeps a measured one (clamped into the new feasible set, braked back
    /// into the safe set if it lies outside). Returns whether the state had to be clamped; on
    /// an error the generator is unchanged. No allocation.
    pub fn set_limits(&mut self, limits: [JointLimits; DOF]) -> Result<bool, LimitsError> {
        let state = self.state;
        let mut g = Generator::new(limits, self.plans[0].dt)?;
        let clamped = g.reset(state);
        *self = g;
        Ok(clamped)
    }

    /// The limits as given.
    pub fn limits(&self) -> &[JointLimits; DOF] {
        &self.limits
    }

    /// The limits the generator plans with: the given ones less the rounding margin, and the
    /// position range shrunk by 1e-9·max(P, 1) rad at each finite end (see the crate docs).
    pub fn planning_limits(&self) -> [JointLimits; DOF] {
        self.plans.map(|p| JointLimits {
            velocity: p.v,
            acceleration: p.a,
            jerk: p.j,
            min: if p.min_h.is_finite() { p.min_p } else { p.min_h },
            max: if p.max_h.is_finite() { p.max_p } else { p.max_h },
        })
    }

    /// The period, s.
    pub fn period_s(&self) -> f64 {
        self.plans[0].dt
    }

    /// Starts from a (measured) state. Velocity and acceleration are clamped into the feasible
    /// set (a state outside it, e.g. |v| > V, is brought back within the limits by braking);
    /// returns whether it had to clamp.
    ///
    /// Precisely: the position is kept (a non-finite one becomes 0 clamped into the range, a
    /// finite one is clamped into ±1e9 rad), the acceleration is clamped into ±A (planning),
    /// the velocity into ±1000·V; a non-finite velocity or acceleration becomes 0. The state
    /// is then kept as it is even if it is outside the safe set (|v| > V, a velocity that
    /// will overshoot V, a position out of range or too close to a bound at speed): `track`
    /// and `stop` brake it back, with the jerk and acceleration limits kept all along. The
    /// return value is true if anything was changed or the state is outside the safe set.
    /// The target history is seeded with the state, so a target stream that continues from it
    /// is followed in sync from the first tick.
    pub fn reset(&mut self, state: MotionState) -> bool {
        let mut clamped = false;
        for i in 0..DOF {
            let plan = &self.plans[i];
            let (p0, v0, a0) = (state.position[i], state.velocity[i], state.acceleration[i]);
            debug_assert!(p0.is_finite() && v0.is_finite() && a0.is_finite(), "reset with {state:?}");
            let p = if p0.is_finite() {
                p0.clamp(-SANE_POSITION, SANE_POSITION)
            } else {
                0.0f64.max(plan.min_p).min(plan.max_p)
            };
            let vmax = RESET_SPEED_FACTOR * plan.v;
            let v = if v0.is_finite() { v0.max(-vmax).min(vmax) } else { 0.0 };
            let a = if a0.is_finite() { a0.max(-plan.a).min(plan.a) } else { 0.0 };
            clamped |= p != p0 || v != v0 || a != a0 || !safety::in_safe_set(plan, p, v, a);
            self.state.position[i] = p;
            self.state.velocity[i] = v;
            self.state.acceleration[i] = a;
            self.history[i] = History::seeded(p, v, a);
        }
        self.limited = false;
        clamped
    }

    /// The current state.
    pub fn state(&self) -> &MotionState {
        &self.state
    }

    /// One tick following the stream of IK targets (a new joint target every tick, usually a
    /// smooth stream, sometimes a jump). Returns the new state.
    ///
    /// Targets are clamped into the planning range. A non-finite target component is a caller
    /// bug (`debug_assert!`); in release that joint makes a stop tick.
    pub fn track(&mut self, target: &[f64; DOF]) -> &MotionState {
        let mut limited = false;
        for (i, &q_raw) in target.iter().enumerate() {
            debug_assert!(q_raw.is_finite(), "non-finite target {target:?}");
            let plan = &self.plans[i];
            let (p, v, a) = (self.state.position[i], self.state.velocity[i], self.state.acceleration[i]);
            let (np, nv, na) = if q_raw.is_finite() {
                let q = fmin(fmax(q_raw, plan.min_p), plan.max_p);
                let h = &mut self.history[i];
                let t = h.observe(q, plan);
                let (desired, _) = law::desired(plan, p, v, a, &t, &mut h.mode);
                let ap = safety::clamp(plan, p, v, a, desired);
                if ap != desired {
                    h.mode.landing_q = f64::NAN; // clamped: off the landing curve
                }
                let (np, mut nv, mut na) = integrate(plan, p, v, ap);
                if t.is_static()
                    && nv.abs() <= plan.tau_v
                    && na.abs() <= plan.tau_a
                    && (np - q).abs() <= plan.tau_p(q)
                {
                    nv = 0.0;
                    na = 0.0;
                }
                limited |= !((np - q).abs() <= plan.tau_p(q) && q_raw >= plan.min_h && q_raw <= plan.max_h);
                (np, nv, na)
            } else {
                limited = true;
                let s = stop_joint(plan, p, v, a);
                self.history[i] = History::seeded(s.0, s.1, s.2);
                s
            };
            self.state.position[i] = np;
            self.state.velocity[i] = nv;
            self.state.acceleration[i] = na;
        }
        self.limited = limited;
        &self.state
    }

    /// One tick of a controlled, time-optimal (per joint) stop: v and a to exactly 0 as fast as
    /// the limits allow, then stays at rest.
    ///
    /// Each joint stops as fast as it can on its own (not synchronised: the joints do not arrive
    /// at rest at the same tick, so the path in joint space is not kept). The position limits
    /// hold, as everywhere. `limited` is left as the last `track` set it.
    pub fn stop(&mut self) -> &MotionState {
        for i in 0..DOF {
            let plan = &self.plans[i];
            let (p, v, a) = (self.state.position[i], self.state.velocity[i], self.state.acceleration[i]);
            let (np, nv, na) = stop_joint(plan, p, v, a);
            self.state.position[i] = np;
            self.state.velocity[i] = nv;
            self.state.acceleration[i] = na;
            self.history[i] = History::seeded(np, nv, na);
        }
        &self.state
    }

    /// v and a exactly 0 on every joint.
    pub fn at_rest(&self) -> bool {
        self.state.velocity.iter().chain(&self.state.acceleration).all(|&x| x == 0.0)
    }

    /// Whether the last `track` left the state off the target (any joint): the limits kept it
    /// from arriving this tick (or the target was outside the range, or not finite).
    pub fn limited(&self) -> bool {
        self.limited
    }

    /// Per joint, how far a stop ([`Generator::stop`]) from the current state moves the joint
    /// in total (its path length; rad or m), in closed form. With a bound of how fast each joint
    /// moves a point of the arm, this bounds how far the point moves before the arm is at rest
    /// (the daemon's fence and self-collision guard).
    pub fn stop_travel(&self) -> [f64; DOF] {
        let mut travel = [0.0; DOF];
        for (i, plan) in self.plans.iter().enumerate() {
            travel[i] = plan.brake.travel(self.state.velocity[i], self.state.acceleration[i]);
        }
        travel
    }

    /// Per joint, where a stop ([`Generator::stop`]) from the current state leaves the joint
    /// (rad or m), in closed form: the state the brake ends in.
    pub fn stop_position(&self) -> [f64; DOF] {
        let mut end = self.state.position;
        for (i, plan) in self.plans.iter().enumerate() {
            end[i] += plan.brake.displacement(self.state.velocity[i], self.state.acceleration[i]);
        }
        end
    }

    /// An upper bound of the time a stop from the current state takes, s (for the SIGTERM
    /// deadline): the closed-form tick count of the slowest joint's brake plus two ticks.
    pub fn stop_time_bound_s(&self) -> f64 {
        let mut ticks = 0.0f64;
        for (i, plan) in self.plans.iter().enumerate() {
            let (v, a) = (self.state.velocity[i], self.state.acceleration[i]);
            if v != 0.0 || a != 0.0 {
                ticks = ticks.max(plan.brake.run(v, a).ticks + 2.0);
            }
        }
        ticks * self.plans[0].dt
    }
}

/// One tick of the model with next acceleration `ap`. A velocity that cancels to within
/// rounding of `v` is exactly zero (the brake's last tick: `a' = −v/dt`). The planning range
/// is 1e-9·P inside the given one, so the clamp onto the given range is never needed except
/// for rounding.
#[inline]
fn integrate(plan: &Plan, p: f64, v: f64, ap: f64) -> (f64, f64, f64) {
    let mut nv = v + ap * plan.dt;
    if nv.abs() <= 4.0 * f64::EPSILON * v.abs() {
        nv = 0.0;
    }
    let mut np = p + nv * plan.dt;
    // Rounding only: a state from a reset outside the safe set may have to leave the range
    // (it cannot stop in time), and then moving on beats a jump.
    let slack = 64.0 * f64::EPSILON * plan.scale;
    if np > plan.max_h && np - plan.max_h <= slack {
        np = plan.max_h;
    } else if np < plan.min_h && plan.min_h - np <= slack {
        np = plan.min_h;
    }
    (np, nv, ap)
}

/// One brake tick; at the end the residue (rounding) is snapped to exactly zero.
#[inline]
fn stop_joint(plan: &Plan, p: f64, v: f64, a: f64) -> (f64, f64, f64) {
    if v == 0.0 && a == 0.0 {
        return (p, 0.0, 0.0);
    }
    let ap = plan.brake.step(v, a);
    let (np, mut nv, mut na) = integrate(plan, p, v, ap);
    if nv.abs() <= plan.tau_v && na.abs() <= plan.tau_a {
        nv = 0.0;
        na = 0.0;
    }
    (np, nv, na)
}
