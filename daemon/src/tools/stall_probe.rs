//! `dujd stall-probe`: how long this machine takes the CPU away from a thread that is running,
//! the reference for the loop's tick times (as cyclictest is the reference for its wake-ups).
//!
//! cyclictest measures how late a sleeping thread wakes. A tick can also be stretched *after*
//! the wake: an interrupt, a kernel thread, or the host stealing the virtual CPU stops the code
//! in the middle of its work, and the tick's wall time grows by the gap. No code can make its
//! tick shorter than the longest such gap, so a tick maximum is judged against this probe's
//! maximum on the same CPU.
//!
//! **Method.** A thread set up as the loop is (the CPU, `SCHED_FIFO` priority, locked memory)
//! runs a duty cycle: every `period` it reads `CLOCK_MONOTONIC` and `CLOCK_THREAD_CPUTIME_ID`
//! back to back for `busy` of the period, then sleeps to the next period (a sleeping duty cycle,
//! like the loop's, so the kernel's real-time throttling never takes part). One iteration of
//! the read loop costs well under a microsecond; an interval between two consecutive reads
//! above `--threshold-us` is a **gap**: time the code did not run. For each gap the thread's CPU
//! clock says how much of it the kernel charged to the thread: a gap charged in full looks, to
//! the loop's deadline log, exactly like the loop's own compute (the review's "long compute"),
//! although the code was not running.
//!
//! The report gives the gaps per second of busy time above 10, 20, 50 and 100 µs, their
//! percentiles and maximum, the share of busy time lost, and the share of the gaps' time that
//! was charged to the thread.

use std::time::Duration;

use anyhow::{bail, Context};
use dujd_rt::{Clock, MonotonicClock};
use hdrhistogram::Histogram;

/// Thresholds of the per-second gap counts, µs.
pub const COUNT_ABOVE_US: [u64; 4] = [10, 20, 50, 100];

/// What to probe (the `dujd stall-probe` arguments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeOptions {
    /// CPU to pin to (`None`: where the scheduler puts it).
    pub cpu: Option<usize>,
    /// `SCHED_FIFO` priority (`None`: the normal policy).
    pub priority: Option<i32>,
    /// Whole run, s.
    pub duration_s: f64,
    /// Duty-cycle period, µs.
    pub period_us: u64,
    /// Reading time per period, µs.
    pub busy_us: u64,
    /// An interval between two reads longer than this is a gap, µs.
    pub threshold_us: u64,
}

impl ProbeOptions {
    /// Checks the options; the error names the one that is wrong.
    pub fn validate(&self) -> anyhow::Result<()> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            bail!("--duration {} must be a number of seconds in (0, 3600]", self.duration_s);
        }
        if !(10..=1_000_000).contains(&self.period_us) {
            bail!("--period-us {} must be within 10..=1000000", self.period_us);
        }
        if self.busy_us == 0 || self.busy_us >= self.period_us {
            bail!("--busy-us {} must be above 0 and below --period-us {}", self.busy_us, self.period_us);
        }
        if self.threshold_us == 0 || self.threshold_us > 1_000 {
            bail!("--threshold-us {} must be within 1..=1000", self.threshold_us);
        }
        Ok(())
    }
}

/// The gaps seen, accumulated as the probe runs (no allocation per gap).
#[derive(Debug)]
pub struct Gaps {
    threshold_ns: u64,
    /// Gap lengths, ns.
    lengths: Histogram<u64>,
    /// Time spent reading, ns (the gaps included).
    busy_ns: u64,
    /// Sum of the gaps, ns.
    lost_ns: u64,
    /// Sum of the thread CPU time charged across the gaps, ns.
    charged_ns: u64,
    /// Gaps charged to the thread for at least half their length.
    mostly_charged: u64,
    /// Read-loop iterations.
    reads: u64,
}

impl Gaps {
    /// An empty record with gaps above `threshold_ns`.
    pub fn new(threshold_ns: u64) -> Self {
        Self {
            threshold_ns,
            lengths: Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid histogram bounds"),
            busy_ns: 0,
            lost_ns: 0,
            charged_ns: 0,
            mostly_charged: 0,
            reads: 0,
        }
    }

    /// One interval between two consecutive reads: `wall_ns` by the monotonic clock,
    /// `cpu_ns` by the thread's CPU clock.
    pub fn interval(&mut self, wall_ns: u64, cpu_ns: u64) {
        self.reads += 1;
        self.busy_ns += wall_ns;
        if wall_ns > self.threshold_ns {
            self.lengths.saturating_record(wall_ns);
            self.lost_ns += wall_ns;
            let charged = cpu_ns.min(wall_ns);
            self.charged_ns += charged;
            if charged * 2 >= wall_ns {
                self.mostly_charged += 1;
            }
        }
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        let busy_s = self.busy_ns as f64 * 1e-9;
        let per_s = |n: u64| if busy_s > 0.0 { n as f64 / busy_s } else { 0.0 };
        let above =
            COUNT_ABOVE_US.map(|us| per_s(self.lengths.count_between(us * 1000 + 1, self.lengths.high())));
        let q = |p: f64| {
            if self.lengths.is_empty() {
                0.0
            } else {
                self.lengths.value_at_quantile(p) as f64 / 1e3
            }
        };
        Summary {
            busy_s,
            reads: self.reads,
            gaps: self.lengths.len(),
            per_s_above_us: above,
            p50_us: q(0.5),
            p99_us: q(0.99),
            max_us: if self.lengths.is_empty() { 0.0 } else { self.lengths.max() as f64 / 1e3 },
            lost_share: if self.busy_ns > 0 { self.lost_ns as f64 / self.busy_ns as f64 } else { 0.0 },
            charged_share: if self.lost_ns > 0 { self.charged_ns as f64 / self.lost_ns as f64 } else { 0.0 },
            mostly_charged: self.mostly_charged,
        }
    }
}

/// What the probe saw (`--json` prints it as one object).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Time spent reading, s.
    pub busy_s: f64,
    /// Read-loop iterations.
    pub reads: u64,
    /// Gaps above the threshold.
    pub gaps: u64,
    /// Gaps per second of busy time above each of [`COUNT_ABOVE_US`] (only gaps above the
    /// threshold are recorded: with a threshold above 10 µs the first column counts those).
    pub per_s_above_us: [f64; 4],
    /// Median and p99 of the gap lengths, µs.
    pub p50_us: f64,
    /// See [`Summary::p50_us`].
    pub p99_us: f64,
    /// The longest gap, µs.
    pub max_us: f64,
    /// Share of the busy time that was gaps.
    pub lost_share: f64,
    /// Share of the gaps' time that the thread's CPU clock charged to the thread.
    pub charged_share: f64,
    /// Gaps charged for at least half their length.
    pub mostly_charged: u64,
}

/// Runs the probe on the calling thread (pinned and prioritised as asked; the thread keeps
/// that set-up afterwards, so call it from a thread of its own or a process that exits).
pub fn probe(options: &ProbeOptions) -> anyhow::Result<Summary> {
    options.validate()?;
    if let Some(cpu) = options.cpu {
        dujd_rt::thread::pin_current_thread(cpu).with_context(|| format!("--cpu {cpu}"))?;
    }
    if let Some(prio) = options.priority {
        dujd_rt::thread::set_fifo_priority(prio).with_context(|| format!("--priority {prio}"))?;
    }
    let mut clock = MonotonicClock::new();
    let mut gaps = Gaps::new(options.threshold_us * 1000);
    let period_ns = options.period_us * 1000;
    let busy_ns = options.busy_us * 1000;
    let start = clock.now_ns() + period_ns;
    let end = start + Duration::from_secs_f64(options.duration_s).as_nanos() as u64;
    let mut period_start = start;
    while period_start < end {
        clock.sleep_until_ns(period_start);
        let until = period_start + busy_ns;
        let mut wall = clock.now_ns();
        let mut cpu = clock.thread_cpu_ns().unwrap_or(0);
        while wall < until {
            let (w, c) = (clock.now_ns(), clock.thread_cpu_ns().unwrap_or(0));
            gaps.interval(w - wall, c.saturating_sub(cpu));
            (wall, cpu) = (w, c);
        }
        // After an overrun, the next whole period (no burst of catch-up periods).
        period_start += period_ns * (1 + wall.saturating_sub(period_start) / period_ns);
    }
    Ok(gaps.summary())
}

/// The report's lines.
pub fn report(options: &ProbeOptions, s: &Summary) -> String {
    let [a, b, c, d] = s.per_s_above_us;
    let cpu = options.cpu.map_or("any".to_string(), |c| c.to_string());
    let prio = options.priority.map_or("normal".to_string(), |p| format!("FIFO {p}"));
    format!(
        "stall probe: CPU {cpu}, {prio}, {} µs of every {} µs for {} s ({:.1} s reading, {} reads)\n\
         gaps > {} µs: {} ({:.3} % of the busy time lost); length p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs\n\
         gaps per second of busy time: > 10 µs {a:.1}, > 20 µs {b:.1}, > 50 µs {c:.1}, > 100 µs {d:.1}\n\
         charged to the thread's CPU time: {:.0} % of the gaps' time; {} of {} gaps for at least half their length\n",
        options.busy_us,
        options.period_us,
        options.duration_s,
        s.busy_s,
        s.reads,
        options.threshold_us,
        s.gaps,
        s.lost_share * 100.0,
        s.p50_us,
        s.p99_us,
        s.max_us,
        s.charged_share * 100.0,
        s.mostly_charged,
        s.gaps,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> ProbeOptions {
        ProbeOptions {
            cpu: None,
            priority: None,
            duration_s: 1.0,
            period_us: 1000,
            busy_us: 500,
            threshold_us: 5,
        }
    }

    #[test]
    fn gaps_above_the_threshold_are_counted_per_busy_second_and_charged_by_the_cpu_clock() {
        let mut g = Gaps::new(5_000);
        // 1 s of 100 ns reads, then three gaps: 12 µs fully charged, 60 µs not, 150 µs half.
        for _ in 0..10_000_000 {
            g.interval(100, 100);
        }
        g.interval(12_000, 12_000);
        g.interval(60_000, 1_000);
        g.interval(150_000, 75_000);
        g.interval(4_000, 0); // below the threshold: no gap
        let s = g.summary();
        assert_eq!(s.gaps, 3);
        assert_eq!(s.reads, 10_000_004);
        assert!((s.busy_s - 1.000226).abs() < 1e-9, "{}", s.busy_s);
        let per = |x: f64| x * s.busy_s;
        assert!((per(s.per_s_above_us[0]) - 3.0).abs() < 1e-9, "{:?}", s.per_s_above_us);
        assert!((per(s.per_s_above_us[1]) - 2.0).abs() < 1e-9);
        assert!((per(s.per_s_above_us[2]) - 2.0).abs() < 1e-9);
        assert!((per(s.per_s_above_us[3]) - 1.0).abs() < 1e-9);
        assert!((s.max_us - 150.0).abs() < 0.2, "{}", s.max_us);
        assert!((s.lost_share - 222_000.0 / 1_000_226_000.0).abs() < 1e-12);
        assert!((s.charged_share - 88_000.0 / 222_000.0).abs() < 1e-12);
        assert_eq!(s.mostly_charged, 2);
    }

    #[test]
    fn a_cpu_clock_ahead_of_the_wall_clock_charges_no_more_than_the_gap() {
        let mut g = Gaps::new(1_000);
        g.interval(2_000, 5_000);
        assert_eq!(g.summary().charged_share, 1.0);
    }

    #[test]
    fn no_gap_gives_zeros_not_nan() {
        let s = Gaps::new(5_000).summary();
        assert_eq!((s.gaps, s.max_us, s.lost_share, s.charged_share), (0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn bad_options_are_named() {
        for (o, word) in [
            (ProbeOptions { duration_s: f64::NAN, ..options() }, "--duration"),
            (ProbeOptions { duration_s: 0.0, ..options() }, "--duration"),
            (ProbeOptions { period_us: 5, ..options() }, "--period-us"),
            (ProbeOptions { busy_us: 1000, ..options() }, "--busy-us"),
            (ProbeOptions { busy_us: 0, ..options() }, "--busy-us"),
            (ProbeOptions { threshold_us: 0, ..options() }, "--threshold-us"),
        ] {
            let e = o.validate().unwrap_err().to_string();
            assert!(e.contains(word), "{e}");
        }
        options().validate().unwrap();
    }

    #[test]
    fn a_short_probe_runs_and_reads() {
        let o = ProbeOptions { duration_s: 0.05, ..options() };
        let s = probe(&o).unwrap();
        assert!(s.reads > 1000, "{s:?}");
        // Busy time is what the machine gave the probe: some, and never more than its duration
        // (how much depends on the load, so no lower bound is asserted).
        assert!(s.busy_s > 0.0 && s.busy_s < 0.05, "{s:?}");
        assert!(report(&o, &s).contains("stall probe: CPU any"));
    }
}
