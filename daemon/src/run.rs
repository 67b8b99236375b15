//! `dujd run`: the fixed-rate loop.
//!
//! Start-up, once: validate the config, build the controller's workspace, open the iceoryx2
//! node and ports (dead nodes are cleaned up there), start the logger thread, pin the loop
//! thread, optionally SCHED_FIFO and mlockall (warn, or fail when `strict`), pre-fault the
//! stack. Then each tick: wait for the absolute deadline (clock_nanosleep TIMER_ABSTIME;
//! missed periods are skipped and counted, never burst), take the newest command and joint state, run the
//! pure [`crate::control::Controller`] tick with a budget check that reads `CLOCK_MONOTONIC`
//! against the wake plus `solver.tick-budget-us` less a reserve for the unit under way and the
//! publish (`solve_window_end`; a full solve that does not fit goes on next tick, see
//! [`crate::control`]), publish the setpoint (every tick, except while waiting for the first
//! joint state), stamped with the tick's nominal time, and, every `status_every_ticks`, the
//! `LoopStatus`; measure the phases and hand timing and the tick's events (a miss, a solve
//! spread over several ticks, a rejected or unreachable command, the end of a damped or stale
//! episode, a failed port operation: [`crate::events`]) to the logger through lock-free rings.
//! A failed port operation is counted per port (the command, setpoint and status counts are
//! published in `LoopStatus`) and the tick goes on: the next tick receives and sends again.
//!
//! With `[remote]` enabled ([`dujd_settings::RemoteConfig`]) the tick also publishes copies of
//! the setpoint (every `remote.setpoint-every`), the status and the drive's joint state on the
//! remote copies (`PREFIX/NAME/remote/*`, [`messages::ports::RemotePorts`]) that a bridge may
//! carry to another host, then signals [`crate::remote_wake`]'s helper thread, which notifies
//! the copies' wake event (the bridge's wake-up), and drains the remote command copy. Which command the controller
//! gets is decided by [`arbitrate`]: the local controller always wins; a remote command is
//! followed only with `remote.accept-commands` and while no local controller is present (none
//! holds the local command slot, none sent a command within `loop.stale-timeout-ms`). When
//! remote commands stop arriving (the link dropped), the controller's stale timeout stops the
//! arm under control, as for a silent local controller.
//!
//! The tick locks nothing, formats nothing and logs nothing. The controller, the budget check
//! and the rings allocate nothing; the iceoryx2 sends do: iceoryx2 0.10 takes one small block
//! per send and frees it before the send returns (see [`messages::ports`], "Allocation"). On the
//! loop thread those requests are served from its preallocated block pool
//! ([`dujd_rt::alloc`], entered in `apply_rt_settings`), so after warm-up no request reaches
//! the system allocator: test `loop_tick_allocates_nothing_after_warm_up` checks that, and at
//! most one pooled block per send.
//!
//! SIGINT/SIGTERM (and the end of `--duration`) do not end the loop at once: the ticks go on with
//! `shutting_down` set, so the controller brings the arm to rest under control
//! (`shutting-down`), and the loop ends at the first tick that finds it at rest, or once the
//! generator's stop-time bound at the signal plus `SHUTDOWN_MARGIN_NS` (100 ms) has passed. A tick
//! after skipped periods advances the generator by every period it skipped.

use std::sync::atomic::Ordering;

use anyhow::{bail, Context};
use messages::ports::{DaemonPorts, PortConfig, PortError, RemotePorts};
use messages::qos::Qos;
use messages::{
    JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, ServiceNames, TwistCommand,
};

use crate::control::{Controller, Decision, TickInput};
use crate::counters::Counters;
use crate::events::{EventDetector, LoopEvent, MissEvent, Port};
use crate::log::{LogSender, StartInfo, TickSample};
use dujd_recording::TickRecord;
use dujd_rt::{Clock, MonotonicClock, Pacer, Wake};
use dujd_settings::Config;

/// Options from the command line that override the file.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Service prefix override.
    pub service_prefix: Option<String>,
    /// iceoryx2 global prefix (test isolation).
    pub iceoryx_prefix: Option<String>,
    /// Stop after this many seconds.
    pub duration_s: Option<f64>,
    /// Deadline log override.
    pub deadline_log: Option<std::path::PathBuf>,
    /// Flight recording override (`--record`; else `loop.record`).
    pub record: Option<std::path::PathBuf>,
}

/// The loop's state: everything the tick touches, built at start-up.
#[derive(Debug)]
pub struct Daemon {
    controller: Controller,
    ports: DaemonPorts,
    log: LogSender,
    /// The logger's shared values (a second handle, so the tick can borrow both).
    shared: std::sync::Arc<crate::log::SharedStats>,
    /// The run's counters (module `counters`).
    counters: Counters,
    setpoint_seq: u64,
    status_seq: u64,
    deadline_ns: u64,
    period_ns: u64,
    /// Time a tick may spend on a full solve, ns.
    tick_budget_ns: u64,
    status_every_ticks: u64,
    rate_hz: u32,
    events: EventDetector,
    /// This tick's commands (preallocated: the command topic's buffer depth).
    commands: [PoseCommand; Qos::COMMAND.subscriber_max_buffer_size],
    /// This tick's joint states (preallocated: the state topic's buffer depth).
    states: [JointState; Qos::STATE.subscriber_max_buffer_size],
    /// This tick's twists and jogs (preallocated: their topics' buffer depths).
    velocity: VelocityCommands,
    /// `[remote]` enabled: the remote copies and the command arbitration.
    remote: Option<Remote>,
    stale_timeout_ns: u64,
}

/// The twists and jogs of a tick, in preallocated buffers (module docs).
#[derive(Debug)]
struct VelocityCommands {
    twists: [TwistCommand; Qos::TWIST.subscriber_max_buffer_size],
    jogs: [JointJogCommand; Qos::JOG.subscriber_max_buffer_size],
    twist_count: usize,
    jog_count: usize,
}

impl VelocityCommands {
    fn new() -> Self {
        Self {
            twists: [TwistCommand::default(); Qos::TWIST.subscriber_max_buffer_size],
            jogs: [JointJogCommand::default(); Qos::JOG.subscriber_max_buffer_size],
            twist_count: 0,
            jog_count: 0,
        }
    }

    /// Drains both services into the buffers (each keeping its newest); whether a receive
    /// failed.
    fn receive(&mut self, ports: &mut DaemonPorts) -> bool {
        let (mut twists, mut jogs) = (0, 0);
        let buffer = &mut self.twists;
        let failed = ports.drain_twists(|t| push_keeping_newest(buffer, &mut twists, t)).is_err();
        let buffer = &mut self.jogs;
        let failed = failed | ports.drain_jogs(|j| push_keeping_newest(buffer, &mut jogs, j)).is_err();
        (self.twist_count, self.jog_count) = (twists, jogs);
        failed
    }
}

/// The remote copies' ports and the arbitration state (module docs).
#[derive(Debug)]
struct Remote {
    ports: RemotePorts,
    accept_commands: bool,
    setpoint_every: u64,
    /// A local controller holds the local command slot (read at the status rate).
    local_controller: bool,
    /// Daemon time of the newest local command.
    last_local_ns: Option<u64>,
    /// The command the controller follows came from the remote copy.
    following_remote: bool,
    /// Wakes a bridge once the tick published the copies ([`crate::remote_wake`]).
    wake: crate::remote_wake::RemoteWakeThread,
    /// This tick's remote commands, every one a point of the path as the local ones are
    /// (preallocated: the local command buffer's depth, keeping the newest).
    commands: [PoseCommand; Qos::COMMAND.subscriber_max_buffer_size],
}

/// Where the command a tick hands the controller came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandSource {
    /// No new command this tick.
    None,
    /// The local controller (`pose_command`).
    Local,
    /// The remote copy (`remote/pose_command`).
    Remote,
}

/// The command arbitration of one tick: the local command whenever there is one; otherwise the
/// remote one, if remote commands are accepted and no local controller is present. Returns the
/// command for the controller, where it came from, and whether a remote command was dropped.
pub fn arbitrate(
    local: Option<PoseCommand>,
    remote: Option<PoseCommand>,
    accept_remote: bool,
    local_present: bool,
) -> (Option<PoseCommand>, CommandSource, bool) {
    match (local, remote) {
        (Some(c), r) => (Some(c), CommandSource::Local, r.is_some()),
        (None, Some(r)) if accept_remote && !local_present => (Some(r), CommandSource::Remote, false),
        (None, r) => (None, CommandSource::None, r.is_some()),
    }
}

// Every buffered command fits the commanded path: none the buffer kept is dropped by the path.
const _: () = assert!(Qos::COMMAND.subscriber_max_buffer_size <= crate::path::KNOTS);

/// The peers on the daemon's services ([`Daemon::peers`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Peers {
    /// Local controllers publishing commands (0 or 1).
    pub command_publishers: usize,
    /// Drives publishing joint state (0 or 1).
    pub state_publishers: usize,
    /// Subscribers of the local setpoints.
    pub setpoint_subscribers: usize,
    /// Publishers on the remote command copy (0 without `[remote]`).
    pub remote_command_publishers: usize,
    /// Subscribers of the remote setpoint copy (0 without `[remote]`).
    pub remote_setpoint_subscribers: usize,
}

/// What one tick measured.
#[derive(Debug, Clone, Copy)]
pub struct TickReport {
    /// The setpoint published.
    pub setpoint: JointSetpoint,
    /// Whether the tick finished after its deadline.
    pub missed: bool,
}

/// What a tick received: how many commands and joint states are in the daemon's buffers, and
/// whether the commands came from the remote copy.
#[derive(Debug, Clone, Copy)]
struct Received {
    commands: usize,
    states: usize,
    remote: bool,
}

/// The times of a tick's phases, ns (for the miss record).
#[derive(Debug, Clone, Copy)]
struct Phases {
    compute_start: u64,
    publish_start: u64,
    cpu_start: Option<u64>,
}

/// How often a tick's full solve asked its budget, and how often the answer was yes: what a
/// replay answers again ([`crate::replay`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BudgetAnswers {
    /// Questions.
    pub asked: u32,
    /// Yes answers (the first ones: once the answer is no, the tick asks no more).
    pub granted: u32,
}

/// What the tick record needs besides the times.
#[derive(Debug, Clone, Copy)]
struct TickFacts {
    received: Received,
    shutting_down: bool,
    budget: BudgetAnswers,
}

/// The setpoint as published: the controller's, numbered `seq`, stamped with the publish time
/// and flagged when the command came from the remote copy (also what a replay compares).
pub fn published_setpoint(
    decided: &JointSetpoint,
    seq: u64,
    published_ns: u64,
    remote: bool,
) -> JointSetpoint {
    let mut setpoint = *decided;
    setpoint.seq = seq;
    // The stamp is the stream's clock (module `stream`), set by the controller.
    setpoint.published_ns = published_ns;
    if remote && setpoint.command_seq != 0 {
        setpoint.flags |= JointSetpoint::FLAG_REMOTE_COMMAND;
    }
    setpoint
}

/// The daemon's services, opened: claimed before anything is written, so that a second daemon
/// started on the same names fails before it touches the first one's deadline log or recording
/// (it truncated the running daemon's recording, which no reader could open afterwards).
#[derive(Debug)]
pub struct OpenedPorts {
    ports: DaemonPorts,
    remote: Option<Remote>,
}

impl OpenedPorts {
    /// Opens the ports, and the remote copies' with `[remote]` (start-up: allocates).
    pub fn open(config: &Config, io: &PortConfig) -> anyhow::Result<Self> {
        let ports = DaemonPorts::open(io).context("opening the iceoryx2 services")?;
        let remote = if config.remote().enabled {
            let remote_io = PortConfig { node_name: format!("{}_remote", io.node_name), ..io.clone() };
            let remote_ports =
                RemotePorts::open(&remote_io).context("opening the remote copies ([remote] enabled)")?;
            let wake_io = PortConfig { node_name: format!("{}_remote_wake", io.node_name), ..io.clone() };
            let wake = crate::remote_wake::RemoteWakeThread::start(&wake_io, &remote_ports.names().setpoint)?;
            Some(Remote {
                wake,
                ports: remote_ports,
                accept_commands: config.remote().accept_commands,
                setpoint_every: config.remote().setpoint_every,
                local_controller: ports.command_publishers() > 0,
                last_local_ns: None,
                following_remote: false,
                commands: [PoseCommand::default(); Qos::COMMAND.subscriber_max_buffer_size],
            })
        } else {
            None
        };
        Ok(Self { ports, remote })
    }
}

impl Daemon {
    /// Builds the controller and opens the ports (start-up: allocates and logs).
    pub fn new(config: &Config, io: &PortConfig, log: LogSender) -> anyhow::Result<Self> {
        Ok(Self::with_ports(config, OpenedPorts::open(config, io)?, log))
    }

    /// Builds the controller on ports already open (start-up: allocates).
    pub fn with_ports(config: &Config, opened: OpenedPorts, log: LogSender) -> Self {
        let OpenedPorts { ports, remote } = opened;
        let controller = Controller::new(config);
        Self {
            controller,
            ports,
            shared: std::sync::Arc::clone(&log.shared),
            log,
            counters: Counters::default(),
            setpoint_seq: 0,
            status_seq: 0,
            deadline_ns: config.control_loop().deadline_ns,
            period_ns: config.control_loop().period_ns,
            tick_budget_ns: config.control_loop().tick_budget_ns,
            status_every_ticks: config.control_loop().status_every_ticks,
            rate_hz: config.control_loop().rate_hz.round() as u32,
            events: EventDetector::new(config.control_loop().period_ns),
            commands: [PoseCommand::default(); Qos::COMMAND.subscriber_max_buffer_size],
            states: [JointState::default(); Qos::STATE.subscriber_max_buffer_size],
            velocity: VelocityCommands::new(),
            remote,
            stale_timeout_ns: config.control_loop().stale_timeout_ns,
        }
    }

    /// The run's counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The remote copies' names (`None` without `[remote]`).
    pub fn remote_names(&self) -> Option<&ServiceNames> {
        self.remote.as_ref().map(|r| r.ports.names())
    }

    /// The peers on the daemon's services now (what iceoryx2's dynamic configs say; a peer
    /// counted here is connected by the next send or receive, or [`Daemon::update_connections`]).
    pub fn peers(&self) -> Peers {
        Peers {
            command_publishers: self.ports.command_publishers(),
            state_publishers: self.ports.state_publishers(),
            setpoint_subscribers: self.ports.setpoint_subscribers(),
            remote_command_publishers: self.remote.as_ref().map_or(0, |r| r.ports.command_publishers()),
            remote_setpoint_subscribers: self.remote.as_ref().map_or(0, |r| r.ports.setpoint_subscribers()),
        }
    }

    /// Connects every port to peers that appeared (start-up; the tick does it at the status
    /// rate).
    pub fn update_connections(&self) {
        self.ports.update_connections();
        if let Some(r) = &self.remote {
            r.ports.update_connections();
        }
    }

    /// Counts a failed port operation and hands it to the logger (no allocation).
    fn port_error(&mut self, port: Port, error: PortError, wake: &Wake) {
        let c = &mut self.counters;
        *match port {
            Port::Command => &mut c.command_receive_errors,
            Port::State => &mut c.state_receive_errors,
            Port::Setpoint => &mut c.setpoint_send_errors,
            Port::Status => &mut c.status_send_errors,
        } += 1;
        let total = c.port_errors();
        self.log.event(LoopEvent::PortError { tick: wake.tick, t_ns: wake.woke_ns, port, error, total });
    }

    /// One tick after waking from `wake`: receive, decide, publish, account. No lock, no
    /// formatting, and no allocation but the pooled per-send block of iceoryx2 (module docs).
    pub fn tick(&mut self, wake: &Wake, clock: &impl Clock, shutting_down: bool) -> TickReport {
        let received = self.receive(wake);
        let compute_start = clock.now_ns();
        // One system call a tick; read again only on a miss, to tell the thread's own work from
        // time it did not run.
        let cpu_start = clock.thread_cpu_ns();
        let (decision, budget) = self.decide(wake, received, compute_start, clock, shutting_down);
        let publish_start = clock.now_ns();
        let setpoint = self.publish(wake, &decision, received, publish_start, clock);
        let phases = Phases { compute_start, publish_start, cpu_start };
        let facts = TickFacts { received, shutting_down, budget };
        let missed = self.account(wake, &decision, &setpoint, phases, facts, clock);
        TickReport { setpoint, missed }
    }

    /// Receive: every command since the last tick (the remote copy's, when arbitration picks
    /// it) and every joint state, oldest first, into the preallocated buffers.
    fn receive(&mut self, wake: &Wake) -> Received {
        // Each command is a point of the commanded path; more than the buffer holds keeps the
        // newest.
        let mut commands = 0;
        let buffer = &mut self.commands;
        let drained = self.ports.drain_commands(|c| push_keeping_newest(buffer, &mut commands, c));
        if let Err(e) = drained {
            self.port_error(Port::Command, e, wake);
        }
        if let Some(r) = self.remote.as_mut() {
            let local = commands.checked_sub(1).map(|i| self.commands[i]);
            let mut received = 0;
            let buffer = &mut r.commands;
            if r.ports.drain_commands(|c| push_keeping_newest(buffer, &mut received, c)).is_err() {
                self.counters.remote_port_errors += 1;
            }
            let remote = received.checked_sub(1).map(|i| r.commands[i]);
            if local.is_some() {
                r.last_local_ns = Some(wake.woke_ns);
            }
            let recent =
                r.last_local_ns.is_some_and(|t| wake.woke_ns.saturating_sub(t) <= self.stale_timeout_ns);
            let (_, source, dropped) =
                arbitrate(local, remote, r.accept_commands, r.local_controller || recent);
            match source {
                CommandSource::Local => r.following_remote = false,
                CommandSource::Remote => {
                    r.following_remote = true;
                    self.counters.remote_commands_accepted += 1;
                    // No local command this tick: the remote ones are this tick's.
                    self.commands[..received].copy_from_slice(&r.commands[..received]);
                    commands = received;
                }
                CommandSource::None => {}
            }
            self.counters.remote_commands_ignored += u64::from(dropped);
        }
        let mut states = 0;
        let buffer = &mut self.states;
        let drained = self.ports.drain_states(|s| push_keeping_newest(buffer, &mut states, s));
        if let Err(e) = drained {
            self.port_error(Port::State, e, wake);
        }
        if self.velocity.receive(&mut self.ports) {
            self.counters.teleop.velocity_receive_errors += 1;
        }
        let remote = self.remote.as_ref().is_some_and(|r| r.following_remote);
        Received { commands, states, remote }
    }

    /// Decide: the pure controller tick, its full-solve units bounded by the budget check (its
    /// answers counted); a recording gets the tick's input.
    fn decide(
        &mut self,
        wake: &Wake,
        received: Received,
        now_ns: u64,
        clock: &impl Clock,
        shutting_down: bool,
    ) -> (Decision, BudgetAnswers) {
        let solve_until = solve_window_end(wake.woke_ns, self.tick_budget_ns);
        let input = TickInput {
            now_ns,
            nominal_ns: wake.scheduled_ns,
            periods: 1 + wake.skipped_periods,
            commands: &self.commands[..received.commands],
            twists: &self.velocity.twists[..self.velocity.twist_count],
            jogs: &self.velocity.jogs[..self.velocity.jog_count],
            remote: received.remote,
            states: &self.states[..received.states],
            shutting_down,
        };
        let mut budget = BudgetAnswers::default();
        let decision = self.controller.tick(&input, &mut || {
            let yes = clock.now_ns() < solve_until;
            budget.asked += 1;
            budget.granted += u32::from(yes);
            yes
        });
        if let Some(r) = self.log.recording.as_mut() {
            r.begin(wake.tick, &input);
        }
        (decision, budget)
    }

    /// Publish: the setpoint (every tick, except while waiting for the first joint state), its
    /// remote copy, the joint state's remote copy, and at the status rate the `LoopStatus`.
    fn publish(
        &mut self,
        wake: &Wake,
        decision: &Decision,
        received: Received,
        publish_start: u64,
        clock: &impl Clock,
    ) -> JointSetpoint {
        let mut setpoint = decision.setpoint;
        if decision.publish {
            self.setpoint_seq += 1;
            setpoint =
                published_setpoint(&decision.setpoint, self.setpoint_seq, publish_start, received.remote);
            if let Err(e) = self.ports.publish_setpoint(&setpoint) {
                self.port_error(Port::Setpoint, e, wake);
            }
            if let Some(r) = self.remote.as_mut() {
                if self.setpoint_seq % r.setpoint_every == 0 && r.ports.publish_setpoint(&setpoint).is_err() {
                    self.counters.remote_port_errors += 1;
                }
            }
        }
        if let Some(r) = self.remote.as_mut() {
            if let Some(s) = self.states[..received.states].last() {
                if r.ports.publish_state(s).is_err() {
                    self.counters.remote_port_errors += 1;
                }
            }
            // The copies of this tick are out: wake a bridge (the status copy, published
            // further down every status_every_ticks, goes with the next tick's wake).
            r.wake.signal();
        }
        // `ticks` counts this tick from here on (the status below is sent after it).
        if (self.counters.ticks + 1) % self.status_every_ticks == 0 {
            // New peers are connected here, at 10 Hz, instead of inside a setpoint send.
            self.ports.update_connections();
            if let Some(r) = self.remote.as_mut() {
                r.ports.update_connections();
                r.local_controller = self.ports.command_publishers() > 0;
            }
            let status = self.status(wake, decision, received, clock);
            if let Some(r) = self.log.recording.as_mut() {
                r.status(wake.tick, &status);
            }
            if let Err(e) = self.ports.publish_status(&status) {
                self.port_error(Port::Status, e, wake);
            }
            if let Some(r) = self.remote.as_mut() {
                if r.ports.publish_status(&status).is_err() {
                    self.counters.remote_port_errors += 1;
                }
            }
        }
        setpoint
    }

    /// The `LoopStatus` of this tick: the counters (with this tick counted), the logger's window
    /// percentiles, the stream's clocks and the followed controller's clock.
    fn status(
        &mut self,
        wake: &Wake,
        decision: &Decision,
        received: Received,
        clock: &impl Clock,
    ) -> LoopStatus {
        self.status_seq += 1;
        let shared = &self.shared;
        let load = |a: &[std::sync::atomic::AtomicU64; 4]| [0, 1, 2, 3].map(|i| a[i].load(Ordering::Relaxed));
        let stream = self.controller.stream_state(wake.scheduled_ns);
        let clock_state = self.controller.command_clock(received.remote);
        let mut counters = self.counters;
        counters.ticks += 1;
        counters.count(decision);
        counters.status(LoopStatus {
            seq: self.status_seq,
            stamp_ns: clock.now_ns(),
            window_ticks: shared.window_ticks.load(Ordering::Relaxed),
            wake_lateness_ns: load(&shared.wake),
            tick_duration_ns: load(&shared.tick),
            rate_hz: self.rate_hz,
            mode: decision.status.as_u32(),
            stamp_lag_ns: stream.stamp_lag_ns,
            path_lag_ns: stream.path_lag_ns,
            command_delay_ns: stream.delay_ns,
            command_period_ns: clock_state.period_ns,
            command_jitter_ns: clock_state.jitter_ns,
            remote_clock_offset_ns: self.controller.command_clock(true).offset_ns,
            command_clock: clock_state.base.as_u32(),
            command_kind: self.controller.command_kind().as_u32(),
            tool_position_m: decision.setpoint.tool_position_m,
            tool_orientation_xyzw: decision.setpoint.tool_orientation_xyzw,
            ..LoopStatus::default()
        })
    }

    /// Account: fold the tick into the counters, hand its events and timing to the logger, and
    /// whether it missed its deadline.
    fn account(
        &mut self,
        wake: &Wake,
        decision: &Decision,
        setpoint: &JointSetpoint,
        phases: Phases,
        facts: TickFacts,
        clock: &impl Clock,
    ) -> bool {
        self.counters.ticks += 1;
        self.counters.skipped_periods += wake.skipped_periods;
        self.counters.count(decision);
        let log = &mut self.log;
        self.events.observe(wake.tick, wake.woke_ns, decision, |e| log.event(e));
        let finished = clock.now_ns();
        let deadline = wake.scheduled_ns + self.deadline_ns;
        self.log.sample(TickSample {
            wake_lateness_ns: wake.wake_lateness_ns,
            tick_ns: finished.saturating_sub(wake.woke_ns),
        });
        let missed = finished > deadline;
        if missed {
            self.counters.deadline_misses += 1;
            self.log.event(LoopEvent::Miss(MissEvent {
                tick: wake.tick,
                scheduled_ns: wake.scheduled_ns,
                woke_ns: wake.woke_ns,
                finished_ns: finished,
                deadline_ns: deadline,
                compute_ns: phases.publish_start - phases.compute_start,
                publish_ns: finished - phases.publish_start,
                cpu_ns: phases.cpu_start.zip(clock.thread_cpu_ns()).map(|(a, b)| b.saturating_sub(a)),
                // Periods this overrun makes the pacer skip (whole periods past the next one).
                skipped_periods: finished.saturating_sub(wake.scheduled_ns + self.period_ns) / self.period_ns,
                status: decision.status,
                iterations: setpoint.iterations,
                branch: setpoint.branch,
            }));
        }
        if let Some(r) = self.log.recording.as_mut() {
            let tick = TickRecord {
                tick: wake.tick,
                periods: 1 + wake.skipped_periods,
                nominal_ns: wake.scheduled_ns,
                woke_ns: wake.woke_ns,
                now_ns: phases.compute_start,
                publish_ns: phases.publish_start,
                finished_ns: finished,
                budget_asked: facts.budget.asked,
                budget_granted: facts.budget.granted,
                commands: facts.received.commands as u32,
                states: facts.received.states as u32,
                status: decision.status.as_u32(),
                published: decision.publish,
                remote: facts.received.remote,
                shutting_down: facts.shutting_down,
                missed,
            };
            r.end(tick, setpoint);
            self.counters.recorded_ticks_lost = r.ticks_lost();
        }
        self.counters.log_records_lost = self.log.lost();
        self.shared.counters.store(&self.counters);
        missed
    }

    /// The run stopped: hands the episodes still open to the logger.
    pub fn finish(&mut self) {
        let log = &mut self.log;
        self.events.finish(|e| log.event(e));
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }
}

/// Appends `item` after the first `*len` items of `buffer`; a full buffer drops its oldest.
fn push_keeping_newest<T: Copy>(buffer: &mut [T], len: &mut usize, item: T) {
    if *len == buffer.len() {
        buffer.copy_within(1.., 0);
        *len -= 1;
    }
    buffer[*len] = item;
    *len += 1;
}

/// Until when a tick that woke at `woke_ns` may start units of a full solve. The budget counts
/// from the wake, so that the command read is inside it, and its end is kept free for the unit
/// under way when the window closes and for the publish: [`SOLVE_RESERVE_NS`] or a quarter of
/// the budget, whichever is more, but at most half of it. So a tick whose full solve fills its
/// window still ends within about `tick_budget_ns` of its wake.
fn solve_window_end(woke_ns: u64, tick_budget_ns: u64) -> u64 {
    let reserve = SOLVE_RESERVE_NS.max(tick_budget_ns / 4).min(tick_budget_ns / 2);
    woke_ns.saturating_add(tick_budget_ns - reserve)
}

/// The end of a tick's budget kept free of solver units, at least: the longest unit
/// (`cargo bench -p kinematics --bench workspace`, rows "longest unit of `resume`" in
/// kinematics/BENCHMARKS.md: p99 ≤ 2.4 µs, max ≈ 20 µs when preempted, articulated arms) plus
/// the setpoint and status publish (≈ 4 µs), with room for a loaded host.
const SOLVE_RESERVE_NS: u64 = 10_000;

/// Time a shutdown stop may take beyond the generator's bound before the loop exits anyway, ns
/// (counted in ticks).
const SHUTDOWN_MARGIN_NS: u64 = 100_000_000;

/// Applies the real-time settings of the config, warning or failing (strict) when refused.
fn apply_rt_settings(config: &Config) -> anyhow::Result<(i64, i64)> {
    let l = &config.control_loop();
    let strict = l.strict;
    let handle = |what: &str, r: Result<(), dujd_rt::RtError>| -> anyhow::Result<bool> {
        match r {
            Ok(()) => Ok(true),
            Err(e) if strict => bail!("{what}: {e} (loop.strict = true)"),
            Err(e) => {
                tracing::warn!("{what}: {e}; continuing without it (set loop.strict = true to fail instead)");
                Ok(false)
            }
        }
    };
    let mut cpu = -1;
    if let Some(c) = l.cpu {
        if handle("pinning the loop thread", dujd_rt::pin_current_thread(c))? {
            cpu = c as i64;
            // The logger (started earlier, unpinned) must not share the loop's CPU.
            handle(
                "moving the other threads off the loop CPU",
                dujd_rt::thread::move_other_threads_off_cpu(c).map(drop),
            )?;
        }
    }
    let mut prio = 0;
    if let Some(p) = l.priority {
        if handle("SCHED_FIFO", dujd_rt::set_fifo_priority(p))? {
            prio = i64::from(p);
        }
        let _ = dujd_rt::set_timer_slack_ns(1);
    }
    if l.lock_memory {
        handle("mlockall", dujd_rt::lock_memory())?;
    }
    dujd_rt::prefault_stack(256 * 1024);
    // iceoryx2 allocates one small block per send: serve it from this thread's pool.
    dujd_rt::RtPoolAllocator::enter_pool_mode();
    Ok((cpu, prio))
}

/// How `dujd run` ended (its exit code, [`RunEnd::exit_code`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The end of `--duration`, or `SIGINT`/`SIGTERM`: the arm stopped, at rest. Exit 0.
    Stopped,
    /// Another stop signal (its number): the arm stopped, at rest. Exit 128 + n.
    Signal(i32),
    /// The stop's bound ran out before the arm was at rest (a bug: the generator's stop is
    /// bounded in ticks). Exit 3.
    NotAtRest,
}

impl RunEnd {
    /// The process exit code (README, "Exit codes").
    pub fn exit_code(self) -> u8 {
        match self {
            RunEnd::Stopped => 0,
            RunEnd::Signal(n) => dujd_rt::exit_code_for(n),
            RunEnd::NotAtRest => 3,
        }
    }
}

/// Runs the daemon until a stop signal or the duration; returns how it ended.
pub fn run(config: &Config, options: &RunOptions) -> anyhow::Result<RunEnd> {
    let log_path = options.deadline_log.clone().unwrap_or_else(|| config.control_loop().deadline_log.clone());
    crate::log::init_tracing();
    let prefix = options.service_prefix.clone().unwrap_or_else(|| config.service_prefix().to_owned());
    let names = ServiceNames::new(&prefix, config.name()).context("service names")?;
    let mut io = PortConfig::new(names.clone(), format!("dujd_{}", config.name()));
    io.iceoryx_prefix = options.iceoryx_prefix.clone();
    // The services first: a second daemon on these names stops here, having written nothing.
    let opened = OpenedPorts::open(config, &io)?;
    let log_file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .with_context(|| format!("opening the deadline log {}", log_path.display()))?;
    let stop = dujd_rt::install_stop_flag().context("installing the stop-signal handlers")?;
    let l = &config.control_loop();
    let info = StartInfo {
        manipulator: config.name().to_owned(),
        config: config.path().display().to_string(),
        rate_hz: l.rate_hz,
        period_ns: l.period_ns,
        deadline_ns: l.deadline_ns,
        cpu: l.cpu.map_or(-1, |c| c as i64),
        priority: l.priority.map_or(0, i64::from),
        summary_interval_ns: l.summary_interval_ns,
    };
    // Ring: ten seconds of samples at the configured rate, at least 4096.
    let capacity = ((l.rate_hz * 10.0) as usize).max(4096);
    let record_path = options.record.clone().or_else(|| l.record.clone());
    let recording = match &record_path {
        Some(path) => {
            let info = crate::record::recording_info(config, dujd_rt::monotonic_now_ns());
            Some(crate::record::RecordSink::create(path.clone(), &info, crate::record::limits(config))?)
        }
        None => None,
    };
    let (sender, logger) =
        crate::log::start(info, log_file, capacity, recording).context("starting the logger thread")?;
    let shared = std::sync::Arc::clone(&sender.shared);
    let mut daemon = Daemon::with_ports(config, opened, sender);
    daemon.update_connections();
    let dead = daemon.ports.dead_nodes();
    shared.dead_nodes_removed.store(dead.removed, Ordering::Relaxed);
    shared.dead_nodes_failed.store(dead.failed, Ordering::Relaxed);
    let (cpu, prio) = apply_rt_settings(config)?;
    shared.granted_cpu.store(cpu, Ordering::Relaxed);
    shared.granted_priority.store(prio, Ordering::Relaxed);
    shared.started.store(true, Ordering::Release);
    tracing::info!(
        "dujd {} on {}: {} Hz, services {} -> {} (status {}), cpu {}, priority {}, deadline log {}",
        config.name(),
        config.path().display(),
        l.rate_hz,
        names.command,
        names.setpoint,
        names.status,
        if cpu >= 0 { cpu.to_string() } else { "any".into() },
        if prio > 0 { format!("FIFO {prio}") } else { "normal".into() },
        log_path.display()
    );
    if let Some(path) = &record_path {
        tracing::info!("recording every input, tick and output to {}", path.display());
    }
    if let Some(remote) = daemon.remote_names() {
        tracing::info!(
            "remote copies for a bridge: {} {} {} {} (woken on {}); remote commands {} (a local controller always wins); carry them to another host with: dujd-bridge --side arm --service-prefix '{}' -z ZENOH.json5",
            remote.setpoint,
            remote.status,
            remote.state,
            remote.command,
            remote.setpoint,
            if config.remote().accept_commands { "accepted" } else { "ignored" },
            prefix,
        );
    }
    // Sleeps run to their deadline even after SIGINT/SIGTERM: the stop before exit is paced
    // like any other motion (a signal delays the exit by at most one period).
    let clock = MonotonicClock::new();
    let start = clock.now_ns();
    let end = options.duration_s.map(|d| run_end_ns(start, d));
    let mut pacer = Pacer::new(clock, l.period_ns, start);
    // Set once the signal or the duration asks to stop: how many more ticks the stop may take.
    // The generator advances one period per tick whatever the host does (module `stream`), so
    // its bound in ticks holds through stalls; the margin covers rounding.
    let mut shutdown_ticks_left: Option<u64> = None;
    loop {
        let wake = pacer.wait_next();
        let asked = stop.load(Ordering::Relaxed) || end.is_some_and(|e| wake.woke_ns >= e);
        if asked && shutdown_ticks_left.is_none() {
            let bound_ticks =
                (daemon.controller().stop_time_bound_s() * 1e9 / l.period_ns as f64).ceil() as u64;
            shutdown_ticks_left = Some(bound_ticks + SHUTDOWN_MARGIN_NS.div_ceil(l.period_ns));
        }
        if let Some(left) = shutdown_ticks_left.as_mut() {
            if daemon.controller().at_rest() || *left == 0 {
                break;
            }
            *left -= 1;
        }
        daemon.tick(&wake, pacer.clock(), shutdown_ticks_left.is_some());
    }
    let at_rest = daemon.controller().at_rest();
    daemon.finish();
    shared.stop.store(true, Ordering::Release);
    let totals = logger.join().map_err(|_| anyhow::anyhow!("the logger thread panicked"))?;
    let c = daemon.counters();
    tracing::info!(
        "stopped after {} ticks: {} deadline misses, {} periods skipped, {} rejected, {} unreachable, {} commands with unplaceable stamps, {} path jumps; {} full solves, {} over several ticks ({} ticks over budget, {} superseded); {} stall faults (longest stall {} µs); wake lateness p50 {} µs p99 {} µs max {} µs; tick p50 {} µs p99 {} µs",
        c.ticks,
        c.deadline_misses,
        c.skipped_periods,
        c.rejected_commands,
        c.unreachable_commands,
        c.unaligned_stamps,
        c.path_jumps,
        c.full_solves,
        c.multi_tick_solves,
        c.solve_overrun_ticks,
        c.superseded_solves,
        c.stall_faults,
        c.longest_stall_ns / 1000,
        totals.wake.p50 / 1000,
        totals.wake.p99 / 1000,
        totals.wake.max / 1000,
        totals.tick.p50 / 1000,
        totals.tick.p99 / 1000,
    );
    if daemon.remote_names().is_some() {
        tracing::info!(
            "remote copies: {} ticks followed a new remote command, {} ticks dropped remote commands (a local controller present, or remote.accept-commands off), {} failed port operations",
            c.remote_commands_accepted,
            c.remote_commands_ignored,
            c.remote_port_errors
        );
    }
    match (&totals.recording, &record_path) {
        (Some(Ok(r)), Some(path)) => tracing::info!(
            "recording {}: {} ticks written, {} lost (the ring was full), {} items not written",
            path.display(),
            r.ticks,
            r.ticks_lost,
            r.write_errors
        ),
        (Some(Err(e)), _) => tracing::error!("{e}"),
        _ => {}
    }
    let end = match dujd_rt::first_stop_signal() {
        _ if !at_rest => RunEnd::NotAtRest,
        Some(n) if dujd_rt::exit_code_for(n) != 0 => RunEnd::Signal(n),
        _ => RunEnd::Stopped,
    };
    match end {
        RunEnd::NotAtRest => {
            tracing::error!("the arm was not at rest when the stop's bound ran out (exit 3)")
        }
        RunEnd::Signal(n) => tracing::info!("stopped on signal {n} (exit {})", end.exit_code()),
        RunEnd::Stopped => {}
    }
    Ok(end)
}

/// When a run of `duration_s` seconds started at `start_ns` ends: the float cast saturates and
/// the sum too, so a duration past the clock's range (`--duration 1e30`) runs until stopped
/// instead of wrapping to an end before the start (which stopped the run at once).
fn run_end_ns(start_ns: u64, duration_s: f64) -> u64 {
    start_ns.saturating_add((duration_s * 1e9) as u64)
}

#[cfg(test)]
mod tests {
    use super::{arbitrate, push_keeping_newest, run_end_ns, solve_window_end, CommandSource};
    use messages::PoseCommand;

    #[test]
    fn a_duration_past_the_clocks_range_runs_until_stopped_instead_of_ending_at_once() {
        let start = 5_000_000_000;
        assert_eq!(run_end_ns(start, 2.5), start + 2_500_000_000);
        // 1.9e10 s and more once wrapped to an end before the start: 0 ticks, exit 0.
        for d in [1.9e10, 1e12, 1e30, f64::MAX] {
            assert_eq!(run_end_ns(start, d), u64::MAX, "--duration {d}");
        }
    }

    #[test]
    fn a_full_buffer_keeps_the_newest_items_in_order() {
        let mut buffer = [0u32; 3];
        let mut len = 0;
        for item in 1..=5 {
            push_keeping_newest(&mut buffer, &mut len, item);
        }
        assert_eq!((len, buffer), (3, [3, 4, 5]));
        let mut short = [0u32; 3];
        let mut len = 0;
        push_keeping_newest(&mut short, &mut len, 7);
        assert_eq!((len, short[0]), (1, 7));
    }

    fn cmd(seq: u64) -> Option<PoseCommand> {
        Some(PoseCommand { seq, ..PoseCommand::default() })
    }

    #[test]
    fn the_local_command_always_wins_and_a_remote_one_counts_only_without_a_local_controller() {
        let seq = |c: Option<PoseCommand>| c.map(|c| c.seq);
        // Local beats remote, whatever the settings; the remote one is dropped.
        for (accept, present) in [(false, false), (true, false), (true, true)] {
            let (c, src, dropped) = arbitrate(cmd(1), cmd(2), accept, present);
            assert_eq!((seq(c), src, dropped), (Some(1), CommandSource::Local, true));
        }
        // Remote only when accepted and no local controller is present.
        let (c, src, dropped) = arbitrate(None, cmd(2), true, false);
        assert_eq!((seq(c), src, dropped), (Some(2), CommandSource::Remote, false));
        for (accept, present) in [(false, false), (true, true), (false, true)] {
            let (c, src, dropped) = arbitrate(None, cmd(2), accept, present);
            assert_eq!((seq(c), src, dropped), (None, CommandSource::None, true));
        }
        let (c, src, dropped) = arbitrate(None, None, true, false);
        assert_eq!((seq(c), src, dropped), (None, CommandSource::None, false));
    }

    #[test]
    fn the_solve_window_keeps_a_quarter_of_the_budget_and_at_least_10_us_but_never_over_half() {
        // 1 kHz default budget, 200 µs: a quarter (50 µs) is kept.
        assert_eq!(solve_window_end(1_000, 200_000), 151_000);
        // 10 kHz default budget, 20 µs: 10 µs are kept.
        assert_eq!(solve_window_end(1_000, 20_000), 11_000);
        // A tiny budget keeps half of it.
        assert_eq!(solve_window_end(1_000, 8_000), 5_000);
    }
}
