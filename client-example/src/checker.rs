//! The setpoint checker: everything `duj-client` verifies about the daemon's answers, as pure
//! code fed with the commands sent and the setpoints received (so tests feed it synthetic ones).
//!
//! Per setpoint:
//! - **lost setpoints**: gaps in `JointSetpoint::seq` (the daemon counts +1 per tick); a seq
//!   that goes backwards means the daemon restarted and is counted as such, not as a gap, as is
//!   the next setpoint after [`SetpointChecker::expect_restart`] (the caller saw another daemon process
//!   take the setpoint publisher). The time without setpoints across a restart is reported as
//!   the restart gap, in ticks. A gap whose first setpoint after it was already half the
//!   subscriber buffer's depth old on arrival is also counted as lost *while the client drained
//!   late*: the buffer keeps the newest [`SetpointCheckerConfig::setpoint_buffer`] setpoints, so a client
//!   that does not drain for longer than that loses the oldest, and the first one it then gets
//!   has waited about that many periods. Such a loss measures the client's scheduling, not the
//!   daemon (which numbers every tick, and never publishes more than one setpoint per period);
//!   a gap whose next setpoint arrives fresh does not have that excuse;
//! - **status** counts, and a timeline of runs of equal status (for "was it stale, then
//!   tracking again?" questions);
//! - **FK error**: `|FK(positions).position − command.position|` against the command the setpoint
//!   answers (looked up by `command_seq` and `command_stamp_ns` in a ring of recently sent
//!   commands). Only setpoints that claim to *be* the solution of that command are checked:
//!   status `tracking`, no motion- or position-limit flag, and a command that was not
//!   deliberately spoiled. A clamped or damped setpoint lags its command by design;
//! - **latency**: receive time − `command_stamp_ns`, for the first setpoint answering each new
//!   command (later ticks answering the same command measure how old it is, not the loop);
//! - **joint steps** between consecutive setpoints against velocity limit × the periods between their
//!   stamps (+1e-9);
//! - |det J| as reported and as recomputed from the positions, and answers to injected faults.
//!
//! A setpoint's age on arrival is the receive time − `published_ns` (when the daemon sent it);
//! `stamp_ns`, the tick's nominal time, is not used.

use hdrhistogram::Histogram;
use kinematics::{jacobian_det, wrap_pi, Joints, Manipulator, Pose};
use messages::path::{self, Knot};
use messages::{JointSetpoint, LoopStatus, PoseCommand, SetpointStatus};

use crate::cli::FaultKind;
use crate::report::{
    CheckReport, DetReport, FaultReport, FkReport, LatencyReport, RestartReport, SetpointCounts,
    StatusCounts, StepReport,
};
use dujd_otg::StreamCheck;

/// Commands remembered for the FK check; at 1 kHz, 4 s of history.
pub const RING: usize = 4096;
/// Status runs kept in the timeline; later changes are counted, not stored.
pub const MAX_TIMELINE: usize = 1000;
/// Margin on the joint step limit, rad or m.
pub const STEP_TOLERANCE: f64 = 1e-9;
/// Restarts remembered one by one in the report; later ones are only counted.
pub const MAX_RESTART_EVENTS: usize = 100;
/// A receive gap at least this long counts as a silence, ns.
pub const SILENCE_NS: u64 = 100_000_000;
/// Status counters: one per known code, then one for unknown codes.
pub const STATUS_SLOTS: usize = SetpointStatus::ALL.len() + 1;
const UNKNOWN_SLOT: usize = STATUS_SLOTS - 1;

/// What the checker needs to know about the daemon.
#[derive(Debug, Clone)]
pub struct SetpointCheckerConfig {
    /// The manipulator, for forward kinematics and the Jacobian.
    pub manipulator: Manipulator,
    /// The config's `[tool]` and `[base]`: pose commands name the tool in the world, so the FK
    /// judged is the tool point's in the world (the hand's in {B} without them).
    pub frames: kinematics::Frames,
    /// Per joint: the largest step per tick, velocity limit × period (rad or m; ∞ = none).
    pub step_limit: [f64; 6],
    /// The solver's ε, m: the FK error a tracking setpoint should stay below.
    pub eps_m: f64,
    /// |det J| below which the daemon damps.
    pub det_threshold: f64,
    /// The daemon's period, ns (turns a restart gap into ticks).
    pub period_ns: u64,
    /// Depth of the client's setpoint subscriber buffer, setpoints (the setpoint topic's
    /// `subscriber_max_buffer_size`): a drain later than this many periods loses setpoints.
    pub setpoint_buffer: u64,
    /// Per joint, the configured velocity, acceleration, jerk and position limits (the
    /// [`StreamCheck`] of the stream is measured against them).
    pub motion_limits: [dujd_otg::JointLimits; 6],
    /// `loop.command-delay-ms`, ns: a setpoint stamped T answers the commanded path at
    /// T − this (0: the command it echoes).
    pub command_delay_ns: u64,
}

#[derive(Debug, Clone, Copy)]
struct Sent {
    command: PoseCommand,
    fault: Option<FaultKind>,
}

/// Statistics over a window (the run, or one second of it).
#[derive(Debug, Clone)]
pub struct Window {
    /// Setpoints received.
    pub setpoints: u64,
    /// Per status code; the last slot collects unknown codes.
    pub statuses: [u64; STATUS_SLOTS],
    /// FK errors of the checked setpoints, nm.
    pub fk_nm: Histogram<u64>,
}

impl Window {
    fn new() -> Self {
        Self {
            setpoints: 0,
            statuses: [0; STATUS_SLOTS],
            // 1 nm .. 100 m at 3 significant digits: the bounds are constants, so this cannot fail.
            fk_nm: Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid histogram bounds"),
        }
    }

    fn reset(&mut self) {
        self.setpoints = 0;
        self.statuses = [0; STATUS_SLOTS];
        self.fk_nm.reset();
    }

    /// Setpoints counted as tracking or damped (following the latest command).
    pub fn following(&self) -> u64 {
        self.statuses[SetpointStatus::Tracking as usize] + self.statuses[SetpointStatus::Damped as usize]
    }

    /// FK error quantile of the checked setpoints, m (`None` if none was checked).
    pub fn fk_quantile_m(&self, q: f64) -> Option<f64> {
        (!self.fk_nm.is_empty()).then(|| self.fk_nm.value_at_quantile(q) as f64 * 1e-9)
    }

    /// Largest FK error of the checked setpoints, m.
    pub fn fk_max_m(&self) -> Option<f64> {
        (!self.fk_nm.is_empty()).then(|| self.fk_nm.max() as f64 * 1e-9)
    }

    /// `(name, count)` of every status seen, in code order.
    pub fn status_counts(&self) -> StatusCounts {
        status_counts(&self.statuses)
    }
}

fn status_index(code: u32) -> usize {
    SetpointStatus::from_u32(code).map_or(UNKNOWN_SLOT, |s| s as usize)
}

fn status_name(code: u32) -> &'static str {
    match SetpointStatus::from_u32(code) {
        Some(s) => s.as_str(),
        None => "unknown",
    }
}

fn status_counts(counts: &[u64; STATUS_SLOTS]) -> StatusCounts {
    let mut out = StatusCounts::new();
    for (i, &n) in counts.iter().enumerate() {
        if n > 0 {
            let name = if i == UNKNOWN_SLOT { "unknown" } else { status_name(i as u32) };
            out.insert(name.to_owned(), n);
        }
    }
    out
}

/// The checker. Feed it with [`SetpointChecker::on_sent`] and [`SetpointChecker::on_setpoint`].
#[derive(Debug)]
pub struct SetpointChecker {
    /// The daemon's estimate of this client's clock offset, from its newest `LoopStatus`
    /// ([`SetpointChecker::on_status`]; `None` before one named it): the `path_time_ns` of a
    /// setpoint answering a remote command is on the daemon's clock, the command's stamp plus it.
    remote_clock_offset_ns: Option<i64>,
    /// When the first tracking setpoint that was its command's solution arrived (the end of the
    /// start transient).
    arrived_ns: Option<u64>,
    /// Tracking setpoints FK-checked after the arrival, motion-limited ones included.
    after_arrival_checked: u64,
    /// Their largest FK position error, m.
    after_arrival_max_m: f64,
    /// The stream's velocity, acceleration and jerk by finite differences at the stamps.
    motion: StreamCheck,
    /// Tracking setpoints flagged motion-limited (the generator had not arrived on the IK
    /// solution: not FK-checked).
    motion_limited: u64,
    /// When the last of them arrived, s after the first setpoint.
    motion_limited_last_s: Option<f64>,
    cfg: SetpointCheckerConfig,
    ring: Vec<Option<Sent>>,
    /// The whole run.
    pub total: Window,
    /// Since the last [`SetpointChecker::take_window`].
    pub window: Window,
    last: Option<JointSetpoint>,
    lost: u64,
    lost_late_drain: u64,
    restarts: u64,
    restart_expected: bool,
    restart_gap_ticks: u64,
    restart_events: Vec<RestartReport>,
    silences: u64,
    first_seq: Option<u64>,
    first_recv_ns: Option<u64>,
    last_recv_ns: Option<u64>,
    max_receive_gap_ns: u64,
    non_finite_joints: u64,
    timeline: Vec<(u32, u64)>,
    timeline_changes_dropped: u64,
    fk_checked_over_eps: u64,
    fk_unmatched: u64,
    fk_orientation_max: f64,
    fk_max_m: Option<f64>,
    newest_answered: u64,
    latency_ns: Histogram<u64>,
    steps_checked: u64,
    step_violations: u64,
    max_step: [f64; 6],
    max_step_ratio: f64,
    det_min_reported: f64,
    det_min_computed: f64,
    det_below_threshold: u64,
    faults: Vec<(FaultKind, u64, [u64; STATUS_SLOTS])>,
    commands_sent: u64,
}

impl SetpointChecker {
    /// A checker with nothing recorded.
    pub fn new(cfg: SetpointCheckerConfig) -> Self {
        Self {
            remote_clock_offset_ns: None,
            motion: StreamCheck::new(&cfg.motion_limits),
            motion_limited: 0,
            motion_limited_last_s: None,
            arrived_ns: None,
            after_arrival_checked: 0,
            after_arrival_max_m: 0.0,
            cfg,
            ring: vec![None; RING],
            total: Window::new(),
            window: Window::new(),
            last: None,
            lost: 0,
            lost_late_drain: 0,
            restarts: 0,
            restart_expected: false,
            restart_gap_ticks: 0,
            restart_events: Vec::new(),
            silences: 0,
            first_seq: None,
            first_recv_ns: None,
            last_recv_ns: None,
            max_receive_gap_ns: 0,
            non_finite_joints: 0,
            timeline: Vec::new(),
            timeline_changes_dropped: 0,
            fk_checked_over_eps: 0,
            fk_unmatched: 0,
            fk_orientation_max: 0.0,
            fk_max_m: None,
            newest_answered: 0,
            // 100 ns .. 100 s: constant bounds.
            latency_ns: Histogram::new_with_bounds(100, 100_000_000_000, 3).expect("valid histogram bounds"),
            steps_checked: 0,
            step_violations: 0,
            max_step: [0.0; 6],
            max_step_ratio: 0.0,
            det_min_reported: f64::INFINITY,
            det_min_computed: f64::INFINITY,
            det_below_threshold: 0,
            faults: FaultKind::ALL.iter().map(|&k| (k, 0, [0; STATUS_SLOTS])).collect(),
            commands_sent: 0,
        }
    }

    /// Takes the daemon's newest status: its estimate of a remote controller's clock offset
    /// (0 while it has none), by which a remote command's path time maps back onto this
    /// client's clock. (Judged on the daemon's clock as they were, every remote setpoint was
    /// 30 µm over eps, the offset's 0.2 ms at the circle's speed.)
    pub fn on_status(&mut self, status: &LoopStatus) {
        if status.remote_clock_offset_ns != 0 {
            self.remote_clock_offset_ns = Some(status.remote_clock_offset_ns);
        }
    }

    /// Records a command just published (`fault`: it was spoiled on purpose).
    pub fn on_sent(&mut self, command: &PoseCommand, fault: Option<FaultKind>) {
        self.ring[(command.seq % RING as u64) as usize] = Some(Sent { command: *command, fault });
        self.commands_sent += 1;
        if let Some(kind) = fault {
            if let Some(f) = self.faults.iter_mut().find(|f| f.0 == kind) {
                f.1 += 1;
            }
        }
    }

    fn lookup(&self, seq: u64, stamp_ns: u64) -> Option<Sent> {
        self.ring[(seq % RING as u64) as usize]
            .filter(|s| s.command.seq == seq && s.command.stamp_ns == stamp_ns)
    }

    /// Checks one setpoint, received at `recv_ns` (`CLOCK_MONOTONIC`).
    pub fn on_setpoint(&mut self, sp: &JointSetpoint, recv_ns: u64) {
        for w in [&mut self.total, &mut self.window] {
            w.setpoints += 1;
            w.statuses[status_index(sp.status)] += 1;
        }
        let restarted = self.sequence(sp, recv_ns);
        self.timeline_push(sp.status);
        if restarted {
            self.motion.reset();
        }
        self.motion.push(sp.stamp_ns, sp.positions);
        if sp.status == SetpointStatus::Tracking as u32 && sp.flags & JointSetpoint::FLAG_MOTION_LIMITED != 0
        {
            self.motion_limited += 1;
            let since = recv_ns.saturating_sub(self.first_recv_ns.unwrap_or(recv_ns));
            self.motion_limited_last_s = Some(since as f64 * 1e-9);
        }

        let joints = Joints::from_row_slice(&sp.positions);
        let finite = sp.positions.iter().all(|v| v.is_finite());
        if !finite {
            self.non_finite_joints += 1;
        }
        if let Some(prev) = self.last.filter(|p| finite && !restarted && sp.seq == p.seq + 1) {
            self.step(&prev, sp);
        }
        if sp.det_j.is_finite() {
            self.det_min_reported = self.det_min_reported.min(sp.det_j.abs());
            if sp.det_j.abs() < self.cfg.det_threshold {
                self.det_below_threshold += 1;
            }
        }
        if finite {
            let det = jacobian_det(&self.cfg.manipulator, &joints).abs();
            self.det_min_computed = self.det_min_computed.min(det);
        }

        // Only commands this client sent (seq and stamp match): another controller's are not ours
        // to check. The first setpoint answering a new command measures the loop's latency.
        let sent = if sp.command_seq == 0 { None } else { self.lookup(sp.command_seq, sp.command_stamp_ns) };
        if sent.is_some() && sp.command_seq > self.newest_answered {
            self.newest_answered = sp.command_seq;
            self.latency_ns.saturating_record(recv_ns.saturating_sub(sp.command_stamp_ns).max(100));
        }
        let reference = sent.filter(|s| s.fault.is_none()).and_then(|s| self.reference(sp, &s.command));
        match sent {
            Some(Sent { fault: Some(kind), .. }) => {
                if let Some(f) = self.faults.iter_mut().find(|f| f.0 == kind) {
                    f.2[status_index(sp.status)] += 1;
                }
            }
            Some(Sent { fault: None, .. }) if finite && self.is_solution(sp) => {
                if let Some(reference) = reference {
                    self.fk(&reference, &joints);
                    self.track_after_arrival(&reference, &joints, recv_ns, true);
                }
            }
            Some(Sent { fault: None, .. })
                if finite
                    && sp.status == SetpointStatus::Tracking as u32
                    && sp.flags & JointSetpoint::FLAG_POSITION_LIMITED == 0 =>
            {
                // Motion-limited: not the solution, but after the arrival it must stay close.
                if let Some(reference) = reference {
                    self.track_after_arrival(&reference, &joints, recv_ns, false);
                }
            }
            Some(_) => {}
            None if sp.status == SetpointStatus::Tracking as u32 => self.fk_unmatched += 1,
            None => {}
        }
        self.last = Some(*sp);
    }

    /// The tracking error of every tracking setpoint once the generator has arrived on its
    /// target the first time (the end of the start transient), motion-limited ones included.
    fn track_after_arrival(&mut self, command: &PoseCommand, joints: &Joints, recv_ns: u64, solution: bool) {
        if self.arrived_ns.is_none() {
            if !solution {
                return;
            }
            self.arrived_ns = Some(recv_ns);
        }
        let reached = self.cfg.frames.tool_in_world(&self.cfg.manipulator.forward(joints));
        let error = (reached.position - nalgebra::Vector3::from(command.position_m)).norm();
        self.after_arrival_checked += 1;
        self.after_arrival_max_m = self.after_arrival_max_m.max(error);
    }

    /// The pose the setpoint answers: the commanded path at its `path_time_ns`, by the
    /// protocol's rule ([`messages::path`]) through the good commands this client sent around
    /// that time, or `newest`, the command it echoes, without a delay. `None` when the setpoint
    /// answers no path time, when the client has not sent a command after that time (the daemon
    /// had to extrapolate; nothing to compare with yet) or none before it, and for a remote
    /// command while the daemon's estimate of this clock's offset is not known yet.
    fn reference(&self, sp: &JointSetpoint, newest: &PoseCommand) -> Option<PoseCommand> {
        if self.cfg.command_delay_ns == 0 {
            return Some(*newest);
        }
        let at = Some(sp.path_time_ns).filter(|&t| t != 0)?;
        let at = if sp.flags & JointSetpoint::FLAG_REMOTE_COMMAND != 0 {
            at.checked_add_signed(self.remote_clock_offset_ns?.checked_neg()?)?
        } else {
            at
        };
        let good = |seq: u64| {
            self.ring[(seq % RING as u64) as usize]
                .filter(|s| s.command.seq == seq && s.fault.is_none())
                .map(|s| s.command)
        };
        // Commands this client sent around the echoed one (the daemon may lag or lead a little):
        // the first after `at`, and up to three before it (the rule's tangents look back).
        let span = (RING / 4) as u64;
        let mut knots = [Knot::default(); 4];
        let mut before = 0;
        let mut after = None;
        for seq in newest.seq.saturating_sub(span)..newest.seq.saturating_add(span) {
            let Some(c) = good(seq) else { continue };
            let previous = (before > 0).then(|| knots[before.min(4) - 1].xyzw);
            let knot = Knot {
                t_ns: c.stamp_ns,
                position: c.position_m,
                xyzw: previous.map_or(c.orientation_xyzw, |p| path::same_hemisphere(&p, c.orientation_xyzw)),
            };
            if c.stamp_ns <= at {
                if before == 4 {
                    knots.copy_within(1.., 0);
                    before = 3;
                }
                knots[before] = knot;
                before += 1;
            } else {
                after = Some((c, knot));
                break;
            }
        }
        let (b, b_knot) = after?;
        if before == 0 {
            return None;
        }
        let mut run = [Knot::default(); 4];
        let keep = before.min(3);
        run[..keep].copy_from_slice(&knots[before - keep..before]);
        run[keep] = b_knot;
        let (position_m, orientation_xyzw) = path::between(&run[..=keep], at);
        Some(PoseCommand { position_m, orientation_xyzw, ..b })
    }

    /// Whether the setpoint claims to be the converged solution of the path at its stamp.
    fn is_solution(&self, sp: &JointSetpoint) -> bool {
        // An extrapolated point solves a pose the commands had not given yet.
        let limited = JointSetpoint::FLAG_MOTION_LIMITED
            | JointSetpoint::FLAG_POSITION_LIMITED
            | JointSetpoint::FLAG_EXTRAPOLATED;
        sp.status == SetpointStatus::Tracking as u32 && sp.flags & limited == 0
    }

    /// Sequence bookkeeping; `true` if this setpoint is the first of a restarted daemon.
    fn sequence(&mut self, sp: &JointSetpoint, recv_ns: u64) -> bool {
        let expected = std::mem::take(&mut self.restart_expected);
        let restarted = match self.last {
            None => {
                self.first_seq = Some(sp.seq);
                self.first_recv_ns = Some(recv_ns);
                false
            }
            Some(prev) if sp.seq > prev.seq && !expected => {
                let gap = sp.seq - prev.seq - 1;
                self.lost += gap;
                // Half the buffer's depth: an on-time drain comes within a fraction of a period,
                // and the first setpoint after an overflow has waited about the whole depth.
                let late_ns = self.cfg.setpoint_buffer / 2 * self.cfg.period_ns;
                if gap > 0 && recv_ns.saturating_sub(sp.published_ns) >= late_ns {
                    self.lost_late_drain += gap;
                }
                false
            }
            Some(prev) => {
                self.restart(&prev, sp, recv_ns);
                true
            }
        };
        if let Some(prev) = self.last_recv_ns {
            let gap = recv_ns.saturating_sub(prev);
            self.max_receive_gap_ns = self.max_receive_gap_ns.max(gap);
            if gap >= SILENCE_NS {
                self.silences += 1;
            }
        }
        self.last_recv_ns = Some(recv_ns);
        restarted
    }

    /// Counts a restart between `prev` (the old daemon's last setpoint) and `sp` (the new one's
    /// first): the ticks' worth of time between their sends without a setpoint.
    fn restart(&mut self, prev: &JointSetpoint, sp: &JointSetpoint, recv_ns: u64) {
        self.restarts += 1;
        let gap_ns = if sp.published_ns > prev.published_ns {
            sp.published_ns - prev.published_ns
        } else {
            recv_ns.saturating_sub(self.last_recv_ns.unwrap_or(recv_ns))
        };
        let period = self.cfg.period_ns.max(1);
        let gap_ticks = ((gap_ns + period / 2) / period).saturating_sub(1);
        self.restart_gap_ticks += gap_ticks;
        if self.restart_events.len() < MAX_RESTART_EVENTS {
            self.restart_events.push(RestartReport {
                at_s: recv_ns.saturating_sub(self.first_recv_ns.unwrap_or(recv_ns)) as f64 * 1e-9,
                last_seq_before: prev.seq,
                first_seq_after: sp.seq,
                gap_ticks,
                gap_ms: gap_ns as f64 * 1e-6,
            });
        }
    }

    /// The next setpoint is the first of another daemon process (the caller saw a new process
    /// take the setpoint publisher): count it as a restart even if its `seq` goes on upwards.
    pub fn expect_restart(&mut self) {
        self.restart_expected = true;
    }

    /// Daemon restarts counted so far.
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// When the last setpoint arrived (`CLOCK_MONOTONIC`, ns), if one did.
    pub fn last_receive_ns(&self) -> Option<u64> {
        self.last_recv_ns
    }

    fn timeline_push(&mut self, status: u32) {
        let full = self.timeline.len() >= MAX_TIMELINE;
        match self.timeline.last_mut() {
            Some((s, n)) if *s == status => *n += 1,
            _ if full => self.timeline_changes_dropped += 1,
            _ => self.timeline.push((status, 1)),
        }
    }

    fn step(&mut self, prev: &JointSetpoint, sp: &JointSetpoint) {
        self.steps_checked += 1;
        let mut violated = false;
        // The setpoints are stamped on the daemon's nominal grid: after skipped periods, two
        // consecutive setpoints are several periods apart, and so is the allowed step.
        let periods = (sp.stamp_ns.saturating_sub(prev.stamp_ns) as f64 / self.cfg.period_ns as f64).max(1.0);
        for i in 0..6 {
            let d = sp.positions[i] - prev.positions[i];
            let step =
                if self.cfg.manipulator.is_prismatic(i) { d.abs() } else { wrap_pi(d).abs() } / periods;
            self.max_step[i] = self.max_step[i].max(step);
            let limit = self.cfg.step_limit[i];
            if limit.is_finite() {
                self.max_step_ratio = self.max_step_ratio.max(step / limit);
                violated |= step > limit + STEP_TOLERANCE;
            }
        }
        if violated {
            self.step_violations += 1;
        }
    }

    fn fk(&mut self, command: &PoseCommand, joints: &Joints) {
        let target = Pose::from_quaternion(command.position_m, command.orientation_xyzw);
        let reached = self.cfg.frames.tool_in_world(&self.cfg.manipulator.forward(joints));
        let err = (reached.position - target.position).norm();
        let nm = (err * 1e9).round().max(1.0) as u64;
        self.total.fk_nm.saturating_record(nm);
        self.window.fk_nm.saturating_record(nm);
        if err > self.cfg.eps_m {
            self.fk_checked_over_eps += 1;
        }
        self.fk_max_m = Some(self.fk_max_m.map_or(err, |m| m.max(err)));
        let rot = kinematics::orientation_error(&reached.rotation, &target.rotation).norm();
        self.fk_orientation_max = self.fk_orientation_max.max(rot);
    }

    /// Notes the end of the run at `now_ns`: a daemon that stopped answering before it shows as
    /// a long receive gap.
    pub fn finish(&mut self, now_ns: u64) {
        if let Some(last) = self.last_recv_ns {
            self.max_receive_gap_ns = self.max_receive_gap_ns.max(now_ns.saturating_sub(last));
        }
    }

    /// Returns the window's statistics and starts a new window.
    pub fn take_window(&mut self) -> Window {
        let w = self.window.clone();
        self.window.reset();
        w
    }

    /// Setpoints lost so far (sequence gaps).
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// The largest FK error of a checked setpoint so far, m.
    pub fn fk_max_m(&self) -> Option<f64> {
        self.fk_max_m
    }

    /// Joint-step violations so far.
    pub fn step_violations(&self) -> u64 {
        self.step_violations
    }

    /// The report of everything seen.
    pub fn report(&self) -> CheckReport {
        let finite_or_none = |v: f64| v.is_finite().then_some(v);
        let lat = &self.latency_ns;
        CheckReport {
            commands_sent: self.commands_sent,
            setpoints: SetpointCounts {
                received: self.total.setpoints,
                lost: self.lost,
                lost_late_drain: self.lost_late_drain,
                daemon_restarts: self.restarts,
                restart_gap_ticks: self.restart_gap_ticks,
                restarts: self.restart_events.clone(),
                silences: self.silences,
                first_seq: self.first_seq,
                last_seq: self.last.map(|s| s.seq),
                non_finite_joints: self.non_finite_joints,
                max_receive_gap_ms: self.max_receive_gap_ns as f64 * 1e-6,
            },
            statuses: self.total.status_counts(),
            timeline: self.timeline.iter().map(|&(s, n)| (status_name(s).to_owned(), n)).collect(),
            timeline_changes_dropped: self.timeline_changes_dropped,
            last_status: self.last.map(|s| status_name(s.status).to_owned()),
            fk: FkReport {
                eps_m: self.cfg.eps_m,
                checked: self.total.fk_nm.len(),
                over_eps: self.fk_checked_over_eps,
                unmatched_tracking: self.fk_unmatched,
                p50_m: self.total.fk_quantile_m(0.5),
                p99_m: self.total.fk_quantile_m(0.99),
                max_m: self.fk_max_m,
                orientation_max: self.fk_orientation_max,
                motion_limited: self.motion_limited,
                motion_limited_last_s: self.motion_limited_last_s,
                arrived_s: self
                    .arrived_ns
                    .zip(self.first_recv_ns)
                    .map(|(a, f)| a.saturating_sub(f) as f64 * 1e-9),
                after_arrival_checked: self.after_arrival_checked,
                after_arrival_max_m: (self.after_arrival_checked > 0).then_some(self.after_arrival_max_m),
            },
            latency: LatencyReport {
                samples: lat.len(),
                p50_us: (!lat.is_empty()).then(|| lat.value_at_quantile(0.5) as f64 * 1e-3),
                p99_us: (!lat.is_empty()).then(|| lat.value_at_quantile(0.99) as f64 * 1e-3),
                max_us: (!lat.is_empty()).then(|| lat.max() as f64 * 1e-3),
            },
            joint_steps: StepReport {
                checked: self.steps_checked,
                violations: self.step_violations,
                max_ratio: self.max_step_ratio,
                max_step: self.max_step,
                limit_per_tick: self.cfg.step_limit.map(finite_or_none),
            },
            det_j: DetReport {
                threshold: self.cfg.det_threshold,
                min_abs_reported: finite_or_none(self.det_min_reported),
                min_abs_computed: finite_or_none(self.det_min_computed),
                below_threshold: self.det_below_threshold,
            },
            faults: self
                .faults
                .iter()
                .filter(|f| f.1 > 0)
                .map(|&(kind, sent, statuses)| FaultReport {
                    kind: kind.as_str().to_owned(),
                    sent,
                    answered: status_counts(&statuses),
                })
                .collect(),
            motion: self.motion.report(),
        }
    }
}

#[cfg(test)]
mod tests {
    use kinematics::paper;

    use super::*;

    const LIMIT: f64 = std::f64::consts::PI * 1e-3;

    fn checker() -> SetpointChecker {
        SetpointChecker::new(SetpointCheckerConfig {
            manipulator: paper::manipulator(kinematics::ArmKind::Articulated),
            frames: kinematics::Frames::IDENTITY,
            step_limit: [LIMIT, LIMIT, LIMIT, 2.0 * LIMIT, 2.0 * LIMIT, 2.0 * LIMIT],
            eps_m: 1e-5,
            det_threshold: 0.002,
            period_ns: 1_000_000,
            setpoint_buffer: 16,
            command_delay_ns: 0,
            motion_limits: [dujd_otg::JointLimits {
                velocity: 1.0,
                acceleration: 4.0,
                jerk: 100.0,
                min: f64::NEG_INFINITY,
                max: f64::INFINITY,
            }; 6],
        })
    }

    const Q: [f64; 6] = [0.4, 1.2, -1.0, 0.3, 0.2, -0.1];

    /// A checker with a 2 ms delay that sent commands 1 to 3 (1 ms apart, the last two at the
    /// same pose), and the three.
    fn checker_after_three_commands() -> (SetpointChecker, [PoseCommand; 3]) {
        let mut c = checker();
        c.cfg.command_delay_ns = 2_000_000;
        let q2 = [0.41, 1.2, -1.0, 0.3, 0.2, -0.1];
        let sent = [command_for(&c, 1, &Q), command_for(&c, 2, &q2), command_for(&c, 3, &q2)];
        for cmd in &sent {
            c.on_sent(cmd, None);
        }
        (c, sent)
    }

    /// `reference` is a quarter of the way from `a` to `b`.
    fn assert_a_quarter_of_the_way(reference: &PoseCommand, a: &PoseCommand, b: &PoseCommand) {
        for k in 0..3 {
            let expected = a.position_m[k] + 0.25 * (b.position_m[k] - a.position_m[k]);
            assert!((reference.position_m[k] - expected).abs() < 1e-15, "{k}: {:?}", reference.position_m);
        }
    }

    #[test]
    fn with_a_delay_a_setpoint_is_judged_against_the_path_at_its_path_time() {
        let (mut c, [a, b, newest]) = checker_after_three_commands();
        // At path time 1.25 ms: a quarter of the way from command 1 to 2.
        let mut sp = setpoint(1, &newest, Q, SetpointStatus::Tracking);
        sp.path_time_ns = 1_250_000;
        assert_a_quarter_of_the_way(&c.reference(&sp, &newest).unwrap(), &a, &b);
        // Past the newest command sent: nothing to judge against yet.
        sp.path_time_ns = 3_500_000;
        assert!(c.reference(&sp, &newest).is_none());
        // Without a delay: the echoed command.
        c.cfg.command_delay_ns = 0;
        assert_eq!(c.reference(&sp, &newest).unwrap().position_m, newest.position_m);
    }

    #[test]
    fn a_remote_setpoint_is_judged_at_its_path_time_on_this_clients_clock() {
        let (mut c, [a, b, newest]) = checker_after_three_commands();
        // The daemon placed them 0.5 ms later on its clock: path time 1.75 ms there is 1.25 ms
        // here, a quarter of the way from command 1 to 2.
        let mut sp = setpoint(1, &newest, Q, SetpointStatus::Tracking);
        sp.flags |= JointSetpoint::FLAG_REMOTE_COMMAND;
        sp.path_time_ns = 1_750_000;
        assert!(c.reference(&sp, &newest).is_none(), "no offset known yet: not judged");
        c.on_status(&LoopStatus { remote_clock_offset_ns: 500_000, ..LoopStatus::default() });
        assert_a_quarter_of_the_way(&c.reference(&sp, &newest).unwrap(), &a, &b);
    }

    /// The command whose exact solution is `q`.
    fn command_for(c: &SetpointChecker, seq: u64, q: &[f64; 6]) -> PoseCommand {
        let pose = c.cfg.manipulator.forward(&Joints::from_row_slice(q));
        PoseCommand {
            seq,
            stamp_ns: 1_000_000 * seq,
            position_m: pose.position.into(),
            orientation_xyzw: pose.quaternion_xyzw(),
            ..PoseCommand::default()
        }
    }

    /// A checker that has sent one command, seq 1, to the joints `Q`.
    fn checker_after_one_command() -> (SetpointChecker, PoseCommand) {
        let mut c = checker();
        let cmd = command_for(&c, 1, &Q);
        c.on_sent(&cmd, None);
        (c, cmd)
    }

    /// A setpoint sent 0.3 ms after `command` was stamped (its nominal tick 0.1 ms before that).
    fn setpoint(
        seq: u64,
        command: &PoseCommand,
        positions: [f64; 6],
        status: SetpointStatus,
    ) -> JointSetpoint {
        JointSetpoint {
            seq,
            stamp_ns: command.stamp_ns + 200_000,
            published_ns: command.stamp_ns + 300_000,
            command_seq: command.seq,
            command_stamp_ns: command.stamp_ns,
            positions,
            det_j: 0.1,
            status: status as u32,
            ..JointSetpoint::default()
        }
    }

    #[test]
    fn exact_tracking_setpoints_pass_every_check() {
        let mut c = checker();
        for k in 1..=100u64 {
            let cmd = command_for(&c, k, &Q);
            c.on_sent(&cmd, None);
            c.on_setpoint(&setpoint(10 + k, &cmd, Q, SetpointStatus::Tracking), cmd.stamp_ns + 500_000);
        }
        let r = c.report();
        assert_eq!(r.setpoints.received, 100);
        assert_eq!(r.setpoints.lost, 0);
        assert_eq!(r.fk.checked, 100);
        assert_eq!(r.fk.over_eps, 0);
        assert!(r.fk.max_m.unwrap() < 1e-8);
        assert_eq!(r.joint_steps.violations, 0);
        assert_eq!(r.latency.samples, 100);
        assert!((r.latency.p50_us.unwrap() - 500.0).abs() < 1.0, "{:?}", r.latency);
        assert_eq!(r.timeline, vec![("tracking".to_owned(), 100)]);
    }

    #[test]
    fn sequence_gaps_count_as_lost_setpoints_and_a_reset_as_a_daemon_restart() {
        let (mut c, cmd) = checker_after_one_command();
        for seq in [5, 6, 9, 10, 14, 2, 3] {
            c.on_setpoint(&setpoint(seq, &cmd, Q, SetpointStatus::Tracking), cmd.stamp_ns + 1);
        }
        let r = c.report();
        assert_eq!(r.setpoints.lost, 2 + 3);
        assert_eq!(r.setpoints.daemon_restarts, 1);
        assert_eq!(r.setpoints.first_seq, Some(5));
    }

    #[test]
    fn setpoints_lost_while_the_client_drained_late_are_told_apart_from_other_gaps() {
        let (mut c, cmd) = checker_after_one_command();
        let at = |seq: u64| {
            let mut sp = setpoint(seq, &cmd, Q, SetpointStatus::Tracking);
            sp.published_ns = seq * 1_000_000;
            // The nominal stamp is not the age's reference: even a far one changes nothing.
            sp.stamp_ns = 0;
            sp
        };
        // Drained on time (0.1 ms after each publish) up to seq 10.
        for seq in 1..=10 {
            c.on_setpoint(&at(seq), seq * 1_000_000 + 100_000);
        }
        // No drain for 30 periods: the 16-deep buffer kept seq 25..=40, and seq 25 arrives 15
        // periods old.
        for seq in 25..=40 {
            c.on_setpoint(&at(seq), 40 * 1_000_000 + 100_000);
        }
        // Two setpoints missing although the next one arrives fresh: not the client's lateness.
        c.on_setpoint(&at(43), 43 * 1_000_000 + 100_000);
        let r = c.report();
        assert_eq!(r.setpoints.lost, 14 + 2);
        assert_eq!(r.setpoints.lost_late_drain, 14);
    }

    #[test]
    fn a_restart_is_counted_with_its_gap_in_ticks_and_not_as_lost_setpoints() {
        let (mut c, cmd) = checker_after_one_command();
        let at = |seq: u64, stamp_ms: u64| {
            let mut sp = setpoint(seq, &cmd, Q, SetpointStatus::Tracking);
            sp.published_ns = stamp_ms * 1_000_000;
            sp.stamp_ns = sp.published_ns - 100_000;
            sp
        };
        // The old daemon: seq 500..=502 at 1..3 ms; the new one answers 1.5 s later from seq 40.
        for (seq, ms) in [(500, 1), (501, 2), (502, 3)] {
            c.on_setpoint(&at(seq, ms), ms * 1_000_000);
        }
        c.on_setpoint(&at(40, 1503), 1_503_000_000);
        c.on_setpoint(&at(41, 1504), 1_504_000_000);
        let r = c.report();
        assert_eq!(r.setpoints.lost, 0);
        assert_eq!(r.setpoints.daemon_restarts, 1);
        assert_eq!(r.setpoints.restart_gap_ticks, 1499);
        assert_eq!(r.setpoints.silences, 1);
        let e = &r.setpoints.restarts[0];
        assert_eq!((e.last_seq_before, e.first_seq_after, e.gap_ticks), (502, 40, 1499));
        assert!((e.gap_ms - 1500.0).abs() < 1e-9 && (e.at_s - 1.502).abs() < 1e-9, "{e:?}");
        assert_eq!(r.joint_steps.checked, 3, "no step is checked across the restart");
    }

    #[test]
    fn an_expected_restart_is_counted_even_when_seq_goes_on_upwards() {
        let (mut c, cmd) = checker_after_one_command();
        c.on_setpoint(&setpoint(10, &cmd, Q, SetpointStatus::Tracking), 0);
        c.expect_restart();
        c.on_setpoint(&setpoint(300, &cmd, Q, SetpointStatus::Tracking), 0);
        c.on_setpoint(&setpoint(302, &cmd, Q, SetpointStatus::Tracking), 0);
        let r = c.report();
        assert_eq!(r.setpoints.daemon_restarts, 1);
        assert_eq!(r.setpoints.lost, 1, "only the gap after the restart is lost");
        assert_eq!(c.restarts(), 1);
    }

    #[test]
    fn a_wrong_solution_shows_as_fk_error_above_eps() {
        let (mut c, cmd) = checker_after_one_command();
        let mut off = Q;
        off[1] += 1e-3; // ~1 mm at the hand
        c.on_setpoint(&setpoint(1, &cmd, off, SetpointStatus::Tracking), 0);
        let r = c.report();
        assert_eq!(r.fk.checked, 1);
        assert_eq!(r.fk.over_eps, 1);
        assert!(r.fk.max_m.unwrap() > 1e-4);
    }

    #[test]
    fn clamped_damped_and_holding_setpoints_are_not_fk_checked() {
        let (mut c, cmd) = checker_after_one_command();
        let far = [0.0; 6];
        let mut clamped = setpoint(1, &cmd, far, SetpointStatus::Tracking);
        clamped.flags = JointSetpoint::FLAG_MOTION_LIMITED;
        c.on_setpoint(&clamped, 0);
        c.on_setpoint(&setpoint(2, &cmd, far, SetpointStatus::Damped), 0);
        c.on_setpoint(&setpoint(3, &cmd, far, SetpointStatus::HoldingStale), 0);
        let r = c.report();
        assert_eq!(r.fk.checked, 0);
        assert_eq!(r.statuses.get("tracking"), Some(&1));
        assert_eq!(r.statuses.get("damped"), Some(&1));
        assert_eq!(r.statuses.get("holding-stale"), Some(&1));
    }

    #[test]
    fn a_joint_step_beyond_the_velocity_limit_is_a_violation_and_one_within_is_not() {
        let (mut c, cmd) = checker_after_one_command();
        let mut q = Q;
        c.on_setpoint(&setpoint(1, &cmd, q, SetpointStatus::Tracking), 0);
        q[0] += LIMIT; // exactly at the limit: allowed
        c.on_setpoint(&setpoint(2, &cmd, q, SetpointStatus::Tracking), 0);
        q[2] -= LIMIT * 1.01;
        c.on_setpoint(&setpoint(3, &cmd, q, SetpointStatus::Tracking), 0);
        q[5] += 1.5 * LIMIT; // joint 6 may move twice as fast
        c.on_setpoint(&setpoint(4, &cmd, q, SetpointStatus::Tracking), 0);
        q[1] += 10.0; // after a gap: not a step
        c.on_setpoint(&setpoint(6, &cmd, q, SetpointStatus::Tracking), 0);
        let r = c.report();
        assert_eq!(r.joint_steps.checked, 3);
        assert_eq!(r.joint_steps.violations, 1);
        assert!((r.joint_steps.max_ratio - 1.01).abs() < 1e-9);
    }

    #[test]
    fn angle_steps_across_pi_are_measured_the_short_way() {
        let (mut c, cmd) = checker_after_one_command();
        let mut q = Q;
        q[3] = std::f64::consts::PI - 1e-3;
        c.on_setpoint(&setpoint(1, &cmd, q, SetpointStatus::Tracking), 0);
        q[3] = -std::f64::consts::PI + 1e-3;
        c.on_setpoint(&setpoint(2, &cmd, q, SetpointStatus::Tracking), 0);
        assert_eq!(c.report().joint_steps.violations, 0);
    }

    #[test]
    fn answers_to_injected_faults_are_counted_by_status_and_kind() {
        let mut c = checker();
        let good = command_for(&c, 1, &Q);
        c.on_sent(&good, None);
        c.on_setpoint(&setpoint(1, &good, Q, SetpointStatus::Tracking), 0);
        let mut bad = command_for(&c, 2, &Q);
        bad.position_m[0] = f64::NAN;
        c.on_sent(&bad, Some(FaultKind::Nan));
        c.on_setpoint(&setpoint(2, &bad, Q, SetpointStatus::Rejected), 0);
        c.on_setpoint(&setpoint(3, &bad, Q, SetpointStatus::Rejected), 0);
        let good = command_for(&c, 3, &Q);
        c.on_sent(&good, None);
        c.on_setpoint(&setpoint(4, &good, Q, SetpointStatus::Tracking), 0);
        let r = c.report();
        assert_eq!(r.faults.len(), 1);
        assert_eq!(r.faults[0].kind, "nan");
        assert_eq!(r.faults[0].sent, 1);
        assert_eq!(r.faults[0].answered.get("rejected"), Some(&2));
        assert_eq!(
            r.timeline,
            vec![("tracking".to_owned(), 1), ("rejected".to_owned(), 2), ("tracking".to_owned(), 1)]
        );
        assert_eq!(r.fk.checked, 2, "the spoiled command is not FK-checked");
    }

    #[test]
    fn latency_is_measured_once_per_command_and_only_for_commands_this_client_sent() {
        let (mut c, cmd) = checker_after_one_command();
        c.on_setpoint(&setpoint(1, &cmd, Q, SetpointStatus::Tracking), cmd.stamp_ns + 400_000);
        c.on_setpoint(&setpoint(2, &cmd, Q, SetpointStatus::HoldingStale), cmd.stamp_ns + 900_000_000);
        // An answer to another controller's command (same seq, other stamp).
        let mut foreign = command_for(&c, 2, &Q);
        foreign.stamp_ns += 7;
        c.on_setpoint(&setpoint(3, &foreign, Q, SetpointStatus::Tracking), foreign.stamp_ns + 1);
        let r = c.report();
        assert_eq!(r.latency.samples, 1);
        assert_eq!(r.fk.unmatched_tracking, 1);
    }

    #[test]
    fn unknown_status_codes_are_counted_as_unknown() {
        let mut c = checker();
        let cmd = command_for(&c, 1, &Q);
        let mut sp = setpoint(1, &cmd, Q, SetpointStatus::Tracking);
        sp.status = 99;
        c.on_setpoint(&sp, 0);
        assert_eq!(c.report().statuses.get("unknown"), Some(&1));
    }

    #[test]
    fn solving_is_counted_by_name_and_never_checked_as_a_solution() {
        let (mut c, cmd) = checker_after_one_command();
        let mut sp = setpoint(1, &cmd, [0.0; 6], SetpointStatus::Tracking);
        sp.status = SetpointStatus::Solving.as_u32();
        c.on_setpoint(&sp, 0);
        let r = c.report();
        assert_eq!(r.statuses.get("solving"), Some(&1));
        assert_eq!(r.statuses.get("unknown"), None);
        assert_eq!(r.fk.checked, 0, "a solving setpoint is not the command's solution");
        assert_eq!(r.fk.unmatched_tracking, 0);
    }

    #[test]
    fn a_daemon_that_stops_answering_shows_as_a_long_receive_gap() {
        let mut c = checker();
        let cmd = command_for(&c, 1, &Q);
        c.on_setpoint(&setpoint(1, &cmd, Q, SetpointStatus::Tracking), 1_000_000);
        c.on_setpoint(&setpoint(2, &cmd, Q, SetpointStatus::Tracking), 2_000_000);
        c.finish(3_002_000_000);
        assert_eq!(c.report().setpoints.max_receive_gap_ms, 3000.0);
    }

    #[test]
    fn the_window_restarts_after_it_is_taken() {
        let (mut c, cmd) = checker_after_one_command();
        c.on_setpoint(&setpoint(1, &cmd, Q, SetpointStatus::Tracking), 0);
        let w = c.take_window();
        assert_eq!((w.setpoints, w.following()), (1, 1));
        assert!(w.fk_max_m().is_some());
        assert_eq!(c.window.setpoints, 0);
        assert!(c.window.fk_max_m().is_none());
        assert_eq!(c.total.setpoints, 1);
    }
}
