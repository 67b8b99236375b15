//! From parsed records to the review: runs, the selection, counters, causes, bursts, merged
//! percentiles, the event records, and the series the SVG draws.
//!
//! Records from all files are ordered by their wall-clock stamp (files first by their first
//! stamp, so rotated files given in any order line up, then a stable sort). A `start` record
//! opens a run; a counter that goes backwards also does (a restart whose `start` line was lost).
//! Within a run, instants come from the monotonic clock: `start.timestamp + (t_ns - start.t_ns)`
//! for summaries and events, `scheduled_ns` for misses, which is exact where the logger thread
//! stamps late; without a `start` record (or if that disagrees with the stamp by over a minute)
//! the line's own `timestamp` is used.
//!
//! A summary covers the window ending at its `t_ns`; a window is selected when its end lies in
//! `[since, until]`, a miss or an event when its instant (an episode's start) does. Ticks and
//! the other counters are taken as differences of the running totals ([`Totals::since`]), so a
//! corrupt summary line loses no ticks. The `final` record closes the last partial window; its
//! histogram covers the whole run and is used instead of the merged windows when the whole run
//! is selected.

use std::collections::BTreeMap;

use crate::hist::{self, Decoder, Hist};
use crate::input::{FileContents, LineRef, Located};
use crate::report::{
    Burst, Bursts, Cause, CauseCount, Causes, Counts, EventReport, Events, Latency, MissReport, Problems,
    ReviewSummary, RunReport, SlowSolveReport, SolverReport,
};
use crate::schema::{
    Corruption, DeadlineRecord, Miss, Percentiles, SlowSolve, SolveOutcome, Start, Summary, Totals,
};
use crate::time::Timestamp;
use crate::{ReviewError, ReviewOptions, TimeBound};

/// How many corrupt/truncated/bad-histogram lines are listed by number.
pub(crate) const LISTED_LINES: usize = 10;
/// A monotonic-derived instant further than this from the line's stamp is not trusted.
const MAX_CLOCK_DISAGREEMENT_NS: i64 = 60_000_000_000;

/// What the SVG needs beyond the summary.
#[derive(Debug)]
pub(crate) struct Plot {
    /// Per run, per selected summary window: (seconds since origin, wake-lateness percentiles).
    pub windows: Vec<Vec<(f64, Percentiles)>>,
    /// Selected misses: (seconds since origin, lateness ns).
    pub misses: Vec<(f64, i64)>,
    /// Selected events: (seconds since origin of the start, of the end for episodes, record).
    pub events: Vec<(f64, Option<f64>, DeadlineRecord)>,
    /// Merged histograms of the selection.
    pub wake: Option<Hist>,
    pub tick: Option<Hist>,
}

#[derive(Debug)]
struct Window {
    end: Timestamp,
    delta: Totals,
    /// `None` for the tail window closed by `final` (its distribution is only in the whole-run
    /// histogram).
    dist: Option<(Dist, Dist)>,
    file: usize,
    line: u64,
}

/// One latency distribution of a window: the exact histogram if it has one, and the
/// percentiles.
#[derive(Debug, Clone)]
struct Dist {
    /// Base64 V2-deflate hdrhistogram, decoded lazily (keeping thousands decoded would cost GiBs).
    hist: Option<String>,
    pct: Percentiles,
}

impl Dist {
    fn of(pct: Percentiles, hist: String) -> Self {
        // The logger writes "" when serialising failed: no histogram, not a bad one.
        Self { hist: (!hist.trim().is_empty()).then_some(hist), pct }
    }
}

/// A record with its instant and where it came from.
#[derive(Debug)]
struct At<T> {
    at: Timestamp,
    rec: T,
    file: usize,
    line: u64,
}

/// An event record (not a miss, slow solve or summary): its instant, an episode's end.
#[derive(Debug)]
struct Event {
    at: Timestamp,
    until: Option<Timestamp>,
    rec: DeadlineRecord,
    file: usize,
    line: u64,
}

#[derive(Debug)]
struct Run {
    start: Option<(Timestamp, Start)>,
    first: Timestamp,
    last: Timestamp,
    prev: Option<Totals>,
    windows: Vec<Window>,
    misses: Vec<At<Miss>>,
    solves: Vec<At<SlowSolve>>,
    events: Vec<Event>,
    /// The `final` record's whole-run distributions and where it was.
    final_dist: Option<(Dist, Dist, usize, u64)>,
    /// A `final` record closed the run.
    finished: bool,
}

impl Run {
    fn new(first: Timestamp, start: Option<(Timestamp, Start)>) -> Self {
        let prev = start.as_ref().map(|_| Totals::default());
        Self {
            start,
            first,
            last: first,
            prev,
            windows: Vec::new(),
            misses: Vec::new(),
            solves: Vec::new(),
            events: Vec::new(),
            final_dist: None,
            finished: false,
        }
    }

    /// The instant of monotonic time `mono`, stamped `wall` by the logger.
    fn instant(&self, mono: u64, wall: Timestamp) -> Timestamp {
        let Some((start_wall, start)) = &self.start else {
            return wall;
        };
        let delta = i128::from(mono) - i128::from(start.t_ns);
        let derived = i128::from(start_wall.unix_ns()) + delta;
        match i64::try_from(derived) {
            Ok(ns) if (ns - wall.unix_ns()).abs() <= MAX_CLOCK_DISAGREEMENT_NS => Timestamp::from_unix_ns(ns),
            _ => wall,
        }
    }

    fn push_window(&mut self, wall: Timestamp, s: Summary, is_final: bool, file: usize, line: u64) {
        let end = self.instant(s.t_ns, wall);
        let now = s.totals;
        let (wake, tick) = (Dist::of(s.wake_lateness_ns, s.wake_hist), Dist::of(s.tick_ns, s.tick_hist));
        let (delta, dist) = match self.prev {
            Some(p) => (now.since(&p), if is_final { None } else { Some((wake.clone(), tick.clone())) }),
            // No baseline: the window's own counts; the running totals started before the logs.
            None => (
                Totals { ticks: s.window_ticks, misses: s.window_misses, ..Totals::default() },
                Some((wake.clone(), tick.clone())),
            ),
        };
        if is_final {
            self.finished = true;
            if self.prev.is_some() {
                self.final_dist = Some((wake, tick, file, line));
            }
        }
        self.prev = Some(now);
        self.windows.push(Window { end, delta, dist, file, line });
    }
}

/// Splits the ordered records into runs.
fn build_runs(records: Vec<Located>) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for Located { file, line, record } in records {
        let wall = record.timestamp;
        let new_run = match &record.record {
            DeadlineRecord::Start(_) => true,
            DeadlineRecord::Summary(s) | DeadlineRecord::Final(s) => {
                runs.last().is_none_or(|r| r.finished || r.prev.is_some_and(|p| s.totals.ticks < p.ticks))
            }
            _ => runs.is_empty(),
        };
        if new_run {
            let start = match &record.record {
                DeadlineRecord::Start(s) => Some((wall, s.clone())),
                _ => None,
            };
            runs.push(Run::new(wall, start));
        }
        let Some(run) = runs.last_mut() else { continue };
        run.last = run.last.max(wall);
        let at = run.instant(record.record.t_ns(), wall);
        match record.record {
            DeadlineRecord::Start(_) => {}
            DeadlineRecord::Miss(rec) => run.misses.push(At { at, rec, file, line }),
            DeadlineRecord::SlowSolve(rec) => run.solves.push(At { at, rec, file, line }),
            DeadlineRecord::Summary(s) => run.push_window(wall, s, false, file, line),
            DeadlineRecord::Final(s) => run.push_window(wall, s, true, file, line),
            rec => {
                let until = match &rec {
                    DeadlineRecord::Damped(e) | DeadlineRecord::Stale(e) => Some(run.instant(e.end_ns, wall)),
                    _ => None,
                };
                run.events.push(Event { at, until, rec, file, line });
            }
        }
    }
    runs
}

fn cause_of(m: &Miss) -> Cause {
    let (w, c, p) = (m.wake_lateness_ns, m.compute_ns, m.publish_ns);
    // What the record does not name: from the wake to the start of compute (the reads).
    let r = m.finished_ns.saturating_sub(m.woke_ns).saturating_sub(c).saturating_sub(p);
    if w >= c && w >= p && w >= r {
        Cause::LateWakeUp
    } else if r > c && r > p {
        Cause::LongReceive
    } else if m.cpu_ns.is_some_and(|cpu| cpu.saturating_mul(2) < c.saturating_add(p)) {
        Cause::NotRunning
    } else if c >= p {
        Cause::LongCompute
    } else {
        Cause::LongPublish
    }
}

/// Accumulates merged histograms and counts the approximations.
#[derive(Debug)]
struct Merger {
    decoder: Decoder,
    bad: Vec<LineRef>,
}

impl Merger {
    /// The window's histogram: decoded, or approximated from its percentiles (`true`), or none.
    fn window_hist(&mut self, d: &Dist, ticks: u64, file: usize, line: u64) -> Option<(Hist, bool)> {
        if let Some(b64) = &d.hist {
            match self.decoder.decode(b64) {
                Ok(h) => return Some((h, false)),
                Err(why) => self.bad.push(LineRef { file, line, reason: Corruption::BadHistogram(why) }),
            }
        }
        Some((hist::approximate(&d.pct, ticks), true))
    }
}

fn resolve(bound: Option<&TimeBound>, origin: Timestamp) -> Option<Timestamp> {
    bound.map(|b| match *b {
        TimeBound::At(t) => t,
        TimeBound::AfterStart(ns) => origin.saturating_add_ns(i64::try_from(ns).unwrap_or(i64::MAX)),
    })
}

fn secs(ns: i64) -> f64 {
    // Plot coordinates: f64 precision is plenty.
    #[allow(clippy::cast_precision_loss)]
    let s = ns as f64 / 1e9;
    s
}

/// Builds the review from the files' contents.
pub(crate) fn analyze(
    contents: Vec<FileContents>,
    opts: &ReviewOptions,
) -> Result<(ReviewSummary, Plot), ReviewError> {
    // Files in order of their first record (files without records last, in the given order);
    // then records by time (a stable sort: ties keep file and line order).
    let mut indexed: Vec<(usize, FileContents)> = contents.into_iter().enumerate().collect();
    indexed.sort_by_key(|(_, c)| (c.records.is_empty(), c.records.first().map(|r| r.record.timestamp)));
    let mut remap = vec![0; indexed.len()];
    for (new_index, (old_index, _)) in indexed.iter().enumerate() {
        if let Some(slot) = remap.get_mut(*old_index) {
            *slot = new_index;
        }
    }
    let fix = |i: usize| remap.get(i).copied().unwrap_or(i);
    let mut files = Vec::with_capacity(indexed.len());
    let mut corrupt = Vec::new();
    let mut truncated = Vec::new();
    let mut records = Vec::new();
    for (_, c) in indexed {
        files.push(c.report);
        corrupt.extend(c.corrupt);
        truncated.extend(c.truncated);
        records.extend(c.records);
    }
    for l in corrupt.iter_mut().chain(truncated.iter_mut()) {
        l.file = fix(l.file);
    }
    for r in &mut records {
        r.file = fix(r.file);
    }
    if files.iter().all(|f| f.error.is_some() && f.lines == 0) {
        return Err(ReviewError::NoReadableFiles {
            errors: files
                .iter()
                .map(|f| format!("{}: {}", f.path.display(), f.error.as_deref().unwrap_or("")))
                .collect(),
        });
    }
    if records.is_empty() {
        return Err(ReviewError::NoRecords {
            files: files.len(),
            corrupt: corrupt.len() as u64,
            truncated: truncated.len() as u64,
            old_schema: corrupt.iter().filter(|l| l.reason == Corruption::OldSchema).count() as u64,
        });
    }
    records.sort_by_key(|r| r.record.timestamp);
    let runs = build_runs(records);

    let origin = runs
        .first()
        .map(|r| r.start.as_ref().map_or(r.first, |(t, _)| *t))
        .unwrap_or(Timestamp::from_unix_ns(0));
    let since = resolve(opts.since.as_ref(), origin);
    let until = resolve(opts.until.as_ref(), origin);
    let in_range = |t: Timestamp| since.is_none_or(|s| t >= s) && until.is_none_or(|u| t <= u);

    let mut counts = Counts::default();
    let mut events = Events::default();
    let mut causes = Causes::default();
    let mut solver = SolverReport::default();
    let mut slowest: Vec<SlowSolveReport> = Vec::new();
    let mut first: Option<Timestamp> = None;
    let mut last: Option<Timestamp> = None;
    let mut seen = |t: Timestamp| {
        first = Some(first.map_or(t, |f| f.min(t)));
        last = Some(last.map_or(t, |l| l.max(t)));
    };
    let mut merger = Merger { decoder: Decoder::new(), bad: Vec::new() };
    let mut wake_all = hist::empty();
    let mut tick_all = hist::empty();
    let mut approximate_windows = 0_u64;
    let (mut wake_max, mut tick_max) = (0_u64, 0_u64);
    let mut plot =
        Plot { windows: Vec::new(), misses: Vec::new(), events: Vec::new(), wake: None, tick: None };
    let mut selected_misses: Vec<(usize, &At<Miss>)> = Vec::new();
    let mut run_reports = Vec::with_capacity(runs.len());

    for (run_index, run) in runs.iter().enumerate() {
        run_reports.push(RunReport {
            start: run.start.as_ref().map(|(_, s)| s.clone()),
            first: run.first,
            last: run.last,
            clean_stop: run.finished,
        });
        if let Some((t, _)) = &run.start {
            if in_range(*t) {
                seen(*t);
            }
        }
        let mut wake_run = hist::empty();
        let mut tick_run = hist::empty();
        // Largest values: a rebuilt (approximate) histogram only knows its max to hdr precision.
        let (mut wake_run_max, mut tick_run_max) = (0_u64, 0_u64);
        let mut run_approx = 0_u64;
        let mut series = Vec::new();
        let mut all_windows_selected = true;
        for w in &run.windows {
            if !in_range(w.end) {
                all_windows_selected = false;
                continue;
            }
            seen(w.end);
            counts.windows += 1;
            counts.add(&w.delta);
            let d = &w.delta.solver;
            solver.full_solves += d.full_solves;
            solver.overrun_ticks += d.overrun_ticks;
            solver.multi_tick_solves += d.multi_tick_solves;
            solver.superseded_solves += d.superseded_solves;
            solver.records_suppressed += w.delta.suppressed.slow_solve;
            if d.longest_ticks > 0 {
                solver.longest_ticks = Some(solver.longest_ticks.unwrap_or(0).max(d.longest_ticks));
            }
            events.add_suppressed(&w.delta.suppressed);
            let Some((wake, tick)) = &w.dist else {
                continue;
            };
            let mut approx = false;
            if let Some((h, a)) = merger.window_hist(wake, w.delta.ticks, w.file, w.line) {
                approx |= a;
                let max = window_max(&h, a, wake);
                if let Some(p) = hist::percentiles(&h) {
                    series.push((secs(w.end.ns_since(origin)), Percentiles { max, ..p }));
                }
                wake_run_max = wake_run_max.max(max);
                approx |= !hist::merge(&mut wake_run, &h);
            }
            if let Some((h, a)) = merger.window_hist(tick, w.delta.ticks, w.file, w.line) {
                approx |= a;
                tick_run_max = tick_run_max.max(window_max(&h, a, tick));
                approx |= !hist::merge(&mut tick_run, &h);
            }
            run_approx += u64::from(approx);
        }
        // The whole run is selected: its `final` histograms are exact and include the tail.
        if all_windows_selected {
            if let Some((wake, tick, file, line)) = &run.final_dist {
                let w = merger.window_hist(wake, 0, *file, *line).filter(|(_, a)| !a);
                let t = merger.window_hist(tick, 0, *file, *line).filter(|(_, a)| !a);
                if let (Some((w, _)), Some((t, _))) = (w, t) {
                    (wake_run_max, tick_run_max) = (w.max(), t.max());
                    wake_run = w;
                    tick_run = t;
                    run_approx = 0;
                }
            }
        }
        approximate_windows += run_approx;
        wake_max = wake_max.max(wake_run_max);
        tick_max = tick_max.max(tick_run_max);
        let _ = hist::merge(&mut wake_all, &wake_run);
        let _ = hist::merge(&mut tick_all, &tick_run);
        plot.windows.push(series);

        for m in &run.misses {
            if in_range(m.at) {
                seen(m.at);
                selected_misses.push((run_index, m));
            }
        }
        for r in run.solves.iter().filter(|r| in_range(r.at)) {
            seen(r.at);
            solver.records += 1;
            if r.rec.outcome != SolveOutcome::Superseded {
                solver.longest_ticks = Some(solver.longest_ticks.unwrap_or(0).max(u64::from(r.rec.ticks)));
            }
            slowest.push(SlowSolveReport {
                at: r.at,
                since_origin_ns: r.at.ns_since(origin),
                tick: r.rec.tick,
                command_seq: r.rec.command_seq,
                ticks: u64::from(r.rec.ticks),
                outcome: r.rec.outcome,
                file: r.file,
                line: r.line,
            });
        }
        for e in run.events.iter().filter(|e| in_range(e.at)) {
            seen(e.at);
            let secs_of = |t: Timestamp| secs(t.ns_since(origin));
            plot.events.push((secs_of(e.at), e.until.map(secs_of), e.rec.clone()));
            events.push(EventReport {
                at: e.at,
                since_origin_ns: e.at.ns_since(origin),
                until: e.until,
                file: e.file,
                line: e.line,
                record: e.rec.clone(),
            });
        }
    }
    events.truncate(opts.worst);

    let (Some(first), Some(last)) = (first, last) else {
        let span = runs.first().map(|r| r.first).zip(runs.iter().map(|r| r.last).max());
        return Err(ReviewError::NoRecordsInRange {
            since,
            until,
            log_first: span.map(|s| s.0),
            log_last: span.map(|s| s.1),
        });
    };

    // Misses: causes, worst, bursts.
    counts.miss_records = selected_misses.len() as u64;
    if counts.ticks.is_none() {
        counts.misses = counts.miss_records;
    }
    if let Some(ticks) = counts.ticks.filter(|&t| t > 0) {
        #[allow(clippy::cast_precision_loss)]
        let rate = counts.misses as f64 / ticks as f64;
        counts.miss_rate_percent = Some(rate * 100.0);
        counts.misses_per_million = Some(rate * 1e6);
    }
    let mut reports: Vec<MissReport> = Vec::with_capacity(selected_misses.len());
    for &(_, m) in &selected_misses {
        let cause = cause_of(&m.rec);
        let slot = match cause {
            Cause::LateWakeUp => &mut causes.late_wake_up,
            Cause::LongReceive => &mut causes.long_receive,
            Cause::LongCompute => &mut causes.long_compute,
            Cause::LongPublish => &mut causes.long_publish,
            Cause::NotRunning => &mut causes.not_running,
        };
        bump(slot, m.rec.lateness_ns, &m.rec.status);
        if m.rec.skipped_periods > 0 {
            causes.misses_with_skips += 1;
            causes.periods_skipped = causes.periods_skipped.saturating_add(m.rec.skipped_periods);
        }
        plot.misses.push((secs(m.at.ns_since(origin)), m.rec.lateness_ns));
        reports.push(MissReport {
            at: m.at,
            since_origin_ns: m.at.ns_since(origin),
            miss: m.rec.clone(),
            cause,
            file: m.file,
            line: m.line,
        });
    }
    let bursts = find_bursts(&selected_misses, opts.burst_gap_ns, opts.worst, origin);
    reports.sort_by(|a, b| b.miss.lateness_ns.cmp(&a.miss.lateness_ns).then(a.at.cmp(&b.at)));
    reports.truncate(opts.worst);
    slowest.sort_by(|a, b| b.ticks.cmp(&a.ticks).then(a.at.cmp(&b.at)));
    slowest.truncate(opts.worst);
    solver.slowest = slowest;

    let wake_p = hist::percentiles(&wake_all).map(|p| Percentiles { max: wake_max, ..p });
    let tick_p = hist::percentiles(&tick_all).map(|p| Percentiles { max: tick_max, ..p });
    let latency = Latency {
        wake_lateness: wake_p,
        tick_time: tick_p,
        samples: wake_all.len(),
        exact: approximate_windows == 0,
        approximate_windows,
    };
    plot.wake = (!wake_all.is_empty()).then_some(wake_all);
    plot.tick = (!tick_all.is_empty()).then_some(tick_all);

    let problems = Problems {
        corrupt_lines: corrupt.len() as u64,
        corrupt: corrupt.into_iter().take(LISTED_LINES).collect(),
        truncated_lines: truncated.len() as u64,
        truncated: truncated.into_iter().take(LISTED_LINES).collect(),
        bad_histograms: merger.bad.len() as u64,
        bad_histogram_lines: merger.bad.into_iter().take(LISTED_LINES).collect(),
    };
    let summary = ReviewSummary {
        files,
        runs: run_reports,
        origin,
        since,
        until,
        first,
        last,
        span_ns: u64::try_from(last.ns_since(first)).unwrap_or(0),
        counts,
        causes,
        solver,
        events,
        latency,
        worst: reports,
        bursts,
        problems,
        svg: opts.svg.clone(),
    };
    Ok((summary, plot))
}

/// A window's largest value: the published maximum when the histogram was rebuilt from it.
fn window_max(h: &Hist, approximate: bool, d: &Dist) -> u64 {
    if approximate {
        d.pct.max
    } else {
        h.max()
    }
}

fn bump(slot: &mut CauseCount, lateness: i64, status: &str) {
    slot.misses += 1;
    *slot.by_status.entry(status.to_string()).or_default() += 1;
    slot.worst_lateness_ns = Some(slot.worst_lateness_ns.map_or(lateness, |w| w.max(lateness)));
}

fn find_bursts(misses: &[(usize, &At<Miss>)], gap_ns: u64, listed: usize, origin: Timestamp) -> Bursts {
    // Per run, by scheduled time (the monotonic clock of that run).
    let mut by_run: BTreeMap<usize, Vec<&At<Miss>>> = BTreeMap::new();
    for &(run, m) in misses {
        by_run.entry(run).or_default().push(m);
    }
    let mut all = Vec::new();
    for (_, mut ms) in by_run {
        ms.sort_by_key(|m| m.rec.scheduled_ns);
        let mut group: Vec<&At<Miss>> = Vec::new();
        for m in ms {
            if let Some(prev) = group.last() {
                if m.rec.scheduled_ns.saturating_sub(prev.rec.scheduled_ns) > gap_ns {
                    close_burst(&group, origin, &mut all);
                    group.clear();
                }
            }
            group.push(m);
        }
        close_burst(&group, origin, &mut all);
    }
    let count = all.len() as u64;
    let in_bursts = all.iter().map(|b| b.misses).sum();
    all.sort_by(|a, b| b.misses.cmp(&a.misses).then(b.worst_lateness_ns.cmp(&a.worst_lateness_ns)));
    all.truncate(listed);
    all.sort_by_key(|b| b.start);
    Bursts { gap_ns, count, misses: in_bursts, listed: all }
}

fn close_burst(group: &[&At<Miss>], origin: Timestamp, out: &mut Vec<Burst>) {
    let (Some(first), Some(last)) = (group.first(), group.last()) else {
        return;
    };
    if group.len() < 2 {
        return;
    }
    out.push(Burst {
        start: first.at,
        since_origin_ns: first.at.ns_since(origin),
        duration_ns: last.rec.finished_ns.max(last.rec.scheduled_ns).saturating_sub(first.rec.scheduled_ns),
        misses: group.len() as u64,
        worst_lateness_ns: group.iter().map(|m| m.rec.lateness_ns).max().unwrap_or(0),
    });
}

#[cfg(test)]
mod cause_tests {
    use super::{cause_of, Cause};
    use crate::schema::Miss;

    /// A miss 1.5 ms late whose compute phase took 1.5 ms of wall time.
    fn long_compute(cpu_ns: Option<u64>) -> Miss {
        Miss { cpu_ns, ..Miss::new(1, 0, 1_000, 1_510_000, 100_000, 1_500_000, 9_000, 14) }
    }

    #[test]
    fn a_long_compute_is_the_daemons_only_if_the_thread_ran_for_at_least_half_of_it() {
        assert_eq!(cause_of(&long_compute(None)), Cause::LongCompute, "not measured: by phase");
        assert_eq!(cause_of(&long_compute(Some(1_400_000))), Cause::LongCompute);
        assert_eq!(cause_of(&long_compute(Some(20_000))), Cause::NotRunning);
        // A late wake-up stays one whatever the CPU time.
        let late =
            Miss { cpu_ns: Some(1_000), ..Miss::new(1, 0, 900_000, 1_000_000, 100_000, 50_000, 5_000, 9) };
        assert_eq!(cause_of(&late), Cause::LateWakeUp);
    }

    #[test]
    fn the_time_between_the_wake_and_compute_is_the_receive_phase() {
        // Woke 30 µs late, compute 4 µs, publish 2 µs, done 185 µs after the wake: 149 µs went
        // to the reads (a miss of the 10 kHz jump stream, once labelled a late wake-up).
        let m = Miss::new(1, 0, 30_000, 215_000, 100_000, 4_000, 2_000, 1);
        assert_eq!(cause_of(&m), Cause::LongReceive);
        // The same tick with the time in compute instead.
        let m = Miss::new(1, 0, 30_000, 215_000, 100_000, 179_000, 2_000, 1);
        assert_eq!(cause_of(&m), Cause::LongCompute);
    }
}
