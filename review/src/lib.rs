//! dujd-review: `dujd review`, which turns a shift's deadline logs into a report a person can
//! act on.
//!
//! # One schema for writer and reader
//!
//! The log's schema is crate `dujd-log-schema` (re-exported here as [`schema`]): every line a
//! [`LogLine`], a wall-clock stamp and one [`DeadlineRecord`] tagged by `event`. The daemon's
//! logger thread serialises these very types; the review deserialises them. There is no other
//! definition of the format. (The daemon's CLI calls [`run`] for `dujd review`.)
//!
//! While dujd runs, its logger thread writes a `start` record (with the schema version), a
//! `restart` record if stale resources of crashed peers were removed at start-up, a `miss` for
//! every deadline miss, `slow-solve`, `unreachable`, `rejected`, `damped` and `stale` episodes and
//! `port-error` records (those rate-limited per summary interval, the rest counted), a `summary`
//! every second (running totals and the window's latency hdrhistograms) and a `final` record at
//! SIGINT/SIGTERM.
//!
//! # The review
//!
//! [`review`] reads such logs — plain or gzip (detected by magic bytes), or the deadline log a
//! flight recording carries (`dujd run --record FILE.mcap`, MCAP by its magic bytes), rotated into several
//! files (given in any order), still being written (a cut-short last line is counted as
//! *truncated*), or with damaged lines (counted with file and line number and the key that is
//! wrong, skipped) — and reports: run length, ticks, misses and the miss rate, misses by
//! dominant phase, skipped periods, wake-lateness and tick-time percentiles from the merged window
//! histograms, full solves that overran their tick budget, the event records (restarts,
//! unreachable and rejected commands, damped and stale episodes, port errors), the drive's, the
//! path's and the remote copies' counts where not zero (faults, stalls and the longest, joint
//! states rejected, path jumps, …), the twist and jog counters when the run had any (kind
//! switches and refusals, guard ticks and stops, speed-limited setpoints), the worst misses
//! with their context, bursts of misses, lost records and line problems. As text, as JSON
//! (`--json`), and as an SVG chart (`--svg`) that marks the events on the time axis. Lines of the
//! schema-1 format (dujd before this schema) are recognised and counted, not read.
//!
//! The CLI only wires [`ReviewArgs`] to [`run`]; tests and other tools can call [`review`] and
//! inspect the [`ReviewSummary`].
//!
//! # Time bounds
//! `--since`/`--until` take either an RFC 3339 timestamp (`2026-12-13T10:05:00Z`, any UTC
//! offset, optional fraction) or an offset from the start of the (first) run in the logs:
//! `90s`, `5m`, `1h30m`, `250ms`, `1.5s` (units `h`, `m`, `s`, `ms`, `us`, `ns`, summed). The
//! run's start is its `start` record, or the first record if the logs do not contain it. A
//! summary window is selected when its end lies within the bounds (a window cut by a bound is
//! included if it ends inside), a miss when its instant does.
//!
//! # Percentiles
//! Merged from the selected windows' hdrhistograms, so exact to hdr precision (3 digits). When
//! the whole run is selected, the `final` record's whole-run histogram is used (it also covers
//! the last partial second). A window without a usable histogram contributes a histogram rebuilt
//! from its p50/p90/p99/p99.9/max, and the report says the percentiles are approximate.
//!
//! # Causes and bursts
//! A miss is put down to the largest of its wake lateness, compute time and publish time. Misses
//! of one run whose scheduled times are at most `--burst-gap` apart form a burst; bursts of two
//! or more are reported.
//!
//! # Exit status (`run`)
//! 0 with a report; 2 with a message on stderr if no file could be read, no record was found,
//! or nothing lies within `--since`/`--until`; an `Err` (exit 1 in the CLI) if writing failed.

mod analyze;
mod error;
mod hist;
mod input;
mod report;
mod svg;
mod text;

pub use dujd_log_schema::{schema, time};

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

pub use error::{Result, ReviewError};
pub use input::{FileReport, LineRef};
pub use report::{
    Burst, Bursts, Cause, CauseCount, Causes, Counts, EventList, EventReport, Events, Latency, MissReport,
    Problems, ReviewSummary, RunReport, SlowSolveReport, SolverReport,
};
pub use schema::{Corruption, DeadlineRecord, LogLine, Percentiles, Start};
pub use time::{human_ns, Timestamp};

/// Default `--worst`.
pub const DEFAULT_WORST: usize = 10;
/// Default `--burst-gap`: 100 ms.
pub const DEFAULT_BURST_GAP_NS: u64 = 100_000_000;

/// A `--since`/`--until` bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeBound {
    /// An absolute wall-clock instant.
    At(Timestamp),
    /// Nanoseconds after the start of the first run in the logs.
    AfterStart(u64),
}

/// Parses a `--since`/`--until` value: an RFC 3339 timestamp or an offset from the run's start
/// (`90s`, `5m`, `1h30m`, …; see the module docs).
pub fn parse_time_bound(s: &str) -> Result<TimeBound> {
    let t = s.trim();
    let looks_absolute = t.len() >= 10 && t.as_bytes().get(4) == Some(&b'-');
    if looks_absolute {
        return Timestamp::parse_rfc3339(t)
            .map(TimeBound::At)
            .map_err(|reason| ReviewError::InvalidTimeBound { input: s.to_owned(), reason });
    }
    let offset = t.strip_prefix('+').unwrap_or(t);
    time::parse_duration_ns(offset).map(TimeBound::AfterStart).map_err(|reason| {
        ReviewError::InvalidTimeBound {
            input: s.to_owned(),
            reason: format!(
                "{reason}; expected an RFC 3339 timestamp (2026-12-13T10:05:00Z) or an offset \
                 from the run's start (90s, 5m, 1h30m)"
            ),
        }
    })
}

/// Parses a duration such as `100ms`, `1.5s`, `2m` into nanoseconds (for `--burst-gap`).
pub fn parse_duration_ns(s: &str) -> Result<u64> {
    time::parse_duration_ns(s).map_err(|reason| ReviewError::InvalidDuration { input: s.to_owned(), reason })
}

/// What to review and how to report it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReviewOptions {
    /// Deadline log files, plain or gzip, or flight recordings (MCAP), rotated parts in any order.
    pub files: Vec<PathBuf>,
    /// Only windows and misses at or after this.
    pub since: Option<TimeBound>,
    /// Only windows and misses at or before this.
    pub until: Option<TimeBound>,
    /// How many worst misses (and largest bursts) to list.
    pub worst: usize,
    /// Misses at most this far apart (scheduled times, ns) form a burst.
    pub burst_gap_ns: u64,
    /// Print the report as one JSON object instead of text.
    pub json: bool,
    /// Also write an SVG chart here.
    pub svg: Option<PathBuf>,
}

impl ReviewOptions {
    /// Defaults for everything but the files: whole log, worst 10, 100 ms burst gap, text.
    pub fn new(files: Vec<PathBuf>) -> Self {
        Self {
            files,
            since: None,
            until: None,
            worst: DEFAULT_WORST,
            burst_gap_ns: DEFAULT_BURST_GAP_NS,
            json: false,
            svg: None,
        }
    }
}

/// Reads the logs, writes the report (text or JSON) to `out`, and the SVG if asked.
///
/// Damaged, truncated or unreadable inputs are reported, not errors, as long as something was
/// read; see [`ReviewError`] for what is.
pub fn review(opts: &ReviewOptions, out: &mut dyn Write) -> Result<ReviewSummary> {
    if opts.files.is_empty() {
        return Err(ReviewError::NoFiles);
    }
    let contents = opts.files.iter().enumerate().map(|(i, p)| input::read_file(p, i)).collect();
    let (summary, plot) = analyze::analyze(contents, opts)?;
    if let Some(path) = &opts.svg {
        std::fs::write(path, svg::render(&summary, &plot))
            .map_err(|source| ReviewError::Svg { path: path.clone(), source })?;
    }
    if opts.json {
        serde_json::to_writer_pretty(&mut *out, &summary).map_err(std::io::Error::from)?;
        writeln!(out)?;
    } else {
        text::render(&summary, out)?;
    }
    out.flush()?;
    Ok(summary)
}

/// `dujd review` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ReviewArgs {
    /// Deadline log files (plain or gzip; rotated files in any order) or flight recordings
    /// (`dujd run --record FILE.mcap`: the deadline log they carry).
    #[arg(value_name = "LOG", required = true)]
    pub logs: Vec<PathBuf>,
    /// Start of the selection: RFC 3339 timestamp or offset from the run's start (90s, 5m, 1h30m).
    #[arg(long, value_name = "TIME", value_parser = parse_time_bound)]
    pub since: Option<TimeBound>,
    /// End of the selection: RFC 3339 timestamp or offset from the run's start.
    #[arg(long, value_name = "TIME", value_parser = parse_time_bound)]
    pub until: Option<TimeBound>,
    /// How many worst misses (and largest bursts) to list.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_WORST)]
    pub worst: usize,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also write an SVG chart (lateness over time, latency histograms) to FILE.
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// Misses at most this far apart form a burst (e.g. 100ms, 1s).
    #[arg(long, value_name = "DURATION", default_value = "100ms", value_parser = parse_duration_ns)]
    pub burst_gap: u64,
}

impl From<&ReviewArgs> for ReviewOptions {
    fn from(a: &ReviewArgs) -> Self {
        Self {
            files: a.logs.clone(),
            since: a.since,
            until: a.until,
            worst: a.worst,
            burst_gap_ns: a.burst_gap,
            json: a.json,
            svg: a.svg.clone(),
        }
    }
}

/// Runs `dujd review` with stdout as the output: exit code 0 on a report, 2 (with a message on
/// stderr) if no file could be read or no records were found.
pub fn run(args: &ReviewArgs) -> Result<ExitCode> {
    let opts = ReviewOptions::from(args);
    let stdout = std::io::stdout();
    match review(&opts, &mut stdout.lock()) {
        Ok(_) => Ok(ExitCode::SUCCESS),
        Err(e) if e.is_no_data() => {
            eprintln!("dujd review: {e}");
            Ok(ExitCode::from(2))
        }
        // `dujd review … | head`: not a failure.
        Err(ReviewError::Output(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_bounds_accept_timestamps_and_offsets() {
        assert_eq!(parse_time_bound("90s").unwrap(), TimeBound::AfterStart(90_000_000_000));
        assert_eq!(parse_time_bound("+1h30m").unwrap(), TimeBound::AfterStart(5_400_000_000_000));
        let TimeBound::At(t) = parse_time_bound("2026-12-13T10:05:00Z").unwrap() else {
            panic!("not absolute")
        };
        assert_eq!(t.to_string(), "2026-12-13T10:05:00.000000Z");
        assert!(parse_time_bound("yesterday").is_err());
        assert!(parse_time_bound("2026-12-13").is_err());
    }
}
