//! Time for the loop: the [`Clock`] trait, the real [`MonotonicClock`] and a [`MockClock`].
//!
//! The loop never reads time any other way, so injecting a [`MockClock`] makes every timing
//! decision (pacing, skipped periods, stale commands) reproducible in a test.
//!
//! All times are `CLOCK_MONOTONIC` nanoseconds ([`monotonic_now_ns`]): the clock the protocol
//! stamps its messages with (`messages::clock`), which every process on the host shares, so a
//! controller's command stamp and the daemon's clock are comparable (the daemon's tests check
//! that the two read one time line).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

const NS_PER_S: u64 = 1_000_000_000;

/// A monotonic clock with absolute-deadline sleeps.
pub trait Clock {
    /// Now, ns on the clock's monotonic time line.
    fn now_ns(&self) -> u64;
    /// Sleeps until `deadline_ns` on the same time line; returns at once if it has passed.
    /// An implementation may return early when asked to stop (see [`MonotonicClock`]).
    fn sleep_until_ns(&mut self, deadline_ns: u64);
    /// CPU time the calling thread has run, ns (`None`: this clock does not measure it). Read
    /// around a span, it tells whether a long span was the thread's own work or time it did not
    /// run (preempted, or its virtual CPU stolen by the host: with paravirtual steal accounting
    /// the kernel does not charge steal time to the thread).
    fn thread_cpu_ns(&self) -> Option<u64> {
        None
    }
}

/// `CLOCK_MONOTONIC` now, ns (vDSO, no system call, no allocation).
pub fn monotonic_now_ns() -> u64 {
    timespec_ns(rustix::time::clock_gettime(rustix::time::ClockId::Monotonic))
}

/// A clock reading in ns (both fields are non-negative on the clocks read here).
fn timespec_ns(ts: rustix::time::Timespec) -> u64 {
    (ts.tv_sec as u64) * NS_PER_S + ts.tv_nsec as u64
}

/// The host's `CLOCK_MONOTONIC`; sleeps with `clock_nanosleep(TIMER_ABSTIME)` (both through
/// `rustix`, without `unsafe`).
///
/// A sleep interrupted by a signal (`EINTR`) is resumed towards the same absolute deadline,
/// unless the clock was given a stop flag ([`MonotonicClock::with_stop_flag`]) that is now set:
/// then it returns early (and, once the flag is set, every later sleep returns at once) so the
/// loop sees the flag within microseconds of a signal sent to its thread instead of after the
/// period. `clock_nanosleep` is never restarted after a signal handler ran (whatever
/// `SA_RESTART` says), so a signal to this thread does interrupt the sleep.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock {
    stop: Option<&'static AtomicBool>,
}

impl MonotonicClock {
    /// A clock whose sleeps always run to their deadline.
    pub fn new() -> Self {
        Self { stop: None }
    }

    /// A clock whose sleeps return early once `stop` is set (checked after each `EINTR`).
    pub fn with_stop_flag(stop: &'static AtomicBool) -> Self {
        Self { stop: Some(stop) }
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_now_ns()
    }

    /// `CLOCK_THREAD_CPUTIME_ID`: a system call (not in the vDSO), ≈ 0.3 µs, no allocation.
    fn thread_cpu_ns(&self) -> Option<u64> {
        Some(timespec_ns(rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime)))
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        let deadline = rustix::time::Timespec {
            tv_sec: (deadline_ns / NS_PER_S) as _,
            tv_nsec: (deadline_ns % NS_PER_S) as _,
        };
        if self.stop.is_some_and(|s| s.load(Ordering::Acquire)) {
            return;
        }
        loop {
            match rustix::thread::clock_nanosleep_absolute(rustix::thread::ClockId::Monotonic, &deadline) {
                Ok(()) => return,
                Err(rustix::io::Errno::INTR) => {
                    if self.stop.is_some_and(|s| s.load(Ordering::Acquire)) {
                        return;
                    }
                }
                Err(e) => {
                    // EINVAL is the only other documented error and the timespec is valid.
                    debug_assert!(false, "clock_nanosleep failed with {e}");
                    return;
                }
            }
        }
    }
}

/// A manual clock for tests: time moves only when told.
///
/// `sleep_until_ns` jumps time to the deadline (never backwards), plus any delay injected with
/// [`MockClock::delay_next_wake`]; [`MockClock::advance`] models work that takes time. Clones
/// share the same time line, so a test keeps a clone to steer the clock owned by a
/// [`Pacer`](super::Pacer).
#[derive(Debug, Clone, Default)]
pub struct MockClock {
    now: Arc<AtomicU64>,
    wake_delay: Arc<AtomicU64>,
}

impl MockClock {
    /// A clock reading `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        Self { now: Arc::new(AtomicU64::new(start_ns)), wake_delay: Arc::new(AtomicU64::new(0)) }
    }

    /// Moves time forward by `ns` (work that took that long).
    pub fn advance(&self, ns: u64) {
        self.now.fetch_add(ns, Ordering::SeqCst);
    }

    /// Sets the time; it must not go backwards (checked in debug builds).
    pub fn set(&self, now_ns: u64) {
        let old = self.now.swap(now_ns, Ordering::SeqCst);
        debug_assert!(now_ns >= old, "MockClock moved backwards");
    }

    /// Makes the next sleep wake `ns` after its deadline (wake-up latency), once.
    pub fn delay_next_wake(&self, ns: u64) {
        self.wake_delay.store(ns, Ordering::SeqCst);
    }
}

impl Clock for MockClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        let delay = self.wake_delay.swap(0, Ordering::SeqCst);
        let now = self.now.load(Ordering::SeqCst);
        self.now.store(now.max(deadline_ns) + delay, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_never_goes_backwards() {
        let c = MonotonicClock::new();
        let mut last = c.now_ns();
        for _ in 0..1000 {
            let now = c.now_ns();
            assert!(now >= last);
            last = now;
        }
    }

    #[test]
    fn monotonic_sleep_returns_at_or_after_the_deadline() {
        let mut c = MonotonicClock::new();
        let deadline = c.now_ns() + 2_000_000;
        c.sleep_until_ns(deadline);
        assert!(c.now_ns() >= deadline);
    }

    #[test]
    fn monotonic_sleep_to_a_past_deadline_returns_at_once() {
        let mut c = MonotonicClock::new();
        let before = c.now_ns();
        c.sleep_until_ns(before.saturating_sub(1_000_000_000));
        assert!(c.now_ns() >= before);
    }

    #[test]
    fn mock_sleep_jumps_to_the_deadline_and_never_back() {
        let mut c = MockClock::new(1_000);
        c.sleep_until_ns(5_000);
        assert_eq!(c.now_ns(), 5_000);
        c.sleep_until_ns(4_000);
        assert_eq!(c.now_ns(), 5_000);
    }

    #[test]
    fn mock_injected_delay_applies_to_one_wake_only() {
        let mut c = MockClock::new(0);
        let probe = c.clone();
        probe.delay_next_wake(300);
        c.sleep_until_ns(1_000);
        assert_eq!(probe.now_ns(), 1_300);
        c.sleep_until_ns(2_000);
        assert_eq!(probe.now_ns(), 2_000);
        probe.advance(50);
        assert_eq!(c.now_ns(), 2_050);
    }
}
