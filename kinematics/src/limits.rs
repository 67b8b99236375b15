//! Joint position limits, and the choice of a revolute angle's 2π-equivalent inside them.

use std::f64::consts::{PI, TAU};

use crate::error::{KinematicsError, Result};
use crate::Joints;

/// A closed interval `[min, max]` for one joint (radians or metres); infinite bounds mean none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
}

impl Default for JointLimit {
    fn default() -> Self {
        Self::UNLIMITED
    }
}

impl JointLimit {
    /// No limit.
    pub const UNLIMITED: JointLimit = JointLimit { min: f64::NEG_INFINITY, max: f64::INFINITY };

    /// `[min, max]`.
    pub fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    /// Whether both bounds are infinite.
    pub fn is_unlimited(&self) -> bool {
        self.min == f64::NEG_INFINITY && self.max == f64::INFINITY
    }

    /// Whether `x` lies within, with a tolerance.
    #[inline]
    pub fn contains(&self, x: f64, tolerance: f64) -> bool {
        x >= self.min - tolerance && x <= self.max + tolerance
    }

    /// Whether the open interval `(lo, hi)` (radians, taken modulo 2π) meets this limit.
    pub(crate) fn meets_angle_range(&self, lo: f64, hi: f64) -> bool {
        if self.max - self.min >= TAU {
            return true;
        }
        // Shift (lo, hi) by multiples of 2π and test overlap of open/closed intervals.
        let k_min = ((self.min - hi) / TAU).floor() as i64 - 1;
        let k_max = ((self.max - lo) / TAU).ceil() as i64 + 1;
        (k_min..=k_max).any(|k| {
            let shift = k as f64 * TAU;
            lo + shift < self.max && hi + shift > self.min
        })
    }

    /// The 2π-equivalent of angle `a` inside the limit: the one in (−π, π] if inside, else the
    /// first inside; `None` if none is.
    #[inline]
    pub fn wrap_angle(&self, a: f64, tolerance: f64) -> Option<f64> {
        let principal = crate::wrap_pi(a);
        if self.contains(principal, tolerance) {
            return Some(principal);
        }
        if !self.min.is_finite() && !self.max.is_finite() {
            return Some(principal);
        }
        let base = if self.min.is_finite() { self.min - tolerance } else { self.max + tolerance - TAU };
        // Smallest equivalent >= base.
        let candidate = base + (principal - base).rem_euclid(TAU);
        self.contains(candidate, tolerance).then_some(candidate)
    }
}

/// Limits for all six joints.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointLimits(pub [JointLimit; 6]);

impl JointLimits {
    /// Limits that leave the wrist's θ5, θ6 inside (−90°, 90°) and everything else free: the
    /// paper's examples (they select Table B.1 row 1).
    pub fn paper() -> Self {
        let mut l = [JointLimit::UNLIMITED; 6];
        l[4] = JointLimit::new(-PI / 2.0, PI / 2.0);
        l[5] = JointLimit::new(-PI / 2.0, PI / 2.0);
        Self(l)
    }

    /// Puts every revolute joint (`prismatic(i)` false) on its 2π-equivalent inside its limit
    /// and reports whether all joints then lie within them (tolerance `tol`): what
    /// [`Manipulator::wrap_into_limits`](crate::Manipulator::wrap_into_limits) does, for callers
    /// that know the joints' kinds before the arm is built (a configuration's checks).
    #[inline]
    pub fn wrap_into(&self, q: &mut Joints, tol: f64, prismatic: impl Fn(usize) -> bool) -> bool {
        let mut inside = true;
        for (i, limit) in self.0.iter().enumerate() {
            if prismatic(i) {
                inside &= limit.contains(q[i], tol);
            } else {
                match limit.wrap_angle(q[i], tol) {
                    Some(a) => q[i] = a,
                    None => inside = false,
                }
            }
        }
        inside
    }

    /// Checks that every limit is ordered and not NaN.
    pub fn validate(&self) -> Result<()> {
        for (i, l) in self.0.iter().enumerate() {
            if l.min.partial_cmp(&l.max) != Some(std::cmp::Ordering::Less) {
                return Err(KinematicsError::BadLimit { joint: i + 1, min: l.min, max: l.max });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_finds_the_equivalent_inside_the_limit() {
        let l = JointLimit::new(0.0, 6.0);
        assert!((l.wrap_angle(-1.0, 0.0).unwrap() - (TAU - 1.0)).abs() < 1e-12);
        assert_eq!(JointLimit::new(0.0, 1.0).wrap_angle(-2.5, 0.0), None);
        assert!((JointLimit::UNLIMITED.wrap_angle(4.0, 0.0).unwrap() - (4.0 - TAU)).abs() < 1e-12);
    }

    #[test]
    fn angle_ranges_meet_only_overlapping_limits() {
        let l = JointLimit::new(-PI / 2.0, PI / 2.0);
        assert!(l.meets_angle_range(-PI / 2.0, PI / 2.0));
        assert!(!l.meets_angle_range(PI / 2.0, 1.5 * PI));
        assert!(JointLimit::new(-PI, PI).meets_angle_range(PI / 2.0, 1.5 * PI));
    }

    #[test]
    fn unordered_or_nan_limits_are_rejected() {
        let mut l = JointLimits::default();
        l.0[2] = JointLimit::new(1.0, 0.0);
        assert!(l.validate().is_err());
        l.0[2] = JointLimit::new(f64::NAN, 0.0);
        assert!(l.validate().is_err());
    }
}
