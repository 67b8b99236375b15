//! The non-real-time side of the loop: a logger thread that receives per-tick samples and
//! deadline-miss records through preallocated lock-free SPSC rings (rtrb), keeps HDR
//! histograms, publishes window percentiles back to the loop through atomics, and writes the
//! deadline log as JSON lines via tracing (target `deadline`): every miss, a summary every
//! interval, a final summary at stop, and `slow-solve` records for full solves that were spread
//! over several ticks (at most [`SOLVE_EVENTS_PER_WINDOW`] per summary interval; the rest are
//! counted in the summaries' `solve_events_suppressed`). The loop never blocks on it: a full
//! ring drops the record and counts the loss.
//!
//! Memory stays flat over a run: the rings are touched whole at start-up ([`start`]), and the
//! summaries' histograms are encoded with buffers and a deflate state kept for the whole run
//! (`HistEncoder`), so the logger thread's steady state allocates only small, short-lived blocks
//! (the formatting of each record), which glibc recycles without growing its arena.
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
use flate2::{Compress, Compression, FlushCompress, Status};
use hdrhistogram::serialization::{Serializer, V2Serializer};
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

/// hdrhistogram's cookie for a V2 serialisation wrapped in zlib (`V2DeflateSerializer`).
const V2_COMPRESSED_COOKIE: u32 = 0x1c84_9304 | 0x10;

/// Writes histograms as hdrhistogram's `V2DeflateSerializer` does (its cookie, the payload
/// length, the zlib stream of the V2 serialisation), base64-encoded, with buffers and a deflate
/// state that live as long as the logger: after [`HistEncoder::new`] it allocates nothing.
///
/// Why not a `V2DeflateSerializer` per summary: it builds a fresh zlib encoder each call (a
/// ~300 kB deflate state) besides its ~150–230 kB V2 buffer, and the logger encoded two
/// histograms a second. glibc served those blocks from the logger thread's arena and handed
/// them back with `madvise(MADV_DONTNEED)` twice a second: page faults and TLB shoot-downs that
/// reach the loop's CPU, and an arena whose high-water mark crept up.
struct HistEncoder {
    v2: V2Serializer,
    raw: Vec<u8>,
    packed: Vec<u8>,
    zlib: Compress,
}

impl HistEncoder {
    /// Allocates everything, by encoding a histogram that spans the whole range once (the V2
    /// buffer is sized, and zero-filled, up to the largest recorded value).
    fn new() -> Self {
        let mut encoder = Self {
            v2: V2Serializer::new(),
            raw: Vec::with_capacity(64 * 1024),
            packed: Vec::with_capacity(64 * 1024),
            zlib: Compress::new(Compression::default(), true),
        };
        let mut full = new_histogram();
        let _ = full.record(1);
        let _ = full.record(full.high());
        let mut out = String::with_capacity(4 * 1024);
        encoder.encode(&full, &mut out);
        encoder
    }

    /// Replaces `out` with the base64 of `h`'s V2 deflate serialisation (empty if that fails).
    fn encode(&mut self, h: &Histogram<u64>, out: &mut String) {
        out.clear();
        self.raw.clear();
        self.packed.clear();
        if self.v2.serialize(h, &mut self.raw).is_err() {
            return;
        }
        self.packed.extend_from_slice(&V2_COMPRESSED_COOKIE.to_be_bytes());
        self.packed.extend_from_slice(&[0; 4]); // the length, filled in below
        self.zlib.reset();
        // Each round at least doubles the room, so a handful always suffices.
        let mut finished = false;
        for _ in 0..32 {
            if self.packed.capacity() - self.packed.len() < 256 {
                // Grows only for a histogram that compresses worse than any before.
                self.packed.reserve(self.packed.capacity().max(1024));
            }
            let done = self.zlib.total_in() as usize;
            match self.zlib.compress_vec(&self.raw[done..], &mut self.packed, FlushCompress::Finish) {
                Ok(Status::StreamEnd) => {
                    finished = true;
                    break;
                }
                Ok(Status::Ok | Status::BufError) => {}
                Err(_) => break,
            }
        }
        if !finished {
            return;
        }
        let Ok(len) = u32::try_from(self.packed.len() - 8) else { return };
        self.packed[4..8].copy_from_slice(&len.to_be_bytes());
        base64::engine::general_purpose::STANDARD.encode_string(&self.packed, out);
    }
}

/// Touches every slot of a new ring once, so that its pages are resident from the start rather
/// than faulted in the first time the writer gets there. The miss ring (about 200 kB at 1 kHz) is
/// written only on a miss: at a few misses a second it took tens of minutes to fill, and the
/// daemon's RSS crept up by as much.
fn prefault<T: Copy>(tx: &mut rtrb::Producer<T>, rx: &mut rtrb::Consumer<T>, fill: T) {
    while tx.push(fill).is_ok() {}
    while rx.pop().is_ok() {}
}

/// Starts the logger thread; returns the loop's sender and the thread handle (which returns
/// the whole-run percentiles of wake lateness and tick time when it ends).
pub fn start(
    info: StartInfo,
    ring_capacity: usize,
) -> std::io::Result<(LogSender, std::thread::JoinHandle<RunTotals>)> {
    let (mut sample_tx, mut sample_rx) = rtrb::RingBuffer::<TickSample>::new(ring_capacity);
    let (mut miss_tx, mut miss_rx) = rtrb::RingBuffer::<MissRecord>::new(ring_capacity / 4 + 16);
    let (mut solve_tx, mut solve_rx) = rtrb::RingBuffer::<SolveRecord>::new(256);
    prefault(&mut sample_tx, &mut sample_rx, TickSample::default());
    let no_miss = MissRecord {
        tick: 0,
        scheduled_ns: 0,
        woke_ns: 0,
        finished_ns: 0,
        deadline_ns: 0,
        compute_ns: 0,
        publish_ns: 0,
        skipped_periods: 0,
        status: SetpointStatus::Waiting,
        iterations: 0,
        branch: 0,
    };
    prefault(&mut miss_tx, &mut miss_rx, no_miss);
    let no_solve = SolveRecord { tick: 0, t_ns: 0, command_seq: 0, ticks: 0, superseded: false };
    prefault(&mut solve_tx, &mut solve_rx, no_solve);
    let shared = Arc::new(SharedStats::default());
    let sh = Arc::clone(&shared);
    let handle = std::thread::Builder::new().name("dujd-logger".into()).spawn(move || {
        let mut total_wake = new_histogram();
        let mut total_tick = new_histogram();
        let mut window_wake = new_histogram();
        let mut window_tick = new_histogram();
        let mut encoder = HistEncoder::new();
        let (mut hist_w, mut hist_t) = (String::with_capacity(4096), String::with_capacity(4096));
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
                let (pw, pt, window_ticks, wm) = if stopping {
                    encoder.encode(&total_wake, &mut hist_w);
                    encoder.encode(&total_tick, &mut hist_t);
                    (percentiles(&total_wake), percentiles(&total_tick), total_wake.len(), sh.misses.load(Ordering::Relaxed))
                } else {
                    encoder.encode(&window_wake, &mut hist_w);
                    encoder.encode(&window_tick, &mut hist_t);
                    (w, t, window_wake.len(), window_misses)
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

/// The deadline log file, unbuffered: nothing here holds data back, so there is nothing to
/// flush (`flush` is `File::flush`, a no-op), and nothing is flushed per line either. A reader
/// still sees whole records because of how they arrive: tracing-subscriber formats each record,
/// newline included, into one buffer and hands it over in a single `write_all` under the mutex,
/// which reaches the file, opened with `O_APPEND`, as one `write(2)` unless the write comes up
/// short (a full disk, a signal): only then can a reader see part of a line.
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

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::serialization::{Deserializer, V2DeflateSerializer};

    /// A window as a loaded machine gives it: most wake-ups within tens of µs, a tail to
    /// `tail_ns`.
    fn window(seed: u64, tail_ns: u64) -> Histogram<u64> {
        let mut h = new_histogram();
        let mut x = seed | 1;
        for i in 0..1000u64 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = if i % 100 == 0 { 1 + x % tail_ns } else { 20_000 + x % 80_000 };
            h.record(v).unwrap();
        }
        h
    }

    fn decode(text: &str) -> Histogram<u64> {
        let bytes = base64::engine::general_purpose::STANDARD.decode(text).unwrap();
        Deserializer::new().deserialize(&mut bytes.as_slice()).unwrap()
    }

    #[test]
    fn histograms_are_written_as_hdrhistogram_v2_deflate_and_read_back_unchanged() {
        let mut encoder = HistEncoder::new();
        let mut out = String::new();
        for h in [window(1, 5_000_000), window(2, 9_000_000_000), new_histogram()] {
            encoder.encode(&h, &mut out);
            let bytes = base64::engine::general_purpose::STANDARD.decode(&out).unwrap();
            assert_eq!(bytes[..4], V2_COMPRESSED_COOKIE.to_be_bytes(), "the V2 deflate cookie");
            let back = decode(&out);
            assert_eq!(back, h);
            // The same bytes as hdrhistogram's own serialiser would decode to.
            let mut theirs = Vec::new();
            V2DeflateSerializer::new().serialize(&h, &mut theirs).unwrap();
            let theirs: Histogram<u64> = Deserializer::new().deserialize(&mut theirs.as_slice()).unwrap();
            assert_eq!(back, theirs);
        }
    }

    #[test]
    fn the_histogram_encoder_reuses_its_buffers_once_created() {
        let mut encoder = HistEncoder::new();
        let mut out = String::with_capacity(16 * 1024);
        encoder.encode(&window(3, 1_000_000), &mut out);
        let capacities =
            |e: &HistEncoder, out: &String| (e.raw.capacity(), e.packed.capacity(), out.capacity());
        let before = capacities(&encoder, &out);
        for seed in 4..200 {
            // Tails up to the top of the range: the V2 buffer was sized for it in `new`.
            let tail = [1_000_000, 100_000_000, 9_999_000_000][seed as usize % 3];
            encoder.encode(&window(seed, tail), &mut out);
            assert_eq!(decode(&out).len(), 1000);
        }
        assert_eq!(capacities(&encoder, &out), before, "no buffer grew");
    }

    #[test]
    fn a_new_rings_slots_are_all_written_once_and_it_is_empty_again() {
        let (mut tx, mut rx) = rtrb::RingBuffer::<u64>::new(100);
        prefault(&mut tx, &mut rx, 7);
        assert_eq!((tx.slots(), rx.slots()), (100, 0));
        tx.push(1).unwrap();
        assert_eq!(rx.pop(), Ok(1));
    }
}
