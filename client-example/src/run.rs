//! The controller loop: wait for the daemon, then publish a command every period on absolute
//! deadlines and drain the setpoints at least every [`POLL_NS`] in between.
//!
//! This is not a real-time loop (`std::thread::sleep`, formatting once a second), and it need
//! not be: the command is stamped when it is sent, and a deadline the client itself misses is
//! skipped and counted rather than sent late in a burst. What must hold is the polling: the
//! setpoint subscriber buffers 256 samples, 256 ms at 1 kHz, and the client drains it every
//! iteration.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use messages::clock::monotonic_now_ns;
use messages::ports::ControllerPorts;
use messages::{LoopStatus, PoseCommand};

use crate::checker::SetpointChecker;
use crate::cli::{FaultKind, Injection};
use crate::pattern::Pattern;
use crate::report::live_line;

/// The longest sleep between two drains of the setpoint buffer, ns (the timer slack of a
/// normal thread is 50 µs, so this keeps the real gap below 200 µs).
pub const POLL_NS: u64 = 150_000;
/// After the last command, setpoints are drained this long so its answers are counted, ns.
pub const GRACE_NS: u64 = 20_000_000;
const NS_PER_S: f64 = 1e9;

/// The controller's fixed-rate deadlines: period `k` (from 0) is due at `start + k·period`; its
/// command is numbered `k + 1` and stamped with that time, the time its pose is for. A deadline
/// the client missed (it ran late) is skipped and counted, and so is its number: one `seq` per
/// period, the way the daemon's command clock reads `seq` (a replay that went on numbering
/// after skipped periods gave it a grid tilted by the skips, which it once took for 34 and
/// then 60 commands and placed exact stamps up to 0.7 ms off).
#[derive(Debug, Clone)]
pub(crate) struct PublishClock {
    start_ns: u64,
    period_ns: u64,
    /// The next period due.
    next: u64,
}

/// A period [`PublishClock::due`] and what the client missed before it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Due {
    /// The command's sequence number, `k + 1` for period `k`.
    pub seq: u64,
    /// The time its pose is for, s since the start.
    pub t_s: f64,
    /// The same time on `CLOCK_MONOTONIC`, the command's stamp.
    pub stamp_ns: u64,
    /// Deadlines after it that had passed already and are skipped.
    pub missed: u64,
}

impl PublishClock {
    pub(crate) fn new(start_ns: u64, rate_hz: f64) -> Self {
        Self { start_ns, period_ns: ((NS_PER_S / rate_hz).round() as u64).max(1), next: 0 }
    }

    fn deadline(&self, k: u64) -> u64 {
        self.start_ns + k * self.period_ns
    }

    /// The next deadline, ns.
    pub(crate) fn next_deadline_ns(&self) -> u64 {
        self.deadline(self.next)
    }

    /// The period due at `now_ns`, if any: the next one, the deadlines after it that `now_ns`
    /// has passed as well skipped.
    pub(crate) fn due(&mut self, now_ns: u64) -> Option<Due> {
        let k = self.next;
        if now_ns < self.deadline(k) {
            return None;
        }
        self.next = k + 1;
        let mut missed = 0;
        if self.deadline(self.next) <= now_ns {
            missed = (now_ns - self.deadline(self.next)) / self.period_ns + 1;
            self.next += missed;
        }
        let stamp_ns = self.deadline(k);
        Some(Due { seq: k + 1, t_s: (stamp_ns - self.start_ns) as f64 / NS_PER_S, stamp_ns, missed })
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The motion.
    pub pattern: Pattern,
    /// The orientation of the fixed-orientation patterns, `[x, y, z, w]`.
    pub quaternion: [f64; 4],
    /// Command rate, Hz.
    pub rate_hz: f64,
    /// How long to publish, s.
    pub duration_s: f64,
    /// Spoiled commands.
    pub injections: Vec<Injection>,
    /// `(start, length)` of the pause, s into the run.
    pub pause: Option<(f64, f64)>,
    /// Print the live line once a second.
    pub live: bool,
}

/// How the run went, besides what the checker saw.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// Time spent publishing, s.
    pub duration_s: f64,
    /// Publishing deadlines skipped because the client ran late.
    pub deadlines_skipped: u64,
    /// Deadlines on which nothing was sent because of the pause.
    pub paused_commands: u64,
    /// Receive or publish calls that failed (and were retried on the next iteration).
    pub port_errors: u64,
    /// Stopped by SIGINT/SIGTERM.
    pub interrupted: bool,
    /// The daemon's latest loop status.
    pub loop_status: Option<LoopStatus>,
}

impl Plan {
    /// The command with sequence number `seq` for time `t` (s into the run), spoiled if an
    /// injection covers `seq`.
    pub fn command(&self, seq: u64, t: f64, stamp_ns: u64) -> (PoseCommand, Option<FaultKind>) {
        let (mut position, mut quaternion) = self.pattern.pose_at(t, self.quaternion);
        let fault = self.injections.iter().find(|i| i.seqs.contains(&seq)).map(|i| i.kind);
        if let Some(kind) = fault {
            kind.apply(&mut position, &mut quaternion);
        }
        let command = PoseCommand {
            seq,
            stamp_ns,
            position_m: position,
            orientation_xyzw: quaternion,
            ..PoseCommand::default()
        };
        (command, fault)
    }

    /// Whether `t` (s into the run) falls in the pause.
    pub fn paused(&self, t: f64) -> bool {
        self.pause.is_some_and(|(start, len)| t >= start && t < start + len)
    }
}

/// Sleeps until `deadline_ns` (`CLOCK_MONOTONIC`); returns at once if it has passed.
pub(crate) fn sleep_until(deadline_ns: u64) {
    let now = monotonic_now_ns();
    if deadline_ns > now {
        std::thread::sleep(Duration::from_nanos(deadline_ns - now));
    }
}

/// Drains every pending setpoint into the checker; `false` if receiving failed.
pub(crate) fn drain(ports: &mut ControllerPorts, checker: &mut SetpointChecker) -> bool {
    ports.receive_setpoints(|sp| checker.on_setpoint(sp, monotonic_now_ns())).is_ok()
}

/// How waiting for the daemon ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Waited {
    /// A setpoint arrived.
    Answered,
    /// None arrived in time.
    TimedOut,
    /// A stop signal arrived first.
    Interrupted,
}

/// Polls for the daemon's first setpoint for up to `wait_s`.
pub fn wait_for_daemon(
    ports: &mut ControllerPorts,
    checker: &mut SetpointChecker,
    wait_s: f64,
    stop: &AtomicBool,
) -> Waited {
    let deadline = monotonic_now_ns() + (wait_s * NS_PER_S) as u64;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Waited::Interrupted;
        }
        // A failed receive is retried until the deadline: the daemon may be starting.
        drain(ports, checker);
        if checker.total.setpoints > 0 {
            return Waited::Answered;
        }
        if monotonic_now_ns() >= deadline {
            return Waited::TimedOut;
        }
        ports.update_connections();
        sleep_until(monotonic_now_ns() + 1_000_000);
    }
}

/// Runs the plan: publishes, drains and checks until the duration is over or `stop` is set.
pub fn run(
    ports: &mut ControllerPorts,
    plan: &Plan,
    checker: &mut SetpointChecker,
    stop: &AtomicBool,
) -> Outcome {
    let start = monotonic_now_ns();
    let end = start + (plan.duration_s * NS_PER_S) as u64;
    let mut out = Outcome::default();
    let mut deadlines = PublishClock::new(start, plan.rate_hz);
    let mut next_live = start + 1_000_000_000;
    // Warn once per kind of port failure; count every one.
    let (mut warned_receive, mut warned_publish) = (false, false);

    loop {
        if stop.load(Ordering::Relaxed) {
            out.interrupted = true;
            break;
        }
        if !drain(ports, checker) {
            out.port_errors += 1;
            if !std::mem::replace(&mut warned_receive, true) {
                eprintln!("duj-client: warning: receiving setpoints failed; retrying");
            }
        }
        let now = monotonic_now_ns();
        if now >= end {
            break;
        }
        if let Some(due) = deadlines.due(now) {
            out.deadlines_skipped += due.missed;
            if plan.paused(due.t_s) {
                out.paused_commands += 1;
            } else {
                // Stamped with the time its pose is for (the daemon places it on the path by it).
                let (command, fault) = plan.command(due.seq, due.t_s, due.stamp_ns);
                checker.on_sent(&command, fault);
                if ports.publish_command(&command).is_err() {
                    out.port_errors += 1;
                    if !std::mem::replace(&mut warned_publish, true) {
                        eprintln!("duj-client: warning: publishing a command failed; continuing");
                    }
                }
            }
        }
        // Every status (about 10 Hz): the checker maps remote setpoints by the newest clock
        // offset (read once a second, it lagged the offset's drift: 4 µm at the median).
        if let Ok(Some(status)) = ports.latest_status() {
            checker.on_status(&status);
            out.loop_status = Some(status);
        }
        if now >= next_live {
            next_live += 1_000_000_000;
            let window = checker.take_window();
            if plan.live {
                let elapsed = (now - start) as f64 / NS_PER_S;
                eprintln!("{}", live_line(elapsed, checker.total.following(), checker.lost(), &window));
                if window.setpoints == 0 {
                    eprintln!("duj-client: warning: no setpoints in the last second; has dujd stopped?");
                }
            }
        }
        sleep_until(deadlines.next_deadline_ns().min(now + POLL_NS).min(end));
    }
    out.duration_s = (monotonic_now_ns() - start) as f64 / NS_PER_S;

    // The newest status: one that came during the grace, else the last the loop took (it takes
    // every one as it comes, so none may be pending at the end).
    if let Some(status) = finish_run(ports, checker, stop) {
        out.loop_status = Some(status);
    }
    out
}

/// End of a run: drain for [`GRACE_NS`] more (the answers to the last commands are still on
/// their way, unless stopped), close the checker, and return the daemon's latest `LoopStatus`.
pub(crate) fn finish_run(
    ports: &mut ControllerPorts,
    checker: &mut SetpointChecker,
    stop: &AtomicBool,
) -> Option<messages::LoopStatus> {
    let grace_end = monotonic_now_ns() + GRACE_NS;
    while monotonic_now_ns() < grace_end && !stop.load(Ordering::Relaxed) {
        drain(ports, checker);
        sleep_until(monotonic_now_ns() + POLL_NS);
    }
    drain(ports, checker);
    checker.finish(monotonic_now_ns());
    ports.latest_status().ok().flatten()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::{eq16_quaternion, EQ16_POSITION};

    fn plan(injections: Vec<Injection>, pause: Option<(f64, f64)>) -> Plan {
        Plan {
            pattern: Pattern::Hold { position: EQ16_POSITION },
            quaternion: eq16_quaternion(),
            rate_hz: 1000.0,
            duration_s: 1.0,
            injections,
            pause,
            live: false,
        }
    }

    #[test]
    fn a_skipped_deadline_skips_its_seq_and_the_stamps_stay_on_the_periods() {
        let ms = 1_000_000;
        let mut d = PublishClock::new(10 * ms, 1000.0);
        assert_eq!(d.due(10 * ms - 1), None);
        let first = d.due(10 * ms).expect("due at the start");
        assert_eq!((first.seq, first.stamp_ns, first.missed, first.t_s), (1, 10 * ms, 0, 0.0));
        assert_eq!(d.due(10 * ms + 999_999), None, "the next period is not due yet");
        // Woken 3.5 periods late: period 1 is sent, periods 2, 3 and 4 are skipped.
        let late = d.due(14 * ms + ms / 2).expect("due");
        assert_eq!((late.seq, late.stamp_ns, late.missed), (2, 11 * ms, 3));
        assert_eq!(d.next_deadline_ns(), 15 * ms);
        let next = d.due(15 * ms).expect("due");
        assert_eq!((next.seq, next.stamp_ns, next.missed), (6, 15 * ms, 0));
        assert!((next.t_s - 0.005).abs() < 1e-15);
    }

    #[test]
    fn commands_carry_their_seq_and_stamp_and_the_pattern_pose() {
        let (c, fault) = plan(vec![], None).command(7, 0.5, 123);
        assert_eq!((c.seq, c.stamp_ns, fault), (7, 123, None));
        assert_eq!(c.position_m, EQ16_POSITION);
        assert_eq!(c.orientation_xyzw, eq16_quaternion());
        assert_eq!((c.flags, c._reserved), (0, 0));
    }

    #[test]
    fn only_commands_inside_an_injection_range_are_spoiled() {
        let p = plan(vec!["nan-at=10..12".parse().unwrap(), "out-of-reach-at=20".parse().unwrap()], None);
        let fault = |seq| p.command(seq, 0.0, 0).1;
        assert_eq!(fault(9), None);
        assert_eq!(fault(10), Some(FaultKind::Nan));
        assert!(p.command(11, 0.0, 0).0.position_m[0].is_nan());
        assert_eq!(fault(12), None);
        assert_eq!(fault(20), Some(FaultKind::OutOfReach));
        assert_eq!(fault(21), None);
    }

    #[test]
    fn the_pause_covers_its_start_but_not_its_end() {
        let p = plan(vec![], Some((1.0, 0.5)));
        assert!(!p.paused(0.999));
        assert!(p.paused(1.0));
        assert!(p.paused(1.49));
        assert!(!p.paused(1.5));
        assert!(!plan(vec![], None).paused(1.0));
    }
}
