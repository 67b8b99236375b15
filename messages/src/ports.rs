//! Typed iceoryx2 ports for every side of the protocol: [`DaemonPorts`] (command and joint-state
//! subscribers, setpoint and status publishers), [`ControllerPorts`] (command publisher,
//! setpoint and status subscribers) and [`DrivePorts`] (the robot driver's joint-state
//! publisher and setpoint subscriber). With these, a Rust controller or drive needs nothing but
//! this crate. [`MonitorPorts`] observes without publishing; [`RemotePorts`] is the daemon's
//! side of the remote copies a bridge carries to another host (below); [`RemoteWake`] notifies a
//! copy's wake event, and [`BridgeNode`] gives a bridge single ports on the copies.
//!
//! Six publish-subscribe services per daemon instance (names from [`ServiceNames`], QoS from
//! [`crate::qos`]):
//!
//! | service             | payload             | publishers                | QoS                |
//! |---------------------|---------------------|---------------------------|--------------------|
//! | `pose_command`      | [`PoseCommand`]     | 1 (the pose controller)   | [`Qos::COMMAND`]   |
//! | `joint_setpoint`    | [`JointSetpoint`]   | 1 (the daemon)            | [`Qos::SETPOINT`]  |
//! | `loop_status`       | [`LoopStatus`]      | 1 (the daemon)            | [`Qos::STATUS`]    |
//! | `joint_state`       | [`JointState`]      | 1 (the robot driver)      | [`Qos::STATE`]     |
//! | `twist_command`     | [`TwistCommand`]    | 1 (the teleop controller) | [`Qos::TWIST`]     |
//! | `joint_jog_command` | [`JointJogCommand`] | 1 (the jog controller)    | [`Qos::JOG`]       |
//!
//! A controller holds the publisher of one command kind ([`ControllerPorts::open`] poses,
//! [`ControllerPorts::open_kind`] any kind): a pose planner, a teleop device and a jog pendant
//! may run side by side, and the daemon follows one kind at a time.
//!
//! With `[remote]` enabled the daemon also opens four remote copies,
//! `{prefix}/{manipulator}/remote/{topic}` ([`ServiceNames::remote`], [`Qos::REMOTE`]: two
//! publishers, one dujd peer and the tunnel): it publishes copies of its setpoints, status and
//! the drive's joint state there and reads remote pose commands from there ([`RemotePorts`]).
//! A controller or monitor on another host opens them with [`PortConfig::remote`] set.
//!
//! Opening (`open`) allocates, logs (through `tracing`) and may fail with a descriptive
//! [`OpenError`]; it runs once at start-up. The per-tick methods (`latest_command`,
//! `drain_states`, `publish_setpoint`, `publish_status`, and the controller's and drive's) do
//! not lock, format or log, and fail with a fieldless `Copy` [`PortError`], so failing never
//! allocates either.
//!
//! # Allocation (measured by `messages/tests/ports_no_alloc.rs` with a counting allocator)
//!
//! - Receiving (`latest_command`, `drain_states`, `receive_setpoints`, `latest_status`): no
//!   allocation.
//! - Publishing: exactly one small heap block per call, freed again before the call returns.
//!   iceoryx2 0.10 creates an `Rc` for every loaned sample (`SampleMutUninit::new` →
//!   `ChunkMutSharedState::new`); no publish API avoids it (upstream issue
//!   eclipse-iceoryx/iceoryx2#101). The same-size block is freed and taken again every call, so
//!   glibc serves it from the thread cache: no lock, no system call, no new page. The daemon's
//!   loop thread serves it from a preallocated pool instead (`dujd_rt::alloc`).
//! - The first call that meets a new peer (a controller, drive or monitor that appeared) connects to
//!   it lazily: tens of allocations on that call. [`DaemonPorts::update_connections`] does it
//!   ahead, allocation-free when nothing changed; call it in a slot where a tick can afford it.
//!
//! # QoS and start-up order
//!
//! Any side may start first: every one calls `open_or_create` with the protocol's [`Qos`], and
//! nothing else can be asked for, so two peers built on these ports always agree. The side
//! that *creates* a service fixes its QoS; an opener's values are only minimum requirements. A
//! foreign peer (Python, `iox2`) that creates a service first with iceoryx2's defaults
//! (history 0, buffer 2, 2 publishers) therefore makes `open` fail with
//! [`OpenError::OpenService`] naming the unmet requirement, or, if only the publisher limit is
//! looser, with [`OpenError::IncompatibleQos`]: `max_publishers == 1` is checked exactly after
//! opening, because "one controller", "one daemon" and "one drive" rest on it.
//!
//! # Exclusivity
//!
//! Every service admits exactly one publisher. A second daemon on the same names fails to create
//! the setpoint publisher ([`OpenError::AlreadyRunning`]); a second controller fails to create
//! the command publisher ([`OpenError::CommandTopicBusy`]); a second drive fails to create the
//! joint-state publisher ([`OpenError::StateTopicBusy`]). Each error names the service and,
//! when iceoryx2 can tell, the process holding the slot. A crashed holder keeps its slot until
//! its stale resources are removed, which `open` does first (dead-node clean-up).
//!
//! # Signals
//!
//! Opening creates a node, services and ports and never waits on iceoryx2, so it leaves the
//! process's signal handlers alone (iceoryx2 installs its own only on the first `Node::wait` or
//! `WaitSet` run): a controller or drive that never polls iceoryx2 stays stoppable with Ctrl-C, and a
//! stop flag (`dujd_rt::install_stop_flag`) may be installed before or after `open`.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::{Listener, ListenerCreateError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::event::PortFactory as EventService;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubService;

use crate::qos::{Qos, WakeQos};
use crate::{
    CommandKind, JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, ServiceNames,
    TwistCommand,
};

/// Where and as whom to open the ports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortConfig {
    /// The service names.
    pub service_names: ServiceNames,
    /// iceoryx2's `global.prefix` (prefix of every file it creates in `/dev/shm` and `/tmp`):
    /// peers only see each other with the same prefix. `None` keeps the configured one
    /// (`iox2_` by default). Tests set a unique one for isolation.
    pub iceoryx_prefix: Option<String>,
    /// The iceoryx2 node name (shown by `iox2 node list`; need not be unique).
    pub node_name: String,
    /// Open the remote copies (`{prefix}/{manipulator}/remote/{topic}`, [`Qos::REMOTE`],
    /// [`ServiceNames::remote`]) instead of the four local services: what a controller or
    /// monitor on another host uses, whose domain a tunnel connects to the daemon's. The
    /// daemon opens its own side of them with [`RemotePorts`].
    pub remote: bool,
}

impl PortConfig {
    /// A configuration with iceoryx2's configured prefix, on the local services.
    pub fn new(service_names: ServiceNames, node_name: impl Into<String>) -> Self {
        Self { service_names, iceoryx_prefix: None, node_name: node_name.into(), remote: false }
    }
}

/// A per-tick port operation that failed. Fieldless and `Copy`: failing never allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PortError {
    /// `Subscriber::receive` failed (a publisher's connection could not be established).
    #[error("receiving a sample failed")]
    Receive,
    /// Loaning a sample from the publisher's data segment failed.
    #[error("loaning a sample to publish failed")]
    Loan,
    /// `send` failed (a subscriber's connection could not be established).
    #[error("sending a sample failed")]
    Send,
    /// The ports hold no publisher for this command kind (they were opened for another one).
    #[error("no publisher of this command kind was opened")]
    NoPublisher,
    /// Notifying a wake event failed (the sample itself was sent).
    #[error("notifying the wake event failed")]
    Notify,
}

/// Opening the ports failed. Start-up only: the variants carry the names involved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OpenError {
    /// The node name is not a valid iceoryx2 node name.
    #[error("invalid iceoryx2 node name {name:?}")]
    InvalidNodeName {
        /// The refused name.
        name: String,
    },
    /// The service name is not a valid iceoryx2 service name.
    #[error("invalid iceoryx2 service name {name:?}")]
    InvalidServiceName {
        /// The refused name.
        name: String,
    },
    /// The iceoryx2 prefix is not a valid file name (no '/', not empty, at most 255 bytes).
    #[error("invalid iceoryx2 prefix {prefix:?}: it must be a plain file name")]
    InvalidPrefix {
        /// The refused prefix.
        prefix: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("creating the iceoryx2 node {node:?} failed: {source}")]
    NodeCreate {
        /// The node name.
        node: String,
        /// iceoryx2's error.
        source: NodeCreationFailure,
    },
    /// A service could not be opened or created.
    #[error("opening or creating service {service:?} failed: {source}{}", open_hint(source))]
    OpenService {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The opened service was created (by another peer) with a QoS dujd cannot work with.
    #[error("service {service:?} was created with {setting} = {found}, dujd needs {required}; another program created it with other settings (dujd's QoS: messages::qos, the README's \"Messages\" section)")]
    IncompatibleQos {
        /// The service name.
        service: String,
        /// The QoS setting.
        setting: &'static str,
        /// What dujd needs.
        required: usize,
        /// What the service has.
        found: usize,
    },
    /// The services of the iceoryx2 domain could not be listed.
    #[error("listing the iceoryx2 services failed: {source:?}")]
    ListServices {
        /// iceoryx2's error.
        source: iceoryx2::service::ServiceListError,
    },
    /// Another daemon already publishes setpoints on these names.
    #[error("another dujd is already running on these names: service {service:?} already has its one publisher{}; stop it or use another prefix/manipulator", holder_text(*holder_pid))]
    AlreadyRunning {
        /// The setpoint service name.
        service: String,
        /// The process holding the publisher slot, if iceoryx2 can tell.
        holder_pid: Option<i32>,
    },
    /// Another controller already publishes commands of this kind on these names.
    #[error("another controller is already publishing on {service:?}{}; only one controller per command kind may command a daemon", holder_text(*holder_pid))]
    CommandTopicBusy {
        /// The command service name.
        service: String,
        /// The process holding the publisher slot, if iceoryx2 can tell.
        holder_pid: Option<i32>,
    },
    /// Another robot driver already publishes joint state on these names.
    #[error("another robot driver is already publishing joint state on {service:?}{}; only one drive may report a daemon's joints", holder_text(*holder_pid))]
    StateTopicBusy {
        /// The joint-state service name.
        service: String,
        /// The process holding the publisher slot, if iceoryx2 can tell.
        holder_pid: Option<i32>,
    },
    /// A publisher could not be created (other than the slot being taken).
    #[error("creating a publisher on {service:?} failed: {source}")]
    CreatePublisher {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("creating a subscriber on {service:?} failed: {source}")]
    CreateSubscriber {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        source: SubscriberCreateError,
    },
    /// A remote copy's wake event service could not be opened or created.
    #[error("opening or creating the event service {service:?} failed: {source}")]
    OpenEvent {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        source: EventOpenOrCreateError,
    },
    /// A notifier of a wake event could not be created.
    #[error("creating a notifier on {service:?} failed: {source}")]
    CreateNotifier {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        source: NotifierCreateError,
    },
    /// A listener of a wake event could not be created.
    #[error("creating a listener on {service:?} failed: {source}")]
    CreateListener {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        source: ListenerCreateError,
    },
}

// Start-up errors travel into `anyhow` in the binaries.
const _: fn() = || {
    fn send_sync<T: Send + Sync + 'static>() {}
    send_sync::<OpenError>();
};

fn open_hint(e: &PublishSubscribeOpenOrCreateError) -> &'static str {
    use PublishSubscribeOpenError as O;
    match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(o) => match o {
            O::IncompatibleTypes => " (the service carries another payload type: type name, size or alignment differ; is a peer built from another protocol version running?)",
            O::DoesNotSupportRequestedMinBufferSize
            | O::DoesNotSupportRequestedMinHistorySize
            | O::DoesNotSupportRequestedAmountOfPublishers
            | O::DoesNotSupportRequestedAmountOfSubscribers
            | O::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | O::DoesNotSupportRequestedAmountOfNodes => " (another program created the service with smaller QoS than dujd requests; a peer must create it with dujd's QoS: messages::qos, the README's \"Messages\" section)",
            O::IncompatibleOverflowBehavior => " (another program created the service without safe overflow)",
            _ => "",
        },
        _ => "",
    }
}

fn holder_text(pid: Option<i32>) -> String {
    pid.map(|p| format!(" (held by pid {p})")).unwrap_or_default()
}

type Svc = ipc::Service;

/// The node and the services of one daemon instance, opened (or created) with the protocol's
/// QoS: what every side shares before it creates its ports.
#[derive(Debug)]
struct Services {
    /// The names opened: `cfg.service_names`, or their remote copies.
    names: ServiceNames,
    /// Whether these are the remote copies ([`Qos::REMOTE`]).
    remote: bool,
    command: PubSubService<Svc, PoseCommand, ()>,
    setpoint: PubSubService<Svc, JointSetpoint, ()>,
    status: PubSubService<Svc, LoopStatus, ()>,
    state: PubSubService<Svc, JointState, ()>,
    /// The velocity commands: local only (`None` on the remote copies, which do not carry them).
    twist: Option<PubSubService<Svc, TwistCommand, ()>>,
    jog: Option<PubSubService<Svc, JointJogCommand, ()>>,
    /// The node: it registers this process with iceoryx2 for as long as the ports live, and
    /// opens the remote copies' wake events. Last, so that it outlives its services (fields
    /// drop in declaration order).
    node: Node<Svc>,
    dead_nodes: DeadNodes,
}

/// What the dead-node clean-up at start-up did: nonzero means a peer (a daemon, controller or
/// drive) had crashed and left stale resources.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeadNodes {
    /// Dead nodes whose stale resources were removed.
    pub removed: u64,
    /// Dead nodes whose resources could not be removed.
    pub failed: u64,
}

impl Services {
    /// Removes dead nodes' stale resources, creates the node and opens (or creates) the
    /// services. Opening a service touches no port: a second daemon, controller or drive fails
    /// later, at its publisher.
    fn open(cfg: &PortConfig) -> Result<Self, OpenError> {
        Self::open_as(cfg, cfg.remote)
    }

    /// [`open`](Self::open), the local services or (`remote`) their remote copies.
    fn open_as(cfg: &PortConfig, remote: bool) -> Result<Self, OpenError> {
        let (names, qos) = if remote {
            let names = cfg.service_names.remote().map_err(|_| OpenError::InvalidServiceName {
                name: format!("{}/{}/...", cfg.service_names.command, ServiceNames::REMOTE_SEGMENT),
            })?;
            (names, [Qos::REMOTE; 4])
        } else {
            (cfg.service_names.clone(), [Qos::COMMAND, Qos::SETPOINT, Qos::STATUS, Qos::STATE])
        };
        let (node, dead_nodes) = create_node(cfg)?;
        Ok(Self {
            command: open_topic(&node, &names.command, qos[0])?,
            setpoint: open_topic(&node, &names.setpoint, qos[1])?,
            status: open_topic(&node, &names.status, qos[2])?,
            state: open_topic(&node, &names.state, qos[3])?,
            twist: if remote { None } else { Some(open_topic(&node, &names.twist, Qos::TWIST)?) },
            jog: if remote { None } else { Some(open_topic(&node, &names.jog, Qos::JOG)?) },
            names,
            remote,
            node,
            dead_nodes,
        })
    }

    /// The QoS of one of the services opened: `local`, or [`Qos::REMOTE`] for the remote copies.
    fn qos(&self, local: Qos) -> Qos {
        if self.remote {
            Qos::REMOTE
        } else {
            local
        }
    }
}

/// The daemon side: command and joint-state subscribers, setpoint and status publishers.
///
/// Not `Send` (iceoryx2's `ipc::Service` ports hold `Rc`s): open it on the thread that runs the
/// loop.
#[derive(Debug)]
pub struct DaemonPorts {
    command_sub: Subscriber<Svc, PoseCommand, ()>,
    twist_sub: Subscriber<Svc, TwistCommand, ()>,
    jog_sub: Subscriber<Svc, JointJogCommand, ()>,
    state_sub: Subscriber<Svc, JointState, ()>,
    setpoint_pub: Publisher<Svc, JointSetpoint, ()>,
    status_pub: Publisher<Svc, LoopStatus, ()>,
    // After the ports: they drop first.
    services: Services,
}

impl DaemonPorts {
    /// Removes dead nodes' stale resources, creates the node, opens (or creates) the four
    /// services with the protocol's QoS and creates the ports. Start-up only: allocates and
    /// logs. A second daemon on the same names gets [`OpenError::AlreadyRunning`].
    pub fn open(cfg: &PortConfig) -> Result<Self, OpenError> {
        // Always the local services (`cfg.remote` is for peers on another host; the daemon's
        // side of the remote copies is [`RemotePorts`]).
        let services = Services::open_as(cfg, false)?;
        let names = &services.names;
        // The setpoint publisher first: a second daemon fails here, before any port exists.
        let setpoint_pub = create_publisher(&services.setpoint, &names.setpoint, already_running)?;
        let status_pub = create_publisher(&services.status, &names.status, already_running)?;
        let command_sub = create_subscriber(&services.command, &names.command, Qos::COMMAND)?;
        let twist_sub = create_subscriber(local(&services.twist)?, &names.twist, Qos::TWIST)?;
        let jog_sub = create_subscriber(local(&services.jog)?, &names.jog, Qos::JOG)?;
        let state_sub = create_subscriber(&services.state, &names.state, Qos::STATE)?;
        let ports = Self { command_sub, twist_sub, jog_sub, state_sub, setpoint_pub, status_pub, services };
        // Connect to whatever peers exist now, so the first ticks do not do it.
        ports.update_connections();
        Ok(ports)
    }

    /// What the dead-node clean-up in [`open`](Self::open) did.
    pub fn dead_nodes(&self) -> DeadNodes {
        self.services.dead_nodes
    }

    /// Drains every pending command and returns a copy of the newest (`None` if none arrived
    /// since the last call). Per tick: no allocation (once connected), no lock, no formatting.
    pub fn latest_command(&mut self) -> Result<Option<PoseCommand>, PortError> {
        drain_latest(&self.command_sub)
    }

    /// Drains every pending command, oldest first, into `each` (a copy each), and returns how
    /// many there were; per tick the same costs as [`latest_command`](Self::latest_command).
    /// The daemon takes every one of them as a point of the commanded path.
    pub fn drain_commands(&mut self, mut each: impl FnMut(PoseCommand)) -> Result<usize, PortError> {
        receive_all(&self.command_sub, |c| each(*c))
    }

    /// Drains every pending twist, oldest first, into `each`; the costs of
    /// [`drain_commands`](Self::drain_commands).
    pub fn drain_twists(&mut self, mut each: impl FnMut(TwistCommand)) -> Result<usize, PortError> {
        receive_all(&self.twist_sub, |c| each(*c))
    }

    /// Drains every pending joint jog, oldest first, into `each`; the costs of
    /// [`drain_commands`](Self::drain_commands).
    pub fn drain_jogs(&mut self, mut each: impl FnMut(JointJogCommand)) -> Result<usize, PortError> {
        receive_all(&self.jog_sub, |c| each(*c))
    }

    /// Drains every pending joint state, oldest first, into `each` (a copy each), and returns
    /// how many there were; per tick the same costs as [`latest_command`](Self::latest_command).
    /// The daemon judges every one of them: a valid state is never hidden by a bad one that
    /// arrived after it in the same tick.
    pub fn drain_states(&mut self, mut each: impl FnMut(JointState)) -> Result<usize, PortError> {
        receive_all(&self.state_sub, |s| each(*s))
    }

    /// Publishes one setpoint to every connected subscriber. Per tick: one transient heap
    /// block inside iceoryx2 (module docs, "Allocation"), no lock, no formatting.
    pub fn publish_setpoint(&mut self, setpoint: &JointSetpoint) -> Result<usize, PortError> {
        publish(&self.setpoint_pub, setpoint)
    }

    /// Publishes one loop status; the same costs as [`publish_setpoint`](Self::publish_setpoint).
    pub fn publish_status(&mut self, status: &LoopStatus) -> Result<usize, PortError> {
        publish(&self.status_pub, status)
    }

    /// Connects the ports to peers that appeared since the last call (iceoryx2 otherwise does
    /// it lazily inside the next `send`/`receive`, which allocates on the tick that sees a new
    /// peer). Allocation-free when nothing changed (it only checks whether the peer list
    /// changed); when a peer appeared it allocates, so call it where a tick can afford that
    /// (e.g. the status slot).
    pub fn update_connections(&self) {
        // A failed connection is retried by the next send/receive; nothing to do here.
        let _ = self.setpoint_pub.update_connections();
        let _ = self.status_pub.update_connections();
        let _ = self.command_sub.update_connections();
        let _ = self.twist_sub.update_connections();
        let _ = self.jog_sub.update_connections();
        let _ = self.state_sub.update_connections();
    }

    /// Controllers currently holding the command publisher slot (0 or 1).
    pub fn command_publishers(&self) -> usize {
        self.services.command.dynamic_config().number_of_publishers()
    }

    /// Controllers currently holding the twist and the jog publisher slots (0 or 1 each).
    pub fn velocity_publishers(&self) -> (usize, usize) {
        let twist = self.services.twist.as_ref().map_or(0, |s| s.dynamic_config().number_of_publishers());
        let jog = self.services.jog.as_ref().map_or(0, |s| s.dynamic_config().number_of_publishers());
        (twist, jog)
    }

    /// Drives currently holding the joint-state publisher slot (0 or 1).
    pub fn state_publishers(&self) -> usize {
        self.services.state.dynamic_config().number_of_publishers()
    }

    /// Subscribers currently connected to the setpoint service.
    pub fn setpoint_subscribers(&self) -> usize {
        self.services.setpoint.dynamic_config().number_of_subscribers()
    }
}

/// A controller's side: the publisher of its command kind, setpoint and status subscribers. Not
/// `Send`, like [`DaemonPorts`].
#[derive(Debug)]
pub struct ControllerPorts {
    command_pub: Option<Publisher<Svc, PoseCommand, ()>>,
    twist_pub: Option<Publisher<Svc, TwistCommand, ()>>,
    jog_pub: Option<Publisher<Svc, JointJogCommand, ()>>,
    setpoint_sub: Subscriber<Svc, JointSetpoint, ()>,
    status_sub: Subscriber<Svc, LoopStatus, ()>,
    /// On the remote copies: the command copy's wake event, notified after every command so a
    /// bridge sends it on at once ([`RemoteWake`]).
    command_wake: Option<(Notifier<Svc>, EventService<Svc>)>,
    // After the ports: they drop first.
    services: Services,
}

impl ControllerPorts {
    /// Removes dead nodes' stale resources, creates the node, opens (or creates) the four
    /// services with the protocol's QoS and creates the ports; works whether or not the daemon
    /// runs yet (a daemon that starts later opens the services this created). A second
    /// controller on the same names gets [`OpenError::CommandTopicBusy`]. A pose controller:
    /// [`open_kind`](Self::open_kind) with [`CommandKind::Pose`].
    pub fn open(cfg: &PortConfig) -> Result<Self, OpenError> {
        Self::open_kind(cfg, CommandKind::Pose)
    }

    /// [`open`](Self::open) for a controller of `kind`: it holds that kind's publisher only
    /// (`CommandKind::None`: none, an observer that may still read setpoints and status). A
    /// second controller of the same kind gets [`OpenError::CommandTopicBusy`]; one of another
    /// kind opens beside it. Twists and jogs are local: with [`PortConfig::remote`] only poses
    /// (or none) can be opened ([`OpenError::InvalidServiceName`] names the missing service).
    pub fn open_kind(cfg: &PortConfig, kind: CommandKind) -> Result<Self, OpenError> {
        Self::open_kinds(cfg, &[kind])
    }

    /// [`open_kind`](Self::open_kind) for a controller of several kinds (a bridge forwarding
    /// poses, twists and jogs): one publisher per kind in `kinds`, one setpoint and one status
    /// subscriber for all of them (the daemon sends each setpoint once to this controller, not
    /// once per kind). The daemon still follows one kind at a time (its switch rule).
    pub fn open_kinds(cfg: &PortConfig, kinds: &[CommandKind]) -> Result<Self, OpenError> {
        let services = Services::open(cfg)?;
        let names = &services.names;
        let (mut command_pub, mut twist_pub, mut jog_pub) = (None, None, None);
        for kind in kinds {
            match kind {
                CommandKind::None => {}
                CommandKind::Pose if command_pub.is_none() => {
                    command_pub =
                        Some(create_publisher(&services.command, &names.command, command_topic_busy)?)
                }
                CommandKind::Twist if twist_pub.is_none() => {
                    twist_pub =
                        Some(create_publisher(local(&services.twist)?, &names.twist, command_topic_busy)?)
                }
                CommandKind::Jog if jog_pub.is_none() => {
                    jog_pub = Some(create_publisher(local(&services.jog)?, &names.jog, command_topic_busy)?)
                }
                // A kind named twice: its one publisher.
                CommandKind::Pose | CommandKind::Twist | CommandKind::Jog => {}
            }
        }
        let setpoint_sub =
            create_subscriber(&services.setpoint, &names.setpoint, services.qos(Qos::SETPOINT))?;
        let status_sub = create_subscriber(&services.status, &names.status, services.qos(Qos::STATUS))?;
        let command_wake = if services.remote {
            let event = open_wake(&services.node, &names.command)?;
            Some((create_notifier(&event, &names.command)?, event))
        } else {
            None
        };
        let ports =
            Self { command_pub, twist_pub, jog_pub, setpoint_sub, status_sub, command_wake, services };
        ports.update_connections();
        Ok(ports)
    }

    /// Publishes one pose command (stamp it with
    /// [`monotonic_now_ns`](crate::clock::monotonic_now_ns)). One transient heap block inside
    /// iceoryx2, like every publish (module docs); [`PortError::NoPublisher`] if the ports were
    /// opened for another kind. On the remote copies it then notifies the command copy's wake
    /// event (a bridge's wake-up; one system call).
    pub fn publish_command(&mut self, command: &PoseCommand) -> Result<usize, PortError> {
        let reached = publish(self.command_pub.as_ref().ok_or(PortError::NoPublisher)?, command)?;
        if let Some((notifier, _)) = &self.command_wake {
            notifier.notify().map_err(|_| PortError::Notify)?;
        }
        Ok(reached)
    }

    /// Publishes one twist (as [`publish_command`](Self::publish_command); twists are local:
    /// no wake event).
    pub fn publish_twist(&mut self, twist: &TwistCommand) -> Result<usize, PortError> {
        publish(self.twist_pub.as_ref().ok_or(PortError::NoPublisher)?, twist)
    }

    /// Publishes one joint jog (as [`publish_twist`](Self::publish_twist)).
    pub fn publish_jog(&mut self, jog: &JointJogCommand) -> Result<usize, PortError> {
        publish(self.jog_pub.as_ref().ok_or(PortError::NoPublisher)?, jog)
    }

    /// Calls `f` on every pending setpoint, oldest first; returns how many there were. No
    /// allocation once connected.
    pub fn receive_setpoints(&mut self, f: impl FnMut(&JointSetpoint)) -> Result<usize, PortError> {
        receive_all(&self.setpoint_sub, f)
    }

    /// Drains pending status messages and returns the newest (`None` if none arrived).
    pub fn latest_status(&mut self) -> Result<Option<LoopStatus>, PortError> {
        drain_latest(&self.status_sub)
    }

    /// See [`DaemonPorts::update_connections`].
    pub fn update_connections(&self) {
        if let Some(p) = &self.command_pub {
            let _ = p.update_connections();
        }
        if let Some(p) = &self.twist_pub {
            let _ = p.update_connections();
        }
        if let Some(p) = &self.jog_pub {
            let _ = p.update_connections();
        }
        let _ = self.setpoint_sub.update_connections();
        let _ = self.status_sub.update_connections();
    }

    /// The pid of the process holding the setpoint publisher slot, i.e. the daemon answering
    /// (a dead daemon's until the next node removes its resources); `None` if there is none or
    /// iceoryx2 cannot tell. Reads shared memory and allocates nothing, but walks the
    /// publisher list: call it about once a second, not per setpoint.
    pub fn setpoint_publisher_pid(&self) -> Option<i32> {
        publisher_pid(&self.services.setpoint)
    }
}

/// The robot driver's side: joint-state publisher and setpoint subscriber. What a real drive's
/// bridge or a simulated drive needs: it executes the daemon's setpoints and reports the
/// measured joints. Not `Send`, like [`DaemonPorts`].
#[derive(Debug)]
pub struct DrivePorts {
    state_pub: Publisher<Svc, JointState, ()>,
    setpoint_sub: Subscriber<Svc, JointSetpoint, ()>,
    // After the ports: they drop first.
    services: Services,
}

impl DrivePorts {
    /// Removes dead nodes' stale resources, creates the node, opens (or creates) the four
    /// services with the protocol's QoS and creates the ports; works whether or not the daemon
    /// runs yet. A second drive on the same names gets [`OpenError::StateTopicBusy`].
    pub fn open(cfg: &PortConfig) -> Result<Self, OpenError> {
        // Always the local services: a drive never works through a tunnel.
        let services = Services::open_as(cfg, false)?;
        let names = &services.names;
        // The state publisher first: a second drive fails here, before any port exists.
        let state_pub = create_publisher(&services.state, &names.state, state_topic_busy)?;
        let setpoint_sub = create_subscriber(&services.setpoint, &names.setpoint, Qos::SETPOINT)?;
        let ports = Self { state_pub, setpoint_sub, services };
        ports.update_connections();
        Ok(ports)
    }

    /// Publishes one measured joint state (stamp it with the time of the measurement, on
    /// [`monotonic_now_ns`](crate::clock::monotonic_now_ns)'s clock). One transient heap block
    /// inside iceoryx2, like every publish (module docs).
    pub fn publish_state(&mut self, state: &JointState) -> Result<usize, PortError> {
        publish(&self.state_pub, state)
    }

    /// Calls `f` on every pending setpoint, oldest first; returns how many there were. No
    /// allocation once connected. The buffer holds [`Qos::SETPOINT`]'s
    /// `subscriber_max_buffer_size` setpoints; a drive that polls less often loses the oldest.
    pub fn receive_setpoints(&mut self, f: impl FnMut(&JointSetpoint)) -> Result<usize, PortError> {
        receive_all(&self.setpoint_sub, f)
    }

    /// See [`DaemonPorts::update_connections`].
    pub fn update_connections(&self) {
        let _ = self.state_pub.update_connections();
        let _ = self.setpoint_sub.update_connections();
    }

    /// See [`ControllerPorts::setpoint_publisher_pid`].
    pub fn setpoint_publisher_pid(&self) -> Option<i32> {
        publisher_pid(&self.services.setpoint)
    }
}

/// The daemon's side of the remote copies (`{prefix}/{manipulator}/remote/{topic}`,
/// [`Qos::REMOTE`]): publishers of the setpoint, status and joint-state copies, and the
/// subscriber of remote pose commands. The services a tunnel may bridge to another host; the
/// daemon opens them only when its config enables `[remote]`. Each admits two publishers: the
/// daemon (or, for commands, the controller on the other host) and the tunnel. The per-tick
/// calls cost what [`DaemonPorts`]' do. Not `Send`, like [`DaemonPorts`].
#[derive(Debug)]
pub struct RemotePorts {
    command_sub: Subscriber<Svc, PoseCommand, ()>,
    setpoint_pub: Publisher<Svc, JointSetpoint, ()>,
    status_pub: Publisher<Svc, LoopStatus, ()>,
    state_pub: Publisher<Svc, JointState, ()>,
    // After the ports: they drop first.
    services: Services,
}

impl RemotePorts {
    /// Opens (or creates) the remote copies of `cfg.service_names` (whatever `cfg.remote`
    /// says) on a node of its own and creates the daemon's ports. Start-up only. Both
    /// publisher slots of a copy already taken (another daemon, or a process squatting on
    /// it) is [`OpenError::AlreadyRunning`] naming that copy.
    pub fn open(cfg: &PortConfig) -> Result<Self, OpenError> {
        let services = Services::open_as(cfg, true)?;
        let names = &services.names;
        let setpoint_pub = create_publisher(&services.setpoint, &names.setpoint, already_running)?;
        let status_pub = create_publisher(&services.status, &names.status, already_running)?;
        let state_pub = create_publisher(&services.state, &names.state, already_running)?;
        let command_sub = create_subscriber(&services.command, &names.command, Qos::REMOTE)?;
        let ports = Self { command_sub, setpoint_pub, status_pub, state_pub, services };
        ports.update_connections();
        Ok(ports)
    }

    /// The remote copies' names.
    pub fn names(&self) -> &ServiceNames {
        &self.services.names
    }

    /// Drains every pending remote command, oldest first, into `each`, like
    /// [`DaemonPorts::drain_commands`]: each is a point of the commanded path, as a local
    /// controller's are (taking only the newest made the path a chord of a remote controller's
    /// whenever the link delivered two or more in one tick).
    pub fn drain_commands(&mut self, mut each: impl FnMut(PoseCommand)) -> Result<usize, PortError> {
        receive_all(&self.command_sub, |c| each(*c))
    }

    /// Publishes a copy of a setpoint, like [`DaemonPorts::publish_setpoint`].
    pub fn publish_setpoint(&mut self, setpoint: &JointSetpoint) -> Result<usize, PortError> {
        publish(&self.setpoint_pub, setpoint)
    }

    /// Publishes a copy of a loop status.
    pub fn publish_status(&mut self, status: &LoopStatus) -> Result<usize, PortError> {
        publish(&self.status_pub, status)
    }

    /// Publishes a copy of the joint state the drive reported.
    pub fn publish_state(&mut self, state: &JointState) -> Result<usize, PortError> {
        publish(&self.state_pub, state)
    }

    /// See [`DaemonPorts::update_connections`].
    pub fn update_connections(&self) {
        let _ = self.setpoint_pub.update_connections();
        let _ = self.status_pub.update_connections();
        let _ = self.state_pub.update_connections();
        let _ = self.command_sub.update_connections();
    }

    /// Publishers on the remote command copy (0, 1 or 2: the tunnel, a local process).
    pub fn command_publishers(&self) -> usize {
        self.services.command.dynamic_config().number_of_publishers()
    }

    /// Subscribers connected to the remote setpoint copy (a tunnel holds one).
    pub fn setpoint_subscribers(&self) -> usize {
        self.services.setpoint.dynamic_config().number_of_subscribers()
    }
}

/// A read-only observer: setpoint and status subscribers, no publisher, so a monitor never
/// takes a controller's slot. On the local services, or with [`PortConfig::remote`] on the
/// remote copies from another host. Not `Send`, like [`DaemonPorts`].
#[derive(Debug)]
pub struct MonitorPorts {
    setpoint_sub: Subscriber<Svc, JointSetpoint, ()>,
    status_sub: Subscriber<Svc, LoopStatus, ()>,
    // After the ports: they drop first.
    services: Services,
}

impl MonitorPorts {
    /// Opens (or creates) the services (local or remote, per `cfg.remote`) and the two
    /// subscribers.
    pub fn open(cfg: &PortConfig) -> Result<Self, OpenError> {
        let services = Services::open(cfg)?;
        let names = &services.names;
        let setpoint_sub =
            create_subscriber(&services.setpoint, &names.setpoint, services.qos(Qos::SETPOINT))?;
        let status_sub = create_subscriber(&services.status, &names.status, services.qos(Qos::STATUS))?;
        let ports = Self { setpoint_sub, status_sub, services };
        let _ = ports.setpoint_sub.update_connections();
        let _ = ports.status_sub.update_connections();
        Ok(ports)
    }

    /// The names observed.
    pub fn names(&self) -> &ServiceNames {
        &self.services.names
    }

    /// Calls `f` on every pending setpoint, oldest first; returns how many there were.
    pub fn receive_setpoints(&mut self, f: impl FnMut(&JointSetpoint)) -> Result<usize, PortError> {
        receive_all(&self.setpoint_sub, f)
    }

    /// Drains pending status messages and returns the newest (`None` if none arrived).
    pub fn latest_status(&mut self) -> Result<Option<LoopStatus>, PortError> {
        drain_latest(&self.status_sub)
    }

    /// See [`ControllerPorts::setpoint_publisher_pid`] (through a tunnel: the tunnel's pid).
    pub fn setpoint_publisher_pid(&self) -> Option<i32> {
        publisher_pid(&self.services.setpoint)
    }
}

/// The wake of a remote copy: a notifier on the event service named like the copy
/// (`{prefix}/{manipulator}/remote/{topic}`, [`WakeQos::REMOTE`]), on a node of its own.
/// iceoryx2's publish-subscribe wakes nobody, so a bridge would have to poll the copies; with
/// this it sleeps until they are published. The daemon notifies `remote/joint_setpoint` once
/// per tick that published copies (from a helper thread, never from the loop: the notify is a
/// system call); a remote controller's [`ControllerPorts`] notify `remote/pose_command` after
/// every command. `Send` is not needed: open it on the thread that notifies.
#[derive(Debug)]
pub struct RemoteWake {
    notifier: Notifier<Svc>,
    // After the port: it drops first; the node last.
    _event: EventService<Svc>,
    _node: Node<Svc>,
}

impl RemoteWake {
    /// Opens (or creates) the event service `service` (a remote copy's name) on a node of its
    /// own (`cfg.node_name`, `cfg.iceoryx_prefix`) and creates its notifier. Start-up only.
    pub fn open(cfg: &PortConfig, service: &str) -> Result<Self, OpenError> {
        let (node, _) = create_node(cfg)?;
        let event = open_wake(&node, service)?;
        let notifier = create_notifier(&event, service)?;
        Ok(Self { notifier, _event: event, _node: node })
    }

    /// Wakes every listener of the event (none listening is not an error).
    pub fn notify(&self) -> Result<(), PortError> {
        self.notifier.notify().map(drop).map_err(|_| PortError::Notify)
    }
}

/// A bridge's side of the remote copies in one iceoryx2 domain: a node on which it opens, one
/// by one, the publishers and subscribers of the copies it carries and the listeners of their
/// wake events, each with the protocol's QoS ([`Qos::REMOTE`], [`WakeQos::REMOTE`]). It opens
/// nothing but the names it is given; `dujd-bridge` gives it only remote copies
/// ([`ServiceNames::remote`]). Not `Send`, like the other ports.
#[derive(Debug)]
pub struct BridgeNode {
    node: Node<Svc>,
}

impl BridgeNode {
    /// Removes dead nodes' stale resources and creates the node (`cfg.node_name`,
    /// `cfg.iceoryx_prefix`). Start-up only.
    pub fn open(cfg: &PortConfig) -> Result<Self, OpenError> {
        Ok(Self { node: create_node(cfg)?.0 })
    }

    /// A publisher on the remote copy `service` (one of its two publisher slots); a taken
    /// slot is [`OpenError::AlreadyRunning`] naming it.
    pub fn publisher<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        service: &str,
    ) -> Result<CopyPublisher<T>, OpenError> {
        let topic = open_topic::<T>(&self.node, service, Qos::REMOTE)?;
        let publisher = create_publisher(&topic, service, already_running)?;
        let _ = publisher.update_connections();
        Ok(CopyPublisher { publisher, _topic: topic })
    }

    /// A subscriber on the remote copy `service`, buffering [`Qos::REMOTE`]'s depth.
    pub fn subscriber<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        service: &str,
    ) -> Result<CopySubscriber<T>, OpenError> {
        let topic = open_topic::<T>(&self.node, service, Qos::REMOTE)?;
        let subscriber = create_subscriber(&topic, service, Qos::REMOTE)?;
        let _ = subscriber.update_connections();
        Ok(CopySubscriber { subscriber, _topic: topic })
    }

    /// A listener on the wake event of the remote copy `service`, to attach to a `WaitSet`.
    /// The event service is returned too: keep it as long as the listener.
    pub fn listener(&self, service: &str) -> Result<(Listener<Svc>, EventService<Svc>), OpenError> {
        let event = open_wake(&self.node, service)?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|source| OpenError::CreateListener { service: service.to_owned(), source })?;
        Ok((listener, event))
    }
}

/// A bridge's publisher on one remote copy ([`BridgeNode::publisher`]).
#[derive(Debug)]
pub struct CopyPublisher<T: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Publisher<Svc, T, ()>,
    _topic: PubSubService<Svc, T, ()>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> CopyPublisher<T> {
    /// Publishes a copy of `value` to every connected subscriber.
    pub fn publish(&self, value: &T) -> Result<usize, PortError> {
        publish(&self.publisher, value)
    }
}

/// A bridge's subscriber on one remote copy ([`BridgeNode::subscriber`]).
#[derive(Debug)]
pub struct CopySubscriber<T: Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<Svc, T, ()>,
    _topic: PubSubService<Svc, T, ()>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> CopySubscriber<T> {
    /// Calls `f` on every pending sample, oldest first; returns how many there were.
    pub fn receive_all(&self, f: impl FnMut(&T)) -> Result<usize, PortError> {
        receive_all(&self.subscriber, f)
    }
}

/// `name` as an iceoryx2 service name; one it refuses is [`OpenError::InvalidServiceName`].
fn service_name(name: &str) -> Result<ServiceName, OpenError> {
    ServiceName::new(name).map_err(|_| OpenError::InvalidServiceName { name: name.to_owned() })
}

/// Opens or creates the wake event service `name` with [`WakeQos::REMOTE`].
fn open_wake(node: &Node<Svc>, name: &str) -> Result<EventService<Svc>, OpenError> {
    let service_name = service_name(name)?;
    let q = WakeQos::REMOTE;
    node.service_builder(&service_name)
        .event()
        .max_notifiers(q.max_notifiers)
        .max_listeners(q.max_listeners)
        .max_nodes(q.max_nodes)
        .open_or_create()
        .map_err(|source| OpenError::OpenEvent { service: name.to_owned(), source })
}

fn create_notifier(event: &EventService<Svc>, name: &str) -> Result<Notifier<Svc>, OpenError> {
    event
        .notifier_builder()
        .create()
        .map_err(|source| OpenError::CreateNotifier { service: name.to_owned(), source })
}

/// The manipulator names that have a daemon's status service under `service_prefix` in this
/// iceoryx2 domain (`iceoryx_prefix`, or the configured one): every `{service_prefix}/NAME/loop_status`,
/// or with `remote` every `{service_prefix}/NAME/remote/loop_status` (the copies a tunnel brings
/// from the arms' host), sorted. What a supervisor watches without being told the names; the
/// same list as `iox2 service list`, filtered. A service outlives its daemon while a peer still
/// holds it, so a name listed may belong to an arm whose daemon has stopped.
pub fn list_arms(
    iceoryx_prefix: Option<&str>,
    service_prefix: &str,
    remote: bool,
) -> Result<Vec<String>, OpenError> {
    let config = iceoryx_config_with_prefix(iceoryx_prefix)?;
    let suffix = if remote {
        format!("/{}/{}", ServiceNames::REMOTE_SEGMENT, ServiceNames::STATUS_TOPIC)
    } else {
        format!("/{}", ServiceNames::STATUS_TOPIC)
    };
    let head = format!("{service_prefix}/");
    let mut arms = Vec::new();
    <Svc as iceoryx2::service::Service>::list(&config, |service| {
        let name = service.static_details.name().as_str();
        if let Some(arm) = name.strip_prefix(&head).and_then(|rest| rest.strip_suffix(&suffix)) {
            // One segment: `a/b/loop_status` under the prefix is not an arm named `a/b`.
            if !arm.is_empty() && !arm.contains('/') {
                arms.push(arm.to_owned());
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|source| OpenError::ListServices { source })?;
    arms.sort();
    arms.dedup();
    Ok(arms)
}

/// The iceoryx2 configuration for `cfg`: the global one (config file lookup), with the prefix
/// replaced when one is given.
fn iceoryx_config(cfg: &PortConfig) -> Result<Config, OpenError> {
    iceoryx_config_with_prefix(cfg.iceoryx_prefix.as_deref())
}

fn iceoryx_config_with_prefix(iceoryx_prefix: Option<&str>) -> Result<Config, OpenError> {
    let mut config = Config::global_config().clone();
    if let Some(prefix) = iceoryx_prefix {
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|_| OpenError::InvalidPrefix { prefix: prefix.to_owned() })?;
    }
    Ok(config)
}

fn create_node(cfg: &PortConfig) -> Result<(Node<Svc>, DeadNodes), OpenError> {
    let config = iceoryx_config(cfg)?;
    let dead = remove_dead_nodes(&config);
    let name = NodeName::new(&cfg.node_name)
        .map_err(|_| OpenError::InvalidNodeName { name: cfg.node_name.clone() })?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&config)
        .create::<Svc>()
        .map_err(|source| OpenError::NodeCreate { node: cfg.node_name.clone(), source })?;
    Ok((node, dead))
}

/// How long the start-up clean-up waits for a peer that is removing the same dead node (a
/// controller reconnecting after the crash runs the same clean-up at the same moment).
const PEER_CLEANUP_WAIT: Duration = Duration::from_millis(500);

/// Removes the stale resources of nodes whose process died (so a crashed daemon's or
/// controller's publisher slot is free again). A node a peer is removing at the same moment is
/// waited for (up to [`PEER_CLEANUP_WAIT`]) and counts as removed: its resources are gone either
/// way. Failures are logged, not fatal: node creation retries the same clean-up.
fn remove_dead_nodes(config: &Config) -> DeadNodes {
    let mut removed = 0u64;
    let mut failed = 0u64;
    let listed = Node::<Svc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            match view.blocking_remove_stale_resources(PEER_CLEANUP_WAIT) {
                Ok(()) => removed += 1,
                Err(e) => {
                    failed += 1;
                    tracing::warn!(error = ?e, "could not remove a dead iceoryx2 node's resources");
                }
            }
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        let e: NodeListFailure = e;
        tracing::warn!(error = ?e, "could not list iceoryx2 nodes to remove dead ones");
    }
    if removed > 0 || failed > 0 {
        tracing::warn!(
            removed,
            failed,
            "removed stale resources of dead iceoryx2 nodes (a peer crashed earlier)"
        );
    }
    DeadNodes { removed, failed }
}

/// Opens or creates a service with `qos`, every value set (none left to iceoryx2's configured
/// defaults), and checks the one value iceoryx2 only checks as a minimum but dujd needs exactly.
fn open_topic<T: Debug + ZeroCopySend>(
    node: &Node<Svc>,
    name: &str,
    qos: Qos,
) -> Result<PubSubService<Svc, T, ()>, OpenError> {
    let service_name = service_name(name)?;
    let service = node
        .service_builder(&service_name)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(qos.max_nodes)
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(qos.subscriber_max_borrowed_samples)
        .enable_safe_overflow(qos.enable_safe_overflow)
        .open_or_create()
        .map_err(|source| OpenError::OpenService { service: name.to_owned(), source })?;
    let found = service.static_config().max_publishers();
    if found != qos.max_publishers {
        return Err(OpenError::IncompatibleQos {
            service: name.to_owned(),
            setting: "max_publishers",
            required: qos.max_publishers,
            found,
        });
    }
    Ok(service)
}

/// A service the local services have and the remote copies do not (twist, jog).
fn local<T: Debug + ZeroCopySend>(
    service: &Option<PubSubService<Svc, T, ()>>,
) -> Result<&PubSubService<Svc, T, ()>, OpenError> {
    service.as_ref().ok_or_else(|| OpenError::InvalidServiceName {
        name: "twist_command/joint_jog_command on the remote copies (velocity commands are local only)"
            .into(),
    })
}

/// The error for a taken setpoint or status publisher slot: another daemon runs.
fn already_running(service: String, holder_pid: Option<i32>) -> OpenError {
    OpenError::AlreadyRunning { service, holder_pid }
}

/// The error for a taken command publisher slot: another controller runs.
fn command_topic_busy(service: String, holder_pid: Option<i32>) -> OpenError {
    OpenError::CommandTopicBusy { service, holder_pid }
}

/// The error for a taken joint-state publisher slot: another drive runs.
fn state_topic_busy(service: String, holder_pid: Option<i32>) -> OpenError {
    OpenError::StateTopicBusy { service, holder_pid }
}

/// Creates the one publisher of a service; a taken slot becomes `busy(service, holder pid)`.
fn create_publisher<T: Debug + ZeroCopySend>(
    service: &PubSubService<Svc, T, ()>,
    name: &str,
    busy: fn(String, Option<i32>) -> OpenError,
) -> Result<Publisher<Svc, T, ()>, OpenError> {
    service.publisher_builder().create().map_err(|source| match source {
        PublisherCreateError::ExceedsMaxSupportedPublishers => busy(name.to_owned(), publisher_pid(service)),
        source => OpenError::CreatePublisher { service: name.to_owned(), source },
    })
}

fn create_subscriber<T: Debug + ZeroCopySend>(
    service: &PubSubService<Svc, T, ()>,
    name: &str,
    qos: Qos,
) -> Result<Subscriber<Svc, T, ()>, OpenError> {
    service
        .subscriber_builder()
        .buffer_size(qos.subscriber_max_buffer_size)
        .create()
        .map_err(|source| OpenError::CreateSubscriber { service: name.to_owned(), source })
}

/// The pid of the process holding a service's (first) publisher slot.
fn publisher_pid<T: Debug + ZeroCopySend>(service: &PubSubService<Svc, T, ()>) -> Option<i32> {
    let mut pid = None;
    service.dynamic_config().list_publishers(|details| {
        pid = details.node_id.pid::<Svc>().ok().map(|p| p.value());
        CallbackProgression::Stop
    });
    pid
}

/// Receives every pending sample ([`receive_all`]) and returns a copy of the newest.
fn drain_latest<T: Debug + ZeroCopySend + Copy + 'static>(
    sub: &Subscriber<Svc, T, ()>,
) -> Result<Option<T>, PortError> {
    let mut latest = None;
    receive_all(sub, |sample| latest = Some(*sample))?;
    Ok(latest)
}

/// Calls `f` on every pending sample, oldest first, and returns how many there were. Samples
/// are dropped (given back) one by one, so at most one is borrowed at a time.
fn receive_all<T: Debug + ZeroCopySend>(
    sub: &Subscriber<Svc, T, ()>,
    mut f: impl FnMut(&T),
) -> Result<usize, PortError> {
    let mut n = 0;
    while let Some(sample) = sub.receive().map_err(|_| PortError::Receive)? {
        f(sample.payload());
        n += 1;
    }
    Ok(n)
}

/// Publishes a copy of `value`; returns how many subscribers it reached. 0: nobody is
/// listening now; a subscriber that connects later gets only the newest one, from the
/// service's history ([`Qos`]: every topic keeps one but twists and jogs).
fn publish<T: Debug + ZeroCopySend + Copy + 'static>(
    publisher: &Publisher<Svc, T, ()>,
    value: &T,
) -> Result<usize, PortError> {
    let sample = publisher.loan_uninit().map_err(|_| PortError::Loan)?;
    sample.write_payload(*value).send().map_err(|_| PortError::Send)
}
