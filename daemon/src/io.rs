//! The daemon's iceoryx2 ports ([`DaemonPorts`]) and a controller's ([`ClientPorts`]).
//!
//! Three publish-subscribe services per daemon instance (names from [`ServiceNames`]):
//!
//! | service          | payload           | publishers         | QoS              |
//! |------------------|-------------------|--------------------|------------------|
//! | `pose_command`   | [`PoseCommand`]   | 1 (the controller) | [`COMMAND_QOS`]  |
//! | `joint_setpoint` | [`JointSetpoint`] | 1 (the daemon)     | [`SETPOINT_QOS`] |
//! | `loop_status`    | [`LoopStatus`]    | 1 (the daemon)     | [`STATUS_QOS`]   |
//!
//! Opening (`open`) allocates, logs and may fail with a descriptive [`IoError`]; it runs once at
//! start-up. The per-tick methods (`latest_command`, `publish_setpoint`, `publish_status`, and
//! the client's) do not lock, format or log, and fail with a fieldless [`PortError`] (wrapped in
//! [`IoError::Port`]).
//!
//! # Allocation (measured by `daemon/tests/io_no_alloc.rs` with a counting allocator)
//!
//! - Receiving (`latest_command`, `receive_setpoints`, `latest_status`): no allocation.
//! - Publishing: exactly one small heap block per call, freed again before the call returns.
//!   iceoryx2 0.10 creates an `Rc` for every loaned sample (`SampleMutUninit::new` →
//!   `ChunkMutSharedState::new`); no publish API avoids it (upstream issue
//!   eclipse-iceoryx/iceoryx2#101). The same-size block is freed and taken again every call, so
//!   glibc serves it from the thread cache: no lock, no system call, no new page.
//! - The first call that meets a new peer (a controller or monitor that appeared) connects to
//!   it lazily: tens of allocations on that tick. [`DaemonPorts::update_connections`] does it
//!   ahead, allocation-free when nothing changed; call it in a slot where a tick can afford it.
//!
//! # QoS and start-up order
//!
//! Either side may start first: both call `open_or_create` with the same [`TopicQos`]. The side
//! that *creates* a service fixes its QoS; an opener's values are only minimum requirements
//! (iceoryx2 checks `existing >= requested` for publishers, subscribers, buffer and history, and
//! equality for safe overflow). A foreign peer (Python, `iox2`) that creates a service first
//! with iceoryx2's defaults (history 0, buffer 2, 2 publishers) therefore makes our `open` fail
//! with [`IoError::OpenService`] naming the unmet requirement, or, if only the publisher limit
//! is looser, with [`IoError::IncompatibleQos`]: `max_publishers == 1` is checked exactly after
//! opening, because "one controller" and "one daemon" rest on it.
//!
//! # Exclusivity
//!
//! Every service admits exactly one publisher. A second daemon on the same names fails to create
//! the setpoint publisher ([`IoError::AlreadyRunning`]); a second controller fails to create the
//! command publisher ([`IoError::CommandTopicBusy`]). Both errors name the service and, when
//! iceoryx2 can tell, the process holding the slot. A crashed holder keeps its slot until its
//! stale resources are removed, which `open` does first (dead-node clean-up).
//!
//! # Signals
//!
//! iceoryx2 installs its own `SIGINT`/`SIGTERM` handlers, without chaining, the first time a
//! `Node::wait` or `WaitSet` runs (see [`crate::rt::signal`]). [`DaemonPorts::open`] makes that
//! happen inside `open` and then restores the daemon's stop handler (chained to iceoryx2's) if
//! it was installed before, so `rt::install_stop_flag` works whether it is called before or
//! after `open`, and nothing later replaces it. [`ClientPorts::open`] leaves signals alone: a
//! controller that never polls iceoryx2 stays stoppable with Ctrl-C.

use core::fmt::Debug;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubService;
use messages::{JointSetpoint, LoopStatus, PoseCommand, ServiceNames};

use crate::rt::{restore_stop_handlers, RtError};

/// Where and as whom to open the ports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IoConfig {
    /// The three service names.
    pub service_names: ServiceNames,
    /// iceoryx2's `global.prefix` (prefix of every file it creates in `/dev/shm` and `/tmp`):
    /// peers only see each other with the same prefix. `None` keeps the configured one
    /// (`iox2_` by default). Tests set a unique one for isolation.
    pub iceoryx_prefix: Option<String>,
    /// The iceoryx2 node name (shown by `iox2 node list`; need not be unique).
    pub node_name: String,
}

impl IoConfig {
    /// A configuration with iceoryx2's configured prefix.
    pub fn new(service_names: ServiceNames, node_name: impl Into<String>) -> Self {
        Self { service_names, iceoryx_prefix: None, node_name: node_name.into() }
    }
}

/// The publish-subscribe QoS of one service, requested identically by every dujd peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    /// Publishers the service admits (1 for every dujd service: exclusivity rests on it).
    pub max_publishers: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
    /// Samples a late subscriber receives on connecting.
    pub history_size: usize,
    /// The largest subscriber buffer the service admits; our subscribers use exactly this.
    pub subscriber_max_buffer_size: usize,
    /// A full subscriber buffer drops its oldest sample (never blocks the publisher).
    pub enable_safe_overflow: bool,
}

/// `pose_command`: one controller; the daemon plus a few monitors subscribe; the daemon drains
/// every tick and keeps the newest, so a small buffer suffices (overflow drops the oldest).
pub const COMMAND_QOS: TopicQos = TopicQos {
    max_publishers: 1,
    max_subscribers: 4,
    history_size: 1,
    subscriber_max_buffer_size: 4,
    enable_safe_overflow: true,
};

/// `joint_setpoint`: the daemon publishes every tick; up to 8 subscribers, each able to fall
/// 16 ticks behind before losing setpoints.
pub const SETPOINT_QOS: TopicQos = TopicQos {
    max_publishers: 1,
    max_subscribers: 8,
    history_size: 1,
    subscriber_max_buffer_size: 16,
    enable_safe_overflow: true,
};

/// `loop_status`: about 10 Hz; readers want the latest.
pub const STATUS_QOS: TopicQos = TopicQos {
    max_publishers: 1,
    max_subscribers: 8,
    history_size: 1,
    subscriber_max_buffer_size: 4,
    enable_safe_overflow: true,
};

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
}

/// Opening the ports failed, or a per-tick operation did ([`IoError::Port`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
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
    #[error("service {service:?} was created with {setting} = {found}, dujd needs {required}; another program created it with other settings")]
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
    /// Another daemon already publishes setpoints on these names.
    #[error("another dujd is already running on these names: service {service:?} already has its one publisher{}; stop it or use another prefix/manipulator", holder_text(*holder_pid))]
    AlreadyRunning {
        /// The setpoint service name.
        service: String,
        /// The process holding the publisher slot, if iceoryx2 can tell.
        holder_pid: Option<i32>,
    },
    /// Another controller already publishes commands on these names.
    #[error("another controller is already publishing on {service:?}{}; only one controller may command a daemon", holder_text(*holder_pid))]
    CommandTopicBusy {
        /// The command service name.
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
    /// Restoring the daemon's stop handler after iceoryx2 installed its own failed.
    #[error("restoring the stop-signal handler after opening the iceoryx2 ports failed: {0}")]
    StopHandler(#[source] RtError),
    /// A per-tick operation failed.
    #[error(transparent)]
    Port(#[from] PortError),
}

// Start-up errors travel into `anyhow` in the binary.
const _: fn() = || {
    fn send_sync<T: Send + Sync + 'static>() {}
    send_sync::<IoError>();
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
            | O::DoesNotSupportRequestedAmountOfNodes => " (another program created the service with smaller QoS than dujd requests; create it with dujd's TopicQos)",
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

/// The daemon side: command subscriber, setpoint and status publishers.
///
/// Not `Send` (iceoryx2's `ipc::Service` ports hold `Rc`s): open it on the thread that runs the
/// loop.
#[derive(Debug)]
pub struct DaemonPorts {
    command_sub: Subscriber<Svc, PoseCommand, ()>,
    setpoint_pub: Publisher<Svc, JointSetpoint, ()>,
    status_pub: Publisher<Svc, LoopStatus, ()>,
    command_service: PubSubService<Svc, PoseCommand, ()>,
    setpoint_service: PubSubService<Svc, JointSetpoint, ()>,
    _status_service: PubSubService<Svc, LoopStatus, ()>,
    node: Node<Svc>,
    dead_nodes: DeadNodes,
}

/// What the dead-node clean-up at start-up did: nonzero means a peer (a daemon or controller)
/// had crashed and left stale resources.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeadNodes {
    /// Dead nodes whose stale resources were removed.
    pub removed: u64,
    /// Dead nodes whose resources could not be removed.
    pub failed: u64,
}

impl DaemonPorts {
    /// Removes dead nodes' stale resources, creates the node, opens (or creates) the three
    /// services and creates the ports. Start-up only: allocates and logs.
    ///
    /// Also settles signal handling (module docs, "Signals"): iceoryx2's handlers are installed
    /// here, and the daemon's stop handler, if already installed, is restored on top of them.
    pub fn open(cfg: &IoConfig) -> Result<Self, IoError> {
        let (node, dead_nodes) = create_node(cfg)?;
        settle_signal_handlers(&node)?;
        let names = &cfg.service_names;

        // The setpoint publisher first: a second daemon fails here, before touching anything.
        let setpoint_service = open_topic::<JointSetpoint>(&node, &names.setpoint, SETPOINT_QOS)?;
        let setpoint_pub = setpoint_service.publisher_builder().create().map_err(|source| match source {
            PublisherCreateError::ExceedsMaxSupportedPublishers => IoError::AlreadyRunning {
                service: names.setpoint.clone(),
                holder_pid: publisher_pid(&setpoint_service),
            },
            source => IoError::CreatePublisher { service: names.setpoint.clone(), source },
        })?;

        let status_service = open_topic::<LoopStatus>(&node, &names.status, STATUS_QOS)?;
        let status_pub = status_service.publisher_builder().create().map_err(|source| match source {
            PublisherCreateError::ExceedsMaxSupportedPublishers => IoError::AlreadyRunning {
                service: names.status.clone(),
                holder_pid: publisher_pid(&status_service),
            },
            source => IoError::CreatePublisher { service: names.status.clone(), source },
        })?;

        let command_service = open_topic::<PoseCommand>(&node, &names.command, COMMAND_QOS)?;
        let command_sub = create_subscriber(&command_service, &names.command, COMMAND_QOS)?;

        let ports = Self {
            command_sub,
            setpoint_pub,
            status_pub,
            command_service,
            setpoint_service,
            _status_service: status_service,
            node,
            dead_nodes,
        };
        // Connect to whatever peers exist now, so the first ticks do not do it.
        ports.update_connections();
        Ok(ports)
    }

    /// Drains every pending command and returns a copy of the newest (`None` if none arrived
    /// since the last call). Per tick: no allocation (once connected), no lock, no formatting.
    pub fn latest_command(&mut self) -> Result<Option<PoseCommand>, IoError> {
        drain_latest(&self.command_sub).map_err(IoError::Port)
    }

    /// Publishes one setpoint to every connected subscriber. Per tick: one transient heap
    /// block inside iceoryx2 (module docs, "Allocation"), no lock, no formatting.
    pub fn publish_setpoint(&mut self, setpoint: &JointSetpoint) -> Result<(), IoError> {
        publish(&self.setpoint_pub, setpoint).map_err(IoError::Port)
    }

    /// Publishes one loop status; the same costs as [`publish_setpoint`](Self::publish_setpoint).
    pub fn publish_status(&mut self, status: &LoopStatus) -> Result<(), IoError> {
        publish(&self.status_pub, status).map_err(IoError::Port)
    }

    /// Connects the ports to peers that appeared since the last call (iceoryx2 otherwise does
    /// it lazily inside the next `send`/`receive`, which allocates on the tick that sees a new
    /// peer). Allocation-free when nothing changed (it only checks whether the peer list changed); when a peer
    /// appeared it allocates, so call it where a tick can afford that (e.g. the status slot).
    pub fn update_connections(&self) {
        // A failed connection is retried by the next send/receive; nothing to do here.
        let _ = self.setpoint_pub.update_connections();
        let _ = self.status_pub.update_connections();
        let _ = self.command_sub.update_connections();
    }

    /// Controllers currently holding the command publisher slot (0 or 1).
    pub fn command_publishers(&self) -> usize {
        self.command_service.dynamic_config().number_of_publishers()
    }

    /// Subscribers currently connected to the setpoint service.
    pub fn setpoint_subscribers(&self) -> usize {
        self.setpoint_service.dynamic_config().number_of_subscribers()
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }

    /// What the dead-node clean-up in [`open`](Self::open) did.
    pub fn dead_nodes(&self) -> DeadNodes {
        self.dead_nodes
    }
}

/// A controller's side: command publisher, setpoint and status subscribers. Not `Send`, like
/// [`DaemonPorts`].
#[derive(Debug)]
pub struct ClientPorts {
    command_pub: Publisher<Svc, PoseCommand, ()>,
    setpoint_sub: Subscriber<Svc, JointSetpoint, ()>,
    status_sub: Subscriber<Svc, LoopStatus, ()>,
    _command_service: PubSubService<Svc, PoseCommand, ()>,
    _setpoint_service: PubSubService<Svc, JointSetpoint, ()>,
    _status_service: PubSubService<Svc, LoopStatus, ()>,
    node: Node<Svc>,
}

impl ClientPorts {
    /// Opens (or creates) the three services with the daemon's QoS and creates the ports; works
    /// whether or not the daemon runs yet. A second controller on the same names gets
    /// [`IoError::CommandTopicBusy`].
    pub fn open(cfg: &IoConfig) -> Result<Self, IoError> {
        let (node, _) = create_node(cfg)?;
        let names = &cfg.service_names;

        let command_service = open_topic::<PoseCommand>(&node, &names.command, COMMAND_QOS)?;
        let command_pub = command_service.publisher_builder().create().map_err(|source| match source {
            PublisherCreateError::ExceedsMaxSupportedPublishers => IoError::CommandTopicBusy {
                service: names.command.clone(),
                holder_pid: publisher_pid(&command_service),
            },
            source => IoError::CreatePublisher { service: names.command.clone(), source },
        })?;

        let setpoint_service = open_topic::<JointSetpoint>(&node, &names.setpoint, SETPOINT_QOS)?;
        let setpoint_sub = create_subscriber(&setpoint_service, &names.setpoint, SETPOINT_QOS)?;
        let status_service = open_topic::<LoopStatus>(&node, &names.status, STATUS_QOS)?;
        let status_sub = create_subscriber(&status_service, &names.status, STATUS_QOS)?;

        let ports = Self {
            command_pub,
            setpoint_sub,
            status_sub,
            _command_service: command_service,
            _setpoint_service: setpoint_service,
            _status_service: status_service,
            node,
        };
        ports.update_connections();
        Ok(ports)
    }

    /// Publishes one command.
    pub fn publish_command(&mut self, command: &PoseCommand) -> Result<(), IoError> {
        publish(&self.command_pub, command).map_err(IoError::Port)
    }

    /// Calls `f` on every pending setpoint, oldest first; returns how many there were.
    pub fn receive_setpoints(&mut self, mut f: impl FnMut(&JointSetpoint)) -> Result<usize, IoError> {
        let mut n = 0;
        while let Some(sample) = self.setpoint_sub.receive().map_err(|_| IoError::Port(PortError::Receive))? {
            f(sample.payload());
            n += 1;
        }
        Ok(n)
    }

    /// Drains pending status messages and returns the newest (`None` if none arrived).
    pub fn latest_status(&mut self) -> Result<Option<LoopStatus>, IoError> {
        drain_latest(&self.status_sub).map_err(IoError::Port)
    }

    /// See [`DaemonPorts::update_connections`].
    pub fn update_connections(&self) {
        let _ = self.command_pub.update_connections();
        let _ = self.setpoint_sub.update_connections();
        let _ = self.status_sub.update_connections();
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }
}

/// Has iceoryx2 install its signal handlers now (its singleton is created by the first
/// termination poll, which a zero-length `Node::wait` performs), then puts ours back on top.
fn settle_signal_handlers(node: &Node<Svc>) -> Result<(), IoError> {
    debug_assert_eq!(node.signal_handling_mode(), SignalHandlingMode::HandleTerminationRequests);
    // The result only says whether a signal was recorded; none can be, as iceoryx2's handler
    // did not exist before this call.
    let _ = node.wait(core::time::Duration::ZERO);
    restore_stop_handlers().map_err(IoError::StopHandler)?;
    Ok(())
}

/// The iceoryx2 configuration for `cfg`: the global one (config file lookup), with the prefix
/// replaced when one is given.
fn iceoryx_config(cfg: &IoConfig) -> Result<Config, IoError> {
    let mut config = Config::global_config().clone();
    if let Some(prefix) = &cfg.iceoryx_prefix {
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|_| IoError::InvalidPrefix { prefix: prefix.clone() })?;
    }
    Ok(config)
}

fn create_node(cfg: &IoConfig) -> Result<(Node<Svc>, DeadNodes), IoError> {
    let config = iceoryx_config(cfg)?;
    let dead = remove_dead_nodes(&config);
    let name = NodeName::new(&cfg.node_name)
        .map_err(|_| IoError::InvalidNodeName { name: cfg.node_name.clone() })?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&config)
        .create::<Svc>()
        .map_err(|source| IoError::NodeCreate { node: cfg.node_name.clone(), source })?;
    Ok((node, dead))
}

/// Removes the stale resources of nodes whose process died (so a crashed daemon's or
/// controller's publisher slot is free again). Failures are logged, not fatal: node creation
/// retries the same clean-up.
fn remove_dead_nodes(config: &Config) -> DeadNodes {
    let mut removed = 0u64;
    let mut failed = 0u64;
    let listed = Node::<Svc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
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

fn open_topic<T: Debug + ZeroCopySend>(
    node: &Node<Svc>,
    name: &str,
    qos: TopicQos,
) -> Result<PubSubService<Svc, T, ()>, IoError> {
    let service_name =
        ServiceName::new(name).map_err(|_| IoError::InvalidServiceName { name: name.to_owned() })?;
    let service = node
        .service_builder(&service_name)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .enable_safe_overflow(qos.enable_safe_overflow)
        .open_or_create()
        .map_err(|source| IoError::OpenService { service: name.to_owned(), source })?;
    let found = service.static_config().max_publishers();
    if found != qos.max_publishers {
        return Err(IoError::IncompatibleQos {
            service: name.to_owned(),
            setting: "max_publishers",
            required: qos.max_publishers,
            found,
        });
    }
    Ok(service)
}

fn create_subscriber<T: Debug + ZeroCopySend>(
    service: &PubSubService<Svc, T, ()>,
    name: &str,
    qos: TopicQos,
) -> Result<Subscriber<Svc, T, ()>, IoError> {
    service
        .subscriber_builder()
        .buffer_size(qos.subscriber_max_buffer_size)
        .create()
        .map_err(|source| IoError::CreateSubscriber { service: name.to_owned(), source })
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

/// Receives every pending sample and returns a copy of the newest. Samples are dropped (given
/// back) one by one, so at most one is borrowed at a time.
fn drain_latest<T: Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<Svc, T, ()>,
) -> Result<Option<T>, PortError> {
    let mut latest = None;
    while let Some(sample) = sub.receive().map_err(|_| PortError::Receive)? {
        latest = Some(*sample.payload());
    }
    Ok(latest)
}

fn publish<T: Debug + ZeroCopySend + Copy>(
    publisher: &Publisher<Svc, T, ()>,
    value: &T,
) -> Result<(), PortError> {
    let sample = publisher.loan_uninit().map_err(|_| PortError::Loan)?;
    sample.write_payload(*value).send().map_err(|_| PortError::Send)?;
    Ok(())
}
