//! Joint limits as given, their validation, and the planning limits derived from them.
//!
//! The generator plans with limits a little inside the given ones, so that the limits still
//! hold for the finite differences an outside checker recomputes from the published f64
//! positions (see "Rounding margin" in the crate docs). `Plan` holds those planning limits and
//! the tolerances derived from the same rounding bound; it is computed once, in
//! [`crate::Generator::new`].

use crate::brake::Brake;
use crate::num::fmax;

/// One joint's limits. Units: rad, rad/s, rad/s², rad/s³.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Largest |velocity|, rad/s.
    pub velocity: f64,
    /// Largest |acceleration|, rad/s².
    pub acceleration: f64,
    /// Largest |jerk|, rad/s³.
    pub jerk: f64,
    /// Lowest position, rad (may be `-INFINITY`).
    pub min: f64,
    /// Highest position, rad (may be `INFINITY`).
    pub max: f64,
}

/// What was wrong with the limits or the period given to [`crate::Generator::new`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LimitsError {
    /// The period must be finite and > 0.
    #[error("period {value} s must be finite and > 0")]
    Period {
        /// The period given, s.
        value: f64,
    },
    /// A velocity, acceleration or jerk limit was not finite and > 0, or absurdly large.
    #[error("joint {joint}: {name} limit {value} must be finite, > 0 and <= {largest}")]
    Limit {
        /// 0-based joint index.
        joint: usize,
        /// `"velocity"`, `"acceleration"` or `"jerk"`.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The largest value accepted (so that no intermediate quantity can overflow).
        largest: f64,
    },
    /// The position range must satisfy `min < max` (neither NaN), finite bounds within
    /// ±[`SANE_POSITION`] rad, and be wider than the planning margin at both ends.
    #[error(
        "joint {joint}: position range [{min}, {max}] must satisfy min < max, finite bounds within \
         ±{SANE_POSITION} rad, wider than the planning margin"
    )]
    Range {
        /// 0-based joint index.
        joint: usize,
        /// Lowest position given, rad.
        min: f64,
        /// Highest position given, rad.
        max: f64,
    },
    /// The rounding margin (see the crate docs) would take more than
    /// [`MAX_MARGIN_FRACTION`] of a limit: the period is too short for the position magnitude.
    #[error(
        "joint {joint}: the rounding margin {margin:e} eats more than {percent}% of the {name} limit \
         {limit} (period too short for the position range)",
        percent = MAX_MARGIN_FRACTION * 100.0
    )]
    Margin {
        /// 0-based joint index.
        joint: usize,
        /// `"velocity"`, `"acceleration"` or `"jerk"`.
        name: &'static str,
        /// The margin, in the limit's unit.
        margin: f64,
        /// The limit given.
        limit: f64,
    },
    /// A stop from full speed would take more than [`MAX_STOP_TICKS`] ticks.
    #[error("joint {joint}: a stop from full speed takes {ticks:e} ticks (> {MAX_STOP_TICKS:e})")]
    TooSlow {
        /// 0-based joint index.
        joint: usize,
        /// `(v/a + a/j)/period`.
        ticks: f64,
    },
}

/// Relative part of the planning margin on v, a and j.
pub const REL_MARGIN: f64 = 1e-7;
/// `c` of the rounding margin `c·ε·P/dt^k` (k = 1, 2, 3 for v, a, j).
pub const ROUNDING_FACTOR: f64 = 16.0;
/// The position magnitude P assumed for a joint with an infinite bound, rad (two turns).
pub const UNBOUNDED_POSITION: f64 = 4.0 * std::f64::consts::PI;
/// Largest accepted margin, as a fraction of the limit.
pub const MAX_MARGIN_FRACTION: f64 = 0.01;
/// Finite position bounds beyond this are rejected; targets and states are clamped into it.
pub const SANE_POSITION: f64 = 1e9;
/// Largest accepted `(v/a + a/j)/period`.
pub const MAX_STOP_TICKS: f64 = 1e8;
/// The planning range is the given one shrunk by this times max(P, 1) at each end, rad.
pub const POSITION_MARGIN: f64 = 1e-9;

const LARGEST: [(&str, f64); 3] = [("velocity", 1e6), ("acceleration", 1e9), ("jerk", 1e13)];

/// One joint's planning limits and tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Plan {
    /// Tick, s, and its inverse.
    pub dt: f64,
    pub inv_dt: f64,
    /// Planning limits: velocity, acceleration, jerk.
    pub v: f64,
    pub a: f64,
    pub j: f64,
    /// The brake with the planning limits.
    pub brake: Brake,
    /// Planning position range (finite: ±SANE_POSITION for an infinite bound).
    pub min_p: f64,
    pub max_p: f64,
    /// The range as given.
    pub min_h: f64,
    pub max_h: f64,
    /// max(P, 1), rad.
    pub scale: f64,
    /// Snap-to-rest tolerances on v and a (from the rounding budget).
    pub tau_v: f64,
    pub tau_a: f64,
}

impl Plan {
    pub fn new(joint: usize, l: &JointLimits, dt: f64) -> Result<Plan, LimitsError> {
        let given = [l.velocity, l.acceleration, l.jerk];
        for (&(name, largest), &value) in LARGEST.iter().zip(&given) {
            if !(value.is_finite() && value > 0.0 && value <= largest) {
                return Err(LimitsError::Limit { joint, name, value, largest });
            }
        }
        let range_err = LimitsError::Range { joint, min: l.min, max: l.max };
        let sane = |x: f64| x.is_infinite() || x.abs() <= SANE_POSITION;
        if !(l.min < l.max && sane(l.min) && sane(l.max)) {
            return Err(range_err);
        }
        let ticks = (l.velocity / l.acceleration + l.acceleration / l.jerk) / dt;
        if !ticks.is_finite() || ticks > MAX_STOP_TICKS {
            return Err(LimitsError::TooSlow { joint, ticks });
        }
        let p = if l.min.is_finite() && l.max.is_finite() {
            l.min.abs().max(l.max.abs())
        } else {
            let finite = [l.min, l.max].iter().filter(|x| x.is_finite()).fold(0.0f64, |m, x| m.max(x.abs()));
            finite.max(UNBOUNDED_POSITION)
        };
        let scale = p.max(1.0);
        let round = ROUNDING_FACTOR * f64::EPSILON * scale;
        let mut planned = [0.0; 3];
        for (k, (&(name, _), &limit)) in LARGEST.iter().zip(&given).enumerate() {
            let margin = round / dt.powi(k as i32 + 1);
            if !margin.is_finite() || margin > MAX_MARGIN_FRACTION * limit {
                return Err(LimitsError::Margin { joint, name, margin, limit });
            }
            planned[k] = limit * (1.0 - REL_MARGIN) - margin;
        }
        let [v, a, j] = planned;
        let m_p = POSITION_MARGIN * scale;
        let min_p = if l.min.is_finite() { l.min + m_p } else { -SANE_POSITION };
        let max_p = if l.max.is_finite() { l.max - m_p } else { SANE_POSITION };
        if max_p - min_p <= 2.0 * m_p {
            return Err(range_err);
        }
        Ok(Plan {
            dt,
            v,
            a,
            j,
            brake: Brake::new(a, j * dt, dt, 1.0 / dt),
            inv_dt: 1.0 / dt,
            min_p,
            max_p,
            min_h: l.min,
            max_h: l.max,
            scale,
            tau_v: f64::EPSILON * scale / (3.0 * dt),
            tau_a: f64::EPSILON * scale / (dt * dt),
        })
    }

    /// Position tolerance around a target q: rounding (32 ε·max(|q|, 1)).
    #[inline]
    pub fn tau_p(&self, q: f64) -> f64 {
        32.0 * f64::EPSILON * fmax(q.abs(), 1.0)
    }

    /// In-sync tolerances on (p, v, a) around a target at q. For a moving target the state's v
    /// and a differ from the target's finite differences by the position rounding, ε·|q|/dt
    /// and ε·|q|/dt² (the state is the exact sum, the differences see rounded positions); a
    /// static target has exact zero differences, and then the tolerances are those of the
    /// snap to rest.
    #[inline]
    pub fn tau_sync(&self, q: f64, moving: bool) -> (f64, f64, f64) {
        let tp = self.tau_p(q);
        if moving {
            (tp, tp * self.inv_dt, 2.0 * tp * self.inv_dt * self.inv_dt)
        } else {
            (tp, self.tau_v, self.tau_a)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> JointLimits {
        JointLimits { velocity: 3.0, acceleration: 10.0, jerk: 100.0, min: -3.0, max: 3.0 }
    }

    #[test]
    fn planning_limits_are_inside_the_given_ones_by_the_documented_margin() {
        let plan = Plan::new(0, &limits(), 1e-4).unwrap();
        let round = ROUNDING_FACTOR * f64::EPSILON * 3.0;
        assert!((plan.j - (100.0 * (1.0 - REL_MARGIN) - round / 1e-12)).abs() < 1e-12);
        assert!(plan.j < 100.0 && plan.j > 99.9);
        assert!(plan.a < 10.0 && plan.v < 3.0);
        assert!(plan.min_p > -3.0 && plan.max_p < 3.0 && plan.max_p > 3.0 - 1e-8);
    }

    #[test]
    fn bad_limits_name_the_joint_and_the_rule() {
        let mut l = limits();
        l.jerk = f64::NAN;
        assert!(matches!(Plan::new(4, &l, 1e-3), Err(LimitsError::Limit { joint: 4, name: "jerk", .. })));
        let mut l = limits();
        l.min = 3.0;
        assert!(matches!(Plan::new(2, &l, 1e-3), Err(LimitsError::Range { joint: 2, .. })));
        let mut l = limits();
        l.max = f64::NAN;
        assert!(matches!(Plan::new(1, &l, 1e-3), Err(LimitsError::Range { joint: 1, .. })));
        // 100 kHz with ±3 rad: the jerk margin is 16·ε·3/1e-15 ≈ 1e4 rad/s³.
        let e = Plan::new(5, &limits(), 1e-5).unwrap_err();
        assert!(matches!(e, LimitsError::Margin { joint: 5, name: "jerk", .. }), "{e}");
        assert!(e.to_string().contains("joint 5"));
        let mut l = limits();
        l.min = f64::NEG_INFINITY;
        l.max = f64::INFINITY;
        assert!(Plan::new(0, &l, 1e-4).is_ok());
    }

    #[test]
    fn every_limits_error_says_the_joint_the_value_and_the_rule() {
        let texts = [
            LimitsError::Period { value: 0.0 },
            LimitsError::Limit { joint: 1, name: "jerk", value: f64::NAN, largest: 1e12 },
            LimitsError::Range { joint: 2, min: 3.0, max: 1.0 },
            LimitsError::Margin { joint: 3, name: "acceleration", margin: 0.25, limit: 4.0 },
            LimitsError::TooSlow { joint: 4, ticks: 2.5e9 },
        ]
        .map(|e| e.to_string());
        assert_eq!(
            texts,
            [
                "period 0 s must be finite and > 0",
                "joint 1: jerk limit NaN must be finite, > 0 and <= 1000000000000",
                "joint 2: position range [3, 1] must satisfy min < max, finite bounds within ±1000000000 rad, \
                 wider than the planning margin",
                "joint 3: the rounding margin 2.5e-1 eats more than 1% of the acceleration limit 4 (period too \
                 short for the position range)",
                "joint 4: a stop from full speed takes 2.5e9 ticks (> 1e8)",
            ]
        );
    }
}
