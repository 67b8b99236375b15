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
//!   restart too (see [`SetpointChecker::expect_restart`]).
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

use crate::checker::SetpointChecker;
use crate::cli::SoakArgs;
use crate::run::{drain, finish_run, sleep_until, Outcome, Plan, PublishClock, POLL_NS};

mod criteria;
mod report;
mod rss;
mod status_totals;

pub use report::SoakReport;
pub use rss::vm_rss_kb;
use rss::RssTrack;
use status_totals::StatusTotals;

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
    fn poll_pid(&mut self, ports: &ControllerPorts, checker: &mut SetpointChecker) {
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

    fn progress_line(&self, checker: &SetpointChecker, elapsed_s: f64, width: usize) -> String {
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

    fn show_progress(&mut self, checker: &SetpointChecker, elapsed_s: f64) {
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
    checker: &mut SetpointChecker,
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

    let start = monotonic_now_ns();
    let end = start + (p.duration_s * NS_PER_S) as u64;
    let progress_every = if plan.progress == Progress::Tty { TTY_PROGRESS_NS } else { PLAIN_PROGRESS_NS };
    let mut deadlines = PublishClock::new(start, p.rate_hz);
    let mut next_status = start;
    let (mut next_sample, mut next_progress) = (start + SAMPLE_NS, start + progress_every);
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
        if let Some(due) = deadlines.due(now) {
            soak.out.run.deadlines_skipped += due.missed;
            // Stamped with the time its pose is for (as `run` does), not the send time: the
            // daemon follows commands by their stamps, so a pose stamped up to a drain interval
            // late puts that jitter × the tour's speed into the commanded path, and the
            // generator chased it at its acceleration limit (motion-limited after arrival).
            let (command, fault) = p.command(due.seq, due.t_s, due.stamp_ns);
            checker.on_sent(&command, fault);
            if ports.publish_command(&command).is_err() {
                soak.out.run.port_errors += 1;
                if !std::mem::replace(&mut warned_publish, true) {
                    soak.note("warning: publishing a command failed; continuing");
                }
            }
        }
        if now >= next_status {
            next_status = now + STATUS_NS;
            if let Ok(Some(status)) = ports.latest_status() {
                checker.on_status(&status);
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
        sleep_until(deadlines.next_deadline_ns().min(now + POLL_NS).min(end));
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_print_as_minutes_and_hours() {
        assert_eq!(hms(59.9), "0:59");
        assert_eq!(hms(61.0), "1:01");
        assert_eq!(hms(4.0 * 3600.0 + 62.0), "4:01:02");
    }
}
