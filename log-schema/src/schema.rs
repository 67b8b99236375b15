//! The deadline log's schema: the one definition of what `dujd run` writes and `dujd review`
//! reads.
//!
//! A deadline log is JSON lines. Every line is a [`LogLine`]: the wall-clock `timestamp` at which
//! the logger wrote it and one [`DeadlineRecord`], internally tagged by `event`:
//!
//! ```text
//! {"timestamp":"2026-12-13T10:00:01.500000Z","event":"miss","tick":1500,"scheduled_ns":…}
//! ```
//!
//! The daemon's logger thread builds these values from the plain-data events the loop hands it
//! and serialises them with serde_json; the review deserialises them with the same derive. A
//! line that does not deserialise is diagnosed by [`LogLine::parse`] down to the key that is
//! missing or mistyped ([`Corruption`]), so a damaged log is reported line by line.
//!
//! # Versions
//!
//! [`Start::schema`] is [`SCHEMA`] (2). Schema 1 was the tracing-field format (`kind` instead of
//! `event`, percentiles as JSON inside strings); its lines are recognised and reported as
//! [`Corruption::OldSchema`], not read. Unknown keys are ignored, so a newer daemon may add keys
//! without breaking an older review; a new `event` is reported as [`Corruption::UnknownEvent`].
//! Keys added to an existing record within schema 2 are `#[serde(default)]`, so a log written
//! before them still reads, with them zero: [`EventCounts::drive`], and [`Totals`]' `drive`,
//! `path`, `teleop` and `remote` blocks and `recorded_ticks_lost` (every counter of the loop now
//! reaches the log's totals).
//!
//! Every `*_ns` instant is `CLOCK_MONOTONIC` of the daemon's host (the `start` record's `t_ns`
//! ties it to the wall clock); durations are nanoseconds. Counters in [`Totals`] are running
//! totals since the run started.

use hdrhistogram::Histogram;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use messages::TeleopCounters;

use crate::time::Timestamp;

pub use crate::hist::encode_histogram;

/// The schema version this crate writes and reads ([`Start::schema`]).
pub const SCHEMA: u32 = 2;

/// One line of the deadline log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogLine {
    /// When the logger wrote the line (UTC wall clock, for people and for ordering files).
    pub timestamp: Timestamp,
    /// What the line records.
    #[serde(flatten)]
    pub record: DeadlineRecord,
}

/// Everything the deadline log records, tagged by `event` (kebab-case).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum DeadlineRecord {
    /// The run started (the first line of every run).
    Start(Start),
    /// The run found stale iceoryx2 resources of dead nodes at start-up and removed them: a
    /// daemon or controller had crashed before (typically this is a restart after a crash).
    Restart(Restart),
    /// A tick finished after its deadline (every miss is written).
    Miss(Miss),
    /// A full solve took more than one tick, or was abandoned for a newer pose.
    SlowSolve(SlowSolve),
    /// A command no branch could reach.
    Unreachable(Unreachable),
    /// A command rejected as malformed.
    Rejected(Rejected),
    /// An episode of damped setpoints (near a singularity).
    Damped(Episode),
    /// An episode of holding because the newest command was stale.
    Stale(Episode),
    /// A per-tick port operation failed.
    PortError(PortError),
    /// The drive's side: a joint state rejected, a drive fault (stale state, following error),
    /// or a pose that needed a branch change the command did not allow.
    Drive(Drive),
    /// The counters and latency of the last summary interval.
    Summary(Summary),
    /// The same for the whole run, at a clean stop (SIGINT/SIGTERM, `--duration`).
    Final(Summary),
}

impl DeadlineRecord {
    /// The `event` tag.
    pub fn event(&self) -> &'static str {
        match self {
            Self::Start(_) => "start",
            Self::Restart(_) => "restart",
            Self::Miss(_) => "miss",
            Self::SlowSolve(_) => "slow-solve",
            Self::Unreachable(_) => "unreachable",
            Self::Rejected(_) => "rejected",
            Self::Damped(_) => "damped",
            Self::Stale(_) => "stale",
            Self::PortError(_) => "port-error",
            Self::Drive(_) => "drive",
            Self::Summary(_) => "summary",
            Self::Final(_) => "final",
        }
    }

    /// The monotonic instant the record is about (an episode's start), ns.
    pub fn t_ns(&self) -> u64 {
        match self {
            Self::Start(r) => r.t_ns,
            Self::Restart(r) => r.t_ns,
            Self::Miss(r) => r.scheduled_ns,
            Self::SlowSolve(r) => r.t_ns,
            Self::Unreachable(r) => r.t_ns,
            Self::Rejected(r) => r.t_ns,
            Self::Damped(r) | Self::Stale(r) => r.start_ns,
            Self::PortError(r) => r.t_ns,
            Self::Drive(r) => r.t_ns,
            Self::Summary(r) | Self::Final(r) => r.t_ns,
        }
    }
}

/// `start`: what ran, and where its monotonic clock stood.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Start {
    /// The log schema ([`SCHEMA`]).
    pub schema: u32,
    /// Manipulator name from the config.
    pub manipulator: String,
    /// Path of the config file.
    pub config: String,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Period, ns.
    pub period_ns: u64,
    /// Relative deadline, ns.
    pub deadline_ns: u64,
    /// Summary interval, ns.
    pub summary_interval_ns: u64,
    /// The CPU the loop thread was pinned to, -1 if none (what was granted).
    pub cpu: i64,
    /// The SCHED_FIFO priority granted, 0 if not FIFO.
    pub priority: i64,
    /// `loop.cpu` as configured, -1 if none.
    pub requested_cpu: i64,
    /// `loop.priority` as configured, 0 if none.
    pub requested_priority: i64,
    /// Process id.
    pub pid: u32,
    /// CLOCK_MONOTONIC at start, ns: the time base of every `*_ns` instant of the run.
    pub t_ns: u64,
}

/// `restart`: stale resources of dead iceoryx2 nodes removed at start-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Restart {
    /// When the ports were opened, ns.
    pub t_ns: u64,
    /// Dead nodes whose resources were removed.
    pub dead_nodes_removed: u64,
    /// Dead nodes whose resources could not be removed (see the journal).
    pub dead_nodes_failed: u64,
}

/// `miss`: one tick that finished after its deadline.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Miss {
    /// Tick index.
    pub tick: u64,
    /// When the tick was due, ns.
    pub scheduled_ns: u64,
    /// When the loop thread woke, ns.
    pub woke_ns: u64,
    /// When the tick was done, ns.
    pub finished_ns: u64,
    /// The absolute deadline: `scheduled_ns` + the relative deadline, ns.
    pub deadline_ns: u64,
    /// `finished_ns - deadline_ns`, ns.
    pub lateness_ns: i64,
    /// `woke_ns - scheduled_ns`, ns.
    pub wake_lateness_ns: u64,
    /// The controller's share, ns.
    pub compute_ns: u64,
    /// The publishing share (setpoint, status), ns.
    pub publish_ns: u64,
    /// CPU time the loop thread ran from the start of compute to the end of the tick, ns
    /// (`CLOCK_THREAD_CPUTIME_ID`; absent when not measured). Far below `compute_ns +
    /// publish_ns`, the thread did not run for most of that time: preempted, or its virtual CPU
    /// stolen by the host.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_ns: Option<u64>,
    /// Whole periods the pacer skips because of this overrun.
    pub skipped_periods: u64,
    /// The tick's setpoint status (`tracking`, `damped`, `holding-stale`, …).
    pub status: String,
    /// Solver iterations.
    pub iterations: u32,
    /// IK branch (1-based; 0 = none).
    pub branch: u32,
}

impl Miss {
    /// A miss from the tick's instants (the derived keys computed here, once).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        tick: u64,
        scheduled_ns: u64,
        woke_ns: u64,
        finished_ns: u64,
        deadline_ns: u64,
        compute_ns: u64,
        publish_ns: u64,
        skipped_periods: u64,
    ) -> Self {
        let lateness = i128::from(finished_ns) - i128::from(deadline_ns);
        Self {
            tick,
            scheduled_ns,
            woke_ns,
            finished_ns,
            deadline_ns,
            lateness_ns: i64::try_from(lateness).unwrap_or(i64::MAX),
            wake_lateness_ns: woke_ns.saturating_sub(scheduled_ns),
            compute_ns,
            publish_ns,
            cpu_ns: None,
            skipped_periods,
            status: String::new(),
            iterations: 0,
            branch: 0,
        }
    }
}

/// How a full solve spread over several ticks ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolveOutcome {
    /// It completed.
    Done,
    /// It was abandoned unfinished for a command with another pose.
    Superseded,
}

impl SolveOutcome {
    /// `done` or `superseded`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Done => "done",
            Self::Superseded => "superseded",
        }
    }
}

/// `slow-solve`: a full solve over several ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SlowSolve {
    /// The tick at which it completed or was abandoned.
    pub tick: u64,
    /// When that tick woke, ns.
    pub t_ns: u64,
    /// Seq of the command whose pose it solved (the one that began it).
    pub command_seq: u64,
    /// Ticks it ran.
    pub ticks: u32,
    /// Completed or abandoned.
    pub outcome: SolveOutcome,
}

/// `unreachable`: a command whose pose no branch reaches (counted once per command).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Unreachable {
    /// The tick that found it unreachable.
    pub tick: u64,
    /// When that tick woke, ns.
    pub t_ns: u64,
    /// The command's seq.
    pub command_seq: u64,
    /// Cartesian position error of the closest (unconverged) solution, m; `None` if the solver
    /// produced none.
    pub closest_cpe_m: Option<f64>,
}

/// `rejected`: a command rejected as malformed (the arm stops under control until a good one
/// arrives).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejected {
    /// The tick that received it.
    pub tick: u64,
    /// When that tick woke, ns.
    pub t_ns: u64,
    /// The command's seq.
    pub command_seq: u64,
    /// Why: `non-finite position`, `non-finite quaternion`, `quaternion norm not 1 within
    /// tolerance`, `unknown flag bits`.
    pub reason: String,
}

/// `damped` / `stale`: an episode of consecutive ticks with that status (damped episodes less
/// than a short gap apart are one), written when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Its first tick.
    pub start_tick: u64,
    /// When its first tick woke, ns.
    pub start_ns: u64,
    /// Its last tick.
    pub end_tick: u64,
    /// When its last tick woke, ns.
    pub end_ns: u64,
    /// Ticks with the status in it.
    pub ticks: u64,
    /// The run stopped during the episode (its end is the last tick of the run).
    pub open: bool,
    /// Damped episodes: the smallest `|det J|` of a setpoint in it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_abs_det_j: Option<f64>,
}

impl Episode {
    /// `end_ns - start_ns`, ns.
    pub fn duration_ns(&self) -> u64 {
        self.end_ns.saturating_sub(self.start_ns)
    }
}

/// `port-error`: a per-tick iceoryx2 port operation failed (the tick went on).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PortError {
    /// The tick.
    pub tick: u64,
    /// When it woke, ns.
    pub t_ns: u64,
    /// `command` or `state` (the subscribers), `setpoint` or `status` (the publishers).
    pub port: String,
    /// `receive`, `loan` or `send`.
    pub operation: String,
    /// Port errors of the run so far, this one included.
    pub total: u64,
}

/// `drive`: something about the arm's side of the loop (rate-limited like the other events).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Drive {
    /// The tick.
    pub tick: u64,
    /// When it woke, ns.
    pub t_ns: u64,
    /// `state-rejected` (a joint state was not used), `state-stale`, `following-error` (faults:
    /// a controlled stop follows), or `branch-change-needed`.
    pub what: String,
    /// Details: the rejection's reason, or the command's seq.
    pub detail: String,
}

/// p50/p90/p99/p99.9/max of a latency distribution, ns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median, ns.
    pub p50: u64,
    /// 90th percentile, ns.
    pub p90: u64,
    /// 99th percentile, ns.
    pub p99: u64,
    /// 99.9th percentile, ns.
    pub p999: u64,
    /// Largest value, ns.
    pub max: u64,
}

impl Percentiles {
    /// The percentiles of `h`; all zero when it is empty.
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
        }
    }
}

/// `summary` / `final`: a window's (or, for `final`, the whole run's) latency, and the running
/// totals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// When the window closed, ns.
    pub t_ns: u64,
    /// Running totals since the start.
    pub totals: Totals,
    /// Ticks in the window (`final`: in the run).
    pub window_ticks: u64,
    /// Misses in the window (`final`: in the run).
    pub window_misses: u64,
    /// Wake lateness (woke − scheduled) over the window, ns.
    pub wake_lateness_ns: Percentiles,
    /// Tick time (wake → publish done) over the window, ns.
    pub tick_ns: Percentiles,
    /// The window's wake-lateness hdrhistogram ([`encode_histogram`]); empty if it could not be
    /// encoded.
    pub wake_hist: String,
    /// The same for tick time.
    pub tick_hist: String,
}

/// Running totals since the run started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Totals {
    /// Ticks run.
    pub ticks: u64,
    /// Deadline misses (including those whose record was lost).
    pub misses: u64,
    /// Periods skipped after overruns.
    pub skipped_periods: u64,
    /// Records the loop dropped because its ring to the logger was full.
    pub records_lost: u64,
    /// Lines the logger could not write to the log file.
    pub log_write_errors: u64,
    /// Commands rejected as malformed.
    pub rejected: u64,
    /// Commands no branch could reach.
    pub unreachable: u64,
    /// Ticks held because the command was stale.
    pub stale_ticks: u64,
    /// Ticks whose setpoint was damped.
    pub damped_ticks: u64,
    /// Failed per-tick port operations.
    pub port_errors: u64,
    /// Full-solve counters.
    pub solver: SolverTotals,
    /// Event records not written because of the rate limit (per kind).
    pub suppressed: EventCounts,
    /// The drive's side: joint states not used, faults, stalls (absent in logs written before
    /// it existed: zero, as for the blocks below).
    #[serde(default)]
    pub drive: DriveTotals,
    /// Where commands were placed on the path.
    #[serde(default)]
    pub path: PathTotals,
    /// Twist and jog commands (teleop): kind switches, guards, speed limits, receive errors:
    /// the counters `LoopStatus::teleop` carries, the same struct.
    #[serde(default)]
    pub teleop: TeleopCounters,
    /// The remote copies of the command services (a tunnel).
    #[serde(default)]
    pub remote: RemoteTotals,
    /// Ticks the flight recording (`--record`) lost because its ring had no room (these are
    /// also in `records_lost`).
    #[serde(default)]
    pub recorded_ticks_lost: u64,
}

impl Totals {
    /// Whether the run followed twists or jogs in a way that left counts (any teleop counter
    /// nonzero).
    pub fn had_teleop(&self) -> bool {
        self.teleop.any()
    }

    /// What was added since `earlier` (a running maximum counts only where it grew).
    pub fn since(&self, earlier: &Totals) -> Totals {
        self.combine(earlier, u64::saturating_sub, |now, then| if now > then { now } else { 0 })
    }

    /// The sum of two spans' differences (of a running maximum, the larger).
    pub fn plus(&self, other: &Totals) -> Totals {
        self.combine(other, u64::saturating_add, u64::max)
    }

    /// `f` applied to every counter of `self` and `o`, `longest` to the running maximum.
    fn combine(&self, o: &Totals, f: impl Fn(u64, u64) -> u64, longest: impl Fn(u64, u64) -> u64) -> Totals {
        let (s, e) = (&self.solver, &o.solver);
        let (n, p) = (&self.suppressed, &o.suppressed);
        let (d, r) = (&self.drive, &o.drive);
        let (a, b) = (&self.path, &o.path);
        let (t, u) = (&self.teleop, &o.teleop);
        let (x, y) = (&self.remote, &o.remote);
        Totals {
            ticks: f(self.ticks, o.ticks),
            misses: f(self.misses, o.misses),
            skipped_periods: f(self.skipped_periods, o.skipped_periods),
            records_lost: f(self.records_lost, o.records_lost),
            log_write_errors: f(self.log_write_errors, o.log_write_errors),
            rejected: f(self.rejected, o.rejected),
            unreachable: f(self.unreachable, o.unreachable),
            stale_ticks: f(self.stale_ticks, o.stale_ticks),
            damped_ticks: f(self.damped_ticks, o.damped_ticks),
            port_errors: f(self.port_errors, o.port_errors),
            solver: SolverTotals {
                full_solves: f(s.full_solves, e.full_solves),
                overrun_ticks: f(s.overrun_ticks, e.overrun_ticks),
                multi_tick_solves: f(s.multi_tick_solves, e.multi_tick_solves),
                superseded_solves: f(s.superseded_solves, e.superseded_solves),
                longest_ticks: longest(s.longest_ticks, e.longest_ticks),
            },
            suppressed: EventCounts {
                slow_solve: f(n.slow_solve, p.slow_solve),
                unreachable: f(n.unreachable, p.unreachable),
                rejected: f(n.rejected, p.rejected),
                damped: f(n.damped, p.damped),
                stale: f(n.stale, p.stale),
                port_error: f(n.port_error, p.port_error),
                drive: f(n.drive, p.drive),
                drive_fault: f(n.drive_fault, p.drive_fault),
            },
            drive: DriveTotals {
                rejected_states: f(d.rejected_states, r.rejected_states),
                faults: f(d.faults, r.faults),
                branch_changes_refused: f(d.branch_changes_refused, r.branch_changes_refused),
                stall_faults: f(d.stall_faults, r.stall_faults),
                longest_stall_ns: longest(d.longest_stall_ns, r.longest_stall_ns),
            },
            path: PathTotals {
                unaligned_stamps: f(a.unaligned_stamps, b.unaligned_stamps),
                path_jumps: f(a.path_jumps, b.path_jumps),
            },
            teleop: t.zip_with(*u, &f),
            remote: RemoteTotals {
                commands_accepted: f(x.commands_accepted, y.commands_accepted),
                commands_ignored: f(x.commands_ignored, y.commands_ignored),
                port_errors: f(x.port_errors, y.port_errors),
            },
            recorded_ticks_lost: f(self.recorded_ticks_lost, o.recorded_ticks_lost),
        }
    }
}

/// Full-solve running totals.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolverTotals {
    /// Full solves begun (the tracked branch failed, or there was none).
    pub full_solves: u64,
    /// Ticks that ended with the full solve unfinished because the tick's budget ran out.
    pub overrun_ticks: u64,
    /// Full solves completed in more than one tick.
    pub multi_tick_solves: u64,
    /// Full solves abandoned for a newer pose.
    pub superseded_solves: u64,
    /// The most ticks a completed full solve took (a running maximum).
    pub longest_ticks: u64,
}

/// The drive's side of the loop. The `drive` records say the same, but rate-limited; these are
/// every one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DriveTotals {
    /// Joint states not used (non-finite, a position missing, outside the limits, unknown bits).
    pub rejected_states: u64,
    /// Faults begun (stale state, following error, stall): each a controlled stop.
    pub faults: u64,
    /// Poses that needed a branch change the command did not allow (once per command).
    pub branch_changes_refused: u64,
    /// Stalls of the loop longer than `loop.stall-timeout-ms` (or path lags beyond it).
    pub stall_faults: u64,
    /// The longest time the loop lost between two ticks, ns (a running maximum).
    pub longest_stall_ns: u64,
}

/// Where commands were placed on the commanded path (no records: counted only).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PathTotals {
    /// Commands whose stamp could not be placed on the path (taken at the tick that received
    /// them).
    pub unaligned_stamps: u64,
    /// Commands too far from the previous one to interpolate (the path restarted there).
    pub path_jumps: u64,
}

/// The remote copies of the command services (`remote/...`; no records: counted only).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RemoteTotals {
    /// Ticks that handed the controller a new remote command.
    pub commands_accepted: u64,
    /// Ticks that dropped new remote commands (a local controller present, or not accepted).
    pub commands_ignored: u64,
    /// Failed receives and sends on the remote copies.
    pub port_errors: u64,
}

/// A count per rate-limited event kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EventCounts {
    /// `slow-solve`.
    pub slow_solve: u64,
    /// `unreachable`.
    pub unreachable: u64,
    /// `rejected`.
    pub rejected: u64,
    /// `damped`.
    pub damped: u64,
    /// `stale`.
    pub stale: u64,
    /// `port-error`.
    pub port_error: u64,
    /// `drive` (absent in logs written before it existed): rejected joint states, refused
    /// branch changes.
    #[serde(default)]
    pub drive: u64,
    /// `drive` records of a fault beginning, limited apart from the others (absent in logs
    /// written before it existed).
    #[serde(default)]
    pub drive_fault: u64,
}

/// Why a line could not be used.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum Corruption {
    /// Not valid UTF-8.
    NotUtf8,
    /// Not valid JSON (serde_json's message).
    BadJson(String),
    /// Valid JSON but not an object.
    NotAnObject,
    /// A schema-1 line (`kind`, no `event`): written by a dujd before schema 2.
    OldSchema,
    /// A required key is absent (`totals.ticks` for a nested one).
    MissingField(String),
    /// A key has a value of the wrong type or range.
    Invalid {
        /// The key (dotted for a nested one).
        field: String,
        /// serde's message.
        reason: String,
    },
    /// `timestamp` is not RFC 3339.
    BadTimestamp(String),
    /// `event` is not one this schema knows.
    UnknownEvent(String),
    /// The line parsed but its `wake_hist`/`tick_hist` did not decode; its window's percentiles
    /// are used instead (approximate).
    BadHistogram(String),
}

impl std::fmt::Display for Corruption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotUtf8 => write!(f, "not UTF-8"),
            Self::BadJson(e) => write!(f, "bad JSON: {e}"),
            Self::NotAnObject => write!(f, "not a JSON object"),
            Self::OldSchema => write!(
                f,
                "a schema-1 record (`kind`, from a dujd before deadline-log schema {SCHEMA}): the format changed, not read"
            ),
            Self::MissingField(k) => write!(f, "missing `{k}`"),
            Self::Invalid { field, reason } => write!(f, "`{field}`: {reason}"),
            Self::BadTimestamp(e) => write!(f, "bad timestamp: {e}"),
            Self::UnknownEvent(e) => write!(f, "unknown event {e:?}"),
            Self::BadHistogram(e) => write!(f, "bad histogram: {e}"),
        }
    }
}

impl LogLine {
    /// Parses one line (without its newline), or says precisely why it is unusable.
    pub fn parse(bytes: &[u8]) -> Result<LogLine, Corruption> {
        let text = std::str::from_utf8(bytes).map_err(|_| Corruption::NotUtf8)?;
        match serde_json::from_str::<LogLine>(text) {
            Ok(line) => Ok(line),
            Err(e) if e.is_syntax() || e.is_eof() => Err(Corruption::BadJson(e.to_string())),
            Err(e) => Err(diagnose(text).unwrap_or_else(|| Corruption::BadJson(e.to_string()))),
        }
    }

    /// The line as JSON, without the newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|e| unreachable!("a LogLine always serialises: {e}"))
    }
}

/// Which key of a line that does not deserialise is wrong. (serde's internally tagged enums
/// buffer the line, and their errors lose the key; the record's own struct, deserialised
/// alone, keeps it.)
fn diagnose(text: &str) -> Option<Corruption> {
    let value: Value = serde_json::from_str(text).ok()?;
    let obj = value.as_object().ok_or(Corruption::NotAnObject);
    let obj = match obj {
        Ok(o) => o,
        Err(c) => return Some(c),
    };
    let Some(event) = obj.get("event") else {
        return Some(if obj.contains_key("kind") {
            Corruption::OldSchema
        } else {
            Corruption::MissingField("event".into())
        });
    };
    let Some(event) = event.as_str() else {
        return Some(Corruption::Invalid { field: "event".into(), reason: "not a string".into() });
    };
    match obj.get("timestamp") {
        None => return Some(Corruption::MissingField("timestamp".into())),
        Some(t) => {
            if let Err(e) = Timestamp::deserialize(t) {
                return Some(Corruption::BadTimestamp(e.to_string()));
            }
        }
    }
    let found = match event {
        "start" => fields::<Start>(&value),
        "restart" => fields::<Restart>(&value),
        "miss" => fields::<Miss>(&value),
        "slow-solve" => fields::<SlowSolve>(&value),
        "unreachable" => fields::<Unreachable>(&value),
        "rejected" => fields::<Rejected>(&value),
        "damped" | "stale" => fields::<Episode>(&value),
        "port-error" => fields::<PortError>(&value),
        "drive" => fields::<Drive>(&value),
        "summary" | "final" => fields::<Summary>(&value),
        other => Some(Corruption::UnknownEvent(other.chars().take(40).collect())),
    };
    found
}

/// The first key of `T` that `value` gets wrong, if any.
fn fields<T: DeserializeOwned>(value: &Value) -> Option<Corruption> {
    let e = serde_path_to_error::deserialize::<_, T>(value).err()?;
    let path = e.path().to_string();
    let reason = e.into_inner().to_string();
    let at = |key: &str| if path == "." { key.to_owned() } else { format!("{path}.{key}") };
    if let Some(key) = reason.strip_prefix("missing field `").and_then(|r| r.split('`').next()) {
        return Some(Corruption::MissingField(at(key)));
    }
    Some(Corruption::Invalid { field: path, reason })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(min_abs_det_j: Option<f64>) -> Episode {
        Episode {
            start_tick: 10,
            start_ns: 5_010_000_000,
            end_tick: 60,
            end_ns: 5_060_000_000,
            ticks: 48,
            open: false,
            min_abs_det_j,
        }
    }

    fn summary() -> Summary {
        let mut h = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).unwrap();
        h.record(12_345).unwrap();
        let solver = SolverTotals {
            full_solves: 4,
            overrun_ticks: 3,
            multi_tick_solves: 2,
            superseded_solves: 1,
            longest_ticks: 5,
        };
        let suppressed = EventCounts {
            slow_solve: 1,
            unreachable: 2,
            rejected: 3,
            damped: 4,
            stale: 5,
            port_error: 6,
            drive: 7,
            drive_fault: 8,
        };
        Summary {
            t_ns: 6_000_000_000,
            totals: Totals {
                ticks: 1000,
                misses: 2,
                skipped_periods: 1,
                records_lost: 0,
                log_write_errors: 0,
                rejected: 7,
                unreachable: 3,
                stale_ticks: 120,
                damped_ticks: 48,
                port_errors: 1,
                solver,
                suppressed,
                drive: DriveTotals {
                    rejected_states: 2,
                    faults: 1,
                    branch_changes_refused: 1,
                    stall_faults: 1,
                    longest_stall_ns: 310_000_000,
                },
                path: PathTotals { unaligned_stamps: 4, path_jumps: 1 },
                teleop: TeleopCounters {
                    kind_refused_commands: 9,
                    kind_switches: 2,
                    guard_decelerate_ticks: 300,
                    guard_halt_ticks: 40,
                    guard_stops: 1,
                    speed_limited_ticks: 25,
                    velocity_receive_errors: 0,
                },
                remote: RemoteTotals { commands_accepted: 0, commands_ignored: 0, port_errors: 0 },
                recorded_ticks_lost: 0,
            },
            window_ticks: 1000,
            window_misses: 2,
            wake_lateness_ns: Percentiles::of(&h),
            tick_ns: Percentiles { p50: 1, p90: 2, p99: 3, p999: 4, max: 5 },
            wake_hist: encode_histogram(&h),
            tick_hist: String::new(),
        }
    }

    /// One record of every variant. The `match` has no wildcard: a new variant fails to compile
    /// until it is added here, so the round trip below covers every variant.
    fn one_of_each() -> Vec<DeadlineRecord> {
        let all = vec![
            DeadlineRecord::Start(Start {
                schema: SCHEMA,
                manipulator: "articulated-fts".into(),
                config: "config/articulated-fts.toml".into(),
                rate_hz: 1000.0,
                period_ns: 1_000_000,
                deadline_ns: 800_000,
                summary_interval_ns: 1_000_000_000,
                cpu: 1,
                priority: 80,
                requested_cpu: 1,
                requested_priority: 80,
                pid: 4242,
                t_ns: 5_000_000_000,
            }),
            DeadlineRecord::Restart(Restart {
                t_ns: 5_000_000_100,
                dead_nodes_removed: 1,
                dead_nodes_failed: 0,
            }),
            DeadlineRecord::Miss(Miss {
                status: "tracking".into(),
                iterations: 3,
                branch: 2,
                cpu_ns: Some(2_500),
                ..Miss::new(7, 5_007_000_000, 5_007_050_000, 5_008_900_000, 5_007_800_000, 1_000, 2_000, 1)
            }),
            DeadlineRecord::SlowSolve(SlowSolve {
                tick: 8,
                t_ns: 5_008_000_000,
                command_seq: 3,
                ticks: 4,
                outcome: SolveOutcome::Superseded,
            }),
            DeadlineRecord::Unreachable(Unreachable {
                tick: 9,
                t_ns: 5_009_000_000,
                command_seq: 5,
                closest_cpe_m: Some(4.25),
            }),
            DeadlineRecord::Rejected(Rejected {
                tick: 9,
                t_ns: 5_009_000_000,
                command_seq: 6,
                reason: "non-finite position".into(),
            }),
            DeadlineRecord::Damped(episode(Some(1.5e-4))),
            DeadlineRecord::Stale(Episode { open: true, ..episode(None) }),
            DeadlineRecord::PortError(PortError {
                tick: 11,
                t_ns: 5_011_000_000,
                port: "setpoint".into(),
                operation: "send".into(),
                total: 1,
            }),
            DeadlineRecord::Drive(Drive {
                tick: 12,
                t_ns: 5_012_000_000,
                what: "following-error".into(),
                detail: "joint 2 at 1.3 times the bound".into(),
            }),
            DeadlineRecord::Summary(summary()),
            DeadlineRecord::Final(summary()),
        ];
        let mut seen = [false; 12];
        for r in &all {
            let i = match r {
                DeadlineRecord::Start(_) => 0,
                DeadlineRecord::Restart(_) => 1,
                DeadlineRecord::Miss(_) => 2,
                DeadlineRecord::SlowSolve(_) => 3,
                DeadlineRecord::Unreachable(_) => 4,
                DeadlineRecord::Rejected(_) => 5,
                DeadlineRecord::Damped(_) => 6,
                DeadlineRecord::Stale(_) => 7,
                DeadlineRecord::PortError(_) => 8,
                DeadlineRecord::Summary(_) => 9,
                DeadlineRecord::Final(_) => 10,
                DeadlineRecord::Drive(_) => 11,
            };
            seen[i] = true;
        }
        assert!(seen.iter().all(|s| *s), "one record of every variant");
        all
    }

    fn line(record: DeadlineRecord) -> LogLine {
        LogLine { timestamp: Timestamp::parse_rfc3339("2026-12-13T10:00:01.5Z").unwrap(), record }
    }

    #[test]
    fn every_deadline_record_variant_is_written_and_read_back_unchanged() {
        for record in one_of_each() {
            let event = record.event();
            let original = line(record);
            let json = original.to_json();
            assert!(
                json.starts_with(&format!(
                    r#"{{"timestamp":"2026-12-13T10:00:01.500000Z","event":"{event}","#
                )),
                "{json}"
            );
            assert!(!json.contains('\n'));
            let back = LogLine::parse(json.as_bytes()).unwrap_or_else(|c| panic!("{event}: {c}: {json}"));
            assert_eq!(back, original, "{json}");
        }
    }

    #[test]
    fn every_variant_names_its_missing_or_mistyped_key() {
        for record in one_of_each() {
            let json = line(record).to_json();
            let mut value: Value = serde_json::from_str(&json).unwrap();
            let obj = value.as_object_mut().unwrap();
            // The first required key (`timestamp`, `event` and the optional ones aside).
            let optional = ["timestamp", "event", "closest_cpe_m", "min_abs_det_j"];
            let key = obj.keys().find(|k| !optional.contains(&k.as_str())).unwrap().clone();
            let original = obj.remove(&key).unwrap();
            let missing = value.to_string();
            assert_eq!(
                LogLine::parse(missing.as_bytes()),
                Err(Corruption::MissingField(key.clone())),
                "{missing}"
            );
            value.as_object_mut().unwrap().insert(key.clone(), Value::Array(vec![original]));
            let wrong = value.to_string();
            assert!(
                matches!(LogLine::parse(wrong.as_bytes()), Err(Corruption::Invalid { ref field, .. }) if *field == key),
                "{wrong}: {:?}",
                LogLine::parse(wrong.as_bytes())
            );
        }
    }

    #[test]
    fn nested_keys_are_named_with_their_path() {
        let json = line(DeadlineRecord::Summary(summary())).to_json();
        let bad = json.replace(r#""damped_ticks":48"#, r#""damped_ticks":"48""#);
        assert!(matches!(
            LogLine::parse(bad.as_bytes()),
            Err(Corruption::Invalid { ref field, .. }) if field == "totals.damped_ticks"
        ));
        let gone = json.replace(r#""port_errors":1,"#, "");
        assert_eq!(
            LogLine::parse(gone.as_bytes()),
            Err(Corruption::MissingField("totals.port_errors".into()))
        );
    }

    #[test]
    fn old_schema_unknown_events_and_bad_lines_are_told_apart() {
        let old = r#"{"timestamp":"2026-12-13T10:00:01.5Z","level":"WARN","kind":"miss","tick":1}"#;
        assert_eq!(LogLine::parse(old.as_bytes()), Err(Corruption::OldSchema));
        let unknown = r#"{"timestamp":"2026-12-13T10:00:01.5Z","event":"reboot"}"#;
        assert_eq!(LogLine::parse(unknown.as_bytes()), Err(Corruption::UnknownEvent("reboot".into())));
        let stamp = r#"{"timestamp":"yesterday","event":"restart","t_ns":1,"dead_nodes_removed":1,"dead_nodes_failed":0}"#;
        assert!(matches!(LogLine::parse(stamp.as_bytes()), Err(Corruption::BadTimestamp(_))));
        assert!(matches!(LogLine::parse(b"{\"event\":"), Err(Corruption::BadJson(_))));
        assert_eq!(LogLine::parse(b"[1]"), Err(Corruption::NotAnObject));
        assert_eq!(LogLine::parse(&[0xff, 0xfe]), Err(Corruption::NotUtf8));
        assert_eq!(LogLine::parse(b"{}"), Err(Corruption::MissingField("event".into())));
    }

    /// A `summary` as dujd wrote it before `totals` had the `drive`, `path`, `teleop` and
    /// `remote` blocks, `recorded_ticks_lost` and `suppressed.drive` (line 5 of the review's
    /// fixture `review/tests/data/review/corrupt.log`).
    const OLD_SUMMARY: &str = r#"{"timestamp":"2026-12-13T10:00:01.000100Z","event":"summary","t_ns":2000100000,"totals":{"ticks":999,"misses":1,"skipped_periods":1,"records_lost":0,"log_write_errors":0,"rejected":0,"unreachable":0,"stale_ticks":0,"damped_ticks":0,"port_errors":0,"solver":{"full_solves":0,"overrun_ticks":0,"multi_tick_solves":0,"superseded_solves":0,"longest_ticks":0},"suppressed":{"slow_solve":0,"unreachable":0,"rejected":0,"damped":0,"stale":0,"port_error":0}},"window_ticks":999,"window_misses":1,"wake_lateness_ns":{"p50":20000,"p90":40000,"p99":90000,"p999":400000,"max":900000},"tick_ns":{"p50":200000,"p90":250000,"p99":290000,"p999":300000,"max":300000},"wake_hist":"","tick_hist":""}"#;

    #[test]
    fn a_summary_written_before_the_teleop_drive_path_and_remote_blocks_reads_with_them_zero() {
        assert!(!OLD_SUMMARY.contains("teleop") && !OLD_SUMMARY.contains("\"drive\""));
        let line = LogLine::parse(OLD_SUMMARY.as_bytes()).unwrap_or_else(|c| panic!("{c}"));
        let DeadlineRecord::Summary(s) = line.record else { panic!("not a summary: {line:?}") };
        let t = s.totals;
        assert_eq!((t.ticks, t.misses, t.skipped_periods), (999, 1, 1));
        assert_eq!(t.teleop, TeleopCounters::default());
        assert_eq!(t.drive, DriveTotals::default());
        assert_eq!(
            (t.path, t.remote, t.recorded_ticks_lost),
            (PathTotals::default(), RemoteTotals::default(), 0)
        );
        assert!(!t.had_teleop());
    }

    #[test]
    fn the_new_blocks_are_written_and_a_running_maximum_differs_as_a_maximum() {
        let mut late = summary().totals;
        late.teleop = TeleopCounters { guard_halt_ticks: 40, kind_switches: 2, ..TeleopCounters::default() };
        late.drive.longest_stall_ns = 9_000_000;
        late.remote.commands_accepted = 700;
        let mut early = summary().totals;
        early.teleop = TeleopCounters { guard_halt_ticks: 15, ..TeleopCounters::default() };
        early.drive.longest_stall_ns = 9_000_000;
        early.remote.commands_accepted = 200;
        let json = serde_json::to_string(&late).unwrap();
        for key in
            [r#""teleop":{"kind_refused_commands":0,"kind_switches":2,"#, r#""drive":{"#, r#""remote":{"#]
        {
            assert!(json.contains(key), "{key} in {json}");
        }
        let d = late.since(&early);
        assert_eq!((d.teleop.guard_halt_ticks, d.teleop.kind_switches), (25, 2));
        assert_eq!(
            (d.remote.commands_accepted, d.drive.longest_stall_ns),
            (500, 0),
            "the maximum did not grow"
        );
        assert!(d.had_teleop() && !Totals::default().had_teleop());
        let both =
            d.plus(&Totals { drive: DriveTotals { longest_stall_ns: 3, ..DriveTotals::default() }, ..d });
        assert_eq!((both.teleop.guard_halt_ticks, both.drive.longest_stall_ns), (50, 3));
    }

    #[test]
    fn keys_a_newer_daemon_adds_are_ignored() {
        let json =
            line(DeadlineRecord::Restart(Restart { t_ns: 1, dead_nodes_removed: 2, dead_nodes_failed: 0 }))
                .to_json()
                .replace(r#""t_ns":1"#, r#""t_ns":1,"new_key":[1,2]"#);
        assert!(LogLine::parse(json.as_bytes()).is_ok(), "{json}");
    }
}
