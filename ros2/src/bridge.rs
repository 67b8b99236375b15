//! The bridge process's loop: the I/O around [`crate::inbound`] and [`crate::outbound`].
//!
//! One thread, outside the daemon's real-time loop (an ordinary process; the daemon is not
//! changed and does not know the bridge is not a Rust controller and a drive). On the iceoryx2
//! side it is a controller ([`ControllerPorts`]: publishes `PoseCommand`s, reads setpoints and
//! the loop status) and, with `[drive] forward-joint-states`, the robot's driver
//! ([`DrivePorts`]: publishes `JointState`); with the teleop inputs configured it is also the
//! twist and the jog controller (the same [`ControllerPorts`] with a publisher per command kind,
//! [`ControllerPorts::open_kinds`]: the daemon follows one kind at a time and hands over from
//! rest, README "Twist and jog"). On the DDS side
//! it is one ROS 2 node (`ros2-client`, RustDDS) with up to four subscriptions and four
//! publishers.
//!
//! Every `[limits] poll-interval-us` (absolute deadlines; a late wake-up skips, never bursts)
//! it takes every pending ROS message (non-blocking), checks and forwards it, drains the
//! daemon's setpoints and publishes each (or every Nth) to ROS, and, every `1 / status-rate-hz`,
//! publishes `/diagnostics`. Nothing blocks: a reliable ROS writer whose send window is full
//! fails the write at once (counted), and iceoryx2 never blocks.
//!
//! When the bridge dies, the daemon sees no more commands (and, if the bridge was its drive, no
//! more joint states) and stops the arm as it does for any controller or drive (`holding-stale`
//! after `loop.stale-timeout-ms`, `state-stale` after `loop.state-timeout-ms`). A restarted
//! bridge removes the dead one's iceoryx2 resources (its publisher slots), and the daemon
//! follows again once fresh commands arrive.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context as _;
use dujd_ros_msgs::RosMessage;
use dujd_rt::{Clock as _, MonotonicClock};
use messages::ports::{ControllerPorts, DrivePorts, OpenError, PortConfig};
use messages::{CommandKind, JointSetpoint, LoopStatus, ServiceNames};
use ros2_client::{
    Context, ContextOptions, Gid, MessageInfo, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};

use crate::config::BridgeConfig;
use crate::counters::{Counters, Input, LogLimiter, Output, Reason};
use crate::inbound::{
    Accepted, JointJogs, JointStates, PoseRules, PoseTargets, RateLimit, Refusal, TwistFrames, Twists,
};
use crate::outbound;
use crate::stamp::{ClockPair, StampTaken};

/// The iceoryx2 node of the controller side.
pub const NODE_NAME: &str = "dujd-ros2";
/// The iceoryx2 node of the drive side.
pub const DRIVE_NODE_NAME: &str = "dujd-ros2-drive";
/// Commands remembered to echo the answered pose's header.
const ANSWER_RING: usize = 4096;

/// How often the bridge checks that rustdds's threads still run, ns.
pub const DDS_CHECK_INTERVAL_NS: u64 = 500_000_000;

/// The threads of rustdds (by name: `RustDDS Participant N event loop`, `RustDDS discovery
/// thread`, shortened by Linux to 15 bytes) ended while the bridge ran. Their poll ends them
/// when it is interrupted, which a SIGSTOP and SIGCONT of the process does (a debugger, Ctrl-Z
/// and `fg`, a container frozen and thawed; stop signals cannot be blocked): the bridge then ran
/// on cut off from ROS, every reliable write failing, and exited 0. Failed writes alone do not
/// tell: a peer stopped the same way fails them too, and the bridge must not restart for that.
#[derive(Debug, thiserror::Error)]
#[error("the DDS participant stopped: {ended} of rustdds's {started} threads ended (its event loop ends when a poll is interrupted, as by a SIGSTOP and SIGCONT of the process); exiting so that a supervisor starts the bridge again")]
pub struct DdsStopped {
    /// rustdds's threads when the bridge started.
    pub started: usize,
    /// How many of them have ended.
    pub ended: usize,
}

/// The number of this process's threads whose name starts with `RustDDS` (0 where `/proc`
/// cannot be read: no check then).
fn rustdds_threads() -> usize {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return 0 };
    tasks
        .filter_map(Result::ok)
        .filter_map(|t| std::fs::read_to_string(t.path().join("comm")).ok())
        .filter(|name| name.starts_with("RustDDS"))
        .count()
}

/// Start-up failures worth their own message.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StartError {
    /// Another controller holds the daemon's command slot.
    #[error("another controller already commands {service}{}: a daemon takes commands from one controller only; stop it (or the other bridge)", pid_text(*holder_pid))]
    CommandTopicBusy {
        /// The command service.
        service: String,
        /// Its holder.
        holder_pid: Option<i32>,
    },
    /// Another driver publishes the daemon's joint state.
    #[error("another drive already publishes {service}{}: set [drive] forward-joint-states = false if the drive talks to dujd directly", pid_text(*holder_pid))]
    StateTopicBusy {
        /// The joint-state service.
        service: String,
        /// Its holder.
        holder_pid: Option<i32>,
    },
}

fn pid_text(pid: Option<i32>) -> String {
    pid.map(|p| format!(" (pid {p})")).unwrap_or_default()
}

/// Where to run besides the config.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// iceoryx2's `global.prefix` (tests isolate with it).
    pub iceoryx_prefix: Option<String>,
    /// Stop at this monotonic time, ns (`--duration`).
    pub until_ns: Option<u64>,
}

/// One subscription and the per-publisher sequence numbers seen on it (for DDS losses).
struct Inbox<M: 'static> {
    sub: Subscription<M>,
    input: Input,
    last_seq: BTreeMap<Gid, i64>,
}

/// A ROS message type the bridge sends or receives: serde both ways (what `ros2-client`'s
/// `Message` is) and its ROS name.
trait Wire: RosMessage + serde::Serialize + serde::de::DeserializeOwned + 'static {}
impl<M: RosMessage + serde::Serialize + serde::de::DeserializeOwned + 'static> Wire for M {}

/// The name `ros2-client` builds a message type's DDS type name from
/// (`geometry_msgs::msg::dds_::PoseStamped_`).
fn dds_type_name<M: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

impl<M: Wire> Inbox<M> {
    /// Takes every pending message (non-blocking) into `each`. A sample that does not
    /// deserialise is refused as [`Reason::Undecodable`] (RustDDS moves past it).
    fn drain(
        &mut self,
        counters: &mut Counters,
        log: &mut LogLimiter,
        now_ns: u64,
        mut each: impl FnMut(M, &mut Counters, &mut LogLimiter),
    ) {
        loop {
            match self.sub.take() {
                Ok(Some((m, info))) => {
                    self.track(&info, counters);
                    counters.received(self.input);
                    each(m, counters, log);
                }
                Ok(None) => return,
                Err(e) => {
                    counters.received(self.input);
                    counters.rejected(self.input, Reason::Undecodable);
                    let refusal = Refusal {
                        reason: Reason::Undecodable,
                        detail: format!("the sample does not deserialise as {}: {e}", M::ros_name()),
                    };
                    log_refusal(log, self.input, &refusal, now_ns);
                }
            }
        }
    }

    fn track(&mut self, info: &MessageInfo, counters: &mut Counters) {
        let seq = info.sequence_number();
        let last = self.last_seq.insert(info.publisher_gid(), seq);
        if let Some(gap) = last.map(|l| seq - l - 1).filter(|&g| g > 0) {
            counters.lost_in_dds(self.input, gap as u64);
        }
    }
}

/// A publisher with its counter.
struct Outbox<M: serde::Serialize> {
    publisher: Publisher<M>,
    output: Output,
}

impl<M: serde::Serialize> Outbox<M> {
    fn publish(&self, m: M, counters: &mut Counters) {
        counters.publish(self.output, self.publisher.publish(m).is_ok());
    }
}

fn create_topic<M: Wire>(
    node: &Node,
    name: &str,
    qos: &QosProfile,
) -> anyhow::Result<ros2_client::dds::rustdds::Topic> {
    let ros_name = Name::parse(name).map_err(|e| anyhow::anyhow!("topic {name:?}: {e}"))?;
    node.create_topic(&ros_name, dds_type_name::<M>(), qos)
        .with_context(|| format!("creating the DDS topic for {name} ({}/{})", M::PACKAGE, M::NAME))
}

fn subscribe<M: Wire>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
    input: Input,
) -> anyhow::Result<Inbox<M>> {
    let topic = create_topic::<M>(node, name, qos)?;
    let sub =
        node.create_subscription::<M>(&topic, None).with_context(|| format!("subscribing to {name}"))?;
    Ok(Inbox { sub, input, last_seq: BTreeMap::new() })
}

fn advertise<M: Wire>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
    output: Output,
) -> anyhow::Result<Outbox<M>> {
    let topic = create_topic::<M>(node, name, qos)?;
    let publisher =
        node.create_publisher::<M>(&topic, None).with_context(|| format!("advertising {name}"))?;
    Ok(Outbox { publisher, output })
}

/// The commands sent, to echo the header of the one each setpoint answers.
#[derive(Debug, Default)]
struct Sent {
    ring: VecDeque<(u64, u64, dujd_ros_msgs::Header)>,
    last_answered: Option<(u64, u64)>,
}

impl Sent {
    fn push(&mut self, seq: u64, stamp_ns: u64, header: dujd_ros_msgs::Header) {
        if self.ring.len() == ANSWER_RING {
            self.ring.pop_front();
        }
        self.ring.push_back((seq, stamp_ns, header));
    }

    /// The header of the command `sp` answers, the first time a setpoint answers it.
    fn newly_answered(&mut self, sp: &JointSetpoint) -> Option<dujd_ros_msgs::Header> {
        let key = (sp.command_seq, sp.command_stamp_ns);
        if sp.command_seq == 0 || self.last_answered == Some(key) {
            return None;
        }
        self.last_answered = Some(key);
        self.ring.iter().rev().find(|(seq, stamp, _)| (*seq, *stamp) == key).map(|(_, _, h)| h.clone())
    }
}

fn log_refusal(log: &mut LogLimiter, input: Input, refusal: &Refusal, now_ns: u64) {
    if let Some(suppressed) = log.admit(input, refusal.reason, now_ns) {
        if suppressed > 0 {
            tracing::warn!(
                "{} refused ({refusal}) [{suppressed} more refused for {} since the last line]",
                input.as_str(),
                refusal.reason
            );
        } else {
            tracing::warn!("{} refused ({refusal})", input.as_str());
        }
    }
}

/// The first message of a run that reached no daemon is logged (the rest are counted).
fn log_undelivered(run: u64, input: Input, output: Output) {
    if run == 1 {
        tracing::warn!(
            "{}: no daemon is subscribed to {}: not delivered (counted as `undelivered.{}` until a daemon subscribes)",
            input.as_str(),
            output.as_str(),
            input.as_str()
        );
    }
}

/// The end of a run of undelivered messages (`ended_run` of them) is logged.
fn log_delivered_again(ended_run: u64, input: Input) {
    if ended_run > 0 {
        tracing::info!(
            "{}: a daemon is subscribed again ({ended_run} not delivered meanwhile)",
            input.as_str()
        );
    }
}

fn count_stamp(counters: &mut Counters, input: Input, taken: StampTaken) {
    match taken {
        StampTaken::AsIs => {}
        StampTaken::Arrival => counters.stamp_at_arrival(input),
        StampTaken::Clamped => counters.stamp_clamped(input),
    }
}

/// Drains `inbox`: each message checked by `accept` at its own reading of the clocks; an accepted one handed to `publish`
/// (with the message; the subscribers it reached, `None` if the daemon's port failed) and
/// counted on `output`, a refused one counted and logged. One that reached no subscriber (no
/// daemon runs) is counted as undelivered, not forwarded.
fn forward<M: Wire, T>(
    inbox: &mut Inbox<M>,
    counters: &mut Counters,
    log: &mut LogLimiter,
    now: ClockPair,
    output: Output,
    mut accept: impl FnMut(&M, ClockPair) -> Result<Accepted<T>, Refusal>,
    mut publish: impl FnMut(&M, &T) -> Option<usize>,
) {
    let input = inbox.input;
    // Each message judged at its own reading of the clocks: one taken at the start of the
    // round was up to 16 ms old by a message that arrived while the round ran on a loaded host,
    // and a message stamped just before it was sent was refused as `stamp-in-future`.
    inbox.drain(counters, log, now.monotonic_ns, |m, counters, log| match accept(&m, ClockPair::now()) {
        Ok(Accepted { payload, stamp }) => {
            count_stamp(counters, input, stamp);
            let reached = publish(&m, &payload);
            counters.publish(output, reached.is_some());
            match reached {
                Some(0) => log_undelivered(counters.undelivered(input), input, output),
                Some(_) => log_delivered_again(counters.forwarded(input), input),
                None => {}
            }
        }
        Err(refusal) => {
            counters.rejected(input, refusal.reason);
            log_refusal(log, input, &refusal, now.monotonic_ns);
        }
    });
}

/// Opens the controller ports with a publisher for each of `kinds`.
fn open_controller(config: &PortConfig, kinds: &[CommandKind]) -> anyhow::Result<ControllerPorts> {
    match ControllerPorts::open_kinds(config, kinds) {
        Ok(p) => Ok(p),
        Err(OpenError::CommandTopicBusy { service, holder_pid }) => {
            Err(StartError::CommandTopicBusy { service, holder_pid }.into())
        }
        Err(e) => {
            let kinds: Vec<&str> = kinds.iter().map(|k| k.as_str()).collect();
            Err(e).with_context(|| format!("opening the iceoryx2 controller ports ({})", kinds.join(", ")))
        }
    }
}

/// The ROS endpoints: up to four subscriptions, four publishers (the optional ones `None`).
struct Ros {
    poses: Inbox<dujd_ros_msgs::PoseStamped>,
    twists: Option<Inbox<dujd_ros_msgs::TwistStamped>>,
    jogs: Option<Inbox<dujd_ros_msgs::JointJog>>,
    states: Option<Inbox<dujd_ros_msgs::JointState>>,
    setpoints: Outbox<dujd_ros_msgs::JointState>,
    forward: Option<Outbox<dujd_ros_msgs::Float64MultiArray>>,
    answered: Option<Outbox<dujd_ros_msgs::Header>>,
    diagnostics: Outbox<dujd_ros_msgs::DiagnosticArray>,
    // Last: the node outlives its endpoints.
    _node: Node,
}

/// The bridge: both sides open, the checks and what it counts. [`Bridge::open`] creates
/// everything, [`Bridge::poll`] does one round, [`Bridge::run`] paces the rounds.
pub struct Bridge {
    cfg: BridgeConfig,
    /// The controller side: a pose publisher, and a twist and a jog publisher for the
    /// configured teleop topics.
    controller: ControllerPorts,
    drive: Option<DrivePorts>,
    ros: Ros,
    pose_targets: PoseTargets,
    twists: Twists,
    joint_jogs: JointJogs,
    joint_states: JointStates,
    counters: Counters,
    reported: Counters,
    log: LogLimiter,
    sent: Sent,
    status: Option<(LoopStatus, u64)>,
    last_setpoint_seq: Option<u64>,
    next_diagnostics_ns: u64,
    batch: Vec<JointSetpoint>,
}

impl std::fmt::Debug for Bridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge").field("arm", &self.cfg.arm.name).field("counters", &self.counters).finish()
    }
}

impl Bridge {
    /// Opens the iceoryx2 ports (a pose controller's, a twist and a jog controller's for the
    /// configured teleop topics, and a drive's with `[drive] forward-joint-states`) and the ROS
    /// node with its topics, and logs one line naming them.
    pub fn open(cfg: &BridgeConfig, opts: &RunOptions) -> anyhow::Result<Bridge> {
        let arm = &cfg.arm;
        let names = ServiceNames::new(&arm.service_prefix, &arm.name).with_context(|| {
            format!("service names from prefix {:?} and arm {:?}", arm.service_prefix, arm.name)
        })?;
        let port_config = PortConfig {
            service_names: names.clone(),
            iceoryx_prefix: opts.iceoryx_prefix.clone(),
            node_name: NODE_NAME.to_owned(),
            remote: false,
        };
        let t = &cfg.topics;
        // One controller of every kind with a ROS topic: one setpoint and status subscriber.
        let kinds = [
            Some(CommandKind::Pose),
            t.twist.as_ref().map(|_| CommandKind::Twist),
            t.joint_jog.as_ref().map(|_| CommandKind::Jog),
        ];
        let controller = open_controller(&port_config, &kinds.into_iter().flatten().collect::<Vec<_>>())?;
        let drive = if cfg.drive.forward_joint_states {
            let drive_config = PortConfig { node_name: DRIVE_NODE_NAME.to_owned(), ..port_config.clone() };
            match DrivePorts::open(&drive_config) {
                Ok(p) => Some(p),
                Err(OpenError::StateTopicBusy { service, holder_pid }) => {
                    return Err(StartError::StateTopicBusy { service, holder_pid }.into())
                }
                Err(e) => return Err(e).context("opening the iceoryx2 drive ports"),
            }
        } else {
            None
        };
        let ros = Ros::open(cfg, drive.is_some())?;

        tracing::info!(
            "dujd-ros2 {} on DDS domain {} as {}/{} ({}): in {} (PoseStamped, frame {:?}){}{}{}; out {} (JointState){}{}, {} (DiagnosticArray); iceoryx2 {}{}",
            arm.name,
            cfg.domain_id,
            cfg.namespace.trim_end_matches('/'),
            cfg.node_name,
            ros2_client::COMPILED_ROS_DISTRO,
            t.pose_target,
            arm.base_frame,
            t.twist.as_ref().map(|n| format!(", {n} (TwistStamped, frames {:?}{})", arm.base_frame, arm.tool_frame.as_ref().map(|f| format!(" and {f:?}")).unwrap_or_default())).unwrap_or_default(),
            t.joint_jog.as_ref().map(|n| format!(", {n} (JointJog)")).unwrap_or_default(),
            ros.states.as_ref().map(|_| format!(", {} (JointState)", t.joint_states.as_deref().unwrap_or(""))).unwrap_or_default(),
            t.setpoints,
            t.forward_commands.as_ref().map(|n| format!(", {n} (Float64MultiArray)")).unwrap_or_default(),
            t.answered_pose.as_ref().map(|n| format!(", {n} (Header)")).unwrap_or_default(),
            t.diagnostics,
            names.command,
            if drive.is_some() { format!(" and {}", names.state) } else { String::new() },
        );

        let pose_targets = PoseTargets::new(
            PoseRules {
                base_frame: arm.base_frame.clone(),
                quaternion_tolerance: arm.quaternion_tolerance,
                stamps: cfg.stamps,
                allow_branch_change: arm.allow_branch_change,
            },
            RateLimit::new(cfg.limits.max_command_rate_hz, cfg.limits.command_burst),
        );
        let rate = || RateLimit::new(cfg.limits.max_command_rate_hz, cfg.limits.command_burst);
        let frames = TwistFrames { base: arm.base_frame.clone(), tool: arm.tool_frame.clone() };
        Ok(Bridge {
            joint_states: JointStates::new(arm.joint_names.clone(), cfg.drive.extra_joints, cfg.stamps),
            pose_targets,
            twists: Twists::new(frames, cfg.stamps, rate()),
            joint_jogs: JointJogs::new(arm.joint_names.clone(), cfg.stamps, rate()),
            controller,
            drive,
            ros,
            counters: Counters::default(),
            reported: Counters::default(),
            log: LogLimiter::new(cfg.limits.log_interval_ns),
            sent: Sent::default(),
            status: None,
            last_setpoint_seq: None,
            next_diagnostics_ns: 0,
            batch: Vec::with_capacity(64),
            cfg: cfg.clone(),
        })
    }

    /// Polls every `[limits] poll-interval-us` on absolute deadlines (a late wake-up skips the
    /// missed polls, never bursts) until `stop` is set or `until_ns`; returns the counters, or
    /// [`DdsStopped`] when the DDS side has stopped.
    pub fn run(mut self, stop: &AtomicBool, until_ns: Option<u64>) -> Result<Counters, DdsStopped> {
        let mut clock = MonotonicClock::new();
        let interval = self.cfg.limits.poll_interval_ns;
        let mut next_poll = clock.now_ns();
        let started = rustdds_threads();
        let mut next_check = clock.now_ns() + DDS_CHECK_INTERVAL_NS;
        while !stop.load(Ordering::Relaxed) {
            let now = ClockPair::now();
            if until_ns.is_some_and(|u| now.monotonic_ns >= u) {
                break;
            }
            self.poll(now);
            if now.monotonic_ns >= next_check {
                next_check = now.monotonic_ns + DDS_CHECK_INTERVAL_NS;
                let running = rustdds_threads();
                if running < started {
                    let stopped = DdsStopped { started, ended: started - running };
                    tracing::info!("dujd-ros2 {} stopping: {}", self.cfg.arm.name, summary(&self.counters));
                    return Err(stopped);
                }
            }
            next_poll += interval;
            let after = clock.now_ns();
            if next_poll < after {
                next_poll = after + interval;
            }
            clock.sleep_until_ns(next_poll);
        }
        tracing::info!("dujd-ros2 {} stopping: {}", self.cfg.arm.name, summary(&self.counters));
        Ok(self.counters)
    }

    /// One round at `now`: every pending ROS message checked and forwarded, every pending
    /// setpoint published to ROS, the newest loop status kept, and `/diagnostics` when due.
    pub fn poll(&mut self, now: ClockPair) {
        self.forward_poses(now);
        self.forward_twists(now);
        self.forward_jogs(now);
        self.forward_joint_states(now);
        self.publish_setpoints(now);
        if let Ok(Some(s)) = self.controller.latest_status() {
            self.status = Some((s, now.monotonic_ns));
        }
        if now.monotonic_ns >= self.next_diagnostics_ns {
            self.publish_diagnostics(now);
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    fn forward_poses(&mut self, now: ClockPair) {
        let Self { ros, counters, log, pose_targets, controller, sent, .. } = self;
        let accept = |pose: &_, at| pose_targets.accept(pose, at);
        forward(&mut ros.poses, counters, log, now, Output::PoseCommand, accept, |pose, command| {
            let reached = controller.publish_command(command).ok();
            if reached.is_some_and(|n| n > 0) {
                sent.push(command.seq, command.stamp_ns, pose.header.clone());
            }
            reached
        });
    }

    fn forward_twists(&mut self, now: ClockPair) {
        let Self { ros, counters, log, twists, controller, .. } = self;
        let Some(inbox) = ros.twists.as_mut() else { return };
        let accept = |twist: &_, at| twists.accept(twist, at);
        forward(inbox, counters, log, now, Output::TwistCommand, accept, |_, command| {
            controller.publish_twist(command).ok()
        });
    }

    fn forward_jogs(&mut self, now: ClockPair) {
        let Self { ros, counters, log, joint_jogs, controller, .. } = self;
        let Some(inbox) = ros.jogs.as_mut() else { return };
        let accept = |jog: &_, at| joint_jogs.accept(jog, at);
        forward(inbox, counters, log, now, Output::JointJogCommand, accept, |_, command| {
            controller.publish_jog(command).ok()
        });
    }

    fn forward_joint_states(&mut self, now: ClockPair) {
        let Self { ros, counters, log, joint_states, drive, .. } = self;
        let (Some(inbox), Some(drive)) = (ros.states.as_mut(), drive.as_mut()) else { return };
        let accept = |state: &_, at| joint_states.accept(state, at);
        forward(inbox, counters, log, now, Output::JointState, accept, |_, state| {
            drive.publish_state(state).ok()
        });
    }

    fn publish_setpoints(&mut self, now: ClockPair) {
        self.batch.clear();
        let batch = &mut self.batch;
        if self.controller.receive_setpoints(|sp| batch.push(*sp)).is_err() {
            tracing::debug!("receiving setpoints failed");
        }
        // One clock reading for the batch: every setpoint maps to ROS time with the same offset.
        let out_clock = if self.batch.is_empty() { now } else { ClockPair::now() };
        let every = self.cfg.limits.setpoint_every;
        for sp in &self.batch {
            let c = &mut self.counters;
            c.setpoints_received += 1;
            if let Some(last) = self.last_setpoint_seq.filter(|&last| sp.seq > last + 1) {
                c.setpoints_lost += sp.seq - last - 1;
            }
            self.last_setpoint_seq = Some(sp.seq);
            if every > 1 && sp.seq % every != 0 {
                c.setpoints_skipped += 1;
                continue;
            }
            let ros = &self.ros;
            ros.setpoints
                .publish(outbound::setpoint_joint_state(sp, &self.cfg.arm.joint_names, out_clock), c);
            if let Some(out) = &ros.forward {
                out.publish(outbound::forward_command(sp), c);
            }
            if let (Some(out), Some(header)) = (&ros.answered, self.sent.newly_answered(sp)) {
                out.publish(header, c);
            }
        }
    }

    fn publish_diagnostics(&mut self, now: ClockPair) {
        let array = outbound::diagnostics(outbound::DiagnosticsInput {
            arm: &self.cfg.arm.name,
            status: self.status,
            counters: &self.counters,
            previous: &self.reported,
            now,
        });
        self.ros.diagnostics.publish(array, &mut self.counters);
        self.reported = self.counters.clone();
        self.next_diagnostics_ns = now.monotonic_ns + self.cfg.limits.status_period_ns;
        // Connect to iceoryx2 peers that appeared (a restarted daemon) here, not per setpoint.
        self.controller.update_connections();
        if let Some(d) = &self.drive {
            d.update_connections();
        }
    }
}

impl Ros {
    /// The node and its topics; the joint-state subscription only when it is forwarded.
    fn open(cfg: &BridgeConfig, with_states: bool) -> anyhow::Result<Ros> {
        let context = Context::with_options(ContextOptions::new().domain_id(cfg.domain_id))
            .with_context(|| format!("creating the DDS participant on domain {}", cfg.domain_id))?;
        let node_name = NodeName::new(&cfg.namespace, &cfg.node_name)
            .map_err(|e| anyhow::anyhow!("node name {:?} in {:?}: {e}", cfg.node_name, cfg.namespace))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false).start_parameter_services(false))
            .context("creating the ROS 2 node")?;
        let (t, q) = (&cfg.topics, &cfg.qos);
        let n = &mut node;
        Ok(Ros {
            poses: subscribe(n, &t.pose_target, &q.pose_target, Input::PoseTarget)?,
            twists: t.twist.as_ref().map(|name| subscribe(n, name, &q.twist, Input::Twist)).transpose()?,
            jogs: t
                .joint_jog
                .as_ref()
                .map(|name| subscribe(n, name, &q.joint_jog, Input::JointJog))
                .transpose()?,
            states: match &t.joint_states {
                Some(name) if with_states => Some(subscribe(n, name, &q.joint_states, Input::JointStates)?),
                _ => None,
            },
            setpoints: advertise(n, &t.setpoints, &q.setpoints, Output::Setpoints)?,
            forward: t
                .forward_commands
                .as_ref()
                .map(|name| advertise(n, name, &q.forward_commands, Output::ForwardCommands))
                .transpose()?,
            answered: t
                .answered_pose
                .as_ref()
                .map(|name| advertise(n, name, &q.answered_pose, Output::AnsweredPose))
                .transpose()?,
            diagnostics: advertise(n, &t.diagnostics, &q.diagnostics, Output::Diagnostics)?,
            _node: node,
        })
    }
}

/// Opens both sides and runs until `stop` is set (SIGINT/SIGTERM) or `opts.until_ns`; returns
/// the counters.
pub fn run(cfg: &BridgeConfig, opts: &RunOptions, stop: &AtomicBool) -> anyhow::Result<Counters> {
    // The DDS participant starts its threads here, with the signals blocked: a Ctrl-C or `kill`
    // then reaches this thread (the stop flag), never rustdds's event loop, whose poll would
    // fail with EINTR and end it (a page of errors at every clean stop, before).
    let bridge = dujd_rt::with_signals_blocked(|| Bridge::open(cfg, opts))??;
    Ok(bridge.run(stop, opts.until_ns)?)
}

/// The counters as one line: `key=value` pairs.
pub fn summary(c: &Counters) -> String {
    c.entries().into_iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rustdds_threads_are_counted_by_name() {
        let before = rustdds_threads();
        let started = std::sync::Barrier::new(2);
        let done = std::sync::Barrier::new(2);
        std::thread::scope(|scope| {
            std::thread::Builder::new()
                .name("RustDDS Participant 0 event loop".into())
                .spawn_scoped(scope, || {
                    started.wait();
                    done.wait();
                })
                .unwrap();
            started.wait();
            assert_eq!(rustdds_threads(), before + 1);
            done.wait();
        });
        // A joined thread leaves /proc/self/task a moment after the join returns.
        let gone = (0..100).any(|_| {
            std::thread::sleep(std::time::Duration::from_millis(10));
            rustdds_threads() == before
        });
        assert!(gone, "an ended thread is still counted");
    }

    #[test]
    fn dds_type_names_are_the_ros2_ones() {
        use dujd_ros_msgs::{DiagnosticArray, Float64MultiArray, Header, JointState, PoseStamped};
        let name = |n: MessageTypeName| n.dds_msg_type();
        assert_eq!(name(dds_type_name::<PoseStamped>()), "geometry_msgs::msg::dds_::PoseStamped_");
        assert_eq!(name(dds_type_name::<JointState>()), "sensor_msgs::msg::dds_::JointState_");
        assert_eq!(name(dds_type_name::<Float64MultiArray>()), "std_msgs::msg::dds_::Float64MultiArray_");
        assert_eq!(name(dds_type_name::<DiagnosticArray>()), "diagnostic_msgs::msg::dds_::DiagnosticArray_");
        assert_eq!(name(dds_type_name::<Header>()), "std_msgs::msg::dds_::Header_");
    }

    #[test]
    fn the_answered_header_is_echoed_once_per_command_and_only_for_ours() {
        let mut sent = Sent::default();
        let header = |s: i32| dujd_ros_msgs::Header {
            stamp: dujd_ros_msgs::Time { sec: s, nanosec: 0 },
            frame_id: "base_link".into(),
        };
        sent.push(1, 100, header(1));
        sent.push(2, 200, header(2));
        let sp = |seq, stamp| JointSetpoint {
            command_seq: seq,
            command_stamp_ns: stamp,
            ..JointSetpoint::default()
        };
        assert_eq!(sent.newly_answered(&sp(0, 0)), None, "no command yet");
        assert_eq!(sent.newly_answered(&sp(1, 100)), Some(header(1)));
        assert_eq!(sent.newly_answered(&sp(1, 100)), None, "answered already");
        assert_eq!(
            sent.newly_answered(&sp(2, 999)),
            None,
            "a stamp we did not send: another bridge's command"
        );
        assert_eq!(sent.newly_answered(&sp(2, 200)), Some(header(2)));
    }
}
