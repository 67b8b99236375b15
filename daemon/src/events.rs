//! The loop's events as plain data: what a tick hands the logger besides its timing.
//!
//! The tick pushes [`LoopEvent`]s (`Copy`, no heap, no formatting) into the logger's ring; the
//! logger thread turns each into the log schema's [`DeadlineRecord`] ([`LoopEvent::to_record`])
//! and writes it, rate-limited per kind (see [`crate::log`]). What [`EventDetector`] hands on:
//!
//! - the controller's own events of the tick ([`TickEvent`] in its decision): each rejected
//!   command with its reason, each unreachable command, each joint state not used, a fault
//!   beginning, a branch change refused, a full solve spread over several ticks;
//! - the start and end edges of *episodes*: consecutive ticks whose setpoint was `damped`, and
//!   consecutive ticks `holding-stale`. An episode is handed over once, when it has ended, with
//!   its first and last tick and, for damped ones, the smallest `|det J|` in it. Damped episodes
//!   less than [`DAMPED_BRIDGE_NS`] apart are one (a path that grazes the damping threshold
//!   would otherwise flicker between damped and tracking); an episode still open when the run
//!   stops is closed at its last tick and marked `open`.
//!
//! Misses and port errors are reported by the run loop where they happen, as the same
//! [`LoopEvent`]s.

use dujd_log_schema::schema::{self, DeadlineRecord, Episode, SlowSolve, SolveOutcome, Unreachable};
use messages::SetpointStatus;

use crate::control::{Decision, TickEvent};
use crate::drive::StateRejection;
use messages::ports::PortError;
use messages::CommandError;

/// Damped episodes whose ticks are at most this far apart are one episode, ns.
pub const DAMPED_BRIDGE_NS: u64 = 50_000_000;

/// The loop's per-tick ports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    /// The `pose_command` subscriber.
    Command,
    /// The `joint_setpoint` publisher.
    Setpoint,
    /// The `loop_status` publisher.
    Status,
    /// The `joint_state` subscriber.
    State,
}

impl Port {
    /// The name in the log.
    pub fn as_str(self) -> &'static str {
        match self {
            Port::Command => "command",
            Port::Setpoint => "setpoint",
            Port::Status => "status",
            Port::State => "state",
        }
    }
}

/// A tick that finished after its deadline.
#[derive(Debug, Clone, Copy)]
pub struct MissEvent {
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
    /// The thread's CPU time from compute start to the end of the tick, ns (None: not measured).
    pub cpu_ns: Option<u64>,
    /// Periods the pacer skips because of this overrun.
    pub skipped_periods: u64,
    /// The tick's status.
    pub status: SetpointStatus,
    /// Solver iterations.
    pub iterations: u32,
    /// Branch.
    pub branch: u32,
}

/// What the loop hands the logger, besides the per-tick timing. Plain data: building and sending
/// one never allocates. Where the schema's record is plain data itself it is sent as it is; the
/// others carry codes instead of the record's strings.
#[derive(Debug, Clone, Copy)]
pub enum LoopEvent {
    /// A deadline miss.
    Miss(MissEvent),
    /// A full solve that took more than one tick (or was abandoned for a newer pose).
    SlowSolve(SlowSolve),
    /// A command found unreachable.
    Unreachable(Unreachable),
    /// A command rejected as malformed.
    Rejected {
        /// The tick.
        tick: u64,
        /// When it woke, ns.
        t_ns: u64,
        /// The command's seq.
        command_seq: u64,
        /// Why.
        reason: CommandError,
    },
    /// A damped episode ended.
    Damped(Episode),
    /// A stale episode ended.
    Stale(Episode),
    /// A joint state rejected, a drive fault begun, or a branch change refused.
    Drive {
        /// The tick.
        tick: u64,
        /// When it woke, ns.
        t_ns: u64,
        /// What happened.
        what: DriveEvent,
        /// The command's seq (branch changes).
        command_seq: u64,
    },
    /// A port operation failed.
    PortError {
        /// The tick.
        tick: u64,
        /// When it woke, ns.
        t_ns: u64,
        /// Which port.
        port: Port,
        /// What failed.
        error: PortError,
        /// Port errors of the run so far, this one included.
        total: u64,
    },
}

/// What a [`LoopEvent::Drive`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveEvent {
    /// A joint state was not used.
    StateRejected(StateRejection),
    /// A drive fault began (its status: stale state or following error).
    Fault(SetpointStatus),
    /// The pose needs another IK branch and the command does not allow it.
    BranchChangeRefused,
}

/// The rate-limited kinds, as indices into the logger's per-kind counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RateLimitedKind {
    /// `slow-solve`.
    SlowSolve,
    /// `unreachable`.
    Unreachable,
    /// `rejected`.
    Rejected,
    /// `damped`.
    Damped,
    /// `stale`.
    Stale,
    /// `port-error`.
    PortError,
    /// `drive`: rejected joint states and refused branch changes.
    Drive,
    /// `drive` records of a fault beginning (stale state, following error): a budget of their
    /// own, so that a drive flooding bad states cannot hide the fault they lead to.
    DriveFault,
}

impl RateLimitedKind {
    /// Every kind, in index order.
    pub const ALL: [RateLimitedKind; 8] = [
        RateLimitedKind::SlowSolve,
        RateLimitedKind::Unreachable,
        RateLimitedKind::Rejected,
        RateLimitedKind::Damped,
        RateLimitedKind::Stale,
        RateLimitedKind::PortError,
        RateLimitedKind::Drive,
        RateLimitedKind::DriveFault,
    ];

    /// The counter of this kind in `c`.
    pub fn count_mut(self, c: &mut schema::EventCounts) -> &mut u64 {
        match self {
            RateLimitedKind::SlowSolve => &mut c.slow_solve,
            RateLimitedKind::Unreachable => &mut c.unreachable,
            RateLimitedKind::Rejected => &mut c.rejected,
            RateLimitedKind::Damped => &mut c.damped,
            RateLimitedKind::Stale => &mut c.stale,
            RateLimitedKind::PortError => &mut c.port_error,
            RateLimitedKind::Drive => &mut c.drive,
            RateLimitedKind::DriveFault => &mut c.drive_fault,
        }
    }
}

impl LoopEvent {
    /// The rate limit this event falls under (`None`: misses, every one is written).
    pub fn limited(&self) -> Option<RateLimitedKind> {
        match self {
            LoopEvent::Miss(_) => None,
            LoopEvent::SlowSolve(_) => Some(RateLimitedKind::SlowSolve),
            LoopEvent::Unreachable(_) => Some(RateLimitedKind::Unreachable),
            LoopEvent::Rejected { .. } => Some(RateLimitedKind::Rejected),
            LoopEvent::Damped(_) => Some(RateLimitedKind::Damped),
            LoopEvent::Stale(_) => Some(RateLimitedKind::Stale),
            LoopEvent::PortError { .. } => Some(RateLimitedKind::PortError),
            LoopEvent::Drive { what: DriveEvent::Fault(_), .. } => Some(RateLimitedKind::DriveFault),
            LoopEvent::Drive { .. } => Some(RateLimitedKind::Drive),
        }
    }

    /// The log record (the logger thread's side: allocates its strings).
    pub fn to_record(&self) -> DeadlineRecord {
        match *self {
            LoopEvent::Miss(m) => DeadlineRecord::Miss(schema::Miss {
                status: m.status.as_str().to_owned(),
                cpu_ns: m.cpu_ns,
                iterations: m.iterations,
                branch: m.branch,
                ..schema::Miss::new(
                    m.tick,
                    m.scheduled_ns,
                    m.woke_ns,
                    m.finished_ns,
                    m.deadline_ns,
                    m.compute_ns,
                    m.publish_ns,
                    m.skipped_periods,
                )
            }),
            LoopEvent::SlowSolve(r) => DeadlineRecord::SlowSolve(r),
            LoopEvent::Unreachable(r) => DeadlineRecord::Unreachable(r),
            LoopEvent::Rejected { tick, t_ns, command_seq, reason } => {
                DeadlineRecord::Rejected(schema::Rejected {
                    tick,
                    t_ns,
                    command_seq,
                    reason: reason.as_str().to_owned(),
                })
            }
            LoopEvent::Damped(e) => DeadlineRecord::Damped(e),
            LoopEvent::Stale(e) => DeadlineRecord::Stale(e),
            LoopEvent::Drive { tick, t_ns, what, command_seq } => {
                let (what, detail) = match what {
                    DriveEvent::StateRejected(r) => ("state-rejected", r.as_str().to_owned()),
                    DriveEvent::Fault(status) => (status.as_str(), "controlled stop".to_owned()),
                    DriveEvent::BranchChangeRefused => (
                        "branch-change-needed",
                        format!("command {command_seq}: stopping on the current branch"),
                    ),
                };
                DeadlineRecord::Drive(schema::Drive { tick, t_ns, what: what.to_owned(), detail })
            }
            LoopEvent::PortError { tick, t_ns, port, error, total } => {
                DeadlineRecord::PortError(schema::PortError {
                    tick,
                    t_ns,
                    port: port.as_str().to_owned(),
                    operation: match error {
                        PortError::Receive => "receive",
                        PortError::Loan => "loan",
                        _ => "send",
                    }
                    .to_owned(),
                    total,
                })
            }
        }
    }
}

/// One status's episode in progress.
#[derive(Debug, Clone, Copy)]
struct EpisodeTracker {
    /// Ticks of another status an episode bridges.
    bridge_ticks: u64,
    open: Option<Episode>,
}

impl EpisodeTracker {
    fn new(bridge_ticks: u64) -> Self {
        Self { bridge_ticks, open: None }
    }

    /// One tick, with the value whose minimum the episode keeps (`None`: none is kept); the
    /// episode that ended, if one did.
    fn update(&mut self, active: bool, tick: u64, t_ns: u64, value: Option<f64>) -> Option<Episode> {
        match (&mut self.open, active) {
            (Some(e), true) => {
                e.end_tick = tick;
                e.end_ns = t_ns;
                e.ticks += 1;
                e.min_abs_det_j = match (e.min_abs_det_j, value) {
                    (Some(m), Some(v)) => Some(m.min(v)),
                    (m, v) => m.or(v),
                };
                None
            }
            (None, true) => {
                self.open = Some(Episode {
                    start_tick: tick,
                    start_ns: t_ns,
                    end_tick: tick,
                    end_ns: t_ns,
                    ticks: 1,
                    open: false,
                    min_abs_det_j: value,
                });
                None
            }
            (Some(e), false) if tick.saturating_sub(e.end_tick) > self.bridge_ticks => self.open.take(),
            _ => None,
        }
    }

    /// The run stopped after `last_tick`: the episode still open, if any.
    fn finish(&mut self, last_tick: u64) -> Option<Episode> {
        self.open.take().map(|e| Episode { open: e.end_tick >= last_tick, ..e })
    }
}

/// Turns a tick's decision into the logger's events (module docs).
#[derive(Debug, Clone)]
pub struct EventDetector {
    damped: EpisodeTracker,
    stale: EpisodeTracker,
    last_tick: u64,
}

impl EventDetector {
    /// A detector for a loop of period `period_ns`.
    pub fn new(period_ns: u64) -> Self {
        Self {
            damped: EpisodeTracker::new(DAMPED_BRIDGE_NS / period_ns.max(1)),
            stale: EpisodeTracker::new(0),
            last_tick: 0,
        }
    }

    /// One tick (`tick` woke at `t_ns`) that decided `d`: hands each event to `emit`.
    pub fn observe(&mut self, tick: u64, t_ns: u64, d: &Decision, mut emit: impl FnMut(LoopEvent)) {
        self.last_tick = tick;
        let drive = |what, command_seq| LoopEvent::Drive { tick, t_ns, what, command_seq };
        for e in d.events.iter() {
            match *e {
                TickEvent::CommandRejected { seq, reason } => {
                    emit(LoopEvent::Rejected { tick, t_ns, command_seq: seq, reason })
                }
                TickEvent::Unreachable { seq, closest_cpe_m } => emit(LoopEvent::Unreachable(Unreachable {
                    tick,
                    t_ns,
                    command_seq: seq,
                    closest_cpe_m: closest_cpe_m.is_finite().then_some(closest_cpe_m),
                })),
                TickEvent::StateRejected(r) => {
                    emit(drive(DriveEvent::StateRejected(r), d.setpoint.command_seq))
                }
                TickEvent::FaultBegan(status) => {
                    emit(drive(DriveEvent::Fault(status), d.setpoint.command_seq))
                }
                TickEvent::BranchChangeRefused { seq } => emit(drive(DriveEvent::BranchChangeRefused, seq)),
                TickEvent::SlowSolve(s) => emit(LoopEvent::SlowSolve(SlowSolve {
                    tick,
                    t_ns,
                    command_seq: s.command_seq,
                    ticks: s.ticks,
                    outcome: if s.superseded { SolveOutcome::Superseded } else { SolveOutcome::Done },
                })),
                // Counted only (`counters::Counters::count`); a stall shows in the misses.
                TickEvent::PathRestarted { .. }
                | TickEvent::Stall { .. }
                | TickEvent::FullSolveBegun { .. }
                | TickEvent::SolveOverrun
                | TickEvent::KindRefused { .. }
                | TickEvent::KindTakenOver { .. }
                | TickEvent::GuardStop(_) => {}
            }
        }
        let damped = d.status == SetpointStatus::Damped;
        let det = d.setpoint.det_j.abs();
        if let Some(e) = self.damped.update(damped, tick, t_ns, det.is_finite().then_some(det)) {
            emit(LoopEvent::Damped(e));
        }
        if let Some(e) = self.stale.update(d.status == SetpointStatus::HoldingStale, tick, t_ns, None) {
            emit(LoopEvent::Stale(e));
        }
    }

    /// The run stopped: hands over the episodes still open.
    pub fn finish(&mut self, mut emit: impl FnMut(LoopEvent)) {
        if let Some(e) = self.damped.finish(self.last_tick) {
            emit(LoopEvent::Damped(e));
        }
        if let Some(e) = self.stale.finish(self.last_tick) {
            emit(LoopEvent::Stale(e));
        }
    }
}

#[cfg(test)]
impl MissEvent {
    /// A miss for tests: 10 ns late after a 2 ns late wake-up.
    pub(crate) fn example() -> Self {
        Self {
            tick: 1,
            scheduled_ns: 10,
            woke_ns: 12,
            finished_ns: 30,
            deadline_ns: 20,
            compute_ns: 15,
            publish_ns: 3,
            cpu_ns: Some(17),
            skipped_periods: 0,
            status: SetpointStatus::Damped,
            iterations: 4,
            branch: 2,
        }
    }
}

#[cfg(test)]
pub(crate) fn example_episode() -> Episode {
    Episode { start_tick: 1, start_ns: 2, end_tick: 3, end_ns: 4, ticks: 3, open: false, min_abs_det_j: None }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::TickEvents;
    use messages::JointSetpoint;

    /// A decision of `status` whose setpoint answers command `command_seq`, with `events`.
    fn decision(command_seq: u64, status: SetpointStatus, det_j: f64, events: &[TickEvent]) -> Decision {
        let mut all = TickEvents::NONE;
        for e in events {
            all.push_for_tests(*e);
        }
        let setpoint = JointSetpoint { command_seq, det_j, cpe_m: 4.5, ..JointSetpoint::default() };
        Decision { setpoint, status, publish: true, events: all }
    }

    /// Runs `statuses` (one a tick, 1 ms apart) through a detector, tick k with `events(k)`;
    /// returns the logger's events.
    fn run(statuses: &[(SetpointStatus, f64)], events: impl Fn(usize) -> Vec<TickEvent>) -> Vec<LoopEvent> {
        let mut d = EventDetector::new(1_000_000);
        let mut out = Vec::new();
        for (k, (status, det)) in statuses.iter().enumerate() {
            let k64 = k as u64;
            d.observe(k64, k64 * 1_000_000, &decision(k64, *status, *det, &events(k)), |e| out.push(e));
        }
        d.finish(|e| out.push(e));
        out
    }

    #[test]
    fn damped_runs_less_than_the_bridge_apart_are_one_episode_with_its_smallest_det() {
        use SetpointStatus::{Damped, Tracking};
        let mut s = vec![(Tracking, 1.0); 5];
        s.extend([(Damped, 0.3), (Damped, 0.1), (Damped, 0.2)]);
        s.extend(vec![(Tracking, 1.0); 20]); // 20 ms: bridged
        s.extend([(Damped, 0.05)]);
        s.extend(vec![(Tracking, 1.0); 60]); // 60 ms: ends it
        s.extend([(Damped, -0.5)]); // open at the stop
        let events = run(&s, |_| Vec::new());
        let episodes: Vec<Episode> = events
            .iter()
            .filter_map(|e| if let LoopEvent::Damped(e) = e { Some(*e) } else { None })
            .collect();
        assert_eq!(episodes.len(), 2, "{episodes:?}");
        let first = episodes[0];
        assert_eq!((first.start_tick, first.end_tick, first.ticks, first.open), (5, 28, 4, false));
        assert_eq!(first.min_abs_det_j, Some(0.05));
        assert_eq!(first.duration_ns(), 23_000_000);
        let last = episodes[1];
        assert_eq!((last.start_tick, last.ticks, last.open, last.min_abs_det_j), (89, 1, true, Some(0.5)));
    }

    #[test]
    fn stale_episodes_end_on_the_first_fresh_tick_and_every_rejection_and_unreachable_is_an_event() {
        use SetpointStatus::{HoldingStale, Rejected, Tracking, Unreachable};
        let s =
            [(Tracking, 1.0), (HoldingStale, 1.0), (HoldingStale, 1.0), (Rejected, 1.0), (Unreachable, 1.0)];
        let events = |k: usize| match k {
            // Two rejections in one tick: two events.
            3 => vec![
                TickEvent::CommandRejected { seq: 7, reason: CommandError::QuaternionNorm },
                TickEvent::CommandRejected { seq: 8, reason: CommandError::UnknownFlags },
            ],
            4 => vec![TickEvent::Unreachable { seq: 9, closest_cpe_m: 4.5 }],
            _ => Vec::new(),
        };
        let events = run(&s, events);
        assert_eq!(events.len(), 4, "{events:?}");
        assert!(matches!(
            events[0],
            LoopEvent::Rejected { tick: 3, command_seq: 7, reason: CommandError::QuaternionNorm, .. }
        ));
        assert!(matches!(
            events[1],
            LoopEvent::Rejected { tick: 3, command_seq: 8, reason: CommandError::UnknownFlags, .. }
        ));
        assert!(matches!(
            events[2],
            LoopEvent::Stale(Episode {
                start_tick: 1,
                end_tick: 2,
                ticks: 2,
                open: false,
                min_abs_det_j: None,
                ..
            })
        ));
        assert!(matches!(
            events[3],
            LoopEvent::Unreachable(u) if u.tick == 4 && u.command_seq == 9 && u.closest_cpe_m == Some(4.5)
        ));
    }

    #[test]
    fn every_loop_event_becomes_its_record() {
        let slow =
            SlowSolve { tick: 1, t_ns: 2, command_seq: 3, ticks: 4, outcome: SolveOutcome::Superseded };
        let events = [
            LoopEvent::Miss(MissEvent::example()),
            LoopEvent::SlowSolve(slow),
            LoopEvent::Unreachable(Unreachable { tick: 1, t_ns: 2, command_seq: 3, closest_cpe_m: None }),
            LoopEvent::Rejected { tick: 1, t_ns: 2, command_seq: 3, reason: CommandError::NonFinitePosition },
            LoopEvent::Damped(Episode { min_abs_det_j: Some(1e-4), ..example_episode() }),
            LoopEvent::Stale(example_episode()),
            LoopEvent::PortError { tick: 1, t_ns: 2, port: Port::Setpoint, error: PortError::Loan, total: 1 },
        ];
        let records: Vec<DeadlineRecord> = events.iter().map(LoopEvent::to_record).collect();
        let tags: Vec<&str> = records.iter().map(DeadlineRecord::event).collect();
        assert_eq!(tags, ["miss", "slow-solve", "unreachable", "rejected", "damped", "stale", "port-error"]);
        let DeadlineRecord::Miss(m) = &records[0] else { unreachable!() };
        assert_eq!((m.lateness_ns, m.wake_lateness_ns, m.status.as_str()), (10, 2, "damped"));
        assert!(matches!(&records[3], DeadlineRecord::Rejected(r) if r.reason == "non-finite position"));
        assert!(
            matches!(&records[6], DeadlineRecord::PortError(p) if p.port == "setpoint" && p.operation == "loan")
        );
        assert_eq!(
            events.iter().filter(|e| e.limited().is_some()).count(),
            6,
            "every kind but misses is limited"
        );
    }
}
