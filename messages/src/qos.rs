//! The quality of service of dujd's services, as data: part of the protocol like the payload
//! layouts.
//!
//! iceoryx2 fixes a service's QoS when the service is *created*, by whichever peer comes first;
//! a peer that *opens* it later only states minimum requirements (iceoryx2 checks
//! `existing >= requested` for publishers, subscribers, nodes, buffer, borrowed samples and
//! history, and equality for safe overflow). So every peer that may start first, the daemon,
//! every controller and the robot driver, must create the services with exactly these values. A peer that
//! creates one with iceoryx2's defaults (history 0, buffer 2, 2 publishers) stops the daemon
//! from starting (`DoesNotSupportRequestedMinBufferSize`, ...).
//!
//! [`ports`](crate::ports) opens every service with these values and nothing else, so a Rust
//! peer built on it cannot get them wrong; a foreign peer takes them from the README's
//! "Messages" section or from the protocol JSON ([`layout::protocol_json`](crate::layout::protocol_json),
//! shipped as `client-example/python/dujd_protocol.json`), which the Python client reads.
//!
//! Every value is set explicitly, none is left to iceoryx2's configured defaults: a config file
//! that changes `defaults.publish-subscribe` cannot change dujd's protocol.
//!
//! # The remote copies (bridged to other hosts)
//!
//! [`REMOTE_SERVICES`] are the services a bridge carries to another host (`dujd-bridge`, or
//! any link that holds ports in the daemon's domain): `{prefix}/{manipulator}/remote/{topic}`,
//! all with [`Qos::REMOTE`]. A remote copy admits two publishers, one dujd peer and the link
//! (`dujd-bridge` holds one port per copy: a publisher where it imports, a subscriber where it
//! exports; iceoryx2's tunnel held both on every service it bridged), and each copy has a wake
//! event of the same name ([`WakeQos::REMOTE`]) so a bridge needs no polling. The four services
//! above stay as they are, one publisher each: a bridge never opens them
//! (`docs/deployment.md`, section 9).

use crate::{
    JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, ServiceNames, TwistCommand,
};

/// The publish-subscribe QoS of one service, requested identically by every dujd peer (field
/// names are iceoryx2's service-builder methods, which the Python bindings share).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Publishers the service admits. 1 for every dujd service: "one controller commands a
    /// daemon", "one daemon per name" and "one drive reports the joints" rest on it, so it is
    /// checked exactly after opening.
    pub max_publishers: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
    /// Nodes (processes' iceoryx2 nodes) that may have the service open at once.
    pub max_nodes: usize,
    /// Samples a late subscriber receives on connecting.
    pub history_size: usize,
    /// The largest subscriber buffer the service admits; dujd's subscribers use exactly this.
    pub subscriber_max_buffer_size: usize,
    /// Samples one subscriber may hold at once (dujd's ports hold one: each is copied out and
    /// released at once).
    pub subscriber_max_borrowed_samples: usize,
    /// A full subscriber buffer drops its oldest sample (the publisher never blocks).
    pub enable_safe_overflow: bool,
}

impl Qos {
    /// What the local services share, and `joint_state`'s QoS as it is: one
    /// publisher, four subscribers, 20 nodes, history 1, a buffer of 4, two borrowed samples,
    /// safe overflow. The others differ from it only where their docs say.
    const LOCAL: Qos = Qos {
        max_publishers: 1,
        max_subscribers: 4,
        max_nodes: 20,
        history_size: 1,
        subscriber_max_buffer_size: 4,
        subscriber_max_borrowed_samples: 2,
        enable_safe_overflow: true,
    };

    /// `pose_command`: one controller; the daemon plus a few monitors subscribe. Every command
    /// is a knot of the commanded path the daemon follows (README "The commanded path"), so
    /// the buffer holds 32 (32 ms of 1 kHz commands): a daemon stalled by its host for less
    /// than that loses none, and its path stays the controller's (a lost command would turn
    /// two segments into one chord). Overflow drops the oldest; history 1 gives a daemon that
    /// starts late the last command.
    pub const COMMAND: Qos = Qos { subscriber_max_buffer_size: 32, ..Qos::LOCAL };

    /// `joint_setpoint`: the daemon publishes every tick; up to 8 subscribers, each able to
    /// fall 256 ticks behind (256 ms at 1 kHz, 25.6 ms at 10 kHz) before losing setpoints. The
    /// depth covers the longest stalls a shared host gives a process that wants every seq (a
    /// two-vCPU VM here stalls even SCHED_FIFO threads for 10-21 ms); it costs the daemon's
    /// publisher 8 x 258 samples of shared memory, about 0.5 MB.
    pub const SETPOINT: Qos = Qos { max_subscribers: 8, subscriber_max_buffer_size: 256, ..Qos::LOCAL };

    /// `loop_status`: about 10 Hz; readers want the latest.
    pub const STATUS: Qos = Qos { max_subscribers: 8, ..Qos::LOCAL };

    /// `joint_state`: the one robot driver publishes; the daemon plus a few monitors
    /// subscribe. The daemon drains the buffer every tick and keeps the newest, so a small
    /// buffer suffices (overflow drops the oldest); history 1 gives a daemon that starts late
    /// the last measured state.
    pub const STATE: Qos = Qos::LOCAL;

    /// `twist_command`: one teleop controller; the daemon drains the buffer every tick, checks
    /// every twist and follows the newest. **No history**: a daemon (re)started or a subscriber
    /// joining late must never take a twist from the past as if it were new (MoveIt's stale
    /// twist republished forever, moveit #3049); the next twist the controller sends is the
    /// first one taken.
    pub const TWIST: Qos = Qos { history_size: 0, ..Qos::LOCAL };

    /// `joint_jog_command`: as [`Qos::TWIST`], for the same reason.
    pub const JOG: Qos = Qos { history_size: 0, ..Qos::LOCAL };

    /// Every remote copy (`{prefix}/{manipulator}/remote/{topic}`, [`REMOTE_SERVICES`]): two
    /// publishers, one dujd peer (the daemon on the arm's host; the remote controller on the
    /// other) and the bridge. The setpoint stream's depth (256) for every topic (a bridge or
    /// remote controller stalled for 256 samples loses the oldest). Apart from the history
    /// and the buffer these are iceoryx2's own defaults.
    pub const REMOTE: Qos = Qos { max_publishers: 2, ..Qos::SETPOINT };
}

/// The event service beside a remote copy (same name), which wakes a bridge when the copy was
/// published: a few notifiers (the daemon's wake thread on the arm's host, a remote controller
/// on the other), a few listeners (a bridge, iceoryx2's tunnel with `--listener`, a monitor). No
/// deadline and no notifier-created/dropped/dead events: a wake means "data are waiting", no
/// more. Every value is set explicitly, like [`Qos`]'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WakeQos {
    /// Notifiers the event service admits.
    pub max_notifiers: usize,
    /// Listeners the event service admits.
    pub max_listeners: usize,
    /// Nodes that may have the event service open at once.
    pub max_nodes: usize,
}

impl WakeQos {
    /// The QoS of every remote copy's wake event.
    pub const REMOTE: WakeQos = WakeQos { max_notifiers: 4, max_listeners: 4, max_nodes: 20 };
}

/// Which side of the protocol publishes on a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// A controller commanding the daemon (one per command kind).
    Controller,
    /// The daemon.
    Daemon,
    /// The robot driver: a real drive's bridge or a simulated drive, which executes the
    /// setpoints and reports the measured joint state.
    Driver,
}

impl Side {
    /// `"controller"`, `"daemon"` or `"driver"`, as in the protocol JSON.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Controller => "controller",
            Self::Daemon => "daemon",
            Self::Driver => "driver",
        }
    }
}

/// One service of a daemon instance: `{prefix}/{manipulator}/{topic}`, its payload type, who
/// publishes and its QoS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Service {
    /// The topic suffix (`"pose_command"`).
    pub topic: &'static str,
    /// The payload's iceoryx2 type name (`"dujd.PoseCommand.v1"`).
    pub type_name: &'static str,
    /// Who publishes.
    pub publisher: Side,
    /// The QoS every peer requests.
    pub qos: Qos,
}

/// The local services, in the order of the payload tables: command, setpoint, status, state,
/// twist, jog.
pub const SERVICES: [Service; 6] = [
    Service {
        topic: ServiceNames::COMMAND_TOPIC,
        type_name: PoseCommand::TYPE_NAME,
        publisher: Side::Controller,
        qos: Qos::COMMAND,
    },
    Service {
        topic: ServiceNames::SETPOINT_TOPIC,
        type_name: JointSetpoint::TYPE_NAME,
        publisher: Side::Daemon,
        qos: Qos::SETPOINT,
    },
    Service {
        topic: ServiceNames::STATUS_TOPIC,
        type_name: LoopStatus::TYPE_NAME,
        publisher: Side::Daemon,
        qos: Qos::STATUS,
    },
    Service {
        topic: ServiceNames::STATE_TOPIC,
        type_name: JointState::TYPE_NAME,
        publisher: Side::Driver,
        qos: Qos::STATE,
    },
    Service {
        topic: ServiceNames::TWIST_TOPIC,
        type_name: TwistCommand::TYPE_NAME,
        publisher: Side::Controller,
        qos: Qos::TWIST,
    },
    Service {
        topic: ServiceNames::JOG_TOPIC,
        type_name: JointJogCommand::TYPE_NAME,
        publisher: Side::Controller,
        qos: Qos::JOG,
    },
];

/// The remote copies, in the same order: `remote/pose_command` (a controller on another host,
/// through the tunnel), `remote/joint_setpoint`, `remote/loop_status` and `remote/joint_state`
/// (copies the daemon publishes). Names: [`ServiceNames::remote`].
pub const REMOTE_SERVICES: [Service; 4] = [
    Service {
        topic: "remote/pose_command",
        type_name: PoseCommand::TYPE_NAME,
        publisher: Side::Controller,
        qos: Qos::REMOTE,
    },
    Service {
        topic: "remote/joint_setpoint",
        type_name: JointSetpoint::TYPE_NAME,
        publisher: Side::Daemon,
        qos: Qos::REMOTE,
    },
    Service {
        topic: "remote/loop_status",
        type_name: LoopStatus::TYPE_NAME,
        publisher: Side::Daemon,
        qos: Qos::REMOTE,
    },
    Service {
        topic: "remote/joint_state",
        type_name: JointState::TYPE_NAME,
        publisher: Side::Daemon,
        qos: Qos::REMOTE,
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_service_admits_exactly_one_publisher_and_drops_the_oldest_when_full() {
        for s in SERVICES {
            assert_eq!(s.qos.max_publishers, 1, "{}", s.topic);
            assert!(s.qos.enable_safe_overflow, "{}", s.topic);
            // A late subscriber gets the latest pose, state, setpoint and status; a velocity
            // command never outlives its sender.
            let velocity = matches!(s.topic, "twist_command" | "joint_jog_command");
            assert_eq!(s.qos.history_size, usize::from(!velocity), "{}", s.topic);
            assert!(s.qos.max_nodes > s.qos.max_subscribers, "{}: every subscriber's node fits", s.topic);
        }
    }

    #[test]
    fn the_service_table_names_the_topics_and_payloads_in_protocol_order() {
        let topics: Vec<_> = SERVICES.iter().map(|s| (s.topic, s.type_name, s.publisher.as_str())).collect();
        assert_eq!(
            topics,
            [
                ("pose_command", "dujd.PoseCommand.v1", "controller"),
                ("joint_setpoint", "dujd.JointSetpoint.v4", "daemon"),
                ("loop_status", "dujd.LoopStatus.v5", "daemon"),
                ("joint_state", "dujd.JointState.v1", "driver"),
                ("twist_command", "dujd.TwistCommand.v1", "controller"),
                ("joint_jog_command", "dujd.JointJogCommand.v1", "controller"),
            ]
        );
    }

    #[test]
    fn remote_copies_are_the_local_topics_under_remote_with_room_for_the_tunnel() {
        for (local, remote) in SERVICES.iter().zip(REMOTE_SERVICES) {
            assert_eq!(remote.topic, format!("{}/{}", ServiceNames::REMOTE_SEGMENT, local.topic));
            assert_eq!(remote.type_name, local.type_name);
            // One dujd peer plus the tunnel's publisher; its subscriber and node fit too.
            assert_eq!(remote.qos.max_publishers, 2, "{}", remote.topic);
            assert!(remote.qos.max_subscribers >= 2 && remote.qos.max_nodes > remote.qos.max_subscribers);
            assert!(remote.qos.subscriber_max_buffer_size >= local.qos.subscriber_max_buffer_size);
            assert!(remote.qos.history_size >= 1 && remote.qos.enable_safe_overflow);
        }
        let names = ServiceNames::new("p", "arm").unwrap().remote().unwrap();
        let topics = [&names.command, &names.setpoint, &names.status, &names.state];
        for (name, s) in topics.into_iter().zip(REMOTE_SERVICES) {
            assert_eq!(*name, format!("p/arm/{}", s.topic));
        }
    }

    #[test]
    fn the_setpoint_buffer_stays_256_deep_and_the_daemon_keeps_the_newest_state() {
        assert_eq!(Qos::SETPOINT.subscriber_max_buffer_size, 256);
        assert_eq!(
            (Qos::STATE.max_publishers, Qos::STATE.max_subscribers, Qos::STATE.subscriber_max_buffer_size),
            (1, 4, 4)
        );
    }
}
