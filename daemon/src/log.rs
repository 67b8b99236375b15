//! The non-real-time side of the loop: a logger thread that receives per-tick samples and the
//! loop's events ([`LoopEvent`]) through preallocated lock-free SPSC rings (rtrb), keeps HDR
//! histograms, publishes window percentiles back to the loop through atomics, and writes the
//! deadline log.
//!
//! The log's format is the schema of [`dujd_log_schema::schema`]: the logger builds
//! [`DeadlineRecord`]s and serialises each as one JSON line (serde_json into a reused buffer, one
//! `write` per line, so a reader never sees half a record). It writes the `start` record (and a
//! `restart` record when stale iceoryx2 resources were removed at start-up), every miss, the
//! other events at most [`EVENTS_PER_WINDOW`] per kind per summary interval (the rest are counted
//! in the summaries' `suppressed` totals), a `summary` every interval and a `final` summary at
//! stop. Rejected commands and port errors are also warned about on stderr, once per interval.
//! The loop never blocks on it: a full ring drops the record and counts the loss; a failed write
//! is counted (`log_write_errors`) and warned about.
//!
//! Memory stays flat over a run: the rings are touched whole at start-up ([`start`]), and the
//! summaries' histograms are encoded with buffers and a deflate state kept for the whole run
//! (`dujd_log_schema::hist::HistEncoder`), so the logger thread's steady state allocates only small, short-lived blocks
//! (each line's encoded histograms), which glibc recycles without growing its arena.

use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use dujd_log_schema::hist::{window_histogram, HistEncoder};
use dujd_log_schema::schema::{self, DeadlineRecord, EventCounts, LogLine, Percentiles, Totals};
use dujd_log_schema::Timestamp;
use hdrhistogram::Histogram;

use crate::counters::SharedCounters;
use crate::events::{DriveEvent, LoopEvent, RateLimitedKind};
use crate::record::{RecordRing, RecordSink};

/// Per-tick timing, sent every tick.
#[derive(Debug, Clone, Copy, Default)]
pub struct TickSample {
    /// Wake lateness, ns.
    pub wake_lateness_ns: u64,
    /// Wake → publish done, ns.
    pub tick_ns: u64,
}

/// Event records of one rate-limited kind written per summary interval at most.
pub const EVENTS_PER_WINDOW: u64 = 10;

/// Values the logger publishes for the loop (window percentiles) and the loop for the logger
/// (its counters). Plain atomics: no locks on either side.
#[derive(Debug, Default)]
pub struct SharedStats {
    /// p50, p99, p99.9, max wake lateness of the last window.
    pub wake: [AtomicU64; 4],
    /// Same for tick duration.
    pub tick: [AtomicU64; 4],
    /// Ticks in the last window.
    pub window_ticks: AtomicU64,
    /// The run's counters, stored by the loop every tick (module `counters`).
    pub counters: SharedCounters,
    /// Lines the logger could not write (written by the logger).
    pub log_write_errors: AtomicU64,
    /// Dead iceoryx2 nodes whose resources were removed at start-up.
    pub dead_nodes_removed: AtomicU64,
    /// Dead iceoryx2 nodes whose resources could not be removed.
    pub dead_nodes_failed: AtomicU64,
    /// Set to stop the logger after its final summary.
    pub stop: AtomicBool,
    /// Set by the loop once its real-time settings are applied (the start record waits for it).
    pub started: AtomicBool,
    /// The CPU the loop thread was pinned to, or -1 (what was granted, not requested).
    pub granted_cpu: AtomicI64,
    /// The SCHED_FIFO priority granted, or 0.
    pub granted_priority: AtomicI64,
}

impl SharedStats {
    fn totals(&self, suppressed: EventCounts) -> Totals {
        self.counters.load().totals(self.log_write_errors.load(Ordering::Relaxed), suppressed)
    }
}

/// The loop's ends of the rings.
#[derive(Debug)]
pub struct LogSender {
    samples: rtrb::Producer<TickSample>,
    events: rtrb::Producer<LoopEvent>,
    /// Records dropped because a ring was full.
    lost: u64,
    /// The flight recording's ring, when recording ([`crate::record`]).
    pub recording: Option<RecordRing>,
    /// Shared values.
    pub shared: Arc<SharedStats>,
}

impl LogSender {
    /// Sends a tick's timing (never blocks).
    #[inline]
    pub fn sample(&mut self, s: TickSample) {
        if self.samples.push(s).is_err() {
            self.lost += 1;
        }
    }

    /// Sends an event (never blocks; a full ring counts it as lost).
    #[inline]
    pub fn event(&mut self, e: LoopEvent) {
        if self.events.push(e).is_err() {
            self.lost += 1;
        }
    }

    /// Records dropped so far because a ring was full (the recording's lost ticks included).
    pub fn lost(&self) -> u64 {
        self.lost + self.recording.as_ref().map_or(0, RecordRing::ticks_lost)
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
    window_histogram()
}

/// The deadline log file: one serialised [`LogLine`] per `write`; the same line goes into the
/// flight recording when there is one.
#[derive(Debug)]
struct LogFile<W> {
    out: W,
    /// Reused for every line.
    buf: Vec<u8>,
    recording: Option<RecordSink>,
}

impl<W: Write> LogFile<W> {
    /// Writes `record` stamped now; counts a failure in `errors`.
    fn write(&mut self, record: DeadlineRecord, errors: &AtomicU64) {
        self.buf.clear();
        let line = LogLine { timestamp: Timestamp::now(), record };
        let written = serde_json::to_writer(&mut self.buf, &line).is_ok() && {
            if let Some(r) = self.recording.as_mut() {
                r.deadline_line(&self.buf);
            }
            self.buf.push(b'\n');
            self.out.write_all(&self.buf).is_ok()
        };
        if !written {
            errors.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Touches every slot of a new ring once, so that its pages are resident from the start rather
/// than faulted in the first time the writer gets there. The miss ring (about 200 kB at 1 kHz) is
/// written only on a miss: at a few misses a second it took tens of minutes to fill, and the
/// daemon's RSS crept up by as much.
pub(crate) fn prefault<T: Copy>(tx: &mut rtrb::Producer<T>, rx: &mut rtrb::Consumer<T>, fill: T) {
    while tx.push(fill).is_ok() {}
    while rx.pop().is_ok() {}
}

/// The per-kind rate limit of one summary interval.
#[derive(Debug, Default)]
struct RateLimit {
    written: [u64; RateLimitedKind::ALL.len()],
    /// Records not written, running totals per kind.
    suppressed: EventCounts,
}

impl RateLimit {
    /// Whether one more record of `kind` may be written in this interval (counts it either way).
    fn admit(&mut self, kind: RateLimitedKind) -> bool {
        let n = &mut self.written[kind as usize];
        if *n >= EVENTS_PER_WINDOW {
            *kind.count_mut(&mut self.suppressed) += 1;
            return false;
        }
        *n += 1;
        true
    }

    fn new_window(&mut self) {
        self.written = [0; RateLimitedKind::ALL.len()];
    }
}

/// The stderr line for `n` commands (poses, twists, jogs) rejected in an interval.
fn rejected_warning(n: u64, interval_s: f64, last_reason: Option<&str>) -> String {
    format!(
        "{n} command(s) rejected in the last {interval_s:.1} s (last reason: {}); holding the last good setpoint",
        last_reason.unwrap_or("unknown")
    )
}

/// Warns on stderr, once per summary interval, when a counter grew in it: rejected commands,
/// joint states not used, faults begun (the drive's or a stall: each a controlled stop),
/// pose commands whose stamps cannot be placed (a controller's clock that is not the
/// daemon's: the commanded path is lost), failed port operations and unwritten log lines. The deadline log has every one (its records
/// rate-limited, its totals not); stderr says that it happened, and the last reason, once an
/// interval.
#[derive(Debug, Default)]
struct Warnings {
    rejected: u64,
    rejected_states: u64,
    faults: u64,
    port_errors: u64,
    write_errors: u64,
    unaligned_stamps: u64,
    /// The last reason and failure seen (reported with the count).
    last_rejection: Option<&'static str>,
    last_state_rejection: Option<&'static str>,
    last_fault: Option<&'static str>,
    last_port_error: Option<(&'static str, messages::ports::PortError)>,
}

impl Warnings {
    fn see(&mut self, e: &LoopEvent) {
        match e {
            LoopEvent::Rejected { reason, .. } => self.last_rejection = Some(reason.as_str()),
            LoopEvent::Drive { what: DriveEvent::StateRejected(r), .. } => {
                self.last_state_rejection = Some(r.as_str());
            }
            LoopEvent::Drive { what: DriveEvent::Fault(status), .. } => {
                self.last_fault = Some(status.as_str())
            }
            LoopEvent::PortError { port, error, .. } => self.last_port_error = Some((port.as_str(), *error)),
            _ => {}
        }
    }

    /// The warnings of an interval that ended with the totals `t` (none when nothing grew).
    fn window(&mut self, t: &Totals, interval_s: f64) -> Vec<String> {
        let mut out = Vec::new();
        let last = |reason: Option<&str>| reason.unwrap_or("unknown").to_owned();
        if t.rejected > self.rejected {
            out.push(rejected_warning(t.rejected - self.rejected, interval_s, self.last_rejection));
        }
        if t.drive.rejected_states > self.rejected_states {
            out.push(format!(
                "{} joint state(s) not used in the last {interval_s:.1} s (last: {}); the loop goes on with the last good state",
                t.drive.rejected_states - self.rejected_states,
                last(self.last_state_rejection)
            ));
        }
        if t.drive.faults > self.faults {
            out.push(format!(
                "{} fault(s) began in the last {interval_s:.1} s (last: {}); each brings a controlled stop from the last setpoint",
                t.drive.faults - self.faults,
                last(self.last_fault)
            ));
        }
        if t.port_errors > self.port_errors {
            let last =
                self.last_port_error.map_or_else(|| "unknown".to_owned(), |(p, e)| format!("{p} port: {e}"));
            out.push(format!(
                "{} port operation(s) failed in the last {interval_s:.1} s (last: {last}); the loop goes on",
                t.port_errors - self.port_errors
            ));
        }
        if t.path.unaligned_stamps > self.unaligned_stamps {
            out.push(format!(
                "{} pose command(s) in the last {interval_s:.1} s had a stamp that cannot be placed (0, ahead of the clock, too old, or not after the previous command): each was followed from the tick it arrived, its path restarted there; check the controller's stamps (CLOCK_MONOTONIC, ns)",
                t.path.unaligned_stamps - self.unaligned_stamps
            ));
        }
        if t.log_write_errors > self.write_errors {
            out.push(format!(
                "{} deadline-log line(s) could not be written in the last {interval_s:.1} s",
                t.log_write_errors - self.write_errors
            ));
        }
        (self.rejected, self.rejected_states, self.faults, self.port_errors, self.write_errors) =
            (t.rejected, t.drive.rejected_states, t.drive.faults, t.port_errors, t.log_write_errors);
        self.unaligned_stamps = t.path.unaligned_stamps;
        out
    }
}

/// Starts the logger thread writing the deadline log to `out`; returns the loop's sender and the
/// thread handle (which returns the whole-run percentiles of wake lateness and tick time when it
/// ends).
///
/// With `recording` (`dujd run --record`), the loop's sender gets the recording's ring
/// ([`LogSender::recording`]) and the logger writes what arrives on it, with every deadline-log
/// line, into the recording, which it closes after the final record.
pub fn start<W: Write + Send + 'static>(
    info: StartInfo,
    out: W,
    ring_capacity: usize,
    recording: Option<RecordSink>,
) -> std::io::Result<(LogSender, std::thread::JoinHandle<RunTotals>)> {
    let (mut sample_tx, mut sample_rx) = rtrb::RingBuffer::<TickSample>::new(ring_capacity);
    let (mut event_tx, mut event_rx) = rtrb::RingBuffer::<LoopEvent>::new(ring_capacity / 4 + 256);
    prefault(&mut sample_tx, &mut sample_rx, TickSample::default());
    let no_event =
        LoopEvent::Unreachable(schema::Unreachable { tick: 0, t_ns: 0, command_seq: 0, closest_cpe_m: None });
    prefault(&mut event_tx, &mut event_rx, no_event);
    let shared = Arc::new(SharedStats::default());
    let sh = Arc::clone(&shared);
    let (ring, recording) = match recording {
        Some(sink) => {
            let (ring, sink) = sink.ring();
            (Some(ring), Some(sink))
        }
        None => (None, None),
    };
    let handle = std::thread::Builder::new().name("dujd-logger".into()).spawn(move || {
        let mut log = LogFile { out, buf: Vec::with_capacity(8192), recording };
        let mut encoder = HistEncoder::new();
        let errors = &sh.log_write_errors;
        let mut total_wake = new_histogram();
        let mut total_tick = new_histogram();
        let mut window_wake = new_histogram();
        let mut window_tick = new_histogram();
        let mut window_misses = 0u64;
        let mut limit = RateLimit::default();
        let mut warnings = Warnings::default();
        let interval_s = info.summary_interval_ns as f64 * 1e-9;
        while !sh.started.load(Ordering::Acquire) && !sh.stop.load(Ordering::Acquire) {
            std::thread::sleep(Duration::from_millis(1));
        }
        let t_start = dujd_rt::monotonic_now_ns();
        let start = schema::Start {
            schema: schema::SCHEMA,
            manipulator: info.manipulator.clone(),
            config: info.config.clone(),
            rate_hz: info.rate_hz,
            period_ns: info.period_ns,
            deadline_ns: info.deadline_ns,
            summary_interval_ns: info.summary_interval_ns,
            cpu: sh.granted_cpu.load(Ordering::Relaxed),
            priority: sh.granted_priority.load(Ordering::Relaxed),
            requested_cpu: info.cpu,
            requested_priority: info.priority,
            pid: std::process::id(),
            t_ns: t_start,
        };
        log.write(DeadlineRecord::Start(start), errors);
        let (removed, failed) =
            (sh.dead_nodes_removed.load(Ordering::Relaxed), sh.dead_nodes_failed.load(Ordering::Relaxed));
        if removed + failed > 0 {
            let r = schema::Restart { t_ns: t_start, dead_nodes_removed: removed, dead_nodes_failed: failed };
            log.write(DeadlineRecord::Restart(r), errors);
        }
        let mut next_summary = dujd_rt::monotonic_now_ns() + info.summary_interval_ns;
        loop {
            let stopping = sh.stop.load(Ordering::Acquire);
            while let Ok(s) = sample_rx.pop() {
                let _ = window_wake.record(s.wake_lateness_ns.max(1));
                let _ = window_tick.record(s.tick_ns.max(1));
            }
            if let Some(r) = log.recording.as_mut() {
                r.drain();
            }
            while let Ok(e) = event_rx.pop() {
                warnings.see(&e);
                match e.limited() {
                    None => window_misses += 1,
                    Some(kind) if !limit.admit(kind) => continue,
                    Some(_) => {}
                }
                log.write(e.to_record(), errors);
            }
            let now = dujd_rt::monotonic_now_ns();
            if now >= next_summary || stopping {
                let w = Percentiles::of(&window_wake);
                let t = Percentiles::of(&window_tick);
                for (i, v) in [w.p50, w.p99, w.p999, w.max].into_iter().enumerate() {
                    sh.wake[i].store(v, Ordering::Relaxed);
                }
                for (i, v) in [t.p50, t.p99, t.p999, t.max].into_iter().enumerate() {
                    sh.tick[i].store(v, Ordering::Relaxed);
                }
                sh.window_ticks.store(window_wake.len(), Ordering::Relaxed);
                let totals = sh.totals(limit.suppressed);
                for text in warnings.window(&totals, interval_s) {
                    tracing::warn!("{text}");
                }
                if let Some(r) = log.recording.as_mut() {
                    r.window(now);
                }
                let _ = total_wake.add(&window_wake);
                let _ = total_tick.add(&window_tick);
                let (wake, tick, misses) = if stopping {
                    (&total_wake, &total_tick, totals.misses)
                } else {
                    (&window_wake, &window_tick, window_misses)
                };
                let summary = schema::Summary {
                    t_ns: now,
                    totals,
                    window_ticks: wake.len(),
                    window_misses: misses,
                    wake_lateness_ns: Percentiles::of(wake),
                    tick_ns: Percentiles::of(tick),
                    wake_hist: encoder.encode(wake),
                    tick_hist: encoder.encode(tick),
                };
                log.write(
                    if stopping { DeadlineRecord::Final(summary) } else { DeadlineRecord::Summary(summary) },
                    errors,
                );
                window_wake.reset();
                window_tick.reset();
                window_misses = 0;
                limit.new_window();
                next_summary = now + info.summary_interval_ns;
                if stopping {
                    let _ = log.out.flush();
                    let recording =
                        log.recording.take().map(|r| r.finish(sh.counters.load().recorded_ticks_lost));
                    return RunTotals {
                        wake: Percentiles::of(&total_wake),
                        tick: Percentiles::of(&total_tick),
                        ticks: total_wake.len(),
                        recording,
                    };
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    })?;
    Ok((LogSender { samples: sample_tx, events: event_tx, lost: 0, recording: ring, shared }, handle))
}

/// Whole-run percentiles, ns, and how the recording ended.
#[derive(Debug, Clone, Default)]
pub struct RunTotals {
    /// Wake lateness.
    pub wake: Percentiles,
    /// Tick duration.
    pub tick: Percentiles,
    /// Ticks recorded.
    pub ticks: u64,
    /// The flight recording's totals, or why it could not be closed (`None`: no recording).
    pub recording: Option<Result<dujd_recording::RecordingEnd, String>>,
}

/// Sets up tracing: human messages on stderr (the deadline log is written by the logger thread,
/// not through tracing).
pub fn init_tracing() {
    use tracing_subscriber::filter::{LevelFilter, Targets};
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::Layer;
    let console = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(Targets::new().with_default(LevelFilter::INFO));
    let _ = tracing_subscriber::registry().with(console).try_init();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{example_episode, MissEvent, Port};
    use dujd_log_schema::schema::{SlowSolve, SolveOutcome, Unreachable};
    use messages::CommandError;

    #[test]
    fn a_new_rings_slots_are_all_written_once_and_it_is_empty_again() {
        let (mut tx, mut rx) = rtrb::RingBuffer::<u64>::new(100);
        prefault(&mut tx, &mut rx, 7);
        assert_eq!((tx.slots(), rx.slots()), (100, 0));
        tx.push(1).unwrap();
        assert_eq!(rx.pop(), Ok(1));
    }

    /// A `Write` into a shared buffer.
    #[derive(Debug, Clone, Default)]
    struct Buf(Arc<std::sync::Mutex<Vec<u8>>>);

    impl Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn info() -> StartInfo {
        StartInfo {
            manipulator: "m".into(),
            config: "c.toml".into(),
            rate_hz: 1000.0,
            period_ns: 1_000_000,
            deadline_ns: 1_000_000,
            cpu: -1,
            priority: 0,
            // Long: every record below lands in the first window.
            summary_interval_ns: 3_600_000_000_000,
        }
    }

    #[test]
    fn the_logger_writes_every_event_kind_as_schema_records_and_rate_limits_all_but_misses() {
        let buf = Buf::default();
        let (mut tx, logger) = start(info(), buf.clone(), 4096, None).unwrap();
        tx.shared.dead_nodes_removed.store(2, Ordering::Relaxed);
        tx.shared.started.store(true, Ordering::Release);
        for k in 0..25 {
            tx.event(LoopEvent::Miss(MissEvent::example()));
            let outcome = SolveOutcome::Done;
            tx.event(LoopEvent::SlowSolve(SlowSolve { tick: k, t_ns: k, command_seq: k, ticks: 3, outcome }));
            let closest_cpe_m = Some(2.0);
            tx.event(LoopEvent::Unreachable(Unreachable { tick: k, t_ns: k, command_seq: k, closest_cpe_m }));
            let reason = CommandError::NonFinitePosition;
            tx.event(LoopEvent::Rejected { tick: k, t_ns: k, command_seq: k, reason });
            tx.event(LoopEvent::Damped(example_episode()));
            tx.event(LoopEvent::Stale(example_episode()));
            let error = messages::ports::PortError::Send;
            tx.event(LoopEvent::PortError { tick: k, t_ns: k, port: Port::Status, error, total: k + 1 });
        }
        let counters = crate::counters::Counters { deadline_misses: 25, ..Default::default() };
        tx.shared.counters.store(&counters);
        tx.shared.stop.store(true, Ordering::Release);
        logger.join().unwrap();
        let bytes = buf.0.lock().unwrap().clone();
        let lines: Vec<LogLine> = bytes
            .split(|b| *b == b'\n')
            .filter(|l| !l.is_empty())
            .map(|l| LogLine::parse(l).unwrap())
            .collect();
        let count = |event: &str| lines.iter().filter(|l| l.record.event() == event).count();
        assert_eq!((count("start"), count("restart"), count("final")), (1, 1, 1));
        assert_eq!(count("miss"), 25, "every miss is written");
        for event in ["slow-solve", "unreachable", "rejected", "damped", "stale", "port-error"] {
            assert_eq!(count(event) as u64, EVENTS_PER_WINDOW, "{event}");
        }
        let Some(DeadlineRecord::Final(f)) = lines.last().map(|l| &l.record) else {
            panic!("no final record")
        };
        let s = f.totals.suppressed;
        assert_eq!([s.slow_solve, s.unreachable, s.rejected, s.damped, s.stale, s.port_error], [15; 6]);
        assert_eq!((f.totals.misses, f.window_misses, f.totals.records_lost), (25, 25, 0));
        let DeadlineRecord::Start(st) = &lines[0].record else { panic!("not a start record") };
        assert_eq!((st.schema, st.manipulator.as_str(), st.pid), (schema::SCHEMA, "m", std::process::id()));
    }

    #[test]
    fn the_rejection_warning_does_not_call_a_twist_or_jog_a_pose() {
        let w = rejected_warning(3, 1.0, Some(CommandError::StampAhead.as_str()));
        assert!(!w.contains("pose"), "{w}");
        assert!(w.starts_with("3 command(s) rejected") && w.contains("stamp ahead"), "{w}");
    }

    #[test]
    fn stderr_says_once_an_interval_that_joint_states_were_not_used_and_a_fault_began() {
        let mut w = Warnings::default();
        let drive = |what| LoopEvent::Drive { tick: 1, t_ns: 1, what, command_seq: 0 };
        w.see(&drive(DriveEvent::StateRejected(crate::drive::StateRejection::OutsideLimits)));
        w.see(&drive(DriveEvent::Fault(messages::SetpointStatus::StateStale)));
        let mut t = Totals::default();
        t.drive.rejected_states = 40;
        t.drive.faults = 1;
        let texts = w.window(&t, 1.0);
        assert_eq!(texts.len(), 2, "{texts:?}");
        assert!(texts[0].starts_with("40 joint state(s) not used in the last 1.0 s"), "{texts:?}");
        assert!(texts[0].contains("outside the position limits"), "{texts:?}");
        assert!(texts[1].starts_with("1 fault(s) began") && texts[1].contains("state-stale"), "{texts:?}");
        // Nothing grew in the next interval: nothing said.
        assert!(w.window(&t, 1.0).is_empty());
        t.drive.faults = 2;
        assert_eq!(w.window(&t, 1.0).len(), 1);
    }

    #[test]
    fn stderr_says_once_an_interval_that_stamps_could_not_be_placed() {
        let mut w = Warnings::default();
        let mut t = Totals::default();
        t.path.unaligned_stamps = 3000;
        let texts = w.window(&t, 1.0);
        assert_eq!(texts.len(), 1, "{texts:?}");
        assert!(
            texts[0].starts_with("3000 pose command(s) in the last 1.0 s had a stamp that cannot be placed")
        );
        assert!(w.window(&t, 1.0).is_empty(), "nothing new, nothing said");
        t.path.path_jumps = 5;
        assert!(w.window(&t, 1.0).is_empty(), "a jump is a controller's choice, not a fault");
    }

    #[test]
    fn a_flood_of_rejected_joint_states_does_not_hide_the_drive_fault_that_follows() {
        // A drive publishing bad states every period: 10 rejections fill the interval's
        // budget within 10 ms, then the state goes stale. The fault record must still be written.
        let buf = Buf::default();
        let (mut tx, logger) = start(info(), buf.clone(), 4096, None).unwrap();
        tx.shared.started.store(true, Ordering::Release);
        let rejected = DriveEvent::StateRejected(crate::drive::StateRejection::NonFinite);
        for k in 0..50 {
            tx.event(LoopEvent::Drive { tick: k, t_ns: k, what: rejected, command_seq: 0 });
        }
        let fault = DriveEvent::Fault(messages::SetpointStatus::StateStale);
        tx.event(LoopEvent::Drive { tick: 51, t_ns: 51, what: fault, command_seq: 0 });
        tx.shared.stop.store(true, Ordering::Release);
        logger.join().unwrap();
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        let drive: Vec<&str> = text.lines().filter(|l| l.contains(r#""event":"drive""#)).collect();
        let stale = drive.iter().filter(|l| l.contains(r#""what":"state-stale""#)).count();
        let rejections = drive.iter().filter(|l| l.contains(r#""what":"state-rejected""#)).count();
        assert_eq!((rejections as u64, stale), (EVENTS_PER_WINDOW, 1), "{drive:#?}");
    }
}
