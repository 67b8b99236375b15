//! The target stream seen as a trajectory of the same discrete model: its velocity,
//! acceleration and jerk by the backward differences an outside checker would take (times
//! 1/dt instead of divided by dt: the same to an ulp), and which of them are fit to be used
//! as feed-forward.
//!
//! A smooth IK stream is then exactly a trajectory with jerk `j*`, and following it means
//! `u = j*`. A jump gives huge differences for the next three ticks; each estimate is used
//! only while it and the lower ones are within the planning limits, otherwise the target is
//! taken as moving at its last valid order (static after a jump, then constant velocity, then
//! constant acceleration, then fully).

use crate::limits::Plan;

/// The last target sample and its raw differences.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct History {
    q: f64,
    v: f64,
    a: f64,
    /// The tracking law's memory (see [`crate::law`]).
    pub mode: Mode,
}

/// What the tracking law remembers from the last tick of a joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Mode {
    /// The linear law is running (hysteresis).
    pub linear: bool,
    /// The static target the last tick landed onto with the unclamped brake step (NaN: none).
    pub landing_q: f64,
}

impl Default for Mode {
    fn default() -> Mode {
        Mode { linear: false, landing_q: f64::NAN }
    }
}

/// The target of one tick as the tracking law uses it: position and the valid derivatives
/// (zero where invalid).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Target {
    pub q: f64,
    pub v: f64,
    pub a: f64,
    pub j: f64,
}

impl Target {
    /// Static: a target that does not move (then the generator comes exactly to rest on it).
    pub fn is_static(&self) -> bool {
        self.v == 0.0 && self.a == 0.0 && self.j == 0.0
    }
}

impl History {
    /// The history of a target that has been the state itself (after `new`, `reset`, `stop`).
    pub fn seeded(p: f64, v: f64, a: f64) -> History {
        History { q: p, v, a, mode: Mode::default() }
    }

    /// Takes the new (clamped, finite) target sample.
    pub fn observe(&mut self, q: f64, plan: &Plan) -> Target {
        let k = plan.inv_dt;
        let v = (q - self.q) * k;
        let a = (v - self.v) * k;
        let j = (a - self.a) * k;
        let mut t = Target { q, v: 0.0, a: 0.0, j: 0.0 };
        if v.abs() <= plan.v {
            t.v = v;
            if a.abs() <= plan.a {
                t.a = a;
                if j.abs() <= plan.j {
                    t.j = j;
                }
            }
        }
        *self = History { q, v, a, mode: self.mode };
        t
    }
}
