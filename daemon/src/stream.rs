//! The setpoint stream's clocks: one period of motion per published setpoint, whatever the host
//! did between two ticks.
//!
//! A drive in cyclic position mode takes one setpoint per cycle and reads no stamps: the motion
//! between two consecutive setpoints is, to the drive, one cycle's motion. When the loop loses
//! the CPU for a while (a host stall, `SIGSTOP`, a page fault), the next tick wakes several
//! periods late. Advancing the trajectory generator by every period skipped would put the whole
//! skipped motion between two consecutive setpoints: a step no drive accepts. So the generator
//! advances exactly one period per published setpoint, and two clocks follow from that:
//!
//! - **The stamp** (`JointSetpoint.stamp_ns`, [`StreamClock::stamp`]): the stream's own time, the
//!   previous setpoint's stamp plus one period. At the stamps the stream is then the drive's
//!   stream: velocity, acceleration and jerk by differences at the stamps are those between
//!   consecutive setpoints, one cycle apart. Until the first stall the stamp is the tick's
//!   nominal time (its period boundary); after a stall in motion it lags the nominal grid by
//!   the stalled time. It catches up at rest: when this setpoint and the one before are both at
//!   rest at the same position, the stamp jumps to the nominal time (time inserted at rest
//!   changes no difference of a stream at rest).
//! - **The path time** ([`StreamClock::path_time`], `JointSetpoint.path_time_ns`): where on the
//!   commanded path ([`crate::path`]) the tick takes its IK target. Normally the nominal time
//!   less the delay (`loop.command-delay-ms`, longer for a controller whose commands arrive
//!   later: [`DelayEstimate`]). After a stall it lags too, so the arm goes on along the path
//!   from where it was instead of being asked to jump ahead, and then catches up smoothly: it
//!   advances by `(1 + ε)` periods per tick, `|ε|` at most [`CATCH_UP_MAX`] (the target moves
//!   at most 10 % faster, or slower when the delay grew, along the path), following
//!   `lag / CATCH_UP_TIME_S` through a critically damped filter ([`CATCH_UP_FILTER_S`]), so the
//!   target's velocity, acceleration and jerk change smoothly. It never comes closer to the tick
//!   than `loop.command-delay-ms`. Twists and jogs are followed at the same path time
//!   ([`crate::placed`]). A tick that does not follow the path (a stop) releases it:
//!   the next one that follows starts at the nominal time less the delay again.
//!
//! A stall longer than `loop.stall-timeout-ms` is a fault (`stalled`, decided by the
//! controller): a drive has probably timed out by then. So is a lag that grew (stall after stall)
//! beyond what the commanded path keeps ([`crate::path::KNOTS`] knots: a second of a 1 kHz
//! controller, and at any command rate at least twice `loop.command-delay-max-ms +
//! loop.stall-timeout-ms`, 140 ms with the defaults). The stop starts from the last published setpoint, the drive's last command, so
//! it too is continuous as the drive receives it.
//!
//! Pure arithmetic on the times it is given: no clock, no allocation.

/// The largest catch-up rate: the path time advances at most this much faster than real time.
pub const CATCH_UP_MAX: f64 = 0.1;

/// The lag is taken back with this time constant, s (below [`CATCH_UP_MAX`]).
pub const CATCH_UP_TIME_S: f64 = 0.25;

/// Each of the two first-order stages that smooth the catch-up rate, s.
pub const CATCH_UP_FILTER_S: f64 = 0.02;

/// The stamp and the path time of the setpoint stream (module docs).
#[derive(Debug, Clone)]
pub struct StreamClock {
    period_ns: u64,
    /// The configured delay: the path time never comes closer to the tick than this.
    min_delay_ns: u64,
    /// The last published setpoint's stamp.
    stamp_ns: Option<u64>,
    /// The last path time given, ns (f64: the catch-up advances by fractions of a ns).
    path_ns: Option<f64>,
    /// The catch-up rate and its filter stage.
    rate: f64,
    rate_stage: f64,
    /// `period / CATCH_UP_FILTER_S`.
    alpha: f64,
}

impl StreamClock {
    /// A clock for a loop of `period_ns` whose path is followed at least `min_delay_ns` behind
    /// the tick.
    pub fn new(period_ns: u64, min_delay_ns: u64) -> Self {
        let period_s = period_ns as f64 * 1e-9;
        Self {
            period_ns,
            min_delay_ns,
            stamp_ns: None,
            path_ns: None,
            rate: 0.0,
            rate_stage: 0.0,
            alpha: (period_s / CATCH_UP_FILTER_S).min(1.0),
        }
    }

    /// The path time of a tick at `nominal_ns` that follows the path `delay_ns` behind (module
    /// docs): one period after the last, plus or minus the catch-up toward `nominal_ns −
    /// delay_ns`, and never closer to the tick than the configured delay.
    pub fn path_time(&mut self, nominal_ns: u64, delay_ns: u64) -> u64 {
        let target = nominal_ns.saturating_sub(delay_ns) as f64;
        let latest = nominal_ns.saturating_sub(self.min_delay_ns) as f64;
        let Some(last) = self.path_ns else {
            let path = target.min(latest);
            self.path_ns = Some(path);
            return path as u64;
        };
        let unit = last + self.period_ns as f64;
        let lag_s = (target - unit) * 1e-9;
        let wanted = (lag_s / CATCH_UP_TIME_S).clamp(-CATCH_UP_MAX, CATCH_UP_MAX);
        self.rate_stage += self.alpha * (wanted - self.rate_stage);
        self.rate += self.alpha * (self.rate_stage - self.rate);
        let path = (unit + self.rate * self.period_ns as f64).min(latest);
        self.path_ns = Some(path);
        path as u64
    }

    /// The tick does not follow the path: the next that does starts at its nominal time less
    /// the delay, with no catch-up under way.
    pub fn release_path(&mut self) {
        self.path_ns = None;
        self.rate = 0.0;
        self.rate_stage = 0.0;
    }

    /// How far the path time given last lags the nominal time less `delay_ns` of a tick at
    /// `nominal_ns`, ns (0 when released or ahead).
    pub fn path_lag_ns(&self, nominal_ns: u64, delay_ns: u64) -> u64 {
        self.path_ns.map_or(0, |p| (nominal_ns.saturating_sub(delay_ns) as f64 - p).max(0.0) as u64)
    }

    /// The last path time given (`None` when released).
    pub fn last_path_time(&self) -> Option<u64> {
        self.path_ns.map(|p| p as u64)
    }

    /// The catch-up rate the last path time used (0: none under way; negative: slowing down to
    /// a longer delay).
    pub fn catch_up_rate(&self) -> f64 {
        self.rate
    }

    /// The stamp of the setpoint published by the tick at `nominal_ns`: the previous stamp plus
    /// one period, or `nominal_ns` for the first setpoint and when `at_rest_unchanged` (this
    /// setpoint and the one before are at rest at the same position).
    pub fn stamp(&mut self, nominal_ns: u64, at_rest_unchanged: bool) -> u64 {
        let stamp = match self.stamp_ns {
            Some(last) if !at_rest_unchanged => last.saturating_add(self.period_ns).min(nominal_ns),
            _ => nominal_ns,
        };
        self.stamp_ns = Some(stamp);
        stamp
    }

    /// How far the last stamp lags `nominal_ns`, ns.
    pub fn stamp_lag_ns(&self, nominal_ns: u64) -> u64 {
        self.stamp_ns.map_or(0, |s| nominal_ns.saturating_sub(s))
    }
}

/// How far behind the tick the commanded path must be followed for the command of that time to
/// have arrived: the depth of a jitter buffer, adapted to the controller (module docs).
///
/// Every tick that follows the path (the poses', or the twists' and jogs' placed by their stamps:
/// [`crate::placed`]) reports how far the newest command's time lies behind the tick (`gap`): the path time must stay behind the newest command, so the delay must exceed
/// the largest gap, which a tick sees just before the next command arrives (the controller's
/// period plus how late its commands arrive, and plus its stamps' jitter when they are placed
/// on its grid). The delay is the largest gap of about the last second ([`DELAY_BUCKETS`]
/// buckets of [`DELAY_BUCKET_S`]) plus one period, at least `loop.command-delay-ms` and at most
/// `loop.command-delay-max-ms`; a gap beyond that maximum (a pause, not jitter) is not counted.
/// It grows at once and shrinks as old buckets expire; [`StreamClock`] moves the path time to it
/// smoothly.
#[derive(Debug, Clone)]
pub struct DelayEstimate {
    min_ns: u64,
    max_ns: u64,
    margin_ns: u64,
    buckets: [u64; DELAY_BUCKETS],
    current: usize,
    ticks_in_bucket: u64,
    ticks_per_bucket: u64,
    delay_ns: u64,
}

/// Buckets of [`DelayEstimate`]'s window.
pub const DELAY_BUCKETS: usize = 50;

/// Each bucket's span, s (the window: about a second).
pub const DELAY_BUCKET_S: f64 = 0.02;

impl DelayEstimate {
    /// A delay between `min_ns` and `max_ns` for a loop of `period_ns`.
    pub fn new(min_ns: u64, max_ns: u64, period_ns: u64) -> Self {
        Self {
            min_ns,
            max_ns: max_ns.max(min_ns),
            margin_ns: period_ns,
            buckets: [0; DELAY_BUCKETS],
            current: 0,
            ticks_in_bucket: 0,
            ticks_per_bucket: ((DELAY_BUCKET_S * 1e9 / period_ns as f64).round() as u64).max(1),
            delay_ns: min_ns,
        }
    }

    /// One tick that follows the path, whose newest command lies `gap_ns` behind it.
    pub fn observe(&mut self, gap_ns: u64) {
        if gap_ns <= self.max_ns {
            let b = &mut self.buckets[self.current];
            *b = (*b).max(gap_ns);
            self.delay_ns = self.delay_ns.max(self.clamped(gap_ns));
        }
        self.ticks_in_bucket += 1;
        if self.ticks_in_bucket >= self.ticks_per_bucket {
            self.ticks_in_bucket = 0;
            self.current = (self.current + 1) % DELAY_BUCKETS;
            self.buckets[self.current] = 0;
            let largest = self.buckets.iter().copied().max().unwrap_or(0);
            self.delay_ns = self.clamped(largest);
        }
    }

    fn clamped(&self, gap_ns: u64) -> u64 {
        gap_ns.saturating_add(self.margin_ns).clamp(self.min_ns, self.max_ns)
    }

    /// The delay now, ns.
    pub fn delay_ns(&self) -> u64 {
        self.delay_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn without_stalls_the_stamp_is_the_nominal_time_and_the_path_the_nominal_time_less_the_delay() {
        let mut c = StreamClock::new(MS, 2 * MS);
        for k in 10..1000 {
            assert_eq!(c.path_time(k * MS, 2 * MS), k * MS - 2 * MS);
            assert_eq!(c.stamp(k * MS, false), k * MS);
        }
        assert_eq!((c.path_lag_ns(999 * MS, 2 * MS), c.stamp_lag_ns(999 * MS)), (0, 0));
    }

    #[test]
    fn after_a_stall_in_motion_the_stamp_goes_on_one_period_per_setpoint_and_catches_up_at_rest() {
        let mut c = StreamClock::new(MS, 0);
        assert_eq!(c.stamp(MS, false), MS);
        // 300 periods lost: the next setpoint is one period after the last.
        assert_eq!(c.stamp(302 * MS, false), 2 * MS);
        assert_eq!(c.stamp(303 * MS, false), 3 * MS);
        assert_eq!(c.stamp_lag_ns(303 * MS), 300 * MS);
        // At rest twice at the same place: back on the grid.
        assert_eq!(c.stamp(304 * MS, true), 304 * MS);
        assert_eq!(c.stamp(305 * MS, false), 305 * MS);
    }

    #[test]
    fn the_path_time_catches_up_smoothly_without_overshoot_at_no_more_than_ten_percent() {
        for (period, stall) in [(MS, 10 * MS), (MS, 50 * MS), (MS / 10, 50 * MS), (MS / 10, MS)] {
            let mut c = StreamClock::new(period, 2 * MS);
            let mut nominal = 100 * MS;
            c.path_time(nominal, 2 * MS);
            nominal += stall + period;
            let mut last = c.path_time(nominal, 2 * MS);
            let mut steps = vec![];
            for _ in 0..(3 * 1_000_000_000 / period) {
                nominal += period;
                let p = c.path_time(nominal, 2 * MS);
                assert!(p <= nominal - 2 * MS, "ahead of the path");
                steps.push((p - last) as f64 / period as f64);
                last = p;
            }
            let lag = c.path_lag_ns(nominal, 2 * MS);
            assert!(lag < 1_000, "{lag} ns left after 3 s ({period} ns period, {stall} ns stall)");
            // Never slower than real time (this lag is behind), at most 10 % faster; a step's
            // integer ns rounding is a part in 10⁴ of a 10 kHz period.
            let tol = 2.0 / period as f64;
            assert!(steps.iter().all(|&s| (1.0 - tol..=1.0 + CATCH_UP_MAX + tol).contains(&s)), "{steps:?}");
            // Smooth: the rate's tick-to-tick change stays a small fraction of its maximum.
            let biggest_change = steps.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
            assert!(biggest_change < 0.01 * (1.0 + period as f64 / MS as f64), "{biggest_change}");
        }
    }

    #[test]
    fn a_released_path_starts_again_at_the_nominal_time_less_the_delay() {
        let mut c = StreamClock::new(MS, 2 * MS);
        c.path_time(10 * MS, 2 * MS);
        c.path_time(60 * MS, 2 * MS);
        assert!(c.path_lag_ns(60 * MS, 2 * MS) > 40 * MS);
        c.release_path();
        assert_eq!(c.path_lag_ns(61 * MS, 2 * MS), 0);
        assert_eq!(c.path_time(61 * MS, 2 * MS), 59 * MS);
        assert_eq!(c.catch_up_rate(), 0.0);
    }

    #[test]
    fn the_delay_covers_the_largest_gap_of_the_last_second_within_its_bounds() {
        let mut d = DelayEstimate::new(2 * MS, 20 * MS, MS);
        for _ in 0..100 {
            d.observe(MS / 2);
        }
        assert_eq!(d.delay_ns(), 2 * MS, "at least the configured delay");
        d.observe(4 * MS);
        assert_eq!(d.delay_ns(), 5 * MS, "grows at once: the gap plus a period");
        d.observe(500 * MS);
        assert_eq!(d.delay_ns(), 5 * MS, "a pause is not jitter");
        for _ in 0..900 {
            d.observe(MS);
        }
        assert_eq!(d.delay_ns(), 5 * MS, "kept for about a second");
        for _ in 0..200 {
            d.observe(MS);
        }
        assert_eq!(d.delay_ns(), 2 * MS, "then back to what the gaps need");
        d.observe(19 * MS);
        assert_eq!(d.delay_ns(), 20 * MS, "at most the maximum");
    }

    #[test]
    fn a_longer_delay_slows_the_path_down_smoothly_and_a_shorter_one_speeds_it_up_to_its_floor() {
        let mut c = StreamClock::new(MS, 2 * MS);
        let mut last = c.path_time(100 * MS, 2 * MS) as f64;
        let mut steps = vec![];
        for k in 101..4500 {
            // 6 ms of delay for two seconds, then 2 ms again.
            let delay = if k < 2100 { 6 * MS } else { 2 * MS };
            let p = c.path_time(k * MS, delay) as f64;
            assert!(p <= (k * MS - 2 * MS) as f64, "never closer than the configured delay");
            steps.push((p - last) / MS as f64);
            last = p;
            if k == 2099 {
                assert!(c.path_lag_ns(k * MS, 6 * MS) < 10_000, "settled on the longer delay");
                assert!(((k * MS - 6 * MS) as f64 - p).abs() < 10_000.0);
            }
        }
        assert!(steps.iter().all(|&s| (1.0 - CATCH_UP_MAX - 1e-6..=1.0 + CATCH_UP_MAX + 1e-6).contains(&s)));
        assert!((last - (4499 * MS - 2 * MS) as f64).abs() < 10_000.0, "back on the floor");
    }
}
