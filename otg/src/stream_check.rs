//! The outside check of a setpoint stream: velocity, acceleration and jerk by finite
//! differences at the setpoints' stamps, against each joint's limits, and the joint positions
//! against the position range. Pure code, fed one setpoint at a time. The generator keeps the
//! stream within its limits by construction; this is the one checker that measures whether it
//! does, as a drive would (Franka's aborts on a stream beyond its limits): `duj-client` and its
//! simulated drive, the daemon's tests and the trajectory tests use it.
//!
//! # The differences, for uneven spacing
//!
//! Setpoints can be lost, and the stamps are the daemon's clock, so the spacing `hₖ = tₖ − tₖ₋₁`
//! varies. With `pₖ` a joint's position at stamp `tₖ`, the checker computes at each setpoint,
//! from it and the (up to three) before it:
//!
//! ```text
//! vₖ = (pₖ − pₖ₋₁) / (tₖ − tₖ₋₁)
//! aₖ = (vₖ − vₖ₋₁) / ((tₖ − tₖ₋₂) / 2)      the mid-point spacing: vₖ belongs to (tₖ + tₖ₋₁)/2
//! jₖ = (aₖ − aₖ₋₁) / ((tₖ − tₖ₋₃) / 3)
//! ```
//!
//! These are 1!, 2! and 3! times Newton's divided differences `p[tₖ₋₁, tₖ]`,
//! `p[tₖ₋₂, tₖ₋₁, tₖ]` and `p[tₖ₋₃, …, tₖ]`, whatever the spacing. Hence:
//! * they are exact for a polynomial of degree 1, 2, 3 respectively: a constant-jerk stream
//!   gives its jerk exactly, with or without gaps (the naive "Δa over the mid-point spacing of
//!   the a's", `(tₖ + tₖ₋₁ − tₖ₋₂ − tₖ₋₃)/4`, is not: it is off by `J (hₖ − 2hₖ₋₁ + hₖ₋₂)/(12·…)`);
//! * each equals the derivative somewhere inside its stencil (the mean value theorem for
//!   divided differences), so for a smooth stream no value exceeds the true largest
//!   derivative: a ratio above 1 is a real excess, not an artefact of the gaps. Across a long
//!   gap the differences average over it: a stall hides detail, it does not invent any.
//!
//! Each value is attributed to the stamp of the newest setpoint of its stencil.
//!
//! The positions must be continuous as published (`dujd run` keeps revolute joints unwrapped;
//! nothing here wraps angles). A setpoint whose stamp is not after the previous one, or with a
//! non-finite joint, is counted and not differenced; the differencing starts again after it,
//! as it does after [`StreamCheck::reset`] (a daemon restart: the new daemon's first setpoint
//! has nothing to do with the old one's last).
//!
//! Position limits: a joint strictly outside `min..max` of the manipulator's `limits()`
//! (infinite for unlimited joints) is a violation; `dujd run` clamps to the limits exactly.
//!
//! [`StreamCheck::push`] is O(1) and allocates nothing. With the `serde` feature the report
//! serialises (the client's JSON `motion` object).

use crate::{JointLimits, DOF};

/// Velocity, acceleration, jerk: the order of the per-quantity arrays.
const QUANTITIES: [Quantity; 3] = [Quantity::Velocity, Quantity::Acceleration, Quantity::Jerk];

/// Which derivative.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Quantity {
    /// rad/s or m/s.
    Velocity,
    /// rad/s² or m/s².
    Acceleration,
    /// rad/s³ or m/s³.
    Jerk,
}

/// The largest ratio to its limit of one quantity of one joint, and where it happened.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Peak {
    /// |value| / limit (1.0 = at the limit).
    pub ratio: f64,
    /// The value, signed (rad or m per s, s², s³).
    pub value: f64,
    /// The stamp of the setpoint it was computed at (the newest of its stencil), ns.
    pub stamp_ns: u64,
}

/// The single worst excess over all joints and quantities.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Worst {
    /// Which derivative.
    pub quantity: Quantity,
    /// 1-based joint number (q1..q6).
    pub joint: usize,
    /// |value| / limit.
    pub ratio: f64,
    /// The value, signed.
    pub value: f64,
    /// The limit.
    pub limit: f64,
    /// The stamp of the setpoint it was computed at, ns.
    pub stamp_ns: u64,
}

/// What the check found: the `motion` object of the client's JSON report.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct StreamReport {
    /// Setpoints fed (all of them, including the ones counted below as not differenced).
    pub setpoints: u64,
    /// Continuous runs of setpoints differenced: 1 + resets and restarts of the differencing
    /// (0 before the first setpoint).
    pub segments: u64,
    /// Per joint, the largest |v| / velocity limit (0 until two setpoints of a segment).
    pub velocity_ratio: [f64; 6],
    /// Per joint, the largest |a| / acceleration limit.
    pub acceleration_ratio: [f64; 6],
    /// Per joint, the largest |j| / jerk limit.
    pub jerk_ratio: [f64; 6],
    /// Per joint, where each largest velocity was (`null` = none computed yet).
    pub velocity_peak: [Option<Peak>; 6],
    /// Per joint, where each largest acceleration was.
    pub acceleration_peak: [Option<Peak>; 6],
    /// Per joint, where each largest jerk was.
    pub jerk_peak: [Option<Peak>; 6],
    /// The largest ratio of all (`null` until a velocity was computed).
    pub worst: Option<Worst>,
    /// Setpoints with at least one joint outside its position limits.
    pub position_violations: u64,
    /// Per joint, setpoints with that joint outside its limits.
    pub position_violations_per_joint: [u64; 6],
    /// Per joint, the largest distance outside the limits, rad or m (0 = never outside).
    pub position_excess: [f64; 6],
    /// Setpoints whose stamp was not after the previous one's (not differenced).
    pub non_increasing_stamps: u64,
    /// Setpoints with a NaN or infinite joint (not differenced, not position-checked).
    pub non_finite: u64,
}

impl StreamReport {
    /// Whether every ratio is at most 1 and no position was outside its limits.
    pub fn within_limits(&self) -> bool {
        self.worst.is_none_or(|w| w.ratio <= 1.0) && self.position_violations == 0
    }
}

/// The finite-difference limit checker (see the module docs).
#[derive(Debug, Clone)]
pub struct StreamCheck {
    /// Per quantity (velocity, acceleration, jerk), per joint.
    limits: [[f64; 6]; 3],
    /// Per joint, the position range.
    range: [(f64, f64); 6],
    /// The newest setpoints of this segment, newest first: stamps and positions.
    stamps: [u64; 4],
    history: [[f64; 6]; 4],
    /// How many of `stamps`/`history` are valid (0..=4).
    len: usize,
    /// The newest velocity and acceleration computed in this segment (valid from len 2, 3).
    velocity: [f64; 6],
    acceleration: [f64; 6],
    /// The last stamp seen (across resets), for the non-increasing check.
    last_stamp: Option<u64>,
    peaks: [[Option<Peak>; 6]; 3],
    setpoints: u64,
    segments: u64,
    position_violations: u64,
    position_violations_per_joint: [u64; 6],
    position_excess: [f64; 6],
    non_increasing_stamps: u64,
    non_finite: u64,
}

impl StreamCheck {
    /// A checker against each joint's velocity, acceleration and jerk limit (finite and
    /// positive) and position range (infinite bounds for an unlimited joint).
    pub fn new(limits: &[JointLimits; DOF]) -> Self {
        Self {
            limits: [limits.map(|l| l.velocity), limits.map(|l| l.acceleration), limits.map(|l| l.jerk)],
            range: limits.map(|l| (l.min, l.max)),
            stamps: [0; 4],
            history: [[0.0; 6]; 4],
            len: 0,
            velocity: [0.0; 6],
            acceleration: [0.0; 6],
            last_stamp: None,
            peaks: [[None; 6]; 3],
            setpoints: 0,
            segments: 0,
            position_violations: 0,
            position_violations_per_joint: [0; 6],
            position_excess: [0.0; 6],
            non_increasing_stamps: 0,
            non_finite: 0,
        }
    }

    /// The stream restarted (a new daemon): the next setpoint starts a new segment and is not
    /// differenced against the ones before. What was found so far is kept.
    pub fn reset(&mut self) {
        self.len = 0;
    }

    /// One setpoint: its stamp (ns, the daemon's clock) and joint positions (rad or m).
    pub fn push(&mut self, stamp_ns: u64, positions: [f64; 6]) {
        self.setpoints += 1;
        if !positions.iter().all(|p| p.is_finite()) {
            self.non_finite += 1;
            self.len = 0;
            return;
        }
        self.check_positions(&positions);
        if self.last_stamp.is_some_and(|last| stamp_ns <= last) {
            self.non_increasing_stamps += 1;
            self.len = 0;
        }
        self.last_stamp = Some(stamp_ns);
        if self.len == 0 {
            self.segments += 1;
        }
        // Shift in, newest first.
        self.stamps.copy_within(0..3, 1);
        self.history.copy_within(0..3, 1);
        self.stamps[0] = stamp_ns;
        self.history[0] = positions;
        self.len = (self.len + 1).min(4);
        if self.len < 2 {
            return;
        }
        // Spans back from the newest stamp, s: (t₀ − t₁), (t₀ − t₂), (t₀ − t₃). Differences of
        // the integers first, so a stamp of 10¹⁸ ns keeps its nanoseconds.
        let stamps = self.stamps;
        let span = |n: usize| (stamps[0] - stamps[n]) as f64 * 1e-9;
        for i in 0..6 {
            let v = (self.history[0][i] - self.history[1][i]) / span(1);
            self.record(Quantity::Velocity, i, v, stamp_ns);
            if self.len >= 3 {
                let a = (v - self.velocity[i]) / (span(2) / 2.0);
                self.record(Quantity::Acceleration, i, a, stamp_ns);
                if self.len >= 4 {
                    let j = (a - self.acceleration[i]) / (span(3) / 3.0);
                    self.record(Quantity::Jerk, i, j, stamp_ns);
                }
                self.acceleration[i] = a;
            }
            self.velocity[i] = v;
        }
    }

    fn check_positions(&mut self, positions: &[f64; 6]) {
        let mut outside = false;
        for (i, &p) in positions.iter().enumerate() {
            let (min, max) = self.range[i];
            // Written positively, so a NaN bound (never validated through) would count too.
            if !(p >= min && p <= max) {
                outside = true;
                self.position_violations_per_joint[i] += 1;
                let excess = if p < min { min - p } else { p - max };
                self.position_excess[i] = self.position_excess[i].max(excess);
            }
        }
        self.position_violations += u64::from(outside);
    }

    fn record(&mut self, quantity: Quantity, joint: usize, value: f64, stamp_ns: u64) {
        let q = quantity as usize;
        let ratio = value.abs() / self.limits[q][joint];
        let peak = &mut self.peaks[q][joint];
        if peak.is_none_or(|p| ratio > p.ratio) {
            *peak = Some(Peak { ratio, value, stamp_ns });
        }
    }

    /// What was found so far.
    pub fn report(&self) -> StreamReport {
        let ratios = |q: usize| self.peaks[q].map(|p| p.map_or(0.0, |p| p.ratio));
        let mut worst: Option<Worst> = None;
        for (q, quantity) in QUANTITIES.iter().enumerate() {
            for (i, p) in self.peaks[q].iter().enumerate() {
                if let Some(p) = p {
                    if worst.is_none_or(|w| p.ratio > w.ratio) {
                        worst = Some(Worst {
                            quantity: *quantity,
                            joint: i + 1,
                            ratio: p.ratio,
                            value: p.value,
                            limit: self.limits[q][i],
                            stamp_ns: p.stamp_ns,
                        });
                    }
                }
            }
        }
        StreamReport {
            setpoints: self.setpoints,
            segments: self.segments,
            velocity_ratio: ratios(0),
            acceleration_ratio: ratios(1),
            jerk_ratio: ratios(2),
            velocity_peak: self.peaks[0],
            acceleration_peak: self.peaks[1],
            jerk_peak: self.peaks[2],
            worst,
            position_violations: self.position_violations,
            position_violations_per_joint: self.position_violations_per_joint,
            position_excess: self.position_excess,
            non_increasing_stamps: self.non_increasing_stamps,
            non_finite: self.non_finite,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn limits() -> [JointLimits; DOF] {
        [JointLimits {
            velocity: 2.0,
            acceleration: 4.0,
            jerk: 100.0,
            min: f64::NEG_INFINITY,
            max: f64::INFINITY,
        }; DOF]
    }

    /// p(t) = p0 + v0 t + a0 t²/2 + J t³/6 for joint `i` (others: i × 0.1 rad, still).
    fn cubic(t: f64, jerk: f64) -> [f64; 6] {
        let mut p = std::array::from_fn(|i| i as f64 * 0.1);
        p[2] = 0.3 + 0.5 * t - 1.0 * t * t / 2.0 + jerk * t * t * t / 6.0;
        p
    }

    #[test]
    fn a_constant_jerk_cubic_gives_its_jerk_exactly_at_1_khz() {
        let mut c = StreamCheck::new(&limits());
        let jerk = 60.0;
        for k in 0..=1000u64 {
            let t = k as f64 * 1e-3;
            c.push(5_000 * MS + k * MS, cubic(t, jerk));
        }
        let r = c.report();
        assert_eq!((r.setpoints, r.segments), (1001, 1));
        // Exact up to rounding: p ~ 1, third differences ~ J dt³ = 6e-8.
        let j = r.jerk_peak[2].unwrap();
        assert!((j.value - jerk).abs() < 1e-5 * jerk, "{j:?}");
        assert!((r.jerk_ratio[2] - 0.6).abs() < 1e-5);
        // Acceleration: a(t) = −1 + 60 t, exact at each stencil's centre; largest at the end.
        let a = r.acceleration_peak[2].unwrap();
        assert!((a.value - (-1.0 + jerk * (1.0 - 1e-3))).abs() < 1e-6, "{a:?}");
        assert_eq!(a.stamp_ns, 6_000 * MS);
        // Velocity: the secant slope, v(t) at the mid-point plus J h²/24.
        let v = r.velocity_peak[2].unwrap();
        let tm = 1.0 - 0.5e-3;
        let expected = 0.5 - tm + jerk * tm * tm / 2.0 + jerk * 1e-6 / 24.0;
        assert!((v.value - expected).abs() < 1e-9, "{v:?} vs {expected}");
        // The still joints: nothing.
        assert_eq!((r.velocity_ratio[0], r.jerk_ratio[5]), (0.0, 0.0));
        let w = r.worst.unwrap();
        assert_eq!((w.quantity, w.joint), (Quantity::Velocity, 3));
        assert!(!r.within_limits(), "v = {} > 2 rad/s", v.value);
    }

    #[test]
    fn gaps_change_the_spacing_not_the_result() {
        // The same cubic with setpoints lost: 1, 2, 5 and 17 ms steps mixed.
        let mut c = StreamCheck::new(&limits());
        let (mut k, mut n) = (0u64, 0u64);
        while k <= 1000 {
            c.push(k * MS, cubic(k as f64 * 1e-3, -40.0));
            n += 1;
            k += [1, 2, 5, 1, 17, 1, 1][(n % 7) as usize];
        }
        let r = c.report();
        assert_eq!(r.segments, 1);
        let j = r.jerk_peak[2].unwrap();
        assert!((j.value + 40.0).abs() < 1e-4, "{j:?}");
        // Every jerk computed is −40, so its peak is no larger: no gap inflates a value.
        assert!((r.jerk_ratio[2] - 0.4).abs() < 1e-6);
        // A quadratic's acceleration is exact at any spacing too.
        let mut c = StreamCheck::new(&limits());
        for (k, t) in [0u64, 1, 3, 4, 9, 10, 30, 31].iter().enumerate() {
            let s = *t as f64 * 1e-3;
            c.push(*t * MS, [0.0, 1.5 * s * s, 0.0, 0.0, 0.0, 0.0]);
            if k >= 2 {
                assert!((c.report().acceleration_peak[1].unwrap().value - 3.0).abs() < 1e-9);
            }
        }
        assert!(c.report().jerk_ratio[1] < 1e-6);
    }

    #[test]
    fn a_step_is_caught_where_it_happens() {
        let mut c = StreamCheck::new(&limits());
        for k in 0..100u64 {
            let p = if k < 50 { 0.2 } else { 0.21 };
            c.push(k * MS, [p, 0.0, 0.0, 0.0, 0.0, 0.0]);
        }
        let r = c.report();
        // 10 mrad in 1 ms: 10 rad/s (5×), 1e4 rad/s² then, 1e7 rad/s³.
        let v = r.velocity_peak[0].unwrap();
        assert_eq!(v.stamp_ns, 50 * MS);
        assert!((r.velocity_ratio[0] - 5.0).abs() < 1e-9);
        assert!((r.acceleration_ratio[0] - 1e4 / 4.0).abs() < 1e-6);
        assert!(
            (r.jerk_ratio[0] - 2e7 / 100.0).abs() < 1e-3,
            "the step's jerk, ±2·10⁷: {:?}",
            r.jerk_peak[0]
        );
        let w = r.worst.unwrap();
        assert_eq!((w.quantity, w.joint, w.limit), (Quantity::Jerk, 1, 100.0));
        assert!(!r.within_limits());
    }

    #[test]
    fn a_reset_keeps_a_restart_from_being_differenced() {
        let mut c = StreamCheck::new(&limits());
        let slow = |k: u64| [0.001 * k as f64, 0.0, 0.0, 0.0, 0.0, 0.0];
        for k in 0..10 {
            c.push(k * MS, slow(k));
        }
        // The new daemon starts elsewhere (1 rad away), 200 ms later.
        c.reset();
        for k in 200..210 {
            c.push(k * MS, [1.0 + 0.001 * k as f64, 0.0, 0.0, 0.0, 0.0, 0.0]);
        }
        let r = c.report();
        assert_eq!(r.segments, 2);
        assert!(r.within_limits(), "{r:?}");
        assert!((r.velocity_ratio[0] - 0.5).abs() < 1e-9);
        assert!(r.jerk_ratio[0] < 1e-3);
        // Without the reset the jump is seen.
        let mut c = StreamCheck::new(&limits());
        for k in (0..10).chain(200..210) {
            c.push(k * MS, [if k < 200 { 0.0 } else { 1.0 }, 0.0, 0.0, 0.0, 0.0, 0.0]);
        }
        assert!(c.report().velocity_ratio[0] > 2.0);
    }

    #[test]
    fn bad_stamps_and_non_finite_joints_are_counted_not_differenced() {
        let mut c = StreamCheck::new(&limits());
        c.push(10 * MS, [0.0; 6]);
        c.push(11 * MS, [0.001; 6]);
        c.push(11 * MS, [5.0; 6]); // same stamp: would divide by zero
        c.push(12 * MS, [5.001; 6]);
        c.push(13 * MS, [f64::NAN; 6]);
        c.push(14 * MS, [5.003; 6]);
        c.push(15 * MS, [5.004; 6]);
        let r = c.report();
        assert_eq!((r.setpoints, r.non_increasing_stamps, r.non_finite, r.segments), (7, 1, 1, 3));
        assert!(r.worst.unwrap().ratio <= 1.0, "{r:?}");
        assert!(r.velocity_ratio.iter().all(|&v| (v - 0.5).abs() < 1e-9), "{:?}", r.velocity_ratio);
    }

    #[test]
    fn positions_outside_the_limits_are_counted_per_joint() {
        let mut l = limits();
        (l[4].min, l[4].max) = (-1.0, 1.0);
        (l[0].min, l[0].max) = (0.0, 0.5);
        let mut c = StreamCheck::new(&l);
        for (k, (p0, p4)) in
            [(0.1, 0.0), (0.5, 1.0), (0.6, 1.0), (0.1, -1.25), (-0.1, 1.5)].iter().enumerate()
        {
            c.push(k as u64 * 1000 * MS, [*p0, 7.0, -7.0, 100.0, *p4, 0.0]);
        }
        let r = c.report();
        assert_eq!(r.position_violations, 3);
        assert_eq!(r.position_violations_per_joint, [2, 0, 0, 0, 2, 0]);
        assert!((r.position_excess[0] - 0.1).abs() < 1e-12 && (r.position_excess[4] - 0.5).abs() < 1e-12);
        assert!(!r.within_limits());
    }
}
