//! The review's result as data: what `--json` prints and what the text and SVG are drawn from.
//!
//! Every duration is in nanoseconds and every instant an RFC 3339 string, so the JSON can be
//! compared across shifts by a script without knowing how the text humanises them.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use crate::input::{FileReport, LineRef};
use crate::schema::{DeadlineRecord, EventCounts, Miss, Percentiles, SolveOutcome, Start, Totals};
use crate::time::Timestamp;

/// The whole review.
#[derive(Debug, Clone, Serialize)]
pub struct ReviewSummary {
    /// Every file given, in the order they were merged (by first timestamp).
    pub files: Vec<FileReport>,
    /// Daemon runs found (one per `start` record, or per restart of the counters).
    pub runs: Vec<RunReport>,
    /// Time offsets (`--since 90s`) count from here: the first run's `start`, or the first record.
    pub origin: Timestamp,
    /// The selection's lower bound, if `--since` was given.
    pub since: Option<Timestamp>,
    /// The selection's upper bound, if `--until` was given.
    pub until: Option<Timestamp>,
    /// First selected record.
    pub first: Timestamp,
    /// Last selected record.
    pub last: Timestamp,
    /// `last - first`, ns.
    pub span_ns: u64,
    /// Ticks, misses and the other counters.
    pub counts: Counts,
    /// Misses by their dominant phase.
    pub causes: Causes,
    /// Full solves that did not fit in one tick's budget.
    pub solver: SolverReport,
    /// Unreachable and rejected commands, damped and stale episodes, port errors, restarts.
    pub events: Events,
    /// Wake-lateness and tick-time percentiles over the selection.
    pub latency: Latency,
    /// The worst misses by lateness, worst first.
    pub worst: Vec<MissReport>,
    /// Misses clustered in time.
    pub bursts: Bursts,
    /// Lines that could not be used.
    pub problems: Problems,
    /// Where the SVG was written, if requested.
    pub svg: Option<PathBuf>,
}

/// One daemon run.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// Its `start` record, if it was in the logs.
    pub start: Option<Start>,
    /// First record of the run.
    pub first: Timestamp,
    /// Last record of the run.
    pub last: Timestamp,
    /// A `final` record was written (the daemon stopped on SIGINT/SIGTERM).
    pub clean_stop: bool,
}

/// Counters over the selection (differences of the summaries' running totals).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Counts {
    /// Summary windows selected (window end within the selection).
    pub windows: u64,
    /// Ticks in the selected windows; `None` without any summary.
    pub ticks: Option<u64>,
    /// Misses counted by the daemon in those windows (including records lost), or the miss
    /// records if there is no summary.
    pub misses: u64,
    /// Miss records in the selection.
    pub miss_records: u64,
    /// `misses / ticks` in %.
    pub miss_rate_percent: Option<f64>,
    /// `misses / ticks` per million ticks.
    pub misses_per_million: Option<f64>,
    /// Every counter of the summaries, summed over the selected windows (rejected,
    /// unreachable, stale and damped ticks, port errors, records lost, …).
    pub totals: Totals,
}

impl Counts {
    /// Adds one window's differences.
    pub(crate) fn add(&mut self, d: &Totals) {
        *self.ticks.get_or_insert(0) += d.ticks;
        self.misses += d.misses;
        self.totals = self.totals.plus(d);
    }
}

/// Full solves over the selection: the summaries' counters (differences of running totals)
/// and the `slow-solve` records.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SolverReport {
    /// Full solves begun (the tracked branch failed or there was none).
    pub full_solves: u64,
    /// Ticks that ended with the full solve unfinished because its budget ran out: each was a
    /// controlled-stop tick with status `solving`.
    pub overrun_ticks: u64,
    /// Full solves that completed in more than one tick.
    pub multi_tick_solves: u64,
    /// Full solves abandoned unfinished for a newer pose.
    pub superseded_solves: u64,
    /// The most ticks one full solve took (records and summaries), if known.
    pub longest_ticks: Option<u64>,
    /// `slow-solve` records in the selection.
    pub records: u64,
    /// `slow-solve` records the daemon did not write (rate limit).
    pub records_suppressed: u64,
    /// The slowest of them (most ticks first, at most `worst`).
    pub slowest: Vec<SlowSolveReport>,
}

/// The event records of the selection, by kind.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Events {
    /// `restart`: stale resources of crashed peers removed at start-up.
    pub restarts: EventList,
    /// `unreachable` commands.
    pub unreachable: EventList,
    /// `rejected` commands.
    pub rejected: EventList,
    /// `damped` episodes.
    pub damped: EventList,
    /// `stale` episodes.
    pub stale: EventList,
    /// `port-error`s.
    pub port_errors: EventList,
    /// `drive` events: joint states rejected, drive faults, branch changes refused.
    pub drive: EventList,
}

impl Events {
    /// The list an event record belongs to (`None` for misses, slow solves and summaries).
    fn list_mut(&mut self, r: &DeadlineRecord) -> Option<&mut EventList> {
        Some(match r {
            DeadlineRecord::Restart(_) => &mut self.restarts,
            DeadlineRecord::Unreachable(_) => &mut self.unreachable,
            DeadlineRecord::Rejected(_) => &mut self.rejected,
            DeadlineRecord::Damped(_) => &mut self.damped,
            DeadlineRecord::Stale(_) => &mut self.stale,
            DeadlineRecord::PortError(_) => &mut self.port_errors,
            DeadlineRecord::Drive(_) => &mut self.drive,
            _ => return None,
        })
    }

    /// Every list with its heading, in report order.
    pub fn lists(&self) -> [(&'static str, &EventList); 7] {
        [
            ("restarts", &self.restarts),
            ("unreachable commands", &self.unreachable),
            ("rejected commands", &self.rejected),
            ("damped episodes", &self.damped),
            ("stale episodes", &self.stale),
            ("port errors", &self.port_errors),
            ("drive events", &self.drive),
        ]
    }

    pub(crate) fn push(&mut self, e: EventReport) {
        if let Some(list) = self.list_mut(&e.record) {
            list.records += 1;
            list.listed.push(e);
        }
    }

    pub(crate) fn add_suppressed(&mut self, n: &EventCounts) {
        self.unreachable.suppressed += n.unreachable;
        self.rejected.suppressed += n.rejected;
        self.damped.suppressed += n.damped;
        self.stale.suppressed += n.stale;
        self.port_errors.suppressed += n.port_error;
        self.drive.suppressed += n.drive + n.drive_fault;
    }

    /// Keeps the first `n` of each list (time order).
    pub(crate) fn truncate(&mut self, n: usize) {
        for list in [
            &mut self.restarts,
            &mut self.unreachable,
            &mut self.rejected,
            &mut self.damped,
            &mut self.stale,
            &mut self.port_errors,
            &mut self.drive,
        ] {
            list.listed.sort_by_key(|e| e.at);
            list.listed.truncate(n);
        }
    }
}

/// The records of one kind.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EventList {
    /// Records of this kind in the selection.
    pub records: u64,
    /// Records of this kind the daemon did not write (rate limit), by the selected summaries.
    pub suppressed: u64,
    /// The first of them (at most `worst`), in time order.
    pub listed: Vec<EventReport>,
}

/// One event record.
#[derive(Debug, Clone, Serialize)]
pub struct EventReport {
    /// When it happened (an episode: its first tick).
    pub at: Timestamp,
    /// `at - origin`, ns.
    pub since_origin_ns: i64,
    /// An episode's last tick.
    pub until: Option<Timestamp>,
    /// Index into `files`.
    pub file: usize,
    /// 1-based line number.
    pub line: u64,
    /// The record as logged (its `event` tag included).
    pub record: DeadlineRecord,
}

/// One `slow-solve` record.
#[derive(Debug, Clone, Serialize)]
pub struct SlowSolveReport {
    /// When it completed or was abandoned.
    pub at: Timestamp,
    /// `at - origin`, ns.
    pub since_origin_ns: i64,
    /// Tick number.
    pub tick: u64,
    /// Seq of the command whose pose it solved.
    pub command_seq: u64,
    /// Ticks it ran.
    pub ticks: u64,
    /// `done` or `superseded`.
    pub outcome: SolveOutcome,
    /// Index into `files`.
    pub file: usize,
    /// 1-based line number.
    pub line: u64,
}

/// The phase that dominated a miss: the largest of wake lateness, receive (from the wake to the
/// start of compute: the command and joint-state reads), compute and publish time; but a
/// compute or publish phase during which the thread ran for less than half of the time
/// (the record's `cpu_ns`) is the machine's, not the daemon's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cause {
    /// Woke up late (scheduling, interrupts, a noisy neighbour on the core).
    LateWakeUp,
    /// Reading the commands and the joint state took long.
    LongReceive,
    /// The solver took long.
    LongCompute,
    /// Publishing the setpoint took long.
    LongPublish,
    /// Compute and publish took long, but the thread ran for less than half of that time: it
    /// was preempted, or the host stole its virtual CPU.
    NotRunning,
}

impl Cause {
    /// The label used in the report.
    pub fn label(self) -> &'static str {
        match self {
            Self::LateWakeUp => "late wake-up",
            Self::LongReceive => "long receive",
            Self::LongCompute => "long compute",
            Self::LongPublish => "long publish",
            Self::NotRunning => "not running",
        }
    }
}

/// Misses of one cause.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CauseCount {
    /// Miss records of this cause.
    pub misses: u64,
    /// The largest lateness among them, ns.
    pub worst_lateness_ns: Option<i64>,
    /// The misses by the tick's setpoint status (`tracking`, `solving`, ...): a long compute on
    /// a `tracking` tick, whose work is bounded and a few µs, is time the machine took.
    pub by_status: BTreeMap<String, u64>,
}

/// Miss records by cause.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Causes {
    /// Wake lateness dominant.
    pub late_wake_up: CauseCount,
    /// Receive dominant (the wake to the start of compute).
    pub long_receive: CauseCount,
    /// Compute dominant.
    pub long_compute: CauseCount,
    /// Publish dominant.
    pub long_publish: CauseCount,
    /// Compute or publish dominant, but the thread ran less than half of it.
    pub not_running: CauseCount,
    /// Misses after which periods were skipped.
    pub misses_with_skips: u64,
    /// Periods skipped after those misses, by the records.
    pub periods_skipped: u64,
}

/// Latency percentiles over the selection.
#[derive(Debug, Clone, Serialize)]
pub struct Latency {
    /// Wake-up lateness (woke - scheduled).
    pub wake_lateness: Option<Percentiles>,
    /// Tick time.
    pub tick_time: Option<Percentiles>,
    /// Samples (ticks) in the merged histograms.
    pub samples: u64,
    /// All contributing windows had exact histograms.
    pub exact: bool,
    /// Windows whose percentiles were used because their histogram was absent or undecodable.
    pub approximate_windows: u64,
}

/// One miss in the worst-N table: its record and what the review adds.
#[derive(Debug, Clone, Serialize)]
pub struct MissReport {
    /// When it happened (from the run's monotonic clock where the `start` record allows).
    pub at: Timestamp,
    /// `at - origin`, ns.
    pub since_origin_ns: i64,
    /// The record as logged (its keys at the top level of this object).
    #[serde(flatten)]
    pub miss: Miss,
    /// Dominant phase.
    pub cause: Cause,
    /// Index into `files`.
    pub file: usize,
    /// 1-based line number.
    pub line: u64,
}

/// Misses clustered in time.
#[derive(Debug, Clone, Serialize)]
pub struct Bursts {
    /// Misses whose scheduled times are at most this far apart belong to one burst, ns.
    pub gap_ns: u64,
    /// Bursts of at least two misses.
    pub count: u64,
    /// Misses in those bursts.
    pub misses: u64,
    /// The largest bursts (at most `worst`), in time order.
    pub listed: Vec<Burst>,
}

/// One burst.
#[derive(Debug, Clone, Serialize)]
pub struct Burst {
    /// Its first miss.
    pub start: Timestamp,
    /// `start - origin`, ns.
    pub since_origin_ns: i64,
    /// First scheduled to last finished, ns.
    pub duration_ns: u64,
    /// Misses in it.
    pub misses: u64,
    /// Its largest lateness, ns.
    pub worst_lateness_ns: i64,
}

/// Unusable lines.
#[derive(Debug, Clone, Serialize)]
pub struct Problems {
    /// Lines that were not a usable record (bad JSON, missing keys, wrong types).
    pub corrupt_lines: u64,
    /// The first few of them.
    pub corrupt: Vec<LineRef>,
    /// Last lines cut short (a log still being written).
    pub truncated_lines: u64,
    /// The first few of them.
    pub truncated: Vec<LineRef>,
    /// Selected summaries whose histogram did not decode.
    pub bad_histograms: u64,
    /// The first few of them.
    pub bad_histogram_lines: Vec<LineRef>,
}
