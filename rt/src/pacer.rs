//! [`Pacer`]: wake on a fixed grid of absolute deadlines, skipping periods after an overrun.
//!
//! Deadlines are `start_ns + k · period_ns` (tick `k = 1, 2, ...`), computed by adding the
//! period to the previous deadline, never from "now", so wake-up jitter does not accumulate
//! into drift. After an overrun the missed periods are skipped and counted, never run
//! back-to-back to "catch up" (a burst of stale ticks is worse than a gap; ros2_control fixed
//! exactly this).
//!
//! The rule, with `next` the deadline after the previous wake's:
//! - `now < next + period` (on time, or late by less than one whole period): sleep until `next`
//!   (at once if it has passed); `skipped_periods = 0`. Ordinary wake-up jitter is reported as
//!   lateness, not as a skip.
//! - `now ≥ next + period` (an overrun by at least one whole period): the deadlines before `now`
//!   are skipped and the first grid deadline at or after `now` is scheduled; `skipped_periods`
//!   counts the skipped deadlines. A tick whose work took 3.5 periods therefore skips 3 and the
//!   next wake is on the grid, 4 periods after the one that overran.

use super::clock::Clock;

/// One wake-up of a [`Pacer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// The grid index of this wake: `scheduled_ns = start_ns + tick · period_ns`. Consecutive
    /// wakes differ by `1 + skipped_periods`.
    pub tick: u64,
    /// The deadline this wake was scheduled for, ns.
    pub scheduled_ns: u64,
    /// When the clock read after the sleep, ns.
    pub woke_ns: u64,
    /// `woke_ns - scheduled_ns`, 0 if the sleep ended early (a stop request).
    pub wake_lateness_ns: u64,
    /// Grid deadlines skipped right before this wake because of an overrun.
    pub skipped_periods: u64,
}

/// Absolute-deadline periodic scheduling on a [`Clock`].
#[derive(Debug)]
pub struct Pacer<C: Clock> {
    clock: C,
    period_ns: u64,
    start_ns: u64,
    tick: u64,
    total_skipped: u64,
    wakes: u64,
}

impl<C: Clock> Pacer<C> {
    /// A pacer whose grid starts at `start_ns`; the first wake is due at `start_ns + period_ns`.
    ///
    /// `period_ns` must be positive (a start-up invariant: this panics on 0).
    pub fn new(clock: C, period_ns: u64, start_ns: u64) -> Self {
        assert!(period_ns > 0, "Pacer period must be positive");
        Self { clock, period_ns, start_ns, tick: 0, total_skipped: 0, wakes: 0 }
    }

    /// Sleeps until the next deadline (see the module docs for the overrun rule) and reports
    /// the wake. No allocation, no lock; one or two clock reads and one sleep.
    pub fn wait_next(&mut self) -> Wake {
        let period = self.period_ns;
        let mut tick = self.tick + 1;
        let mut next = self.deadline_of(tick);
        let now = self.clock.now_ns();
        let mut skipped = 0;
        if now >= next.saturating_add(period) {
            // First grid deadline at or after `now`: next + k·period >= now.
            skipped = (now - next).div_ceil(period);
            tick += skipped;
            next = self.deadline_of(tick);
        }
        self.clock.sleep_until_ns(next);
        let woke = self.clock.now_ns();
        self.tick = tick;
        self.total_skipped += skipped;
        self.wakes += 1;
        Wake {
            tick,
            scheduled_ns: next,
            woke_ns: woke,
            wake_lateness_ns: woke.saturating_sub(next),
            skipped_periods: skipped,
        }
    }

    fn deadline_of(&self, tick: u64) -> u64 {
        self.start_ns.saturating_add(tick.saturating_mul(self.period_ns))
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The deadline of the latest wake (`start_ns` before the first), ns.
    pub fn last_deadline_ns(&self) -> u64 {
        self.deadline_of(self.tick)
    }

    /// The deadline the next [`wait_next`](Self::wait_next) aims for if no overrun happens, ns.
    /// The tick's work must end before it, or the tick missed its deadline.
    pub fn next_deadline_ns(&self) -> u64 {
        self.deadline_of(self.tick + 1)
    }

    /// Periods skipped since start.
    pub fn total_skipped(&self) -> u64 {
        self.total_skipped
    }

    /// Wakes since start.
    pub fn wakes(&self) -> u64 {
        self.wakes
    }

    /// The clock (to read "now" for work durations without a second clock).
    pub fn clock(&self) -> &C {
        &self.clock
    }
}

#[cfg(test)]
mod tests {
    use super::super::clock::MockClock;
    use super::*;

    const P: u64 = 1_000_000;

    fn pacer() -> (Pacer<MockClock>, MockClock) {
        let clock = MockClock::new(5 * P);
        (Pacer::new(clock.clone(), P, 5 * P), clock)
    }

    /// A pacer's first wake, then `work_ns` of work, then its next wake.
    fn two_wakes(work_ns: u64) -> (Pacer<MockClock>, Wake, Wake) {
        let (mut pacer, clock) = pacer();
        let first = pacer.wait_next();
        clock.advance(work_ns);
        let second = pacer.wait_next();
        (pacer, first, second)
    }

    #[test]
    fn steady_ticks_are_exactly_one_period_apart() {
        let (mut pacer, _) = pacer();
        for k in 1..=100 {
            let w = pacer.wait_next();
            assert_eq!(w.tick, k);
            assert_eq!(w.scheduled_ns, 5 * P + k * P);
            assert_eq!(w.woke_ns, w.scheduled_ns);
            assert_eq!((w.wake_lateness_ns, w.skipped_periods), (0, 0));
        }
        assert_eq!((pacer.wakes(), pacer.total_skipped()), (100, 0));
    }

    #[test]
    fn work_inside_the_period_does_not_shift_the_grid() {
        let (_, first, second) = two_wakes(P * 9 / 10);
        assert_eq!(second.scheduled_ns - first.scheduled_ns, P);
        assert_eq!(second.wake_lateness_ns, 0);
    }

    #[test]
    fn an_overrun_of_three_and_a_half_periods_skips_three_and_resumes_on_the_grid() {
        let (mut pacer, before, after) = two_wakes(P * 7 / 2);
        assert_eq!(after.skipped_periods, 3);
        assert_eq!(after.tick, before.tick + 4);
        assert_eq!(after.scheduled_ns, before.scheduled_ns + 4 * P);
        assert_eq!(after.wake_lateness_ns, 0);
        // No burst: the wake after that is one period later, on the grid.
        let next = pacer.wait_next();
        assert_eq!(next.scheduled_ns, after.scheduled_ns + P);
        assert_eq!(next.woke_ns - after.woke_ns, P);
        assert_eq!(next.skipped_periods, 0);
        assert_eq!(pacer.total_skipped(), 3);
    }

    #[test]
    fn lateness_under_one_period_runs_late_without_skipping() {
        let (mut pacer, before, late) = two_wakes(P * 3 / 2); // half a period past the next deadline
        assert_eq!(late.skipped_periods, 0);
        assert_eq!(late.scheduled_ns, before.scheduled_ns + P);
        assert_eq!(late.wake_lateness_ns, P / 2);
        let next = pacer.wait_next();
        assert_eq!(next.scheduled_ns, before.scheduled_ns + 2 * P);
        assert_eq!(next.wake_lateness_ns, 0);
    }

    #[test]
    fn an_overrun_ending_exactly_on_a_deadline_wakes_on_it() {
        let (_, before, w) = two_wakes(2 * P);
        assert_eq!(w.skipped_periods, 1);
        assert_eq!(w.scheduled_ns, before.scheduled_ns + 2 * P);
        assert_eq!(w.wake_lateness_ns, 0);
    }

    #[test]
    fn a_late_wake_up_is_reported_as_lateness_and_does_not_drift() {
        let (mut pacer, clock) = pacer();
        let first = pacer.wait_next();
        clock.delay_next_wake(250_000);
        let late = pacer.wait_next();
        assert_eq!(late.wake_lateness_ns, 250_000);
        assert_eq!(late.skipped_periods, 0);
        let next = pacer.wait_next();
        assert_eq!(next.scheduled_ns, first.scheduled_ns + 2 * P);
        assert_eq!(next.wake_lateness_ns, 0);
    }

    #[test]
    fn a_long_stall_skips_every_missed_period_at_once() {
        let (pacer, _, w) = two_wakes(1_000 * P + 1);
        assert_eq!(w.skipped_periods, 1_000);
        assert_eq!(w.wake_lateness_ns, 0);
        assert_eq!(pacer.next_deadline_ns(), w.scheduled_ns + P);
    }
}
