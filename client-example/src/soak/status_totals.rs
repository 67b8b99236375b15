//! The daemon's `LoopStatus` summed over a soak: the counters restart with the daemon, so
//! each process's last status is added up (a new process is told by its start time or its
//! `seq` going back), with the worst window percentiles.

use messages::LoopStatus;
use serde::Serialize;

use super::START_TOLERANCE_NS;
use crate::report::{LoopCounters, LoopStatusReport};

/// `LoopStatus` counters summed over daemon processes, and the worst window percentiles.
#[derive(Debug, Clone, Default)]
pub struct StatusTotals {
    period_ns: u64,
    /// Sum of the last status of every daemon process before the current one.
    done: Counters,
    current: Option<LoopStatus>,
    /// Status messages received.
    pub messages: u64,
    /// Daemon processes seen (by their status messages).
    pub daemons: u64,
    wake_p99_max_ns: u64,
    tick_p99_max_ns: u64,
    wake_max_ns: u64,
    tick_max_ns: u64,
}

/// What [`StatusTotals`] sums over daemon processes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Counters {
    daemon: LoopCounters,
    log_records_lost: u64,
}

impl Counters {
    fn of(s: &LoopStatus) -> Self {
        Self { daemon: LoopCounters::of(s), log_records_lost: s.log_records_lost }
    }

    fn plus(self, o: Self) -> Self {
        Self {
            daemon: self.daemon.plus(o.daemon),
            log_records_lost: self.log_records_lost + o.log_records_lost,
        }
    }
}

impl StatusTotals {
    /// Totals for a daemon running with this period.
    pub fn new(period_ns: u64) -> Self {
        Self { period_ns: period_ns.max(1), ..Self::default() }
    }

    /// When the daemon that sent `s` started, estimated from its counters, ns.
    fn start_estimate_ns(&self, s: &LoopStatus) -> i128 {
        i128::from(s.stamp_ns) - i128::from(s.ticks + s.skipped_periods) * i128::from(self.period_ns)
    }

    /// Takes in a status message.
    pub fn on_status(&mut self, s: &LoopStatus) {
        self.messages += 1;
        match self.current {
            None => self.daemons += 1,
            Some(cur) => {
                let moved = (self.start_estimate_ns(s) - self.start_estimate_ns(&cur)).abs();
                if s.seq <= cur.seq || s.ticks < cur.ticks || moved > START_TOLERANCE_NS {
                    self.done = self.done.plus(Counters::of(&cur));
                    self.daemons += 1;
                }
            }
        }
        self.current = Some(*s);
        self.wake_p99_max_ns = self.wake_p99_max_ns.max(s.wake_lateness_ns[LoopStatus::P99]);
        self.tick_p99_max_ns = self.tick_p99_max_ns.max(s.tick_duration_ns[LoopStatus::P99]);
        self.wake_max_ns = self.wake_max_ns.max(s.wake_lateness_ns[LoopStatus::MAX]);
        self.tick_max_ns = self.tick_max_ns.max(s.tick_duration_ns[LoopStatus::MAX]);
    }

    fn totals(&self) -> Option<Counters> {
        self.current.map(|cur| self.done.plus(Counters::of(&cur)))
    }

    /// Deadline misses over every daemon process (`None` before the first status).
    pub fn deadline_misses(&self) -> Option<u64> {
        self.totals().map(|t| t.daemon.deadline_misses)
    }

    /// The totals in the form of the other patterns' `loop_status` (p99 values: the largest
    /// window p99 seen).
    pub fn loop_status_report(&self) -> Option<LoopStatusReport> {
        let t = self.totals()?;
        Some(LoopStatusReport {
            counters: t.daemon,
            wake_lateness_p99_us: self.wake_p99_max_ns as f64 * 1e-3,
            tick_duration_p99_us: self.tick_p99_max_ns as f64 * 1e-3,
        })
    }

    /// The soak report's `loop_status` extras.
    pub fn report(&self) -> StatusExtras {
        StatusExtras {
            messages: self.messages,
            daemons: self.daemons,
            log_records_lost: self.totals().map_or(0, |t| t.log_records_lost),
            wake_lateness_max_us: self.wake_max_ns as f64 * 1e-3,
            tick_duration_max_us: self.tick_max_ns as f64 * 1e-3,
        }
    }
}

/// What the soak adds to `loop_status`.
#[derive(Debug, Clone, Serialize)]
pub struct StatusExtras {
    /// Status messages received.
    pub messages: u64,
    /// Daemon processes they came from.
    pub daemons: u64,
    /// Log records the daemons dropped.
    pub log_records_lost: u64,
    /// The largest wake-up lateness of any window, µs.
    pub wake_lateness_max_us: f64,
    /// The longest tick of any window, µs.
    pub tick_duration_max_us: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(seq: u64, stamp_ms: u64, ticks: u64, misses: u64) -> LoopStatus {
        LoopStatus {
            seq,
            stamp_ns: stamp_ms * 1_000_000,
            ticks,
            deadline_misses: misses,
            ..LoopStatus::default()
        }
    }

    #[test]
    fn loop_status_counters_are_summed_over_daemon_restarts() {
        let mut t = StatusTotals::new(1_000_000);
        assert_eq!(t.deadline_misses(), None);
        t.on_status(&status(1, 1100, 100, 2));
        t.on_status(&status(50, 6000, 5000, 7));
        // A new daemon: seq and ticks start again.
        t.on_status(&status(3, 9300, 300, 1));
        t.on_status(&status(4, 9400, 400, 1));
        assert_eq!(t.deadline_misses(), Some(8));
        assert_eq!(t.loop_status_report().unwrap().counters.ticks, 5400);
        assert_eq!(t.report().daemons, 2);
    }

    #[test]
    fn a_new_daemon_is_recognised_by_its_start_time_even_if_its_seq_is_higher() {
        let mut t = StatusTotals::new(1_000_000);
        t.on_status(&status(2, 1200, 200, 1)); // started at 1.0 s
        t.on_status(&status(30, 8000, 3000, 4)); // started at 5.0 s
        assert_eq!(t.deadline_misses(), Some(5));
        assert_eq!(t.report().daemons, 2);
    }
}
