//! One tick of the controller, pure: given the workspace, the time, the newest command and the
//! newest joint state (if they arrived), produce the setpoint to publish. No I/O, no clock, no
//! allocation, no locks: the run loop wraps it, and tests drive it directly.
//!
//! Per tick, two stages:
//!
//! 1. **Where the arm should be** (the IK target). Validate each command received (finite, unit
//!    quaternion within tolerance, known flags) and add it to the commanded path
//!    ([`crate::path`]) → take the path at the tick's nominal time less `loop.command-delay-ms`
//!    (`FLAG_EXTRAPOLATED` past the newest command) → solve the branch followed last tick with the bounded
//!    Position/Orientation Iteration (the fast path) → if that fails or jumps, the full solve of
//!    every branch, as a resumable [`SolveJob`] → take the converged solution of the branch the
//!    arm is on (see *Branch policy*), revolute joints unwrapped to the 2π-equivalent nearest the
//!    arm → if `|det J|` there is below the threshold, the damped least-squares step from the
//!    arm instead → clamp to the position limits.
//! 2. **How it gets there** ([`dujd_otg::Generator`]): one tick of the jerk-limited trajectory
//!    generator toward that target. The published positions, velocities and accelerations are
//!    the generator's state, sampled at the tick's nominal time, so velocity, acceleration,
//!    jerk and position limits hold in the stream itself, whatever the targets do. When there is
//!    no target to follow — the command is stale, rejected or unreachable, the full solve is
//!    still running, the pose needs another branch, the drive faulted, or the daemon is shutting
//!    down — the generator makes a controlled, time-optimal stop instead (never a hold from
//!    speed in one tick), and the status names the cause; [`JointSetpoint::FLAG_STOPPING`] is
//!    set until the arm is at rest.
//!
//! # Twists, jogs and the guards
//!
//! One command kind is followed at a time ([`crate::kinds`]). A twist moves the tool target by
//! integration ([`crate::twist`]), a jog the joints ([`crate::jog`]); both are placed by their
//! stamps and followed at the path time, on the pose path's adaptive delay ([`crate::placed`]);
//! both are scaled by the guards ([`crate::guard`]) near singularities, joint limits, the fence and
//! self-collision, and both bring the arm to rest along their path when their commands go stale or
//! are rejected. Poses take the path above; with `[tool]` and `[base]` the commanded pose is the
//! tool's in the world, turned into the hand's in {B} for the solver ([`kinematics::Frames`]), and
//! `cpe_m` is measured at the tool point. Whatever the kind, when a fence or the self-collision
//! guard is configured, the generator's next state is published only if its brake keeps every
//! margin ([`Guards::admit`]); otherwise the arm brakes (`halt-fence`, `halt-collision`) and the
//! status stays until it is at rest.
//!
//! # Start and the drive
//!
//! With `loop.start-from = "home"` the generator starts at rest at `loop.home`. With `"state"`
//! (the default) nothing is published until a fresh, valid joint state has arrived
//! ([`SetpointStatus::WaitingForState`]); the first setpoint is that state, exactly, at rest.
//! From then on a stale state ([`SetpointStatus::StateStale`]) or a following error beyond
//! `[following-error]` ([`SetpointStatus::FollowingError`]) is a fault: a controlled stop,
//! latched until the arm is at rest and the drive is fresh and following again (see
//! [`crate::drive`]).
//!
//! # Branch policy
//!
//! The first solve takes the converged solution nearest to the arm, and its branch (arm branch
//! and wrist row) is kept from then on: later full solves take that branch's solution. A pose
//! the branch cannot reach (another branch can) is not tracked: the arm stops with
//! [`SetpointStatus::BranchChangeNeeded`]. A command with [`PoseCommand::FLAG_ALLOW_BRANCH_CHANGE`]
//! lets the daemon take the nearest converged solution of any branch instead (a branch change
//! is a large joint motion for a small pose change; the generator still keeps it within the
//! limits).
//!
//! # The tick never waits on a slow solve
//!
//! The full solve's cost depends on the pose. The tick runs units of the job (each a few µs at
//! most) while the caller's budget check says yes (the run loop reads the clock against the
//! wake plus `solver.tick-budget-us` less a reserve, see `run::solve_window_end`; tests pass a
//! mock), always at least one unit so that a job progresses even when the budget is gone
//! before it starts. An unfinished job stops the arm with status [`SetpointStatus::Solving`]
//! and goes on next tick; a command with a different pose restarts it (the same pose re-sent
//! under a newer seq continues it). The controller counts the ticks that ran out of budget and
//! the solves that took more than one tick, and reports each of those as a
//! [`TickEvent`] in [`Decision::events`] for the deadline log.

use dujd_otg::{Generator, MotionState};
use kinematics::dls::damped_step;
use kinematics::{
    jacobian_and_pose, Branch, DampingSchedule, Frames, Joints, Manipulator, Method, Pose, SolveJob, Solver,
};
use messages::{
    CommandError, CommandKind, Guard, JointJogCommand, JointSetpoint, JointState, PoseCommand,
    SetpointStatus, TwistCommand,
};

use crate::command_clock::{ClockState, CommandClock};
use crate::drive::{DriveMonitor, StateRejection};
use crate::guard::Guards;
use crate::jog::JogFollower;
use crate::kinds::{Admission, KindSwitch};
use crate::path::{CommandPath, CommandPlacement};
use crate::stream::{DelayEstimate, StreamClock};
use crate::twist::TwistFollower;
use dujd_settings::{Config, StartFrom};

/// Squared joint-space distance (rad², angles modulo 2π) from the previous setpoint, or from the
/// previous solution of the branch, within which the tracked branch's
/// solution is taken without solving the others: far more than a tick's motion, far less than
/// the distance between branches.
const TRACK_DISTANCE: f64 = 0.25;

/// Newton steps that take the IK target from within eps to f64 precision (two suffice from a
/// converged POI solution; the third is a margin, skipped once the error is below
/// `kinematics::REFINED` or stops shrinking).
const REFINE_STEPS: u32 = 3;

/// What happened in a tick besides its setpoint, for the counters and the deadline log
/// ([`crate::counters::Counters::count`]): plain data, `Copy`, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TickEvent {
    /// A command rejected as malformed (each one, with its reason).
    CommandRejected {
        /// Its seq.
        seq: u64,
        /// Why.
        reason: CommandError,
    },
    /// A command restarted the commanded path instead of joining it: its stamp could not be
    /// placed ([`CommandPlacement::UnalignedStamp`]) or it was a jump ([`CommandPlacement::Jump`]).
    PathRestarted {
        /// Its seq.
        seq: u64,
        /// Which.
        why: CommandPlacement,
    },
    /// A command no branch reaches (once per command).
    Unreachable {
        /// Its seq.
        seq: u64,
        /// The closest solution's position error, m (infinite: the solver found none).
        closest_cpe_m: f64,
    },
    /// A joint state not used.
    StateRejected(StateRejection),
    /// A fault began (its status: stale state, following error, stall).
    FaultBegan(SetpointStatus),
    /// The pose needs a branch change the command does not allow (once per command).
    BranchChangeRefused {
        /// The command's seq.
        seq: u64,
    },
    /// The loop lost time before this tick (periods skipped), and whether that is a fault.
    Stall {
        /// How long, ns.
        lost_ns: u64,
        /// Longer than `loop.stall-timeout-ms` (or beyond the commands the path keeps).
        fault: bool,
    },
    /// A full solve began.
    FullSolveBegun {
        /// Seq of the command whose pose it solves.
        seq: u64,
    },
    /// This tick ended with a full solve unfinished (its budget ran out).
    SolveOverrun,
    /// A full solve completed after more than one tick, or was abandoned.
    SlowSolve(SolveEvent),
    /// A command of another kind than the one followed, refused by the switch rule.
    KindRefused {
        /// Its kind.
        kind: CommandKind,
        /// Its seq.
        seq: u64,
    },
    /// Another kind took over (`kind`, the new one).
    KindTakenOver {
        /// The kind followed from now on.
        kind: CommandKind,
    },
    /// The guard of what is published braked the arm (a margin would have broken).
    GuardStop(Guard),
}

/// Room for every event one tick can have: one per command (the buffers hold 32 poses, 4 twists
/// and 4 jogs), one per joint state (4), and one of each other kind.
pub const TICK_EVENTS: usize = 56;

/// A tick's events, in a fixed array (no allocation, nothing dropped: [`TICK_EVENTS`] covers the
/// worst tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickEvents {
    events: [TickEvent; TICK_EVENTS],
    len: usize,
}

impl TickEvents {
    /// None yet.
    pub const NONE: TickEvents = TickEvents { events: [TickEvent::SolveOverrun; TICK_EVENTS], len: 0 };

    fn push(&mut self, e: TickEvent) {
        debug_assert!(self.len < TICK_EVENTS, "more events than a tick can have");
        if let Some(slot) = self.events.get_mut(self.len) {
            *slot = e;
            self.len += 1;
        }
    }

    /// Adds `e` (for tests that build decisions by hand).
    #[cfg(test)]
    pub(crate) fn push_for_tests(&mut self, e: TickEvent) {
        self.push(e);
    }

    /// The events, in the order they happened.
    pub fn iter(&self) -> impl Iterator<Item = &TickEvent> {
        self.events[..self.len].iter()
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

// Every command and joint state of a tick has room for its event.
const _: () = assert!(
    messages::qos::Qos::COMMAND.subscriber_max_buffer_size
        + messages::qos::Qos::TWIST.subscriber_max_buffer_size
        + messages::qos::Qos::JOG.subscriber_max_buffer_size
        + messages::qos::Qos::STATE.subscriber_max_buffer_size
        + 10
        <= TICK_EVENTS
);

/// A full solve that did not fit in one tick, for the deadline log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolveEvent {
    /// Seq of the command whose pose the job solved (the command that began it).
    pub command_seq: u64,
    /// Ticks the job ran (this one included).
    pub ticks: u32,
    /// Abandoned for a newer pose (`true`) or completed (`false`).
    pub superseded: bool,
}

/// The full solve in progress: which command began it, and for how many ticks it has run.
#[derive(Debug, Clone, Copy)]
struct Running {
    command_seq: u64,
    ticks: u32,
}

/// The newest good command (its seq and stamp are echoed; its arrival dates staleness).
#[derive(Debug, Clone, Copy)]
struct GoodCommand {
    position: [f64; 3],
    /// Unit quaternion.
    xyzw: [f64; 4],
    seq: u64,
    stamp_ns: u64,
    /// Daemon time it arrived.
    received_ns: u64,
    /// It allows a branch change.
    allow_branch_change: bool,
}

/// What this tick aims at: the commanded path's pose, for the newest command.
#[derive(Debug, Clone, Copy)]
struct Aimed {
    pose: Pose,
    seq: u64,
    allow_branch_change: bool,
}

/// What stage 1 of a tick found (module docs).
#[derive(Debug, Clone, Copy)]
enum Intent {
    /// Follow these joints, the IK target of the path at `path_time_ns` (0 for twists and jogs);
    /// `stopping`: they bring the arm to rest along its path (a stale or rejected twist or jog).
    Follow {
        joints: Joints,
        status: SetpointStatus,
        flags: u32,
        branch: u32,
        iterations: u32,
        path_time_ns: u64,
        stopping: bool,
    },
    /// Stop, for this reason; `cpe_m` as the status reports it.
    Stop { status: SetpointStatus, cpe_m: f64 },
}

/// The controller's state and preallocated workspace.
#[derive(Debug)]
pub struct Controller {
    solver: Solver,
    /// The resumable full solve, preallocated once.
    job: SolveJob,
    /// `Some` while `job` is unfinished.
    running: Option<Running>,
    damping: DampingSchedule,
    stale_timeout_ns: u64,
    quaternion_tolerance: f64,
    /// The trajectory generator: its state is the published setpoint.
    motion: Generator,
    /// `None` with `start-from = "home"`.
    drive: Option<DriveMonitor>,
    /// The generator has a start state (always with `home`; after the first fresh state with
    /// `state`).
    started: bool,
    /// A drive fault being stopped for (latched; see the module docs).
    fault: Option<SetpointStatus>,
    /// The newest good command.
    newest_command: Option<GoodCommand>,
    /// The pose the last tick aimed at (the path's sample).
    aimed_pose: Option<Pose>,
    /// The commands as a path in time; the tick follows it `loop.command-delay-ms` behind.
    path: CommandPath,
    /// The newest command was rejected: its seq and stamp (stopping until a good one arrives).
    rejected_command: Option<(u64, u64)>,
    /// The branch the last setpoint followed: solved first next tick (all only if it fails).
    fast_path_branch: Option<Branch>,
    /// The branch the arm is on, kept across full solves (branch policy).
    arm_branch: Option<Branch>,
    /// The IK solution that branch gave last tick (before damping and limits): while the
    /// generator is still moving toward a far target, the tracked solution stays where it was,
    /// far from the setpoint.
    branch_solution: Option<Joints>,
    /// Seq of the last command counted as unreachable (count once per command).
    unreachable_seq: Option<u64>,
    /// Seq of the last command counted as needing a branch change.
    branch_refused_seq: Option<u64>,
    /// This tick's events (cleared at the start of each tick).
    events: TickEvents,
    /// The stamp and the path time of the stream (one period per setpoint).
    stream: StreamClock,
    /// How far behind the tick the path is followed (at least `loop.command-delay-ms`).
    delay: DelayEstimate,
    /// The clocks of the local controller and of the remote copy (module `command_clock`).
    clocks: [CommandClock; 2],
    /// The last published setpoint was at rest (the stamp may catch up at rest).
    was_at_rest: bool,
    period_ns: u64,
    stall_timeout_ns: u64,
    /// The tool and the mount.
    frames: Frames,
    /// Which command kind is followed.
    kinds: KindSwitch,
    /// The twist and jog followers.
    twist: TwistFollower,
    jog: JogFollower,
    /// The guards (singularity, joint limits, fence, self-collision).
    guards: Guards,
    /// A guard braked the arm: its status stays until the arm is at rest.
    guard_stop: Option<Guard>,
    /// The joints a jog or twist aimed at (for `cpe_m`).
    velocity_target: Option<Joints>,
}

/// What a tick decided, before sequence numbers and stamps are added.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The setpoint (seq, stamp_ns and published_ns left 0 for the caller).
    pub setpoint: JointSetpoint,
    /// The status.
    pub status: SetpointStatus,
    /// Whether to publish it: `false` only while waiting for the first joint state.
    pub publish: bool,
    /// What else happened this tick (rejections, faults, solves, a stall: [`TickEvent`]).
    pub events: TickEvents,
}

/// The setpoint stream's clocks, for the status ([`crate::stream`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StreamState {
    /// How far the stamps lag the nominal grid, ns.
    pub stamp_lag_ns: u64,
    /// How far the path time lags the nominal time less the delay, ns.
    pub path_lag_ns: u64,
    /// The delay the path is followed at, ns.
    pub delay_ns: u64,
}

/// What one tick is given: the times, and what arrived since the last tick.
#[derive(Debug, Clone, Copy)]
pub struct TickInput<'a> {
    /// Daemon time now (the wake), ns: dates arrivals, staleness and the stall.
    pub now_ns: u64,
    /// The tick's nominal time (its period boundary on the wall grid), ns.
    pub nominal_ns: u64,
    /// Periods since the last tick: 1, or more after the loop lost the CPU (skipped periods).
    /// The generator advances one period whatever it is ([`crate::stream`]).
    pub periods: u64,
    /// The commands received since the last tick, oldest first.
    pub commands: &'a [PoseCommand],
    /// The twists received since the last tick, oldest first.
    pub twists: &'a [TwistCommand],
    /// The joint jogs received since the last tick, oldest first.
    pub jogs: &'a [JointJogCommand],
    /// They came from the remote copy (a controller on another host), not the local one.
    pub remote: bool,
    /// The joint states received since the last tick, oldest first; each is judged.
    pub states: &'a [JointState],
    /// A stop signal or the end of the run: stop under control.
    pub shutting_down: bool,
}

impl<'a> TickInput<'a> {
    /// A tick at `now_ns` on time (nominal = now, one period) with nothing received.
    pub fn at(now_ns: u64) -> Self {
        Self {
            now_ns,
            nominal_ns: now_ns,
            periods: 1,
            commands: &[],
            twists: &[],
            jogs: &[],
            remote: false,
            states: &[],
            shutting_down: false,
        }
    }
}

impl Controller {
    /// Builds everything once, from a validated configuration (which checked that the generator
    /// accepts its limits).
    pub fn new(config: &Config) -> Self {
        let period_s = config.control_loop().period_ns as f64 * 1e-9;
        let mut motion = Generator::new(config.generator_limits(), period_s)
            .expect("a validated configuration's limits are the generator's");
        let (drive, started) = match config.control_loop().start_from {
            StartFrom::Home => {
                let mut home = config.control_loop().home;
                config.manipulator().wrap_into_limits(&mut home, 1e-9);
                motion.reset(MotionState { position: home.into(), ..MotionState::default() });
                (None, true)
            }
            StartFrom::State => (
                Some(DriveMonitor::new(
                    *config.manipulator(),
                    config.control_loop().state_timeout_ns,
                    *config.following_error(),
                )),
                false,
            ),
        };
        Self {
            solver: config.solver(),
            job: SolveJob::default(),
            running: None,
            damping: *config.damping(),
            stale_timeout_ns: config.control_loop().stale_timeout_ns,
            quaternion_tolerance: config.control_loop().quaternion_tolerance,
            motion,
            drive,
            started,
            fault: None,
            newest_command: None,
            aimed_pose: None,
            path: CommandPath::new(
                config.control_loop().command_delay_ns,
                config.control_loop().command_extrapolation_ns,
                config.control_loop().period_ns,
                config.control_loop().stale_timeout_ns,
                config.control_loop().path_reach_ns(),
            ),
            rejected_command: None,
            fast_path_branch: None,
            arm_branch: None,
            branch_solution: None,
            unreachable_seq: None,
            branch_refused_seq: None,
            events: TickEvents::NONE,
            stream: StreamClock::new(config.control_loop().period_ns, config.control_loop().command_delay_ns),
            delay: DelayEstimate::new(
                config.control_loop().command_delay_ns,
                config.control_loop().command_delay_max_ns,
                config.control_loop().period_ns,
            ),
            clocks: [CommandClock::new(false), CommandClock::new(true)],
            was_at_rest: false,
            period_ns: config.control_loop().period_ns,
            stall_timeout_ns: config.control_loop().stall_timeout_ns,
            frames: *config.frames(),
            kinds: KindSwitch::default(),
            twist: TwistFollower::new(config),
            jog: JogFollower::new(config),
            guards: Guards::new(config),
            guard_stop: None,
            velocity_target: None,
        }
    }

    /// The manipulator.
    pub fn manipulator(&self) -> &Manipulator {
        self.solver.manipulator()
    }

    /// The last setpoint's joints.
    pub fn joints(&self) -> Joints {
        Joints::from(self.motion.state().position)
    }

    /// Whether the arm is at rest (nothing to stop) or was never started.
    pub fn at_rest(&self) -> bool {
        !self.started || self.motion.at_rest()
    }

    /// An upper bound of the time a stop from the current motion takes, s.
    pub fn stop_time_bound_s(&self) -> f64 {
        self.motion.stop_time_bound_s()
    }

    /// The command kind followed (`LoopStatus.command_kind`).
    pub fn command_kind(&self) -> CommandKind {
        self.kinds.followed()
    }

    /// The guards (for tests and reports: clearances of a configuration).
    pub fn guards(&self) -> &Guards {
        &self.guards
    }

    /// The tool and the mount.
    pub fn frames(&self) -> &Frames {
        &self.frames
    }

    /// Whether a full solve is unfinished (it goes on next tick).
    pub fn solving(&self) -> bool {
        self.running.is_some()
    }

    /// One tick (see [`TickInput`]): the setpoint to publish, its status and what happened.
    ///
    /// The generator advances exactly one period per published setpoint, whatever
    /// `input.periods` says ([`crate::stream`]): after a stall the stream goes on from the last
    /// setpoint, and a stall longer than `loop.stall-timeout-ms` is a `stalled` fault with a
    /// controlled stop. The setpoint's stamp and path time come from the stream's clock.
    ///
    /// `within_budget` is asked before each unit of a full solve after the first (see the module
    /// docs); it answers whether this tick may still spend time on it. The run loop's check
    /// reads the clock; the controller itself never does.
    pub fn tick(&mut self, input: &TickInput<'_>, within_budget: &mut impl FnMut() -> bool) -> Decision {
        let now_ns = input.now_ns;
        self.events = TickEvents::NONE;
        if let Some(drive) = self.drive.as_mut() {
            // Every state counts: a bad one after a good one in the same tick hides nothing.
            for s in input.states {
                if let Err(r) = drive.receive(s, now_ns) {
                    self.events.push(TickEvent::StateRejected(r));
                }
            }
        }
        // The tick that starts from the measured state publishes that state itself (at rest):
        // a drive's first setpoint must be where it is.
        let mut starting = false;
        if !self.started {
            let Some(fresh) = self.drive.as_ref().and_then(|d| d.fresh(now_ns)) else {
                // Commands are taken (and checked) meanwhile; nothing moves.
                for c in input.commands {
                    self.take_command(c, now_ns, input.remote);
                }
                return self.waiting_for_state();
            };
            self.motion.reset(MotionState { position: fresh.positions, ..MotionState::default() });
            self.started = true;
            starting = true;
        }
        let stall_ns =
            if starting { 0 } else { input.periods.saturating_sub(1).saturating_mul(self.period_ns) };

        // A stall beyond the timeout, or a lag beyond the commands the path keeps (module
        // `stream`).
        let lag_beyond_path = self.stream.last_path_time().is_some_and(|t| {
            let next = t.saturating_add(self.period_ns);
            match self.kinds.followed() {
                CommandKind::Twist => self.twist.placed().dropped_before(next),
                CommandKind::Jog => self.jog.placed().dropped_before(next),
                CommandKind::None | CommandKind::Pose => self.path.dropped_before(next),
            }
        });
        let stalled = stall_ns > self.stall_timeout_ns || lag_beyond_path;
        if stall_ns > 0 || stalled {
            self.events.push(TickEvent::Stall { lost_ns: stall_ns, fault: stalled });
        }
        let mut aim = self.aim(input, stalled, within_budget);
        // The margins on what is published: the generator's next state, or a brake.
        if let (Intent::Follow { joints, .. }, false, true) = (aim, starting, self.guards.geometric()) {
            let mut candidate = self.motion.clone();
            candidate.track(&joints.into());
            match self.guards.admit(&candidate) {
                Ok(()) => {
                    self.motion = candidate;
                    self.guards.commit();
                }
                Err(g) => {
                    self.events.push(TickEvent::GuardStop(g));
                    self.guard_stop = Some(g);
                    self.twist.command.detach();
                    self.jog.command.detach();
                    aim = Intent::Stop { status: SetpointStatus::halt(g), cpe_m: f64::NAN };
                    self.motion.stop();
                    self.guards.observe(&Joints::from(self.motion.state().position));
                }
            }
        } else {
            match aim {
                Intent::Follow { joints, .. } if !starting => {
                    self.motion.track(&joints.into());
                }
                Intent::Stop { .. } if !starting => {
                    self.motion.stop();
                }
                _ => {}
            }
            if !starting {
                self.guards.observe(&Joints::from(self.motion.state().position));
            }
        }
        let (status, cpe_override, path_time_ns, stopping) = match aim {
            Intent::Follow { path_time_ns, stopping, .. } => (None, None, path_time_ns, stopping),
            Intent::Stop { status, cpe_m } => {
                self.stream.release_path();
                (Some(status), Some(cpe_m), 0, true)
            }
        };
        let s = *self.motion.state();
        if let Some(d) = self.drive.as_mut() {
            d.published(&s.position);
        }
        let at_rest = self.motion.at_rest();
        let stamp_ns = self.stream.stamp(input.nominal_ns, at_rest && self.was_at_rest && !starting);
        self.was_at_rest = at_rest;
        let m = self.solver.manipulator();
        let q = Joints::from(s.position);
        // FK and the Jacobian in one pass: det J and the tool's pose (at the tool point, in the
        // world: the hand in {B} unless the cell has a tool or a mount) for every setpoint.
        let (jacobian, reached) = jacobian_and_pose(m, &q);
        let det_j = jacobian.determinant();
        let tool = self.frames.tool_in_world(&reached);
        let (seq, stamp) = match self.kinds.followed() {
            CommandKind::Twist => self.twist.command.answered().unwrap_or((0, 0)),
            CommandKind::Jog => self.jog.command.answered().unwrap_or((0, 0)),
            CommandKind::None | CommandKind::Pose => match (self.rejected_command, self.newest_command) {
                (Some(r), _) => r,
                (None, Some(t)) => (t.seq, t.stamp_ns),
                (None, None) => (0, 0),
            },
        };
        let mut setpoint = JointSetpoint {
            stamp_ns,
            command_seq: seq,
            command_stamp_ns: stamp,
            positions: s.position,
            velocities: s.velocity,
            accelerations: s.acceleration,
            det_j,
            path_time_ns,
            tool_position_m: tool.position.into(),
            tool_orientation_xyzw: tool.quaternion_xyzw(),
            ..JointSetpoint::default()
        };
        let status = match aim {
            Intent::Follow { status, flags, branch, iterations, .. } => {
                // A twist or jog brought to rest along its path is a stop: no position error and
                // no iterations, as in any stop (a rejected twist's setpoints carried 3 and 1e-15).
                let aimed = self.aimed_pose.map(|p| p.position).unwrap_or_default();
                setpoint.cpe_m = if stopping { f64::NAN } else { (tool.position - aimed).norm() };
                setpoint.branch = branch;
                setpoint.iterations = if stopping { 0 } else { iterations };
                // The starting tick publishes the measured state, not the solution.
                let limited = self.motion.limited() || starting;
                setpoint.flags = flags | if limited { JointSetpoint::FLAG_MOTION_LIMITED } else { 0 };
                if stopping && !at_rest {
                    setpoint.flags |= JointSetpoint::FLAG_STOPPING;
                }
                status
            }
            Intent::Stop { .. } => {
                setpoint.cpe_m = cpe_override.unwrap_or(f64::NAN);
                if !at_rest {
                    setpoint.flags |= JointSetpoint::FLAG_STOPPING;
                }
                status.unwrap_or(SetpointStatus::Waiting)
            }
        };
        setpoint.status = status.as_u32();
        Decision { setpoint, status, publish: true, events: self.events }
    }

    /// What the clock of the command source the last tick followed estimates (the local one
    /// unless `remote`).
    pub fn command_clock(&self, remote: bool) -> ClockState {
        self.clocks[usize::from(remote)].state()
    }

    /// How far the setpoints' stamps and the path time lag the nominal grid of a tick at
    /// `nominal_ns`, ns, and the delay the path is followed at ([`crate::stream`]).
    pub fn stream_state(&self, nominal_ns: u64) -> StreamState {
        let delay_ns = self.delay.delay_ns();
        StreamState {
            stamp_lag_ns: self.stream.stamp_lag_ns(nominal_ns),
            path_lag_ns: self.stream.path_lag_ns(nominal_ns, delay_ns),
            delay_ns,
        }
    }

    fn waiting_for_state(&self) -> Decision {
        let (seq, stamp) = self.newest_command.map_or((0, 0), |t| (t.seq, t.stamp_ns));
        let status = SetpointStatus::WaitingForState;
        Decision {
            setpoint: JointSetpoint {
                command_seq: seq,
                command_stamp_ns: stamp,
                cpe_m: f64::NAN,
                det_j: f64::NAN,
                status: status.as_u32(),
                tool_position_m: [f64::NAN; 3],
                tool_orientation_xyzw: [f64::NAN; 4],
                ..JointSetpoint::default()
            },
            status,
            publish: false,
            events: self.events,
        }
    }

    /// Takes a command from the local controller or the remote copy: the new target, or a
    /// rejection. Returns the rejection.
    fn take_command(&mut self, c: &PoseCommand, now_ns: u64, remote: bool) -> Option<CommandError> {
        match c.check(self.quaternion_tolerance) {
            Ok(xyzw) => {
                let clock = &mut self.clocks[usize::from(remote)];
                let at = clock.place(c.seq, c.stamp_ns, now_ns, &c.position_m, &xyzw);
                match self.path.push(at, c.position_m, xyzw, now_ns) {
                    CommandPlacement::Knot => {}
                    // The path restarted: the clock's smoothness evidence does not span it (its
                    // grid, if any, judges its own stamps).
                    why @ (CommandPlacement::UnalignedStamp | CommandPlacement::Jump) => {
                        self.events.push(TickEvent::PathRestarted { seq: c.seq, why });
                        clock.restart_evidence();
                    }
                }
                self.newest_command = Some(GoodCommand {
                    position: c.position_m,
                    xyzw,
                    seq: c.seq,
                    stamp_ns: c.stamp_ns,
                    received_ns: now_ns,
                    allow_branch_change: c.flags & PoseCommand::FLAG_ALLOW_BRANCH_CHANGE != 0,
                });
                self.rejected_command = None;
                None
            }
            Err(reason) => {
                self.events.push(TickEvent::CommandRejected { seq: c.seq, reason });
                self.rejected_command = Some((c.seq, c.stamp_ns));
                Some(reason)
            }
        }
    }

    /// A fault: the drive's (stale state, following error) or the loop's own (`stalled` this
    /// tick), latched until the arm is at rest and the cause is gone.
    fn latched_fault(&mut self, now_ns: u64, stalled: bool) -> Option<SetpointStatus> {
        let drive = self.drive.as_ref();
        let now_fault = if stalled {
            Some(SetpointStatus::Stalled)
        } else if drive.is_some_and(|d| d.stale(now_ns)) {
            Some(SetpointStatus::StateStale)
        } else if drive.and_then(|d| d.following_error()).is_some_and(|(_, ratio)| ratio > 1.0) {
            Some(SetpointStatus::FollowingError)
        } else {
            None
        };
        match (self.fault, now_fault) {
            (None, Some(f)) => {
                self.events.push(TickEvent::FaultBegan(f));
                self.fault = Some(f);
            }
            (Some(_), None) if self.motion.at_rest() => self.fault = None,
            _ => {}
        }
        self.fault
    }

    /// Takes the commands of every kind through the switch rule ([`crate::kinds`]).
    fn intake(&mut self, input: &TickInput<'_>) {
        let now_ns = input.now_ns;
        let at_rest = self.motion.at_rest();
        let (stale, period) = (self.stale_timeout_ns, self.period_ns);
        for c in input.commands {
            if self.admit(CommandKind::Pose, c.seq, now_ns, at_rest) {
                self.take_command(c, now_ns, input.remote);
            }
        }
        for t in input.twists {
            if let Some(checked) = self
                .admit_checked(CommandKind::Twist, t.seq, now_ns, at_rest, || t.check(now_ns, stale, period))
            {
                self.twist.take(t, now_ns, checked);
            }
        }
        for j in input.jogs {
            if let Some(checked) = self
                .admit_checked(CommandKind::Jog, j.seq, now_ns, at_rest, || j.check(now_ns, stale, period))
            {
                self.jog.take(j, now_ns, checked);
            }
        }
    }

    /// A velocity command through the switch rule and the protocol's check: `None` if refused,
    /// else the check's result (a rejection is an event).
    fn admit_checked(
        &mut self,
        kind: CommandKind,
        seq: u64,
        now_ns: u64,
        at_rest: bool,
        check: impl FnOnce() -> Result<(), CommandError>,
    ) -> Option<Result<(), CommandError>> {
        if !self.admit(kind, seq, now_ns, at_rest) {
            return None;
        }
        let checked = check();
        if let Err(reason) = checked {
            self.events.push(TickEvent::CommandRejected { seq, reason });
        }
        Some(checked)
    }

    /// Whether a command of `kind` is taken; a take-over forgets the kind followed before.
    fn admit(&mut self, kind: CommandKind, seq: u64, now_ns: u64, at_rest: bool) -> bool {
        match self.kinds.admit(kind, now_ns, self.stale_timeout_ns, at_rest) {
            Admission::Followed => true,
            Admission::Refused => {
                self.events.push(TickEvent::KindRefused { kind, seq });
                false
            }
            Admission::TakesOver => {
                self.events.push(TickEvent::KindTakenOver { kind });
                self.twist.command.clear();
                self.jog.command.clear();
                self.velocity_target = None;
                // A pose stream starts afresh; after a twist or a jog the arm's branch is
                // wherever they left it, and the first full solve finds it again.
                self.newest_command = None;
                self.rejected_command = None;
                self.path.clear();
                self.fast_path_branch = None;
                self.arm_branch = None;
                self.branch_solution = None;
                true
            }
        }
    }

    /// Stage 1 of the tick (module docs).
    fn aim(
        &mut self,
        input: &TickInput<'_>,
        stalled: bool,
        within_budget: &mut impl FnMut() -> bool,
    ) -> Intent {
        let now_ns = input.now_ns;
        let stop = |status| Intent::Stop { status, cpe_m: f64::NAN };
        self.intake(input);
        let fault = self.latched_fault(now_ns, stalled);
        let interrupted = if input.shutting_down {
            Some(SetpointStatus::ShuttingDown)
        } else if fault.is_some() {
            fault
        } else if self.guard_stop.is_some() && !self.motion.at_rest() {
            self.guard_stop.map(SetpointStatus::halt)
        } else {
            self.guard_stop = None;
            None
        };
        if let Some(status) = interrupted {
            // Off the path: twists and jogs start again from where the arm comes to rest.
            self.twist.command.detach();
            self.jog.command.detach();
            return stop(status);
        }
        match self.kinds.followed() {
            CommandKind::Twist => return self.aim_twist(input),
            CommandKind::Jog => return self.aim_jog(input),
            CommandKind::None | CommandKind::Pose => {}
        }
        // Until a good command follows, every tick answers the newest (rejected) command.
        if self.rejected_command.is_some() {
            return stop(SetpointStatus::Rejected);
        }
        let Some(command) = self.newest_command else {
            return stop(SetpointStatus::Waiting);
        };
        if now_ns.saturating_sub(command.received_ns) > self.stale_timeout_ns {
            return stop(SetpointStatus::HoldingStale);
        }
        // The pose to reach this tick: the commanded path at the stream's path time (the delay
        // behind the tick, or behind that while a stall is taken back: module `stream`).
        if let Some(newest) = self.path.newest_time() {
            self.delay.observe(input.nominal_ns.saturating_sub(newest));
        }
        let path_time_ns = self.stream.path_time(input.nominal_ns, self.delay.delay_ns());
        let (pose, extrapolated) = self.path.sample(path_time_ns).unwrap_or_else(|| {
            // No knot yet (the path restarts at every good command, so this does not happen).
            (Pose::from_quaternion(command.position, command.xyzw), false)
        });
        // The path is the tool's in the world; the solver takes the hand's in {B}.
        self.aimed_pose = Some(pose);
        let pose = self.frames.hand_from_world_tool(&pose);
        let target = Aimed { pose, seq: command.seq, allow_branch_change: command.allow_branch_change };
        let previous = self.joints();
        let m = *self.solver.manipulator();
        // Fast path: the branch followed last tick, if it still converges close to the arm or
        // to its last solution; otherwise every branch.
        let tracked = self
            .fast_path_branch
            .map(|b| self.solver.solve_branch(&target.pose, Method::PositionOrientationIteration, b));
        let best = match tracked {
            Some(s)
                if s.converged()
                    && (m.joint_distance(&s.joints, &previous) < TRACK_DISTANCE
                        || self
                            .branch_solution
                            .is_some_and(|q| m.joint_distance(&s.joints, &q) < TRACK_DISTANCE)) =>
            {
                Some(s)
            }
            _ => {
                // Only a completed full solve names the branch to follow again.
                self.fast_path_branch = None;
                if !self.full_solve(&target, within_budget) {
                    return stop(SetpointStatus::Solving);
                }
                let solutions = self.job.solutions();
                let on_branch = |s: &&kinematics::Solution| self.arm_branch.is_none_or(|b| s.branch == b);
                let own = solutions
                    .iter()
                    .filter(|s| s.converged())
                    .filter(on_branch)
                    .min_by(|a, b| {
                        m.joint_distance(&a.joints, &previous)
                            .total_cmp(&m.joint_distance(&b.joints, &previous))
                    })
                    .copied();
                match own {
                    Some(s) => Some(s),
                    None if target.allow_branch_change => solutions.nearest_converged(&m, &previous).copied(),
                    None if solutions.reachable() => {
                        if self.branch_refused_seq != Some(target.seq) {
                            self.branch_refused_seq = Some(target.seq);
                            self.events.push(TickEvent::BranchChangeRefused { seq: target.seq });
                        }
                        return stop(SetpointStatus::BranchChangeNeeded);
                    }
                    None => None,
                }
            }
        };
        self.fast_path_branch = best.map(|s| s.branch);
        self.branch_solution = best.map(|s| s.joints);
        let Some(best) = best else {
            // Close but out of budget: not converged; far (≥ 100 eps) from any solution:
            // unreachable. (The job holds this command's full solve: the fast path found none.)
            let cpe = self.job.solutions().closest().map_or(f64::INFINITY, |s| s.cpe_m);
            let status = if cpe < 100.0 * self.solver.options().eps {
                SetpointStatus::NotConverged
            } else {
                SetpointStatus::Unreachable
            };
            if self.unreachable_seq != Some(target.seq) {
                self.unreachable_seq = Some(target.seq);
                self.events.push(TickEvent::Unreachable { seq: target.seq, closest_cpe_m: cpe });
            }
            return Intent::Stop { status, cpe_m: cpe };
        };
        self.arm_branch = Some(best.branch);
        let m = *self.solver.manipulator();
        // To f64 precision: the generator follows the target's own derivatives, and a solution
        // anywhere within eps scatters by far more than a drive's jerk allows.
        let refined = self.solver.newton_refine(&target.pose, &best.joints, REFINE_STEPS);
        let mut desired = refined.joints;
        for i in 0..6 {
            if !m.is_prismatic(i) {
                desired[i] = kinematics::unwrap_near(desired[i], previous[i]);
            }
        }
        let mut status = SetpointStatus::Tracking;
        // det J at the refined joints (unwrapping by whole turns leaves J as it is).
        if refined.det_j.abs() < self.damping.det_threshold {
            let step = damped_step(&m, &previous, &target.pose, &self.damping);
            desired = previous + step.delta;
            status = SetpointStatus::Damped;
        }
        let mut flags = if extrapolated { JointSetpoint::FLAG_EXTRAPOLATED } else { 0 };
        // Position limits (revolute joints keep their unwrapped value when unlimited).
        for i in 0..6 {
            let l = m.limits().0[i];
            let clamped = desired[i].clamp(l.min, l.max);
            if clamped != desired[i] {
                desired[i] = clamped;
                flags |= JointSetpoint::FLAG_POSITION_LIMITED;
            }
        }
        if let Some(g) = self.guards.target_violation(&desired) {
            return stop(SetpointStatus::halt(g));
        }
        Intent::Follow {
            joints: desired,
            status,
            flags,
            branch: best.number,
            iterations: best.iterations + best.search_evaluations,
            path_time_ns,
            stopping: false,
        }
    }

    /// Stage 1 for twists ([`crate::twist`]).
    fn aim_twist(&mut self, input: &TickInput<'_>) -> Intent {
        let following = self.twist.following(input.now_ns);
        let window = self.velocity_window(input.nominal_ns, following, self.twist.placed().newest_time());
        let step = self.twist.step(input.now_ns, window, &self.solver, &self.guards, &self.motion);
        self.aimed_pose = Some(self.frames.base_to_world(&self.twist.target()));
        self.follow_velocity(step.joints, step.status, step.speed_limited, step.iterations, step.stopping)
    }

    /// The window of stream time a twist's or jog's tick follows its commands over
    /// (`following`: there is one to follow; `newest`: the newest one's place on the stream):
    /// from the last tick's path time to this one's, on the command clock the pose path uses
    /// ([`crate::placed`]); the period before the path time when the path was released (a stop
    /// or a new start). The newest command's gap feeds the delay as a pose's does; the delay is
    /// at least a period (a command stamped at the tick's own time is then followed a tick
    /// later, not lost). A tick with nothing to follow releases the path (an empty window).
    fn velocity_window(&mut self, nominal_ns: u64, following: bool, newest: Option<u64>) -> (u64, u64) {
        if !following {
            self.stream.release_path();
            return (0, 0);
        }
        if let Some(newest) = newest {
            self.delay.observe(nominal_ns.saturating_sub(newest));
        }
        let from = self.stream.last_path_time();
        let to = self.stream.path_time(nominal_ns, self.delay.delay_ns().max(self.period_ns));
        (from.unwrap_or(to.saturating_sub(self.period_ns)), to)
    }

    /// The intent of a twist's or jog's tick: follow `joints` (0 for the branch and the path
    /// time: no solution and no path is followed).
    fn follow_velocity(
        &mut self,
        joints: Joints,
        status: SetpointStatus,
        speed_limited: bool,
        iterations: u32,
        stopping: bool,
    ) -> Intent {
        self.velocity_target = Some(joints);
        Intent::Follow {
            joints,
            status,
            flags: if speed_limited { JointSetpoint::FLAG_SPEED_LIMITED } else { 0 },
            branch: 0,
            iterations,
            path_time_ns: 0,
            stopping,
        }
    }

    /// Stage 1 for jogs ([`crate::jog`]).
    fn aim_jog(&mut self, input: &TickInput<'_>) -> Intent {
        let following = self.jog.following(input.now_ns);
        let window = self.velocity_window(input.nominal_ns, following, self.jog.placed().newest_time());
        let step = self.jog.step(input.now_ns, window, &self.guards, &self.motion);
        let hand = self.solver.manipulator().forward(&step.joints);
        self.aimed_pose = Some(self.frames.tool_in_world(&hand));
        self.follow_velocity(step.joints, step.status, step.speed_limited, 0, step.stopping)
    }

    /// Runs the full solve of `target` as far as the budget allows; whether it is done. A job of
    /// another pose is abandoned (and reported); a job of this pose goes on.
    fn full_solve(&mut self, target: &Aimed, within_budget: &mut impl FnMut() -> bool) -> bool {
        let job_of_this_pose = *self.job.target() == target.pose;
        // The last job solved this very pose: its roots stand. A held pose the followed branch
        // cannot reach (or no branch can) is answered from them, not solved again every tick.
        if job_of_this_pose && self.job.is_done() {
            return true;
        }
        if !(job_of_this_pose && self.running.is_some()) {
            if let Some(r) = self.running {
                let e = SolveEvent { command_seq: r.command_seq, ticks: r.ticks, superseded: true };
                self.events.push(TickEvent::SlowSolve(e));
            }
            self.solver.begin(&mut self.job, &target.pose);
            self.events.push(TickEvent::FullSolveBegun { seq: target.seq });
            self.running = Some(Running { command_seq: target.seq, ticks: 0 });
        }
        // At least one unit per tick, so that a job always progresses.
        let mut first = true;
        let done = self.solver.resume(&mut self.job, || std::mem::take(&mut first) || within_budget());
        let Some(running) = self.running.as_mut() else {
            debug_assert!(false, "a job is running here");
            return false;
        };
        running.ticks = running.ticks.saturating_add(1);
        let r = *running;
        if !done {
            self.events.push(TickEvent::SolveOverrun);
            return false;
        }
        self.running = None;
        if r.ticks > 1 {
            let e = SolveEvent { command_seq: r.command_seq, ticks: r.ticks, superseded: false };
            self.events.push(TickEvent::SlowSolve(e));
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::counters::Counters;

    fn config() -> Config {
        Config::load(&dujd_test_support::default_config_path()).unwrap()
    }

    /// A controller and the counters its decisions add up to (the run loop's fold,
    /// `Counters::count`).
    struct Counted {
        c: Controller,
        n: Counters,
    }

    impl Counted {
        fn tick(&mut self, input: &TickInput<'_>, within_budget: &mut impl FnMut() -> bool) -> Decision {
            let d = self.c.tick(input, within_budget);
            self.n.count(&d);
            d
        }

        fn counters(&self) -> Counters {
            self.n
        }
    }

    impl std::ops::Deref for Counted {
        type Target = Controller;
        fn deref(&self) -> &Controller {
            &self.c
        }
    }

    impl std::ops::DerefMut for Counted {
        fn deref_mut(&mut self) -> &mut Controller {
            &mut self.c
        }
    }

    fn counted(c: Controller) -> Counted {
        Counted { c, n: Counters::default() }
    }

    /// The full solve this tick reported, if any.
    fn slow_solve(d: &Decision) -> Option<SolveEvent> {
        d.events.iter().find_map(|e| if let TickEvent::SlowSolve(s) = e { Some(*s) } else { None })
    }

    fn controller() -> Counted {
        counted(Controller::new(&config()))
    }

    /// A budget that allows nothing: the tick runs the one unit it always runs.
    fn no_budget() -> impl FnMut() -> bool {
        || false
    }

    const MS: u64 = 1_000_000;

    /// The command numbered and stamped `seq` (a stamp the controllers' clocks take as
    /// unaligned: each is placed at its tick).
    fn command(seq: u64, pose: &Pose) -> PoseCommand {
        dujd_test_support::pose_command(seq, seq, pose)
    }

    /// A pose far from the start: the arm runs to it at full speed (the tests that stop it
    /// from speed).
    fn far_pose(c: &Controller) -> Pose {
        c.manipulator().forward(&Joints::new(-0.9, 1.2, -1.0, 1.5, -0.5, 0.2))
    }

    fn tick(c: &mut Counted, now: u64, cmd: Option<&PoseCommand>) -> Decision {
        c.tick(
            &TickInput { commands: cmd.map(std::slice::from_ref).unwrap_or_default(), ..TickInput::at(now) },
            &mut || true,
        )
    }

    /// The published stream as a drive takes it, one setpoint per 1 kHz cycle, checked against
    /// the shipped limits by the workspace's stream checker ([`dujd_otg::StreamCheck`]): every push
    /// asserts that the stream so far is within them.
    struct LimitCheck {
        check: dujd_otg::StreamCheck,
        n: u64,
    }

    impl LimitCheck {
        fn new() -> Self {
            Self { check: dujd_otg::StreamCheck::new(&config().generator_limits()), n: 0 }
        }

        fn push(&mut self, d: &Decision) {
            self.n += 1;
            self.check.push(self.n * MS, d.setpoint.positions);
            let r = self.check.report();
            assert!(r.worst.is_none_or(|w| w.ratio <= 1.0 + 1e-6), "setpoint {}: {:?}", self.n, r.worst);
            assert_eq!(r.position_violations, 0, "setpoint {}", self.n);
        }
    }

    #[test]
    fn waits_at_home_until_the_first_command() {
        let mut c = controller();
        let d = tick(&mut c, 0, None);
        assert_eq!(d.status, SetpointStatus::Waiting);
        assert!(d.publish);
        assert_eq!(Joints::from(d.setpoint.positions), c.joints());
    }

    #[test]
    fn tracks_a_reachable_command_within_the_limits_and_arrives_on_it() {
        let mut c = controller();
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let mut check = LimitCheck::new();
        let mut last = None;
        for k in 0..3000 {
            let d = tick(&mut c, (k + 1) * MS, Some(&command(k, &target)));
            assert!(matches!(d.status, SetpointStatus::Tracking | SetpointStatus::Damped), "{:?}", d.status);
            check.push(&d);
            last = Some(d);
        }
        let d = last.unwrap();
        assert!(d.setpoint.cpe_m < 1e-5, "cpe {}", d.setpoint.cpe_m);
        assert_eq!(d.setpoint.flags & JointSetpoint::FLAG_MOTION_LIMITED, 0, "arrived, not limited");
        assert!(c.at_rest());
    }

    #[test]
    fn rejects_bad_commands_and_stays_at_rest() {
        let mut c = controller();
        let before = c.joints();
        let mut last = None;
        for (k, (p, q, flags)) in [
            ([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], 0),
            ([f64::INFINITY, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], 0),
            ([0.5, 0.2, 0.5], [0.0, 0.0, 0.0, 0.0], 0),
            ([0.5, 0.2, 0.5], [0.0, 0.0, 0.0, 2.0], 0),
            ([0.5, 0.2, 0.5], [0.0, 0.0, 0.0, 1.0], 1 << 7),
        ]
        .into_iter()
        .enumerate()
        {
            let cmd = PoseCommand {
                seq: k as u64,
                position_m: p,
                orientation_xyzw: q,
                flags,
                ..PoseCommand::default()
            };
            let d = tick(&mut c, k as u64, Some(&cmd));
            assert_eq!(d.status, SetpointStatus::Rejected);
            assert_eq!(c.joints(), before);
            last = d.events.iter().find_map(|e| match e {
                TickEvent::CommandRejected { reason, .. } => Some(*reason),
                _ => None,
            });
        }
        assert_eq!(c.counters().rejected_commands, 5);
        assert_eq!(last, Some(CommandError::UnknownFlags));
    }

    #[test]
    fn holds_when_the_command_is_stale_or_unreachable() {
        let mut c = controller();
        let far = Pose::from_quaternion([5.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]);
        let d = tick(&mut c, 0, Some(&command(1, &far)));
        assert_eq!(d.status, SetpointStatus::Unreachable);
        let near = c.manipulator().forward(&Joints::new(0.4, 1.7, -1.6, 2.2, 0.2, 0.9));
        tick(&mut c, MS, Some(&command(2, &near)));
        let mut d = d;
        for k in 2..=201 {
            d = tick(&mut c, k * MS, None);
        }
        assert_eq!(d.status, SetpointStatus::HoldingStale);
    }

    #[test]
    fn a_stale_command_brings_a_controlled_stop_from_speed_not_a_hold() {
        let mut c = controller();
        let far = far_pose(&c);
        let mut check = LimitCheck::new();
        let mut now = 0;
        for k in 0..400 {
            now += MS;
            check.push(&tick(&mut c, now, Some(&command(k, &far))));
        }
        let speed = |c: &Controller| c.motion.state().velocity.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let moving = speed(&c);
        assert!(moving > 0.5, "not at speed: {moving} rad/s");
        // Silent: stale after the timeout; the arm decelerates over many ticks.
        let mut stopping_ticks = 0;
        loop {
            now += MS;
            let d = tick(&mut c, now, None);
            check.push(&d);
            if d.status == SetpointStatus::HoldingStale {
                if d.setpoint.flags & JointSetpoint::FLAG_STOPPING == 0 {
                    break;
                }
                stopping_ticks += 1;
            }
            assert!(stopping_ticks < 5000, "never came to rest");
        }
        assert!(stopping_ticks > 50, "stopped in {stopping_ticks} ticks from {moving} rad/s");
        assert!(c.at_rest());
    }

    #[test]
    fn after_a_stall_each_setpoint_is_one_period_of_motion_from_the_one_before() {
        let mut c = controller();
        let far = far_pose(&c);
        let mut drive_view = LimitCheck::new();
        let mut now = 0;
        let mut last_stamp = None;
        let mut statuses = Vec::new();
        for k in 1..=4000u64 {
            // Two stalls in motion: 4 periods (ridden through) and 300 (a fault).
            let periods = match k {
                200 => 5,
                400 => 300,
                _ => 1,
            };
            now += periods * MS;
            let cmd = PoseCommand { stamp_ns: now, ..command(k, &far) };
            let d = c.tick(&TickInput { commands: &[cmd], periods, ..TickInput::at(now) }, &mut || true);
            drive_view.push(&d);
            // At the stamps the stream is the drive's: one period apart while moving.
            let moving = d.setpoint.velocities.iter().any(|v| *v != 0.0);
            if let (Some(last), true) = (last_stamp, moving) {
                assert_eq!(d.setpoint.stamp_ns - last, MS, "tick {k}");
            }
            last_stamp = Some(d.setpoint.stamp_ns);
            statuses.push(d.status);
        }
        assert!(statuses[199..398].iter().all(|s| s.is_tracking()), "a 4-period stall is ridden through");
        assert_eq!(statuses[399], SetpointStatus::Stalled, "a 300 ms stall is a fault");
        let stopped = statuses[399..].iter().take_while(|s| **s == SetpointStatus::Stalled).count();
        assert!(stopped > 50, "a controlled stop, not a hold: {stopped} ticks");
        assert!(statuses.last().is_some_and(|s| s.is_tracking()), "tracks again once at rest");
        assert_eq!(c.counters().stall_faults, 1);
        assert_eq!(c.counters().longest_stall_ns, 299 * MS);
    }

    /// A controller far faster than the loop: 32 commands a tick (`pose_command`'s buffer
    /// depth), stamped a 32nd of a period apart, along a slow line from the start; before tick
    /// `k` the loop lost `stall(k)` periods (1: on time), and a stalled tick receives the 32
    /// newest commands, as the buffer keeps them. The counters and every tick's status.
    fn fast_controller_with_stalls(
        ticks: u64,
        stall: impl Fn(u64) -> u64,
    ) -> (Counters, Vec<SetpointStatus>) {
        const PER_TICK: u64 = 32;
        let mut c = controller();
        let start = c.manipulator().forward(&c.joints());
        let mut now = 0;
        let mut statuses = Vec::new();
        for k in 1..=ticks {
            let periods = stall(k);
            now += periods * MS;
            let commands: [PoseCommand; PER_TICK as usize] = std::array::from_fn(|i| {
                let stamp = now - MS + (i as u64 + 1) * MS / PER_TICK;
                let mut pose = start;
                pose.position.x += 0.02 * (stamp as f64 * 1e-9).sin();
                dujd_test_support::pose_command(stamp / (MS / PER_TICK), stamp, &pose)
            });
            let d = c.tick(&TickInput { commands: &commands, periods, ..TickInput::at(now) }, &mut || true);
            statuses.push(d.status);
        }
        (c.counters(), statuses)
    }

    #[test]
    fn a_stall_under_the_timeout_is_ridden_through_at_any_command_rate_and_a_lag_beyond_the_path_is_not() {
        // One 40 ms stall (the timeout is 50 ms): the path keeps more than the 42 ms the path
        // time then lags its newest command, however many commands came meanwhile.
        let (n, statuses) = fast_controller_with_stalls(1500, |k| if k == 500 { 41 } else { 1 });
        assert_eq!((n.stall_faults, n.longest_stall_ns), (0, 40 * MS), "{n:?}");
        assert!(
            statuses[10..].iter().all(|s| s.is_tracking()),
            "{:?}",
            statuses.iter().find(|s| !s.is_tracking())
        );
        // 40 ms stalls 50 ticks apart: the lag grows by 35 ms or more each time, beyond what the
        // path keeps, though no stall alone is a fault.
        let (n, statuses) =
            fast_controller_with_stalls(1500, |k| if k >= 500 && k % 50 == 0 { 41 } else { 1 });
        assert_eq!(n.longest_stall_ns, 40 * MS);
        assert!(n.stall_faults >= 1, "{n:?}");
        let first = statuses.iter().position(|s| *s == SetpointStatus::Stalled).unwrap();
        assert!(first > 600, "not before the lag grew: tick {first}");
    }

    #[test]
    fn shutting_down_stops_within_the_bound_and_then_rests() {
        let mut c = controller();
        let far = far_pose(&c);
        let mut now = 0;
        for k in 0..300 {
            now += MS;
            tick(&mut c, now, Some(&command(k, &far)));
        }
        let bound_ticks = (c.stop_time_bound_s() * 1e3).ceil() as u64;
        let mut ticks = 0;
        while !c.at_rest() {
            now += MS;
            let d = c.tick(
                &TickInput { commands: &[command(1000, &far)], shutting_down: true, ..TickInput::at(now) },
                &mut || true,
            );
            assert_eq!(d.status, SetpointStatus::ShuttingDown);
            ticks += 1;
            assert!(ticks <= bound_ticks, "{ticks} ticks > bound {bound_ticks}");
        }
        assert!(ticks > 10, "{ticks}");
    }

    fn from_state() -> Counted {
        counted(Controller::new(&config().with_start_from(StartFrom::State)))
    }

    fn state(q: Joints) -> JointState {
        JointState { positions: q.into(), valid: JointState::VALID_POSITIONS, ..JointState::default() }
    }

    #[test]
    fn from_state_nothing_is_published_until_a_state_and_the_first_setpoint_is_that_state() {
        let mut c = from_state();
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let d = c.tick(&TickInput { commands: &[command(1, &target)], ..TickInput::at(MS) }, &mut || true);
        assert_eq!((d.status, d.publish), (SetpointStatus::WaitingForState, false));
        let mut bad = state(Joints::new(0.1, 1.0, -1.0, 1.0, 0.1, 0.1));
        bad.positions[1] = f64::NAN;
        let d = c.tick(
            &TickInput {
                commands: &[command(2, &target)],
                states: std::slice::from_ref(&bad),
                ..TickInput::at(2 * MS)
            },
            &mut || true,
        );
        assert!(!d.publish);
        assert_eq!(c.counters().rejected_states, 1);
        let measured = Joints::new(0.3, 1.5, -1.4, 1.9, 0.2, 0.7);
        let d = c.tick(
            &TickInput {
                commands: &[command(3, &target)],
                states: std::slice::from_ref(&state(measured)),
                ..TickInput::at(3 * MS)
            },
            &mut || true,
        );
        assert!(d.publish);
        // The first setpoint is the measured state, exactly, at rest, and says it is not the
        // command's solution.
        assert_eq!(d.setpoint.positions, <[f64; 6]>::from(measured));
        assert_ne!(d.setpoint.flags & JointSetpoint::FLAG_MOTION_LIMITED, 0);
        assert_eq!((d.setpoint.velocities, d.setpoint.accelerations), ([0.0; 6], [0.0; 6]));
        // Then it moves toward the command within the limits.
        let mut check = LimitCheck::new();
        check.push(&d);
        let mut q = measured;
        for k in 4..1500 {
            let d = c.tick(
                &TickInput {
                    commands: &[command(k, &target)],
                    states: std::slice::from_ref(&state(q)),
                    ..TickInput::at(k * MS)
                },
                &mut || true,
            );
            check.push(&d);
            q = Joints::from(d.setpoint.positions);
        }
        assert!(c.manipulator().forward(&q).position.metric_distance(&target.position) < 1e-5);
    }

    #[test]
    fn a_valid_state_followed_by_a_bad_one_in_the_same_tick_still_counts() {
        // Issue 18 item 4: only the newest state of a tick used to be judged, so a drive whose
        // every valid state is followed by a NaN one went stale while valid states arrived.
        let mut c = from_state();
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let mut q = Joints::new(0.3, 1.5, -1.4, 1.9, 0.2, 0.7);
        let ticks = 200; // four stale timeouts
        for k in 1..=ticks {
            let mut nan = state(q);
            nan.positions[2] = f64::NAN;
            let d = c.tick(
                &TickInput {
                    commands: &[command(k, &target)],
                    states: &[state(q), nan],
                    ..TickInput::at(k * MS)
                },
                &mut || true,
            );
            assert!(d.publish && d.status.is_tracking(), "tick {k}: {:?}", d.status);
            q = Joints::from(d.setpoint.positions);
        }
        assert_eq!(c.counters().rejected_states, ticks);
        assert_eq!(c.counters().faults, 0);
    }

    #[test]
    fn a_stale_state_and_a_following_error_are_faults_with_a_controlled_stop() {
        let mut c = from_state();
        let measured = Joints::new(0.3, 1.5, -1.4, 1.9, 0.2, 0.7);
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let mut now = 0;
        let mut q = measured;
        for k in 0..100 {
            now += MS;
            let d = c.tick(
                &TickInput {
                    commands: &[command(k, &target)],
                    states: std::slice::from_ref(&state(q)),
                    ..TickInput::at(now)
                },
                &mut || true,
            );
            assert!(d.status.is_tracking(), "{:?}", d.status);
            q = Joints::from(d.setpoint.positions);
        }
        // The drive goes silent: stale after the 50 ms timeout.
        let mut status = SetpointStatus::Tracking;
        for k in 100..200 {
            now += MS;
            status = c
                .tick(&TickInput { commands: &[command(k, &target)], ..TickInput::at(now) }, &mut || true)
                .status;
        }
        assert_eq!(status, SetpointStatus::StateStale);
        assert_eq!(c.counters().faults, 1);
        // Back, but 10 degrees off on joint 2: following error.
        let mut off = c.joints();
        off[1] += 10f64.to_radians();
        let d = c.tick(
            &TickInput {
                commands: &[command(300, &target)],
                states: std::slice::from_ref(&state(off)),
                ..TickInput::at(now + MS)
            },
            &mut || true,
        );
        assert!(
            matches!(d.status, SetpointStatus::StateStale | SetpointStatus::FollowingError),
            "{:?}",
            d.status
        );
    }

    #[test]
    fn with_no_budget_the_full_solve_stops_as_solving_then_completes_and_tracks() {
        let mut c = controller();
        let home = c.joints();
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let cmd = command(7, &target);
        let mut budget = no_budget();
        let mut now = 0;
        let mut ticks = 0;
        let done = loop {
            now += MS;
            ticks += 1;
            assert!(ticks < 1000, "the job never completed");
            let d = c.tick(&TickInput { commands: &[cmd], ..TickInput::at(now) }, &mut budget);
            if d.status != SetpointStatus::Solving {
                break d;
            }
            // At rest at home, answering the command, nothing solved yet.
            assert_eq!(Joints::from(d.setpoint.positions), home);
            assert_eq!((d.setpoint.command_seq, d.setpoint.command_stamp_ns), (7, 7));
            assert_eq!(slow_solve(&d), None);
            assert!(c.solving());
        };
        assert!(ticks > 1, "one unit a tick cannot finish a full solve at once");
        assert!(done.status.is_tracking(), "{:?}", done.status);
        assert_eq!(slow_solve(&done), Some(SolveEvent { command_seq: 7, ticks, superseded: false }));
        let n = c.counters();
        assert_eq!(n.full_solves, 1);
        assert_eq!(n.solve_overrun_ticks, u64::from(ticks - 1));
        assert_eq!(n.multi_tick_solves, 1);
        assert_eq!(n.longest_solve_ticks, u64::from(ticks));
        assert!(!c.solving());
        // Then the fast path follows the branch found, all the way: no more full solves, even
        // on no budget.
        let mut last = done;
        for k in 0..2000 {
            now += MS;
            last = c
                .tick(&TickInput { commands: &[command(8 + k, &target)], ..TickInput::at(now) }, &mut budget);
            assert!(last.status.is_tracking(), "{:?}", last.status);
            assert_eq!(slow_solve(&last), None);
        }
        assert_eq!(c.counters().full_solves, 1);
        assert!(last.setpoint.cpe_m < 1e-5, "cpe {}", last.setpoint.cpe_m);
    }

    #[test]
    fn a_command_with_another_pose_restarts_the_running_solve() {
        let mut c = controller();
        let a = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let b = c.manipulator().forward(&Joints::new(-0.4, 1.4, -1.3, 1.8, -0.2, 0.4));
        let mut budget = no_budget();
        let mut t = |c: &mut Counted, now: u64, cmd: &PoseCommand| {
            c.tick(&TickInput { commands: std::slice::from_ref(cmd), ..TickInput::at(now) }, &mut budget)
        };
        assert_eq!(t(&mut c, MS, &command(1, &a)).status, SetpointStatus::Solving);
        // The same pose under a newer seq continues the job.
        let d = t(&mut c, 2 * MS, &command(2, &a));
        assert_eq!((d.status, d.setpoint.command_seq, slow_solve(&d)), (SetpointStatus::Solving, 2, None));
        assert_eq!(c.counters().full_solves, 1);
        // Another pose abandons it and begins a new one.
        let d = t(&mut c, 3 * MS, &command(3, &b));
        assert_eq!((d.status, d.setpoint.command_seq), (SetpointStatus::Solving, 3));
        assert_eq!(slow_solve(&d), Some(SolveEvent { command_seq: 1, ticks: 2, superseded: true }));
        let n = c.counters();
        assert_eq!((n.full_solves, n.superseded_solves), (2, 1));
        let mut now = 3 * MS;
        let mut ticks = 1;
        let done = loop {
            now += MS;
            ticks += 1;
            assert!(ticks < 1000, "the job never completed");
            let d = t(&mut c, now, &command(3, &b));
            if d.status != SetpointStatus::Solving {
                break d;
            }
        };
        assert!(done.status.is_tracking(), "{:?}", done.status);
        assert_eq!(done.setpoint.command_seq, 3);
        assert_eq!(slow_solve(&done), Some(SolveEvent { command_seq: 3, ticks, superseded: false }));
        assert_eq!(c.counters().multi_tick_solves, 1);
        // The generator arrives on the newer pose.
        for _ in 0..3000 {
            now += MS;
            t(&mut c, now, &command(3, &b));
        }
        let reached = c.manipulator().forward(&c.joints());
        assert!((reached.position - b.position).norm() < 1e-5);
    }

    #[test]
    fn an_unreachable_pose_found_after_several_ticks_holds_as_unreachable() {
        let mut c = controller();
        let far = Pose::from_quaternion([5.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]);
        let mut budget = no_budget();
        let mut now = 0;
        let d = loop {
            now += MS;
            assert!(now < 1000 * MS, "the job never completed");
            let d = c.tick(&TickInput { commands: &[command(1, &far)], ..TickInput::at(now) }, &mut budget);
            if d.status != SetpointStatus::Solving {
                break d;
            }
        };
        assert_eq!(d.status, SetpointStatus::Unreachable);
        assert!(slow_solve(&d).is_some_and(|e| !e.superseded && e.ticks > 1));
        assert_eq!(c.counters().unreachable_commands, 1);
    }

    /// The articulated arm with θ1 limited to ±90°: a pose behind the base is reachable only on
    /// the arm branches that turn θ1 by π.
    fn front_only() -> Counted {
        let shipped = dujd_test_support::default_config_path();
        let text = std::fs::read_to_string(&shipped)
            .unwrap()
            .replace("[limits]\n", "[limits]\nq1 = [-90.0, 90.0]\n");
        counted(Controller::new(&Config::parse(&text, &shipped).unwrap()))
    }

    #[test]
    fn the_branch_never_changes_unless_the_command_allows_it() {
        let mut c = front_only();
        let front = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let mut now = 0;
        let mut d = tick(&mut c, MS, Some(&command(1, &front)));
        for k in 0..2000 {
            now += MS;
            d = tick(&mut c, now, Some(&command(2 + k, &front)));
        }
        assert!(d.status.is_tracking(), "{:?}", d.status);
        let branch = d.setpoint.branch;
        let locked = c.arm_branch.unwrap();
        // A pose that branch cannot reach within the limits and another branch can: the shoulder
        // swung over the top (θ2 past the vertical) reaches behind the base with θ1 in front.
        let mut all = kinematics::Solutions::default();
        let behind = [0.2, -0.4, -1.0, 2.6, 3.0]
            .iter()
            .flat_map(|&q2| [-1.5, 1.5].map(|q3| Joints::new(0.5, q2, q3, 2.0, 0.3, 0.8)))
            .map(|q| c.manipulator().forward(&q))
            .find(|pose| {
                c.solver.solve(pose, Method::PositionOrientationIteration, &mut all);
                let own = all.iter().any(|s| s.converged() && s.branch == locked);
                !own && all.reachable()
            })
            .expect("a pose only another branch reaches");
        // Behind: the tracked branch cannot reach it; another can, but no flag allows it. One
        // unit a tick: the full solve spreads over ticks, then its roots answer the held pose
        // (it is not solved again every tick).
        let solves_before = c.counters().full_solves;
        let mut budget = no_budget();
        let mut statuses = Vec::new();
        for k in 0..300 {
            now += MS;
            statuses.push(
                c.tick(
                    &TickInput { commands: &[command(5000 + k, &behind)], ..TickInput::at(now) },
                    &mut budget,
                )
                .status,
            );
        }
        let solving = statuses.iter().take_while(|s| **s == SetpointStatus::Solving).count();
        assert!(solving > 1 && solving < 100, "{statuses:?}");
        assert!(statuses[solving..].iter().all(|s| *s == SetpointStatus::BranchChangeNeeded), "{statuses:?}");
        assert_eq!(c.counters().full_solves, solves_before + 1);
        assert!(c.counters().branch_changes_refused >= 1);
        // With the flag, the daemon takes the other branch and goes there.
        let mut allowed = command(6000, &behind);
        allowed.flags = PoseCommand::FLAG_ALLOW_BRANCH_CHANGE;
        let mut check = LimitCheck::new();
        for k in 0..6000 {
            now += MS;
            allowed.seq = 6000 + k;
            d = tick(&mut c, now, Some(&allowed));
            check.push(&d);
        }
        assert!(d.status.is_tracking(), "{:?}", d.status);
        assert_ne!(d.setpoint.branch, branch);
        assert!(d.setpoint.cpe_m < 1e-5, "cpe {}", d.setpoint.cpe_m);
    }
}
