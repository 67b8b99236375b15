//! The text report: aligned tables, durations in µs/ms/s, the worst first.
//!
//! Written for an engineer skimming after a shift: a headline, then counts, causes, latency,
//! the worst misses and bursts, and last what could not be read.

use std::io::{self, Write};

use crate::input::LineRef;
use crate::report::{CauseCount, ReviewSummary};
use crate::schema::{DeadlineRecord, Episode};
use crate::schema::{Percentiles, Totals};
use crate::time::{human_ns, human_ns_signed, Timestamp};

/// Column alignment.
#[derive(Debug, Clone, Copy)]
enum Align {
    Left,
    Right,
}

/// A table: rows of cells, padded to the widest cell per column.
#[derive(Debug)]
struct Table {
    align: Vec<Align>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn new(align: &[Align]) -> Self {
        Self { align: align.to_vec(), rows: Vec::new() }
    }

    fn row<I: IntoIterator<Item = String>>(&mut self, cells: I) {
        self.rows.push(cells.into_iter().collect());
    }

    /// A row of a count: its name, the count with thousands separators, a note.
    fn count(&mut self, name: &str, n: u64, note: impl Into<String>) {
        self.row([name.to_owned(), thousands(n), note.into()]);
    }

    /// [`count`](Self::count) where `n` is not zero (a count a run may not have).
    fn count_nonzero(&mut self, name: &str, n: u64, note: impl Into<String>) {
        if n > 0 {
            self.count(name, n, note);
        }
    }

    fn write(&self, out: &mut dyn Write, indent: &str) -> io::Result<()> {
        let cols = self.rows.iter().map(Vec::len).max().unwrap_or(0);
        let width = |c: usize| {
            self.rows.iter().filter_map(|r| r.get(c)).map(|s| s.chars().count()).max().unwrap_or(0)
        };
        let widths: Vec<usize> = (0..cols).map(width).collect();
        for row in &self.rows {
            let mut line = String::from(indent);
            for (c, cell) in row.iter().enumerate() {
                let w = widths.get(c).copied().unwrap_or(0);
                let pad = " ".repeat(w.saturating_sub(cell.chars().count()));
                if c > 0 {
                    line.push_str("  ");
                }
                match self.align.get(c).copied().unwrap_or(Align::Left) {
                    Align::Left => {
                        line.push_str(cell);
                        line.push_str(&pad);
                    }
                    Align::Right => {
                        line.push_str(&pad);
                        line.push_str(cell);
                    }
                }
            }
            writeln!(out, "{}", line.trim_end())?;
        }
        Ok(())
    }
}

/// `1234567` -> `1 234 567`.
pub(crate) fn thousands(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::with_capacity(s.len() + s.len() / 3);
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// An offset from the origin as `+HH:MM:SS.mmm`.
pub(crate) fn offset(ns: i64) -> String {
    let sign = if ns < 0 { "-" } else { "+" };
    let ms = ns.unsigned_abs() / 1_000_000;
    let (h, m, s, milli) = (ms / 3_600_000, ms / 60_000 % 60, ms / 1000 % 60, ms % 1000);
    format!("{sign}{h:02}:{m:02}:{s:02}.{milli:03}")
}

fn pct_row(name: &str, p: Option<&Percentiles>) -> Vec<String> {
    let mut row = vec![name.to_string()];
    match p {
        Some(p) => row.extend([p.p50, p.p90, p.p99, p.p999, p.max].map(human_ns)),
        None => row.push("no data".into()),
    }
    row
}

fn line_ref(s: &ReviewSummary, l: &LineRef) -> String {
    let path = s.files.get(l.file).map_or_else(|| "?".into(), |f| f.path.display().to_string());
    format!("{path}:{}", l.line)
}

fn share(part: u64, whole: u64) -> String {
    if whole == 0 {
        return "-".into();
    }
    #[allow(clippy::cast_precision_loss)]
    let p = part as f64 * 100.0 / whole as f64;
    format!("{p:.1} %")
}

/// Writes the text report.
pub(crate) fn render(s: &ReviewSummary, out: &mut dyn Write) -> io::Result<()> {
    let runs = s.runs.len();
    writeln!(
        out,
        "dujd deadline review: {} file{}, {} run{}, {} → {} ({})",
        s.files.len(),
        plural(s.files.len()),
        runs,
        plural(runs),
        s.first.short(),
        s.last.short(),
        human_ns(s.span_ns)
    )?;

    writeln!(out, "\nFiles")?;
    let mut t = Table::new(&[Align::Left, Align::Left, Align::Right, Align::Right, Align::Left]);
    for f in &s.files {
        t.row([
            f.path.display().to_string(),
            match (f.recording, f.gzip) {
                (true, _) => "recording".into(),
                (false, true) => "gzip".into(),
                (false, false) => "plain".into(),
            },
            format!("{} lines", thousands(f.lines)),
            format!("{} records", thousands(f.records)),
            f.error.clone().map(|e| format!("! {e}")).unwrap_or_default(),
        ]);
    }
    t.write(out, "  ")?;

    writeln!(out, "\nRuns")?;
    for (i, r) in s.runs.iter().enumerate() {
        let head = match &r.start {
            Some(st) => format!(
                "{} · {} Hz (period {}, deadline {}) · {} · {} · pid {} · {}",
                st.manipulator,
                st.rate_hz,
                human_ns(st.period_ns),
                human_ns(st.deadline_ns),
                if st.cpu < 0 { "unpinned".into() } else { format!("cpu {}", st.cpu) },
                if st.priority > 0 { format!("FIFO {}", st.priority) } else { "not FIFO".into() },
                st.pid,
                st.config
            ),
            None => "no start record in the logs (started before them?)".into(),
        };
        writeln!(out, "  #{}  {head}", i + 1)?;
        writeln!(
            out,
            "      {} → {} ({}), {}",
            r.first.short(),
            r.last.short(),
            human_ns(u64::try_from(r.last.ns_since(r.first)).unwrap_or(0)),
            if r.clean_stop {
                "stopped cleanly (final record)"
            } else {
                "no final record (still running, or killed)"
            }
        )?;
    }

    let bound = |b: Option<Timestamp>| {
        b.map_or_else(|| "…".into(), |t| format!("{} ({})", t.short(), offset(t.ns_since(s.origin))))
    };
    if s.since.is_some() || s.until.is_some() {
        writeln!(
            out,
            "\nSelection  {} → {}, offsets from {}",
            bound(s.since),
            bound(s.until),
            s.origin.short()
        )?;
    }

    let c = &s.counts;
    writeln!(out, "\nCounts")?;
    let mut t = Table::new(&[Align::Left, Align::Right, Align::Left]);
    t.row([
        "ticks".into(),
        c.ticks.map_or_else(|| "unknown".into(), thousands),
        format!("({} windows)", thousands(c.windows)),
    ]);
    let rate = match (c.miss_rate_percent, c.misses_per_million) {
        (Some(p), Some(m)) => format!("{p:.4} % · {m:.1} per million ticks"),
        _ => "rate unknown (no summary records)".into(),
    };
    t.count("misses", c.misses, rate);
    t.count("miss records", c.miss_records, "");
    t.count(
        "records lost",
        c.totals.records_lost,
        match (c.totals.records_lost, c.totals.recorded_ticks_lost) {
            (0, _) => String::new(),
            (_, 0) => "(miss records dropped: the logger's ring was full)".into(),
            (_, r) => format!(
                "(records dropped: a ring was full; {} of them ticks of the flight recording)",
                thousands(r)
            ),
        },
    );
    t.count("rejected commands", c.totals.rejected, "");
    t.count("unreachable commands", c.totals.unreachable, "");
    t.count("stale ticks", c.totals.stale_ticks, "(held: no fresh command)");
    t.count("damped ticks", c.totals.damped_ticks, "(near a singularity)");
    t.count("port errors", c.totals.port_errors, "");
    t.count_nonzero("log write errors", c.totals.log_write_errors, "(lines the daemon could not write)");
    t.count("skipped periods", c.totals.skipped_periods, "");
    count_rows(&mut t, &c.totals);
    t.write(out, "  ")?;

    render_solver(s, out)?;
    render_teleop(&c.totals, out)?;
    render_events(s, out)?;

    let k = &s.causes;
    writeln!(out, "\nMisses by cause (dominant phase)")?;
    let mut t = Table::new(&[Align::Left, Align::Right, Align::Right, Align::Right, Align::Left]);
    t.row(["".into(), "misses".into(), "share".into(), "worst".into(), "tick status".into()]);
    let total = c.miss_records;
    let cause_row = |name: &str, cc: &CauseCount| {
        let mut statuses: Vec<(&String, &u64)> = cc.by_status.iter().collect();
        statuses.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        vec![
            name.to_string(),
            thousands(cc.misses),
            share(cc.misses, total),
            cc.worst_lateness_ns.map_or_else(|| "-".into(), human_ns_signed),
            statuses.iter().map(|(s, n)| format!("{s} {}", thousands(**n))).collect::<Vec<_>>().join(", "),
        ]
    };
    t.row(cause_row("late wake-up", &k.late_wake_up));
    t.row(cause_row("long receive", &k.long_receive));
    t.row(cause_row("long compute", &k.long_compute));
    t.row(cause_row("long publish", &k.long_publish));
    t.row(cause_row("not running", &k.not_running));
    t.write(out, "  ")?;
    writeln!(
        out,
        "  {} miss{} skipped periods ({} period{} skipped)",
        thousands(k.misses_with_skips),
        if k.misses_with_skips == 1 { "" } else { "es" },
        thousands(k.periods_skipped),
        plural(usize::try_from(k.periods_skipped).unwrap_or(2))
    )?;

    let l = &s.latency;
    let quality = if l.exact {
        "exact, merged hdr histograms".to_string()
    } else {
        format!("APPROXIMATE: {} window(s) without a usable histogram", l.approximate_windows)
    };
    writeln!(out, "\nLatency over the selection ({} ticks; {quality})", thousands(l.samples))?;
    let mut t =
        Table::new(&[Align::Left, Align::Right, Align::Right, Align::Right, Align::Right, Align::Right]);
    t.row(["".into(), "p50".into(), "p90".into(), "p99".into(), "p99.9".into(), "max".into()]);
    t.row(pct_row("wake lateness", l.wake_lateness.as_ref()));
    t.row(pct_row("tick time", l.tick_time.as_ref()));
    t.write(out, "  ")?;

    writeln!(
        out,
        "\nWorst {} miss{} (by lateness)",
        s.worst.len(),
        if s.worst.len() == 1 { "" } else { "es" }
    )?;
    if s.worst.is_empty() {
        writeln!(out, "  none")?;
    } else {
        let mut t = Table::new(&[
            Align::Left,
            Align::Left,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Right,
            Align::Left,
            Align::Right,
            Align::Right,
            Align::Left,
        ]);
        t.row(
            [
                "time (UTC)",
                "since start",
                "tick",
                "lateness",
                "wake",
                "compute",
                "publish",
                "skip",
                "status",
                "iter",
                "branch",
                "cause",
            ]
            .map(String::from),
        );
        for r in &s.worst {
            let m = &r.miss;
            t.row([
                r.at.short(),
                offset(r.since_origin_ns),
                m.tick.to_string(),
                human_ns_signed(m.lateness_ns),
                human_ns(m.wake_lateness_ns),
                human_ns(m.compute_ns),
                human_ns(m.publish_ns),
                m.skipped_periods.to_string(),
                m.status.clone(),
                m.iterations.to_string(),
                m.branch.to_string(),
                r.cause.label().to_string(),
            ]);
        }
        t.write(out, "  ")?;
    }

    let b = &s.bursts;
    writeln!(
        out,
        "\nBursts (misses ≤ {} apart): {} burst{}, {} misses in bursts",
        human_ns(b.gap_ns),
        thousands(b.count),
        plural(usize::try_from(b.count).unwrap_or(2)),
        thousands(b.misses)
    )?;
    if !b.listed.is_empty() {
        if b.count > b.listed.len() as u64 {
            writeln!(out, "  the {} largest:", b.listed.len())?;
        }
        let mut t = Table::new(&[Align::Left, Align::Left, Align::Right, Align::Right, Align::Right]);
        t.row(["start (UTC)", "since start", "duration", "misses", "worst"].map(String::from));
        for x in &b.listed {
            t.row([
                x.start.short(),
                offset(x.since_origin_ns),
                human_ns(x.duration_ns),
                x.misses.to_string(),
                human_ns_signed(x.worst_lateness_ns),
            ]);
        }
        t.write(out, "  ")?;
    }

    let p = &s.problems;
    writeln!(out, "\nLine problems")?;
    let lists: [(&str, u64, &Vec<LineRef>); 3] = [
        ("corrupt lines", p.corrupt_lines, &p.corrupt),
        ("truncated lines", p.truncated_lines, &p.truncated),
        ("bad histograms", p.bad_histograms, &p.bad_histogram_lines),
    ];
    for (name, n, list) in lists {
        writeln!(out, "  {name:<16}{:>6}", thousands(n))?;
        let mut t = Table::new(&[Align::Left, Align::Left]);
        for l in list {
            t.row([line_ref(s, l), l.reason.to_string()]);
        }
        t.write(out, "      ")?;
        if n > list.len() as u64 {
            writeln!(out, "      … and {} more", thousands(n - list.len() as u64))?;
        }
    }
    if let Some(svg) = &s.svg {
        writeln!(out, "\nSVG written to {}", svg.display())?;
    }
    Ok(())
}

/// The counts of the drive, the path and the remote copies, those that are not zero (a log
/// written before they were counted has none).
fn count_rows(t: &mut Table, totals: &Totals) {
    let (d, p, r) = (&totals.drive, &totals.path, &totals.remote);
    t.count_nonzero(
        "drive faults",
        d.faults,
        "(stale state, following error, stall: a controlled stop each)",
    );
    t.count_nonzero(
        "stall faults",
        d.stall_faults,
        format!("(longest time lost between ticks {})", human_ns(d.longest_stall_ns)),
    );
    if d.stall_faults == 0 && d.longest_stall_ns > 0 {
        t.row([
            "longest stall".into(),
            human_ns(d.longest_stall_ns),
            "(periods lost between two ticks)".into(),
        ]);
    }
    t.count_nonzero(
        "joint states rejected",
        d.rejected_states,
        "(not used: non-finite, missing, outside the limits)",
    );
    t.count_nonzero("branch changes refused", d.branch_changes_refused, "(the command did not allow one)");
    t.count_nonzero(
        "path jumps",
        p.path_jumps,
        "(a command too far from the one before: the path restarted)",
    );
    t.count_nonzero("unaligned stamps", p.unaligned_stamps, "(placed at the tick that received them)");
    t.count_nonzero("remote commands taken", r.commands_accepted, "(ticks with a new remote command)");
    t.count_nonzero(
        "remote commands ignored",
        r.commands_ignored,
        "(a local controller present, or not accepted)",
    );
    t.count_nonzero("remote port errors", r.port_errors, "");
}

/// The twist and jog counters, when the run had any.
fn render_teleop(totals: &Totals, out: &mut dyn Write) -> io::Result<()> {
    if !totals.had_teleop() {
        return Ok(());
    }
    let v = &totals.teleop;
    writeln!(out, "\nTwists and jogs (teleop)")?;
    let mut t = Table::new(&[Align::Left, Align::Right, Align::Left]);
    t.count("kind switches", v.kind_switches, "(one command kind took over from another)");
    t.count("refused by kind", v.kind_refused_commands, "(another kind was followed: the switch rule)");
    t.count(
        "guard decelerating",
        v.guard_decelerate_ticks,
        "ticks (`decelerate-*`: slowed near a singularity, collision, the fence or a limit)",
    );
    t.count("guard halting", v.guard_halt_ticks, "ticks (`halt-*`: the motion held)");
    t.count("guard stops", v.guard_stops, "(brakes: a margin would have broken)");
    t.count("speed limited", v.speed_limited_ticks, "setpoints (asked faster than the limits)");
    t.count("receive errors", v.velocity_receive_errors, "(on twist_command and joint_jog_command)");
    t.write(out, "  ")
}

/// Full solves that did not fit in one tick's budget.
fn render_solver(s: &ReviewSummary, out: &mut dyn Write) -> io::Result<()> {
    let v = &s.solver;
    writeln!(out, "\nFull solves over their tick budget")?;
    let mut t = Table::new(&[Align::Left, Align::Right, Align::Left]);
    t.count("full solves", v.full_solves, "(the tracked branch failed, or there was none)");
    t.count(
        "ticks over budget",
        v.overrun_ticks,
        "(held the last setpoint as `solving`; the solve went on next tick)",
    );
    t.count(
        "over several ticks",
        v.multi_tick_solves,
        v.longest_ticks.map_or_else(String::new, |n| format!("(longest {n} ticks)")),
    );
    t.count("superseded", v.superseded_solves, "(abandoned for a newer pose)");
    t.count(
        "slow-solve records",
        v.records,
        if v.records_suppressed > 0 {
            format!("({} more not written: rate limit)", thousands(v.records_suppressed))
        } else {
            String::new()
        },
    );
    t.write(out, "  ")?;
    if !v.slowest.is_empty() {
        writeln!(out, "  the slowest:")?;
        let mut t =
            Table::new(&[Align::Left, Align::Left, Align::Right, Align::Right, Align::Right, Align::Left]);
        t.row(["time (UTC)", "since start", "tick", "command", "ticks", "outcome"].map(String::from));
        for x in &v.slowest {
            t.row([
                x.at.short(),
                offset(x.since_origin_ns),
                x.tick.to_string(),
                x.command_seq.to_string(),
                x.ticks.to_string(),
                x.outcome.as_str().to_owned(),
            ]);
        }
        t.write(out, "  ")?;
    }
    Ok(())
}

/// What an event record says, in a line.
pub(crate) fn event_detail(r: &DeadlineRecord) -> String {
    let episode = |e: &Episode| {
        format!(
            "{} ticks over {}{}",
            thousands(e.ticks),
            human_ns(e.duration_ns()),
            if e.open { " (open: the run stopped during it)" } else { "" }
        )
    };
    match r {
        DeadlineRecord::Restart(x) => format!(
            "removed the stale resources of {} dead iceoryx2 node(s){}",
            x.dead_nodes_removed,
            if x.dead_nodes_failed > 0 {
                format!(", {} could not be removed", x.dead_nodes_failed)
            } else {
                String::new()
            }
        ),
        DeadlineRecord::Unreachable(x) => format!(
            "command {}: closest solution {}",
            x.command_seq,
            x.closest_cpe_m.map_or_else(|| "none".to_owned(), |c| format!("{c:.4} m away"))
        ),
        DeadlineRecord::Rejected(x) => format!("command {}: {}", x.command_seq, x.reason),
        DeadlineRecord::Damped(e) => format!(
            "{}, min |det J| {}",
            episode(e),
            e.min_abs_det_j.map_or_else(|| "?".to_owned(), |d| format!("{d:.3e}"))
        ),
        DeadlineRecord::Stale(e) => episode(e),
        DeadlineRecord::PortError(x) => {
            format!("{} port: {} failed (error {} of the run)", x.port, x.operation, x.total)
        }
        DeadlineRecord::Drive(x) => format!("{}: {}", x.what, x.detail),
        other => other.event().to_owned(),
    }
}

/// The event records, kind by kind.
fn render_events(s: &ReviewSummary, out: &mut dyn Write) -> io::Result<()> {
    writeln!(out, "\nEvents")?;
    for (name, list) in s.events.lists() {
        let suppressed = if list.suppressed > 0 {
            format!("  ({} more not written: rate limit)", thousands(list.suppressed))
        } else {
            String::new()
        };
        writeln!(out, "  {name:<22}{:>6}{suppressed}", thousands(list.records))?;
        if list.listed.is_empty() {
            continue;
        }
        if list.records > list.listed.len() as u64 {
            writeln!(out, "      the first {}:", list.listed.len())?;
        }
        let mut t = Table::new(&[Align::Left, Align::Left, Align::Left, Align::Left]);
        for e in &list.listed {
            t.row([
                e.at.short(),
                offset(e.since_origin_ns),
                e.until.map_or_else(String::new, |u| format!("→ {}", u.short())),
                event_detail(&e.record),
            ]);
        }
        t.write(out, "      ")?;
    }
    Ok(())
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}
