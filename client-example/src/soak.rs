//! `duj-client soak`: replay a trajectory into a running dujd for a long time and check
//! everything on the way.
//!
//! The loop is [`crate::run::run`]'s (publish on absolute deadlines, drain the setpoints at least
//! every [`POLL_NS`]) plus what only a long run needs:
//!
//! - **Which daemon answers.** The pid of the process holding the setpoint service's one
//!   publisher slot, as iceoryx2 lists it ([`ControllerPorts::setpoint_publisher_pid`], the
//!   same lookup the ports use to name the holder of a busy slot). It is read once a second, and before every drain while no setpoint has
//!   arrived for [`SILENT_NS`]: a restarted daemon registers its publisher before it can send
//!   its first setpoint, so the client knows it is another process before the first setpoint
//!   arrives, even if `seq` happens to go on upwards. A `seq` that goes backwards counts as a
//!   restart too (see [`Checker::expect_restart`]).
//! - **The daemon's memory**: `VmRSS` of that pid (or `--daemon-pid`) from `/proc/PID/status`,
//!   once a second, per process: after a restart the new process has its own baseline.
//! - **The daemon's `LoopStatus`**, summed over daemon processes: the counters restart with the
//!   daemon, so each process's last status is added up ([`StatusTotals`]).
//! - **Progress** on stderr: one line redrawn with `\r` on a terminal, a plain line every 5 s
//!   otherwise.
//! - **Criteria** (`--max-lost`, ...): each one PASS or FAIL with the measured value; any FAIL
//!   makes the exit code 5.
//!
//! The command publisher is never reopened across a daemon restart: iceoryx2 connects it to
//! the new daemon's subscriber (and the setpoint subscriber to the new publisher) inside the next
//! `send`/`receive`, once the new daemon has removed the dead one's resources.

use std::fmt::Write as _;
use std::io::{IsTerminal as _, Write as _};
use std::sync::atomic::{AtomicBool, Ordering};

use messages::clock::monotonic_now_ns;
use messages::ports::ControllerPorts;
use messages::LoopStatus;
use serde::Serialize;

use crate::checker::Checker;
use crate::cli::SoakArgs;
use crate::report::{LoopCounters, LoopStatusReport, Report};
use crate::run::{drain, finish_run, sleep_until, Outcome, Plan, POLL_NS};

const NS_PER_S: f64 = 1e9;
/// No setpoint for this long: look for a new daemon process before every drain, ns.
pub const SILENT_NS: u64 = 20_000_000;
/// How often the daemon's pid and memory are read while setpoints flow, ns.
pub const SAMPLE_NS: u64 = 1_000_000_000;
/// How often the daemon's `LoopStatus` is read (it publishes at about 10 Hz), ns.
pub const STATUS_NS: u64 = 100_000_000;
/// Progress redraw period on a terminal, ns.
pub const TTY_PROGRESS_NS: u64 = 250_000_000;
/// Progress line period when stderr is not a terminal, ns.
pub const PLAIN_PROGRESS_NS: u64 = 5_000_000_000;
/// A new daemon's `LoopStatus` is recognised by its start time (stamp − (ticks + skipped) ×
/// period) moving by more than this, ns, or by its `seq` going back.
pub const START_TOLERANCE_NS: i128 = 50_000_000;
/// Daemon processes remembered one by one in the report.
pub const MAX_PROCESSES: usize = 100;

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Not at all (`--quiet`).
    Off,
    /// One line on a terminal, redrawn in place.
    Tty,
    /// A line every 5 s (stderr is a file or a pipe).
    Plain,
}

impl Progress {
    /// `Tty` if stderr is a terminal, else `Plain`; `Off` if `quiet`.
    pub fn detect(quiet: bool) -> Self {
        if quiet {
            Progress::Off
        } else if std::io::stderr().is_terminal() {
            Progress::Tty
        } else {
            Progress::Plain
        }
    }
}

/// What to soak.
#[derive(Debug, Clone)]
pub struct SoakPlan {
    /// The replay (pattern, rate, duration; no faults, no pause).
    pub plan: Plan,
    /// The soak options (criteria, `--daemon-pid`).
    pub args: SoakArgs,
    /// The trajectory's length, s.
    pub trajectory_duration_s: f64,
    /// Progress display.
    pub progress: Progress,
}

/// `VmRSS` of `pid`, kB (`None`: no such process, a zombie, or `/proc` unreadable).
pub fn vm_rss_kb(pid: i32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    parse_vm_rss_kb(&status)
}

/// The `VmRSS:` line of a `/proc/PID/status` text, kB.
pub fn parse_vm_rss_kb(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line["VmRSS:".len()..].trim().trim_end_matches("kB").trim().parse().ok()
}

/// The resident memory of one daemon process over the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RssProcess {
    /// The pid.
    pub pid: i32,
    /// First sample, kB.
    pub start_kb: u64,
    /// The first sample at least the warm-up after the first (the first sample if the run
    /// ended before), kB: what growth is measured from.
    pub baseline_kb: u64,
    /// Last sample, kB.
    pub end_kb: u64,
    /// Largest sample, kB.
    pub max_kb: u64,
    /// Samples taken.
    pub samples: u64,
    /// Whether the baseline was taken after the warm-up (else it is the first sample).
    pub warmed_up: bool,
    #[serde(skip)]
    first_ns: u64,
}

impl RssProcess {
    /// Last sample − baseline, kB (negative: it shrank).
    pub fn growth_kb(&self) -> i64 {
        self.end_kb as i64 - self.baseline_kb as i64
    }
}

/// RSS samples, per daemon process in the order they appeared.
#[derive(Debug, Clone, Default)]
pub struct RssTrack {
    warmup_ns: u64,
    processes: Vec<RssProcess>,
    dropped_processes: u64,
    failed_reads: u64,
}

impl RssTrack {
    /// A track whose baselines are taken `warmup_ns` after each process's first sample.
    pub fn new(warmup_ns: u64) -> Self {
        Self { warmup_ns, ..Self::default() }
    }

    /// Records a sample of `pid` taken at `now_ns` (`kb: None`: it could not be read).
    pub fn record(&mut self, pid: i32, kb: Option<u64>, now_ns: u64) {
        let Some(kb) = kb else {
            self.failed_reads += 1;
            return;
        };
        let full = self.processes.len() >= MAX_PROCESSES;
        let warmup_ns = self.warmup_ns;
        match self.processes.last_mut() {
            Some(p) if p.pid == pid => {
                p.end_kb = kb;
                p.max_kb = p.max_kb.max(kb);
                p.samples += 1;
                if !p.warmed_up && now_ns.saturating_sub(p.first_ns) >= warmup_ns {
                    p.baseline_kb = kb;
                    p.warmed_up = true;
                }
            }
            _ if full => self.dropped_processes += 1,
            _ => self.processes.push(RssProcess {
                pid,
                start_kb: kb,
                baseline_kb: kb,
                end_kb: kb,
                max_kb: kb,
                samples: 1,
                first_ns: now_ns,
                warmed_up: warmup_ns == 0,
            }),
        }
    }

    /// The newest sample, kB.
    pub fn latest_kb(&self) -> Option<u64> {
        self.processes.last().map(|p| p.end_kb)
    }

    /// The largest growth of any one process that outlived its warm-up, kB; if none did (a
    /// run shorter than the warm-up), the largest growth from the first samples.
    pub fn max_growth_kb(&self) -> Option<i64> {
        let warm = self.processes.iter().filter(|p| p.warmed_up).map(RssProcess::growth_kb).max();
        warm.or_else(|| self.processes.iter().map(RssProcess::growth_kb).max())
    }

    /// The report section (`None` if no sample was ever read).
    pub fn report(&self) -> Option<RssReport> {
        let first = self.processes.first()?;
        let last = self.processes.last()?;
        Some(RssReport {
            pid_start: first.pid,
            pid_end: last.pid,
            start_kb: first.start_kb,
            warmup_s: self.warmup_ns as f64 * 1e-9,
            end_kb: last.end_kb,
            max_kb: self.processes.iter().map(|p| p.max_kb).max().unwrap_or(0),
            growth_kb: self.max_growth_kb().unwrap_or(0),
            failed_reads: self.failed_reads,
            processes_not_listed: self.dropped_processes,
            processes: self.processes.clone(),
        })
    }
}

/// The daemon's memory in the report.
#[derive(Debug, Clone, Serialize)]
pub struct RssReport {
    /// The pid of the first sample.
    pub pid_start: i32,
    /// The pid of the last sample.
    pub pid_end: i32,
    /// VmRSS at the first sample, kB.
    pub start_kb: u64,
    /// The warm-up before each process's baseline, s.
    pub warmup_s: f64,
    /// VmRSS at the last sample, kB.
    pub end_kb: u64,
    /// The largest VmRSS seen, kB.
    pub max_kb: u64,
    /// The largest growth (last sample − baseline) of any one daemon process that outlived the
    /// warm-up (of any process if none did), kB.
    pub growth_kb: i64,
    /// Samples that could not be read (the daemon was gone).
    pub failed_reads: u64,
    /// Daemon processes after the first [`MAX_PROCESSES`], sampled but not listed.
    pub processes_not_listed: u64,
    /// Per daemon process.
    pub processes: Vec<RssProcess>,
}

/// `LoopStatus` counters summed over daemon processes, and the worst window percentiles.
#[derive(Debug, Clone, Default)]
pub struct StatusTotals {
    period_ns: u64,
    /// Sum of the last status of every daemon process before the current one.
    done: Counters,
    current: Option<LoopStatus>,
    /// Status messages received.
    pub messages: u64,
    /// Daemon processes seen (by their status messages).
    pub daemons: u64,
    wake_p99_max_ns: u64,
    tick_p99_max_ns: u64,
    wake_max_ns: u64,
    tick_max_ns: u64,
}

/// What [`StatusTotals`] sums over daemon processes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Counters {
    daemon: LoopCounters,
    log_records_lost: u64,
}

impl Counters {
    fn of(s: &LoopStatus) -> Self {
        Self { daemon: LoopCounters::of(s), log_records_lost: s.log_records_lost }
    }

    fn plus(self, o: Self) -> Self {
        Self {
            daemon: self.daemon.plus(o.daemon),
            log_records_lost: self.log_records_lost + o.log_records_lost,
        }
    }
}

impl StatusTotals {
    /// Totals for a daemon running with this period.
    pub fn new(period_ns: u64) -> Self {
        Self { period_ns: period_ns.max(1), ..Self::default() }
    }

    /// When the daemon that sent `s` started, estimated from its counters, ns.
    fn start_estimate_ns(&self, s: &LoopStatus) -> i128 {
        i128::from(s.stamp_ns) - i128::from(s.ticks + s.skipped_periods) * i128::from(self.period_ns)
    }

    /// Takes in a status message.
    pub fn on_status(&mut self, s: &LoopStatus) {
        self.messages += 1;
        match self.current {
            None => self.daemons += 1,
            Some(cur) => {
                let moved = (self.start_estimate_ns(s) - self.start_estimate_ns(&cur)).abs();
                if s.seq <= cur.seq || s.ticks < cur.ticks || moved > START_TOLERANCE_NS {
                    self.done = self.done.plus(Counters::of(&cur));
                    self.daemons += 1;
                }
            }
        }
        self.current = Some(*s);
        self.wake_p99_max_ns = self.wake_p99_max_ns.max(s.wake_lateness_ns[LoopStatus::P99]);
        self.tick_p99_max_ns = self.tick_p99_max_ns.max(s.tick_duration_ns[LoopStatus::P99]);
        self.wake_max_ns = self.wake_max_ns.max(s.wake_lateness_ns[LoopStatus::MAX]);
        self.tick_max_ns = self.tick_max_ns.max(s.tick_duration_ns[LoopStatus::MAX]);
    }

    fn totals(&self) -> Option<Counters> {
        self.current.map(|cur| self.done.plus(Counters::of(&cur)))
    }

    /// Deadline misses over every daemon process (`None` before the first status).
    pub fn deadline_misses(&self) -> Option<u64> {
        self.totals().map(|t| t.daemon.deadline_misses)
    }

    /// The totals in the form of the other patterns' `loop_status` (p99 values: the largest
    /// window p99 seen).
    pub fn loop_status_report(&self) -> Option<LoopStatusReport> {
        let t = self.totals()?;
        Some(LoopStatusReport {
            counters: t.daemon,
            wake_lateness_p99_us: self.wake_p99_max_ns as f64 * 1e-3,
            tick_duration_p99_us: self.tick_p99_max_ns as f64 * 1e-3,
        })
    }

    /// The soak report's `loop_status` extras.
    pub fn report(&self) -> StatusExtras {
        StatusExtras {
            messages: self.messages,
            daemons: self.daemons,
            log_records_lost: self.totals().map_or(0, |t| t.log_records_lost),
            wake_lateness_max_us: self.wake_max_ns as f64 * 1e-3,
            tick_duration_max_us: self.tick_max_ns as f64 * 1e-3,
        }
    }
}

/// What the soak adds to `loop_status`.
#[derive(Debug, Clone, Serialize)]
pub struct StatusExtras {
    /// Status messages received.
    pub messages: u64,
    /// Daemon processes they came from.
    pub daemons: u64,
    /// Log records the daemons dropped.
    pub log_records_lost: u64,
    /// The largest wake-up lateness of any window, µs.
    pub wake_lateness_max_us: f64,
    /// The longest tick of any window, µs.
    pub tick_duration_max_us: f64,
}

/// How the soak went, besides what the checker saw.
#[derive(Debug, Clone)]
pub struct SoakOutcome {
    /// The loop's counters (as for the other patterns).
    pub run: Outcome,
    /// `LoopStatus` totals.
    pub status: StatusTotals,
    /// Daemon memory.
    pub rss: RssTrack,
    /// Distinct daemon pids seen on the setpoint publisher, in order.
    pub pids: Vec<i32>,
}

/// The state of the loop that is not the checker's.
struct Soak<'a> {
    plan: &'a SoakPlan,
    out: SoakOutcome,
    known_pid: Option<i32>,
    /// Restarts the checker had counted when the last pid change was attributed.
    restarts_attributed: u64,
    silence_noted: bool,
    tty_line_open: bool,
}

impl Soak<'_> {
    /// Prints a message on its own line (clearing the progress line on a terminal).
    fn note(&mut self, message: &str) {
        if self.plan.progress == Progress::Off {
            return;
        }
        if std::mem::replace(&mut self.tty_line_open, false) {
            eprint!("\r\x1b[K");
        }
        eprintln!("duj-client: {message}");
    }

    /// Reads the publisher's pid; a new one means another daemon process answers from now on.
    fn poll_pid(&mut self, ports: &ControllerPorts, checker: &mut Checker) {
        let Some(pid) = ports.setpoint_publisher_pid() else { return };
        if self.known_pid == Some(pid) {
            return;
        }
        if let Some(old) = self.known_pid.replace(pid) {
            // A restart the checker counted already (seq went back) is not counted again.
            if checker.restarts() > self.restarts_attributed {
                self.restarts_attributed = checker.restarts();
            } else {
                checker.expect_restart();
                self.restarts_attributed += 1;
            }
            self.note(&format!("another daemon process took the setpoint publisher (pid {old} -> {pid})"));
        }
        if self.out.pids.len() < MAX_PROCESSES {
            self.out.pids.push(pid);
        }
    }

    fn rss_pid(&self) -> Option<i32> {
        self.plan.args.daemon_pid.or(self.known_pid)
    }

    fn sample_rss(&mut self) {
        if let Some(pid) = self.rss_pid() {
            self.out.rss.record(pid, vm_rss_kb(pid), monotonic_now_ns());
        }
    }

    fn progress_line(&self, checker: &Checker, elapsed_s: f64, width: usize) -> String {
        let duration = self.plan.plan.duration_s;
        let fraction = (elapsed_s / duration).clamp(0.0, 1.0);
        let mut line = String::new();
        if width > 0 {
            let filled = (fraction * width as f64).round() as usize;
            let _ = write!(line, "[{}{}] ", "#".repeat(filled), ".".repeat(width - filled));
        }
        let fk = checker.fk_max_m().map_or_else(|| "-".to_owned(), |v| format!("{v:.1e} m"));
        let _ = write!(
            line,
            "{:3.0}% {}/{} setpoints={} lost={} restarts={} fk max={fk} step violations={} misses={} rss={}",
            fraction * 100.0,
            hms(elapsed_s),
            hms(duration),
            checker.total.setpoints,
            checker.lost(),
            checker.restarts(),
            checker.step_violations(),
            self.out.status.deadline_misses().map_or_else(|| "-".to_owned(), |m| m.to_string()),
            self.out.rss.latest_kb().map_or_else(|| "-".to_owned(), |kb| format!("{kb} kB")),
        );
        line
    }

    fn show_progress(&mut self, checker: &Checker, elapsed_s: f64) {
        match self.plan.progress {
            Progress::Off => {}
            Progress::Tty => {
                let line = self.progress_line(checker, elapsed_s, 20);
                eprint!("\r{line}\x1b[K");
                let _ = std::io::stderr().flush();
                self.tty_line_open = true;
            }
            Progress::Plain => eprintln!("soak {}", self.progress_line(checker, elapsed_s, 0)),
        }
    }
}

/// `h:mm:ss`, or `m:ss` under an hour.
pub fn hms(seconds: f64) -> String {
    let s = seconds.max(0.0) as u64;
    let (h, m, s) = (s / 3600, s / 60 % 60, s % 60);
    if h > 0 {
        format!("{h}:{m:02}:{s:02}")
    } else {
        format!("{m}:{s:02}")
    }
}

/// Runs the soak until the duration is over or `stop` is set.
pub fn run(
    ports: &mut ControllerPorts,
    plan: &SoakPlan,
    checker: &mut Checker,
    stop: &AtomicBool,
    period_ns: u64,
) -> SoakOutcome {
    let p = &plan.plan;
    let mut soak = Soak {
        plan,
        out: SoakOutcome {
            run: Outcome::default(),
            status: StatusTotals::new(period_ns),
            rss: RssTrack::new((plan.args.rss_warmup * NS_PER_S) as u64),
            pids: Vec::new(),
        },
        known_pid: None,
        restarts_attributed: checker.restarts(),
        silence_noted: false,
        tty_line_open: false,
    };
    soak.poll_pid(ports, checker);
    soak.sample_rss();

    let publish_period_ns = ((NS_PER_S / p.rate_hz).round() as u64).max(1);
    let start = monotonic_now_ns();
    let end = start + (p.duration_s * NS_PER_S) as u64;
    let progress_every = if plan.progress == Progress::Tty { TTY_PROGRESS_NS } else { PLAIN_PROGRESS_NS };
    let (mut next_publish, mut next_status) = (start, start);
    let (mut next_sample, mut next_progress) = (start + SAMPLE_NS, start + progress_every);
    let mut seq = 0u64;
    let (mut warned_receive, mut warned_publish) = (false, false);

    loop {
        if stop.load(Ordering::Relaxed) {
            soak.out.run.interrupted = true;
            break;
        }
        let now = monotonic_now_ns();
        let silent_for = checker.last_receive_ns().map_or(u64::MAX, |t| now.saturating_sub(t));
        // While silent, look for a new daemon before every drain: its publisher is registered
        // before its first setpoint can arrive.
        if silent_for >= SILENT_NS || now >= next_sample {
            soak.poll_pid(ports, checker);
        }
        if !drain(ports, checker) {
            soak.out.run.port_errors += 1;
            if !std::mem::replace(&mut warned_receive, true) {
                soak.note("warning: receiving setpoints failed; retrying");
            }
        }
        let now = monotonic_now_ns();
        if now >= end {
            break;
        }
        if now >= next_publish {
            let t = (next_publish - start) as f64 / NS_PER_S;
            seq += 1;
            // Stamped with the time its pose is for (as `run` does), not the send time: the
            // daemon follows commands by their stamps, so a pose stamped up to a drain interval
            // late puts that jitter × the tour's speed into the commanded path, and the
            // generator chased it at its acceleration limit (motion-limited after arrival).
            let (command, fault) = p.command(seq, t, next_publish);
            checker.on_sent(&command, fault);
            if ports.publish_command(&command).is_err() {
                soak.out.run.port_errors += 1;
                if !std::mem::replace(&mut warned_publish, true) {
                    soak.note("warning: publishing a command failed; continuing");
                }
            }
            next_publish += publish_period_ns;
            if next_publish <= now {
                let missed = (now - next_publish) / publish_period_ns + 1;
                next_publish += missed * publish_period_ns;
                soak.out.run.deadlines_skipped += missed;
            }
        }
        if now >= next_status {
            next_status = now + STATUS_NS;
            if let Ok(Some(status)) = ports.latest_status() {
                soak.out.status.on_status(&status);
                soak.out.run.loop_status = Some(status);
            }
            // Silence notes, at most 10 Hz.
            let silent_for = checker.last_receive_ns().map_or(0, |t| now.saturating_sub(t));
            if silent_for >= SAMPLE_NS && !soak.silence_noted {
                soak.silence_noted = true;
                soak.note("warning: no setpoints for 1 s; still publishing (has dujd stopped?)");
            } else if silent_for < SILENT_NS && std::mem::take(&mut soak.silence_noted) {
                soak.note("setpoints again");
            }
        }
        if now >= next_sample {
            next_sample += SAMPLE_NS;
            soak.sample_rss();
        }
        if now >= next_progress {
            next_progress += progress_every;
            soak.show_progress(checker, (now - start) as f64 / NS_PER_S);
        }
        sleep_until(next_publish.min(now + POLL_NS).min(end));
    }
    soak.out.run.duration_s = (monotonic_now_ns() - start) as f64 / NS_PER_S;
    soak.sample_rss();

    if let Some(status) = finish_run(ports, checker, stop) {
        soak.out.status.on_status(&status);
        soak.out.run.loop_status = Some(status);
    }
    if plan.progress != Progress::Off {
        let elapsed = soak.out.run.duration_s;
        soak.show_progress(checker, elapsed);
        if plan.progress == Progress::Tty {
            eprintln!();
        }
    }
    soak.out
}

/// One pass/fail criterion from the command line.
#[derive(Debug, Clone, Serialize)]
pub struct Criterion {
    /// The option, without `--` (`max-lost`, ...).
    pub name: &'static str,
    /// The value given.
    pub limit: f64,
    /// What was measured (`null`: nothing to measure, which fails).
    pub measured: Option<f64>,
    /// Whether it holds.
    pub pass: bool,
}

impl Criterion {
    fn at_most(name: &'static str, limit: f64, measured: Option<f64>) -> Self {
        Self { name, limit, measured, pass: measured.is_some_and(|m| m <= limit) }
    }

    fn at_least(name: &'static str, limit: f64, measured: Option<f64>) -> Self {
        Self { name, limit, measured, pass: measured.is_some_and(|m| m >= limit) }
    }

    /// `<=` or `>=`.
    fn relation(&self) -> &'static str {
        if self.name.starts_with("min-") {
            ">="
        } else {
            "<="
        }
    }
}

/// Evaluates every criterion given in `args`.
pub fn criteria(
    args: &SoakArgs,
    check: &crate::report::CheckReport,
    status: &StatusTotals,
    rss: &RssTrack,
) -> Vec<Criterion> {
    let count = |v: u64| Some(v as f64);
    let mut out = Vec::new();
    if let Some(n) = args.max_lost {
        out.push(Criterion::at_most("max-lost", n as f64, count(check.setpoints.lost)));
    }
    if let Some(m) = args.max_fk_error {
        out.push(Criterion::at_most("max-fk-error", m, check.fk.max_m));
    }
    if let Some(n) = args.max_step_violations {
        out.push(Criterion::at_most("max-step-violations", n as f64, count(check.joint_steps.violations)));
    }
    if let Some(n) = args.max_misses {
        out.push(Criterion::at_most("max-misses", n as f64, status.deadline_misses().map(|m| m as f64)));
    }
    if let Some(n) = args.max_rss_growth_kb {
        out.push(Criterion::at_most("max-rss-growth-kb", n as f64, rss.max_growth_kb().map(|g| g as f64)));
    }
    if let Some(n) = args.min_setpoints {
        out.push(Criterion::at_least("min-setpoints", n as f64, count(check.setpoints.received)));
    }
    if let Some(n) = args.max_restarts {
        out.push(Criterion::at_most("max-restarts", n as f64, count(check.setpoints.daemon_restarts)));
    }
    out
}

/// The soak's own section of the report.
#[derive(Debug, Clone, Serialize)]
pub struct SoakSection {
    /// The trajectory file.
    pub trajectory: String,
    /// Its length, s.
    pub trajectory_duration_s: f64,
    /// Times it was replayed (the run's duration / its length).
    pub loops: f64,
    /// Setpoints a daemon at `rate_hz` sends in `duration_s`.
    pub expected_setpoints: u64,
    /// Where the daemon pid comes from: `iceoryx2` (the setpoint publisher's node) or
    /// `--daemon-pid`.
    pub pid_source: &'static str,
    /// Distinct daemon pids seen on the setpoint publisher, in order.
    pub daemon_pids: Vec<i32>,
    /// The daemon's memory (`null`: never readable).
    pub rss: Option<RssReport>,
    /// `LoopStatus` extras (the totals are in `loop_status`).
    pub loop_status: StatusExtras,
}

/// The `soak` report: the other patterns' report, the soak section and the criteria.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Everything the other patterns report (`loop_status` summed over daemon processes).
    #[serde(flatten)]
    pub run: Report,
    /// Soak-only measurements.
    pub soak: SoakSection,
    /// The criteria given on the command line, in a fixed order.
    pub criteria: Vec<Criterion>,
    /// Every criterion passed (also `true` when none was given).
    pub passed: bool,
}

fn value(name: &str, v: f64) -> String {
    if name == "max-fk-error" {
        format!("{v:.2e} m")
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

impl SoakReport {
    /// Builds the report from the run's pieces.
    pub fn new(mut run: Report, plan: &SoakPlan, outcome: &SoakOutcome) -> Self {
        run.loop_status = outcome.status.loop_status_report();
        let criteria = criteria(&plan.args, &run.check, &outcome.status, &outcome.rss);
        let passed = criteria.iter().all(|c| c.pass);
        let pid_source = if plan.args.daemon_pid.is_some() { "--daemon-pid" } else { "iceoryx2" };
        let soak = SoakSection {
            trajectory: plan.args.trajectory.display().to_string(),
            trajectory_duration_s: plan.trajectory_duration_s,
            loops: if plan.trajectory_duration_s > 0.0 {
                run.duration_s / plan.trajectory_duration_s
            } else {
                0.0
            },
            expected_setpoints: (run.duration_s * run.rate_hz).round() as u64,
            pid_source,
            daemon_pids: outcome.pids.clone(),
            rss: outcome.rss.report(),
            loop_status: outcome.status.report(),
        };
        Self { run, soak, criteria, passed }
    }

    /// The human-readable report.
    pub fn to_text(&self) -> String {
        let mut s = self.run.to_text();
        let k = &self.soak;
        let _ = writeln!(
            s,
            "  soak        trajectory {} ({:.1} s) replayed {:.2} times; expected setpoints={}",
            k.trajectory, k.trajectory_duration_s, k.loops, k.expected_setpoints
        );
        let ls = &k.loop_status;
        let _ = writeln!(
            s,
            "  processes   daemon pids {:?} (from {}); status messages={} from {} process(es); wake max={:.0} µs \
             tick max={:.0} µs log records lost={}",
            k.daemon_pids,
            k.pid_source,
            ls.messages,
            ls.daemons,
            ls.wake_lateness_max_us,
            ls.tick_duration_max_us,
            ls.log_records_lost
        );
        match &k.rss {
            Some(r) => {
                let _ = writeln!(
                    s,
                    "  daemon rss  start={} kB end={} kB max={} kB growth={:+} kB (warm-up {} s)",
                    r.start_kb, r.end_kb, r.max_kb, r.growth_kb, r.warmup_s
                );
                for p in &r.processes {
                    let _ = writeln!(
                        s,
                        "    pid {:<8} start={} kB baseline={} kB ({}) end={} kB max={} kB growth={:+} kB",
                        p.pid,
                        p.start_kb,
                        p.baseline_kb,
                        if p.warmed_up {
                            "after the warm-up"
                        } else {
                            "first sample: seen for less than the warm-up"
                        },
                        p.end_kb,
                        p.max_kb,
                        p.growth_kb()
                    );
                }
            }
            None => {
                let _ = writeln!(s, "  daemon rss  - (no readable daemon pid; give --daemon-pid)");
            }
        }
        if self.criteria.is_empty() {
            let _ = writeln!(s, "  criteria    none given (--max-lost, --max-fk-error, ...)");
        }
        for c in &self.criteria {
            let _ = writeln!(
                s,
                "  {}  {} {} {}: measured {}",
                if c.pass { "PASS" } else { "FAIL" },
                c.name,
                c.relation(),
                value(c.name, c.limit),
                c.measured.map_or_else(|| "nothing".to_owned(), |m| value(c.name, m)),
            );
        }
        let _ = writeln!(s, "  result      {}", if self.passed { "PASS" } else { "FAIL" });
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(seq: u64, stamp_ms: u64, ticks: u64, misses: u64) -> LoopStatus {
        LoopStatus {
            seq,
            stamp_ns: stamp_ms * 1_000_000,
            ticks,
            deadline_misses: misses,
            ..LoopStatus::default()
        }
    }

    #[test]
    fn vm_rss_is_read_from_a_proc_status_text_and_from_this_process() {
        let text = "Name:\tdujd\nVmPeak:\t  20000 kB\nVmRSS:\t    6144 kB\nThreads:\t3\n";
        assert_eq!(parse_vm_rss_kb(text), Some(6144));
        assert_eq!(parse_vm_rss_kb("Name:\tzombie\nState:\tZ (zombie)\n"), None);
        assert!(vm_rss_kb(std::process::id() as i32).is_some_and(|kb| kb > 0));
    }

    #[test]
    fn rss_growth_is_measured_per_daemon_process_from_a_baseline_after_the_warmup() {
        const S: u64 = 1_000_000_000;
        let mut rss = RssTrack::new(10 * S);
        rss.record(100, Some(4000), 0);
        rss.record(100, Some(5000), 9 * S); // still warming up
        rss.record(100, Some(5100), 10 * S); // the baseline
        rss.record(100, Some(5600), 60 * S);
        rss.record(100, None, 61 * S);
        // A restarted daemon seen for less than its warm-up: its first sample is its baseline,
        // and its growth (warm-up included) does not count while another process's does.
        rss.record(200, Some(4000), 62 * S);
        rss.record(200, Some(4900), 63 * S);
        assert_eq!(rss.max_growth_kb(), Some(500));
        let r = rss.report().unwrap();
        assert_eq!((r.pid_start, r.start_kb, r.pid_end, r.end_kb, r.max_kb), (100, 4000, 200, 4900, 5600));
        assert!(r.processes[0].warmed_up && !r.processes[1].warmed_up);
        assert_eq!((r.failed_reads, r.processes.len()), (1, 2));
        assert_eq!((r.processes[0].baseline_kb, r.processes[1].baseline_kb), (5100, 4000));
        assert!(RssTrack::default().report().is_none());
        let mut short = RssTrack::new(10 * S);
        short.record(7, Some(100), 0);
        short.record(7, Some(180), S);
        assert_eq!(short.max_growth_kb(), Some(80), "a run shorter than the warm-up");
        let mut no_warmup = RssTrack::new(0);
        no_warmup.record(7, Some(100), 0);
        no_warmup.record(7, Some(150), S);
        assert_eq!(no_warmup.max_growth_kb(), Some(50));
    }

    #[test]
    fn loop_status_counters_are_summed_over_daemon_restarts() {
        let mut t = StatusTotals::new(1_000_000);
        assert_eq!(t.deadline_misses(), None);
        t.on_status(&status(1, 1100, 100, 2));
        t.on_status(&status(50, 6000, 5000, 7));
        // A new daemon: seq and ticks start again.
        t.on_status(&status(3, 9300, 300, 1));
        t.on_status(&status(4, 9400, 400, 1));
        assert_eq!(t.deadline_misses(), Some(8));
        assert_eq!(t.loop_status_report().unwrap().counters.ticks, 5400);
        assert_eq!(t.report().daemons, 2);
    }

    #[test]
    fn a_new_daemon_is_recognised_by_its_start_time_even_if_its_seq_is_higher() {
        let mut t = StatusTotals::new(1_000_000);
        t.on_status(&status(2, 1200, 200, 1)); // started at 1.0 s
        t.on_status(&status(30, 8000, 3000, 4)); // started at 5.0 s
        assert_eq!(t.deadline_misses(), Some(5));
        assert_eq!(t.report().daemons, 2);
    }

    #[test]
    fn criteria_compare_the_measured_values_and_fail_when_nothing_was_measured() {
        assert!(Criterion::at_most("max-lost", 0.0, Some(0.0)).pass);
        assert!(!Criterion::at_most("max-lost", 0.0, Some(1.0)).pass);
        assert!(!Criterion::at_most("max-fk-error", 1e-4, None).pass);
        assert!(Criterion::at_least("min-setpoints", 10.0, Some(10.0)).pass);
        assert!(!Criterion::at_least("min-setpoints", 10.0, Some(9.0)).pass);
        assert_eq!(Criterion::at_least("min-setpoints", 1.0, None).relation(), ">=");
    }

    #[test]
    fn durations_print_as_minutes_and_hours() {
        assert_eq!(hms(59.9), "0:59");
        assert_eq!(hms(61.0), "1:01");
        assert_eq!(hms(4.0 * 3600.0 + 62.0), "4:01:02");
    }
}
