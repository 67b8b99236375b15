//! The non-real-time side of the loop: a logger thread that receives per-tick samples and
//! deadline-miss records through preallocated lock-free SPSC rings (rtrb), keeps HDR
//! histograms, publishes window percentiles back to the loop through atomics, and writes the
//! deadline log as JSON lines via tracing (target `deadline`): every miss, a summary every
//! interval, a final summary at stop, and `slow-solve` records for full solves that were spread
//! over several ticks (at most [`SOLVE_EVENTS_PER_WINDOW`] per summary interval; the rest are
//! counted in the summaries' `solve_events_suppressed`). The loop never blocks on it: a full
//! ring drops the record and counts the loss.
//!
//! Summaries carry the solver counters as running totals: `full_solves` (begun),
//! `solve_overrun_ticks` (ticks that ended with the full solve unfinished because the tick's
//! budget ran out), `multi_tick_solves` (completed in more than one tick), `superseded_solves`
//! (abandoned for a newer pose) and `longest_solve_ticks`. Logs written before these keys
//! existed simply lack them; `dujd review` reads both.

use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use base64::Engine;
use hdrhistogram::serialization::{Serializer, V2DeflateSerializer};
use hdrhistogram::Histogram;
use messages::SetpointStatus;

/// Per-tick timing, sent every tick.
#[derive(Debug, Clone, Copy, Default)]
pub struct TickSample {
    /// Wake lateness, ns.
    pub wake_lateness_ns: u64,
    /// Wake → publish done, ns.
    pub tick_ns: u64,
}

/// A deadline miss.
#[derive(Debug, Clone, Copy)]
pub struct MissRecord {
    /// Tick index.
    pub tick: u64,
    /// When the tick was due (monotonic ns).
    pub scheduled_ns: u64,
    /// When it woke.
    pub woke_ns: u64,
    /// When it finished.
    pub finished_ns: u64,
    /// Absolute deadline.
    pub deadline_ns: u64,
    /// Compute phase, ns.
    pub compute_ns: u64,
    /// Publish phase, ns.
    pub publish_ns: u64,
    /// Periods the pacer skips because of this overrun.
    pub skipped_periods: u64,
    /// The tick's status.
    pub status: SetpointStatus,
    /// Solver iterations.
    pub iterations: u32,
    /// Branch.
    pub branch: u32,
}

/// A full solve that took more than one tick (or was abandoned for a newer pose).
#[derive(Debug, Clone, Copy)]
pub struct SolveRecord {
    /// Tick index at which it completed or was abandoned.
    pub tick: u64,
    /// When that tick woke (monotonic ns).
    pub t_ns: u64,
    /// Seq of the command whose pose it solved.
    pub command_seq: u64,
    /// Ticks it ran.
    pub ticks: u32,
    /// Abandoned unfinished for a newer pose.
    pub superseded: bool,
}

/// `slow-solve` records written per summary interval at most.
pub const SOLVE_EVENTS_PER_WINDOW: u64 = 10;

/// Values the logger publishes for the loop (window percentiles) and the loop for the logger
/// (counters). Plain atomics: no locks on either side.
#[derive(Debug, Default)]
pub struct SharedStats {
    /// p50, p99, p99.9, max wake lateness of the last window.
    pub wake: [AtomicU64; 4],
    /// Same for tick duration.
    pub tick: [AtomicU64; 4],
    /// Ticks in the last window.
    pub window_ticks: AtomicU64,
    /// Records dropped because a ring was full.
    pub lost: AtomicU64,
    /// Totals, written by the loop.
    pub ticks: AtomicU64,
    /// Deadline misses.
    pub misses: AtomicU64,
    /// Periods skipped.
    pub skipped: AtomicU64,
    /// Rejected commands.
    pub rejected: AtomicU64,
    /// Last rejection reason code (0 = none, else 1 + Rejection index).
    pub last_rejection: AtomicU64,
    /// Full solves begun.
    pub full_solves: AtomicU64,
    /// Ticks that ended with a full solve unfinished (its budget ran out).
    pub solve_overrun_ticks: AtomicU64,
    /// Full solves completed in more than one tick.
    pub multi_tick_solves: AtomicU64,
    /// Full solves abandoned for a newer pose.
    pub superseded_solves: AtomicU64,
    /// The most ticks a completed full solve took.
    pub longest_solve_ticks: AtomicU64,
    /// `slow-solve` records not written (rate limit, or their ring was full).
    pub solve_events_suppressed: AtomicU64,
    /// Set to stop the logger after its final summary.
    pub stop: AtomicBool,
    /// Set by the loop once its real-time settings are applied (the start record waits for it).
    pub started: AtomicBool,
    /// The CPU the loop thread was pinned to, or -1 (what was granted, not requested).
    pub granted_cpu: std::sync::atomic::AtomicI64,
    /// The SCHED_FIFO priority granted, or 0.
    pub granted_priority: std::sync::atomic::AtomicI64,
}

/// The loop's ends of the rings.
#[derive(Debug)]
pub struct LogSender {
    samples: rtrb::Producer<TickSample>,
    misses: rtrb::Producer<MissRecord>,
    solves: rtrb::Producer<SolveRecord>,
    /// Shared values.
    pub shared: Arc<SharedStats>,
}

impl LogSender {
    /// Sends a tick's timing (never blocks).
    #[inline]
    pub fn sample(&mut self, s: TickSample) {
        if self.samples.push(s).is_err() {
            self.shared.lost.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Sends a miss record (never blocks).
    #[inline]
    pub fn miss(&mut self, m: MissRecord) {
        if self.misses.push(m).is_err() {
            self.shared.lost.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Sends a slow-solve record (never blocks; a full ring counts it as suppressed).
    #[inline]
    pub fn solve(&mut self, r: SolveRecord) {
        if self.solves.push(r).is_err() {
            self.shared.solve_events_suppressed.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What the run starts with, for the log's first line.
#[derive(Debug, Clone)]
pub struct StartInfo {
    /// Manipulator name.
    pub manipulator: String,
    /// Config path.
    pub config: String,
    /// Rate.
    pub rate_hz: f64,
    /// Period.
    pub period_ns: u64,
    /// Relative deadline.
    pub deadline_ns: u64,
    /// Pinned CPU or -1.
    pub cpu: i64,
    /// FIFO priority or 0.
    pub priority: i64,
    /// Summary interval.
    pub summary_interval_ns: u64,
}

fn new_histogram() -> Histogram<u64> {
    // 1 ns .. 10 s at 3 significant digits; fixed range so recording never allocates.
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid histogram bounds")
}

fn percentiles(h: &Histogram<u64>) -> [u64; 5] {
    if h.is_empty() {
        return [0; 5];
    }
    [
        h.value_at_quantile(0.5),
        h.value_at_quantile(0.9),
        h.value_at_quantile(0.99),
        h.value_at_quantile(0.999),
        h.max(),
    ]
}

fn encode(h: &Histogram<u64>) -> String {
    let mut buf = Vec::new();
    match V2DeflateSerializer::new().serialize(h, &mut buf) {
        Ok(_) => base64::engine::general_purpose::STANDARD.encode(&buf),
        Err(_) => String::new(),
    }
}

/// Starts the logger thread; returns the loop's sender and the thread handle (which returns
/// the whole-run percentiles of wake lateness and tick time when it ends).
pub fn start(
    info: StartInfo,
    ring_capacity: usize,
) -> std::io::Result<(LogSender, std::thread::JoinHandle<RunTotals>)> {
    let (sample_tx, mut sample_rx) = rtrb::RingBuffer::<TickSample>::new(ring_capacity);
    let (miss_tx, mut miss_rx) = rtrb::RingBuffer::<MissRecord>::new(ring_capacity / 4 + 16);
    let (solve_tx, mut solve_rx) = rtrb::RingBuffer::<SolveRecord>::new(256);
    let shared = Arc::new(SharedStats::default());
    let sh = Arc::clone(&shared);
    let handle = std::thread::Builder::new().name("dujd-logger".into()).spawn(move || {
        let mut total_wake = new_histogram();
        let mut total_tick = new_histogram();
        let mut window_wake = new_histogram();
        let mut window_tick = new_histogram();
        let mut window_misses = 0u64;
        let mut window_solve_events = 0u64;
        let mut last_rejected = 0u64;
        while !sh.started.load(Ordering::Acquire) && !sh.stop.load(Ordering::Acquire) {
            std::thread::sleep(Duration::from_millis(1));
        }
        tracing::info!(
            target: "deadline",
            kind = "start",
            manipulator = info.manipulator.as_str(),
            config = info.config.as_str(),
            rate_hz = info.rate_hz as u64,
            period_ns = info.period_ns,
            deadline_ns = info.deadline_ns,
            cpu = sh.granted_cpu.load(Ordering::Relaxed),
            priority = sh.granted_priority.load(Ordering::Relaxed),
            requested_cpu = info.cpu,
            requested_priority = info.priority,
            pid = u64::from(std::process::id()),
            t_ns = crate::rt::monotonic_now_ns(),
        );
        let mut next_summary = crate::rt::monotonic_now_ns() + info.summary_interval_ns;
        loop {
            let stopping = sh.stop.load(Ordering::Acquire);
            while let Ok(s) = sample_rx.pop() {
                let _ = window_wake.record(s.wake_lateness_ns.max(1));
                let _ = window_tick.record(s.tick_ns.max(1));
            }
            while let Ok(m) = miss_rx.pop() {
                window_misses += 1;
                tracing::warn!(
                    target: "deadline",
                    kind = "miss",
                    tick = m.tick,
                    scheduled_ns = m.scheduled_ns,
                    woke_ns = m.woke_ns,
                    finished_ns = m.finished_ns,
                    deadline_ns = m.deadline_ns,
                    lateness_ns = m.finished_ns as i64 - m.deadline_ns as i64,
                    wake_lateness_ns = m.woke_ns.saturating_sub(m.scheduled_ns),
                    compute_ns = m.compute_ns,
                    publish_ns = m.publish_ns,
                    skipped_periods = m.skipped_periods,
                    status = m.status.as_str(),
                    iterations = u64::from(m.iterations),
                    branch = u64::from(m.branch),
                );
            }
            while let Ok(r) = solve_rx.pop() {
                if window_solve_events >= SOLVE_EVENTS_PER_WINDOW {
                    sh.solve_events_suppressed.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                window_solve_events += 1;
                tracing::warn!(
                    target: "deadline",
                    kind = "slow-solve",
                    tick = r.tick,
                    t_ns = r.t_ns,
                    command_seq = r.command_seq,
                    ticks = u64::from(r.ticks),
                    outcome = if r.superseded { "superseded" } else { "done" },
                );
            }
            let now = crate::rt::monotonic_now_ns();
            if now >= next_summary || stopping {
                let w = percentiles(&window_wake);
                let t = percentiles(&window_tick);
                for (i, k) in [0usize, 2, 3, 4].iter().enumerate() {
                    sh.wake[i].store(w[*k], Ordering::Relaxed);
                    sh.tick[i].store(t[*k], Ordering::Relaxed);
                }
                sh.window_ticks.store(window_wake.len(), Ordering::Relaxed);
                let rejected = sh.rejected.load(Ordering::Relaxed);
                if rejected > last_rejected {
                    let reason = match sh.last_rejection.load(Ordering::Relaxed) {
                        1 => "non-finite position",
                        2 => "non-finite quaternion",
                        3 => "quaternion norm not 1 within tolerance",
                        _ => "unknown",
                    };
                    tracing::warn!(
                        "{} pose command(s) rejected in the last {:.1} s (last reason: {reason}); holding the last good setpoint",
                        rejected - last_rejected,
                        info.summary_interval_ns as f64 * 1e-9
                    );
                    last_rejected = rejected;
                }
                let _ = total_wake.add(&window_wake);
                let _ = total_tick.add(&window_tick);
                let (hist_w, hist_t, pw, pt, window_ticks, wm) = if stopping {
                    (encode(&total_wake), encode(&total_tick), percentiles(&total_wake), percentiles(&total_tick), total_wake.len(), sh.misses.load(Ordering::Relaxed))
                } else {
                    (encode(&window_wake), encode(&window_tick), w, t, window_wake.len(), window_misses)
                };
                let kind = if stopping { "final" } else { "summary" };
                tracing::info!(
                    target: "deadline",
                    kind,
                    t_ns = now,
                    ticks = sh.ticks.load(Ordering::Relaxed),
                    misses = sh.misses.load(Ordering::Relaxed),
                    skipped_periods = sh.skipped.load(Ordering::Relaxed),
                    records_lost = sh.lost.load(Ordering::Relaxed),
                    rejected,
                    window_ticks,
                    window_misses = wm,
                    wake_lateness_ns = serde_json::json!({"p50": pw[0], "p90": pw[1], "p99": pw[2], "p999": pw[3], "max": pw[4]}).to_string().as_str(),
                    tick_ns = serde_json::json!({"p50": pt[0], "p90": pt[1], "p99": pt[2], "p999": pt[3], "max": pt[4]}).to_string().as_str(),
                    wake_hist = hist_w.as_str(),
                    tick_hist = hist_t.as_str(),
                    full_solves = sh.full_solves.load(Ordering::Relaxed),
                    solve_overrun_ticks = sh.solve_overrun_ticks.load(Ordering::Relaxed),
                    multi_tick_solves = sh.multi_tick_solves.load(Ordering::Relaxed),
                    superseded_solves = sh.superseded_solves.load(Ordering::Relaxed),
                    longest_solve_ticks = sh.longest_solve_ticks.load(Ordering::Relaxed),
                    solve_events_suppressed = sh.solve_events_suppressed.load(Ordering::Relaxed),
                );
                window_wake.reset();
                window_tick.reset();
                window_misses = 0;
                window_solve_events = 0;
                next_summary = now + info.summary_interval_ns;
                if stopping {
                    return RunTotals { wake: percentiles(&total_wake), tick: percentiles(&total_tick), ticks: total_wake.len() };
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    })?;
    Ok((LogSender { samples: sample_tx, misses: miss_tx, solves: solve_tx, shared }, handle))
}

/// Whole-run percentiles [p50, p90, p99, p99.9, max], ns.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunTotals {
    /// Wake lateness.
    pub wake: [u64; 5],
    /// Tick duration.
    pub tick: [u64; 5],
    /// Ticks recorded.
    pub ticks: u64,
}

/// Sets up tracing: human messages on stderr, `deadline` events as flattened JSON lines in
/// the deadline log file.
pub fn init_tracing(deadline_log: &std::path::Path) -> std::io::Result<()> {
    use tracing_subscriber::filter::{LevelFilter, Targets};
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::Layer;
    let file = std::fs::OpenOptions::new().create(true).append(true).open(deadline_log)?;
    let file = std::sync::Mutex::new(LineWriter(file));
    let deadline_layer = tracing_subscriber::fmt::layer()
        .json()
        .flatten_event(true)
        .with_current_span(false)
        .with_span_list(false)
        .with_writer(file)
        .with_filter(Targets::new().with_target("deadline", LevelFilter::TRACE));
    let console = tracing_subscriber::fmt::layer().with_writer(std::io::stderr).with_filter(
        Targets::new().with_default(LevelFilter::INFO).with_target("deadline", LevelFilter::OFF),
    );
    let _ = tracing_subscriber::registry().with(deadline_layer).with(console).try_init();
    Ok(())
}

/// A file writer flushed after every line, so a reader sees complete records.
#[derive(Debug)]
struct LineWriter(std::fs::File);

impl Write for LineWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}
