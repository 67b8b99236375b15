//! Synthetic deadline logs for the `dujd review` tests, written the way the daemon writes them.
//!
//! A deterministic 1 kHz run: every tick gets a wake lateness and a tick time from a fixed
//! pseudo-random sequence, recorded into real per-window hdrhistograms (1 ns..60 s, 3 digits)
//! and written as the schema's records ([`DeadlineRecord`], [`encode_histogram`]), exactly like
//! the logger. Misses
//! are injected at chosen ticks with chosen phases. The generator keeps the ground truth (every
//! sample, every window, every miss) so tests can compute the expected numbers independently.
#![allow(dead_code)]

use dujd_review::schema::{
    encode_histogram, DeadlineRecord, LogLine, Miss, Percentiles, Start, Summary, Totals, SCHEMA,
};
use dujd_review::Timestamp;
use hdrhistogram::Histogram;

pub const PERIOD_NS: u64 = 1_000_000;
pub const DEADLINE_NS: u64 = 800_000;
pub const T0_MONO: u64 = 5_000_000_000;
/// 2026-12-13T10:00:00Z.
pub const T0_WALL: i64 = 1_797_156_000_000_000_000;

/// A miss to inject.
#[derive(Debug, Clone)]
pub struct MissSpec {
    pub tick: u64,
    pub wake: u64,
    pub compute: u64,
    pub publish: u64,
    pub skipped: u64,
    /// The ring was full: the daemon counts it but writes no record.
    pub lost: bool,
}

impl MissSpec {
    pub fn new(tick: u64, wake: u64, compute: u64, publish: u64) -> Self {
        Self { tick, wake, compute, publish, skipped: 0, lost: false }
    }
    pub fn skipping(mut self, n: u64) -> Self {
        self.skipped = n;
        self
    }
    pub fn lost(mut self) -> Self {
        self.lost = true;
        self
    }
    pub fn lateness(&self) -> i64 {
        (self.wake + self.compute + self.publish) as i64 - DEADLINE_NS as i64
    }
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub seconds: u64,
    /// Ticks after the last summary, before `final` (0: no tail).
    pub tail_ticks: u64,
    pub misses: Vec<MissSpec>,
    pub histograms: bool,
    pub final_record: bool,
    pub manipulator: String,
    pub seed: u64,
    /// Wall clock and monotonic clock at the start.
    pub t0_wall: i64,
    pub t0_mono: u64,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            seconds: 10,
            tail_ticks: 400,
            misses: Vec::new(),
            histograms: true,
            final_record: true,
            manipulator: "puma560".into(),
            seed: 0x9e37_79b9_7f4a_7c15,
            t0_wall: T0_WALL,
            t0_mono: T0_MONO,
        }
    }
}

/// Ground truth of one summary window.
#[derive(Debug, Clone, Default)]
pub struct WindowTruth {
    /// Wall-clock end (monotonic-derived), unix ns.
    pub end_wall: i64,
    pub wake: Vec<u64>,
    pub tick: Vec<u64>,
    pub misses: u64,
}

/// A generated log and its truth.
#[derive(Debug, Clone)]
pub struct Generated {
    pub lines: Vec<String>,
    pub windows: Vec<WindowTruth>,
    /// The tail after the last summary.
    pub tail: WindowTruth,
    /// Written (not lost) misses with their instant (unix ns).
    pub misses: Vec<(MissSpec, i64)>,
    pub total_ticks: u64,
    pub total_misses: u64,
    pub records_lost: u64,
    pub periods_skipped: u64,
}

impl Generated {
    pub fn all_wake(&self) -> Vec<u64> {
        self.windows.iter().chain([&self.tail]).flat_map(|w| w.wake.iter().copied()).collect()
    }
    pub fn all_tick(&self) -> Vec<u64> {
        self.windows.iter().chain([&self.tail]).flat_map(|w| w.tick.iter().copied()).collect()
    }
    /// The running totals so far, with `rejected` commands.
    fn totals(&self, rejected: u64) -> Totals {
        Totals {
            ticks: self.total_ticks,
            misses: self.total_misses,
            skipped_periods: self.periods_skipped,
            records_lost: self.records_lost,
            rejected,
            ..Totals::default()
        }
    }

    pub fn text(&self) -> String {
        let mut s = self.lines.join("\n");
        s.push('\n');
        s
    }
}

pub fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).unwrap()
}

pub fn hist_of(values: &[u64]) -> Histogram<u64> {
    let mut h = hist();
    for &v in values {
        h.record(v).unwrap();
    }
    h
}

pub fn b64(h: &Histogram<u64>) -> String {
    encode_histogram(h)
}

pub fn pct(h: &Histogram<u64>) -> Percentiles {
    Percentiles::of(h)
}

pub fn stamp(unix_ns: i64) -> String {
    Timestamp::from_unix_ns(unix_ns).to_string()
}

/// One log line: `record` stamped at `unix_ns`.
pub fn line(record: DeadlineRecord, unix_ns: i64) -> String {
    LogLine { timestamp: Timestamp::from_unix_ns(unix_ns), record }.to_json()
}

impl RunSpec {
    /// The wall-clock instant (unix ns) of monotonic instant `mono` in this run.
    pub fn wall_of(&self, mono: u64) -> i64 {
        self.t0_wall + (mono - self.t0_mono) as i64
    }

    /// The line of an event record at monotonic `mono`, stamped as the logger would (a little
    /// after the instant).
    pub fn event_line(&self, record: DeadlineRecord) -> String {
        let at = self.wall_of(record.t_ns()) + 3_000_000;
        line(record, at)
    }
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

fn summary(
    t_ns: u64,
    totals: Totals,
    window: (u64, u64),
    wh: &Histogram<u64>,
    th: &Histogram<u64>,
    histograms: bool,
) -> Summary {
    Summary {
        t_ns,
        totals,
        window_ticks: window.0,
        window_misses: window.1,
        wake_lateness_ns: pct(wh),
        tick_ns: pct(th),
        wake_hist: if histograms { b64(wh) } else { String::new() },
        tick_hist: if histograms { b64(th) } else { String::new() },
    }
}

/// Generates one run.
pub fn generate(spec: &RunSpec) -> Generated {
    let wall_of = |mono: u64| spec.wall_of(mono);
    let mut rng = Rng(spec.seed | 1);
    let start = Start {
        schema: SCHEMA,
        manipulator: spec.manipulator.clone(),
        config: "/etc/dujd/puma560.toml".into(),
        rate_hz: 1000.0,
        period_ns: PERIOD_NS,
        deadline_ns: DEADLINE_NS,
        summary_interval_ns: 1_000_000_000,
        cpu: 3,
        priority: 80,
        requested_cpu: 3,
        requested_priority: 80,
        pid: 4242,
        t_ns: spec.t0_mono,
    };
    let mut lines = vec![line(DeadlineRecord::Start(start), spec.t0_wall)];
    let mut g = Generated {
        lines: Vec::new(),
        windows: Vec::new(),
        tail: WindowTruth::default(),
        misses: Vec::new(),
        total_ticks: 0,
        total_misses: 0,
        records_lost: 0,
        periods_skipped: 0,
    };
    let ticks_total = spec.seconds * 1000 + spec.tail_ticks;
    let mut skip_until = 0_u64;
    let (mut run_wake, mut run_tick) = (hist(), hist());
    let mut cur = WindowTruth::default();
    let (mut wh, mut th) = (hist(), hist());
    for i in 0..ticks_total {
        if i > 0 && i % 1000 == 0 {
            // The summary of the second that just ended.
            let t_ns = spec.t0_mono + i * PERIOD_NS + 100_000;
            cur.end_wall = wall_of(t_ns);
            let totals = g.totals(i / 1000);
            let window = (cur.wake.len() as u64, cur.misses);
            let s = summary(t_ns, totals, window, &wh, &th, spec.histograms);
            lines.push(line(DeadlineRecord::Summary(s), cur.end_wall + 30_000));
            g.windows.push(std::mem::take(&mut cur));
            wh = hist();
            th = hist();
        }
        if i < skip_until {
            continue;
        }
        let scheduled = spec.t0_mono + i * PERIOD_NS;
        let (wake, compute, publish, miss) = match spec.misses.iter().find(|m| m.tick == i) {
            Some(m) => (m.wake, m.compute, m.publish, Some(m.clone())),
            None => {
                let r = rng.next();
                let wake = if r % 500 == 0 { 100_000 + r % 200_000 } else { 2_000 + r % 40_000 };
                (wake, 150_000 + (r >> 20) % 150_000, 5_000 + (r >> 40) % 10_000, None)
            }
        };
        let tick_ns = compute + publish;
        g.total_ticks += 1;
        cur.wake.push(wake);
        cur.tick.push(tick_ns);
        wh.record(wake).unwrap();
        th.record(tick_ns).unwrap();
        run_wake.record(wake).unwrap();
        run_tick.record(tick_ns).unwrap();
        if let Some(m) = miss {
            assert!(m.lateness() > 0, "a miss must be late");
            g.total_misses += 1;
            cur.misses += 1;
            g.periods_skipped += m.skipped;
            skip_until = i + 1 + m.skipped;
            if m.lost {
                g.records_lost += 1;
                continue;
            }
            let woke = scheduled + wake;
            let finished = woke + compute + publish;
            let deadline = scheduled + DEADLINE_NS;
            let rec = Miss {
                status: "tracking".into(),
                iterations: 3 + (i % 4) as u32,
                branch: (i % 8) as u32,
                ..Miss::new(i, scheduled, woke, finished, deadline, compute, publish, m.skipped)
            };
            assert_eq!(rec.lateness_ns, m.lateness());
            lines.push(line(DeadlineRecord::Miss(rec), wall_of(finished) + 2_000_000));
            g.misses.push((m, wall_of(scheduled)));
        }
    }
    g.tail = cur;
    if spec.final_record {
        let t_ns = spec.t0_mono + ticks_total * PERIOD_NS + 200_000;
        let window = (g.total_ticks, g.total_misses);
        let s = summary(t_ns, g.totals(spec.seconds), window, &run_wake, &run_tick, spec.histograms);
        lines.push(line(DeadlineRecord::Final(s), wall_of(t_ns) + 30_000));
    }
    g.lines = lines;
    g
}

/// A fresh directory under the system temp dir for one test.
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("dujd-review-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write as _;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// Runs the review on `files`, returning the summary and the text written.
pub fn review_files(opts: dujd_review::ReviewOptions) -> (dujd_review::ReviewSummary, String) {
    let mut out = Vec::new();
    let s = dujd_review::review(&opts, &mut out).unwrap();
    (s, String::from_utf8(out).unwrap())
}

/// The expected p50/p90/p99/p99.9/max: one histogram of all the samples (the same bucketing
/// the daemon uses), checked against the raw samples to hdr precision.
pub fn expected_percentiles(values: &[u64]) -> Percentiles {
    let h = hist_of(values);
    let mut sorted = values.to_vec();
    sorted.sort_unstable();
    let p = Percentiles::of(&h);
    for (q, v) in [(0.5, p.p50), (0.9, p.p90), (0.99, p.p99), (0.999, p.p999), (1.0, p.max)] {
        let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
        let exact = sorted[rank] as f64;
        assert!((v as f64 - exact).abs() <= exact * 0.001 + 1.0, "q{q}: hdr {v} vs exact {exact}");
    }
    p
}

/// A run with one record of every event kind, and summaries whose totals count them (and a few
/// the rate limit suppressed).
pub fn run_with_events() -> (RunSpec, Vec<String>) {
    use dujd_review::schema::{Drive, Episode, PortError, Rejected, Restart, Unreachable};
    let spec = RunSpec::default();
    let g = generate(&spec);
    let at = |tick: u64| T0_MONO + tick * PERIOD_NS;
    let episode = |start: u64, end: u64, min_abs_det_j| Episode {
        start_tick: start,
        start_ns: at(start),
        end_tick: end,
        end_ns: at(end),
        ticks: end - start + 1,
        open: false,
        min_abs_det_j,
    };
    let events = [
        DeadlineRecord::Restart(Restart { t_ns: at(0) + 1, dead_nodes_removed: 1, dead_nodes_failed: 0 }),
        DeadlineRecord::Rejected(Rejected {
            tick: 1_200,
            t_ns: at(1_200),
            command_seq: 1_190,
            reason: "non-finite position".into(),
        }),
        DeadlineRecord::Unreachable(Unreachable {
            tick: 2_300,
            t_ns: at(2_300),
            command_seq: 2_290,
            closest_cpe_m: Some(4.4),
        }),
        DeadlineRecord::Damped(episode(3_000, 4_200, Some(2.5e-4))),
        DeadlineRecord::Stale(episode(6_000, 6_700, None)),
        DeadlineRecord::PortError(PortError {
            tick: 8_000,
            t_ns: at(8_000),
            port: "setpoint".into(),
            operation: "send".into(),
            total: 1,
        }),
        DeadlineRecord::Drive(Drive {
            tick: 8_500,
            t_ns: at(8_500),
            what: "state-stale".into(),
            detail: "controlled stop".into(),
        }),
    ];
    let mut lines = Vec::new();
    for l in &g.lines {
        let mut line = LogLine::parse(l.as_bytes()).unwrap();
        if let DeadlineRecord::Summary(s) | DeadlineRecord::Final(s) = &mut line.record {
            let t = &mut s.totals;
            let past = |tick: u64| u64::from(s.t_ns > at(tick));
            t.unreachable = past(2_300);
            t.damped_ticks = past(4_200) * 1_201;
            t.stale_ticks = past(6_700) * 701;
            t.port_errors = past(8_000);
            t.suppressed.rejected = past(1_200) * 7;
        }
        lines.push(line.to_json());
    }
    lines.extend(events.into_iter().map(|e| spec.event_line(e)));
    (spec, lines)
}
