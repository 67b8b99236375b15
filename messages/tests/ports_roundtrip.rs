//! `DaemonPorts`, `ControllerPorts` and `DrivePorts` through real iceoryx2 in one process:
//! round trips, newest-command and newest-state semantics, exclusivity errors, start-up order
//! and QoS compatibility.
//!
//! Every test has its own service prefix and iceoryx2 prefix (`io_support::TestEnv`), whose
//! files are removed at teardown.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use iceoryx2::prelude::*;
use messages::ports::PortError;
use messages::ports::{ControllerPorts, DaemonPorts, DrivePorts, OpenError};
use messages::qos::Qos;
use messages::testing::{leftover_iceoryx_files, topic_builder, TestEnv};
use messages::{
    CommandKind, JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, SetpointStatus,
    TwistCommand,
};

fn command(seq: u64) -> PoseCommand {
    PoseCommand {
        seq,
        stamp_ns: 1_000 + seq,
        position_m: [0.1 * seq as f64, 0.2, 0.3],
        ..PoseCommand::default()
    }
}

fn state(seq: u64) -> JointState {
    JointState {
        seq,
        stamp_ns: 5_000 + seq,
        positions: [0.01 * seq as f64, -0.2, 0.3, 0.4, -0.5, 0.6],
        velocities: [0.1, 0.0, -0.1, 0.0, 0.2, 0.0],
        valid: JointState::VALID_POSITIONS | JointState::VALID_VELOCITIES,
        _reserved: 0,
    }
}

fn setpoint(seq: u64) -> JointSetpoint {
    JointSetpoint {
        seq,
        stamp_ns: 1_000_000 * seq,
        published_ns: 1_000_000 * seq + 42_000,
        command_seq: 7,
        command_stamp_ns: 1_007,
        positions: [0.1, 0.2, 0.3, 0.4, 0.5, 0.1 * seq as f64],
        velocities: [1.0, -1.0, 0.5, 0.0, 0.0, 0.25],
        accelerations: [0.0, 2.0, 0.0, -3.0, 0.0, 0.0],
        cpe_m: 1e-7,
        det_j: 0.3,
        status: SetpointStatus::Tracking.as_u32(),
        branch: 1,
        iterations: 3,
        flags: JointSetpoint::FLAG_MOTION_LIMITED | JointSetpoint::FLAG_STOPPING,
        path_time_ns: 1_000_000 * seq + 7,
        tool_position_m: [0.6, 0.3, 0.1 * seq as f64],
        tool_orientation_xyzw: [0.0, 0.6, 0.0, 0.8],
    }
}

#[test]
fn commands_setpoints_and_status_round_trip() {
    let env = TestEnv::new("rt");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();

    assert_eq!(daemon.latest_command().unwrap(), None);
    client.publish_command(&command(7)).unwrap();
    assert_eq!(daemon.latest_command().unwrap(), Some(command(7)));
    assert_eq!(daemon.latest_command().unwrap(), None, "drained");

    let sp = setpoint(1);
    daemon.publish_setpoint(&sp).unwrap();
    let mut got = Vec::new();
    assert_eq!(client.receive_setpoints(|s| got.push(*s)).unwrap(), 1);
    assert_eq!(got, [sp]);

    let status = LoopStatus {
        seq: 1,
        ticks: 100,
        rate_hz: 1000,
        wake_lateness_ns: [1, 2, 3, 4],
        ..LoopStatus::default()
    };
    daemon.publish_status(&status).unwrap();
    assert_eq!(client.latest_status().unwrap(), Some(status));
    assert_eq!(client.latest_status().unwrap(), None);
    assert_eq!(daemon.command_publishers(), 1);
    assert_eq!(daemon.setpoint_subscribers(), 1);
}

#[test]
fn latest_command_returns_the_newest_of_several() {
    let env = TestEnv::new("newest");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();

    for seq in 1..=3 {
        client.publish_command(&command(seq)).unwrap();
    }
    assert_eq!(daemon.latest_command().unwrap(), Some(command(3)));

    // More than the buffer holds: safe overflow drops the oldest, the newest survives.
    for seq in 10..=30 {
        client.publish_command(&command(seq)).unwrap();
    }
    assert_eq!(daemon.latest_command().unwrap(), Some(command(30)));
    assert_eq!(daemon.latest_command().unwrap(), None);
}

#[test]
fn setpoints_arrive_in_order_up_to_the_subscriber_buffer() {
    let env = TestEnv::new("order");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    let n = Qos::SETPOINT.subscriber_max_buffer_size as u64;
    for seq in 1..=n {
        daemon.publish_setpoint(&JointSetpoint { seq, ..JointSetpoint::default() }).unwrap();
    }
    let mut seqs = Vec::new();
    client.receive_setpoints(|s| seqs.push(s.seq)).unwrap();
    assert_eq!(seqs, (1..=n).collect::<Vec<_>>());
}

#[test]
fn joint_states_reach_the_daemon_and_drain_states_hands_over_every_one_oldest_first() {
    let env = TestEnv::new("state");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut drive = DrivePorts::open(&env.config("drive")).unwrap();
    assert_eq!(daemon.state_publishers(), 1);

    assert_eq!(drained_states(&mut daemon), []);
    drive.publish_state(&state(1)).unwrap();
    assert_eq!(drained_states(&mut daemon), [state(1)], "every field arrives");
    assert_eq!(drained_states(&mut daemon), [], "drained");

    for seq in 2..=4 {
        drive.publish_state(&state(seq)).unwrap();
    }
    assert_eq!(drained_states(&mut daemon), [state(2), state(3), state(4)], "every one, in order");
    // More than the buffer holds: safe overflow drops the oldest, the newest survive.
    let n = Qos::STATE.subscriber_max_buffer_size as u64;
    for seq in 10..=10 + 5 * n {
        drive.publish_state(&state(seq)).unwrap();
    }
    let newest: Vec<_> = (10 + 4 * n + 1..=10 + 5 * n).map(state).collect();
    assert_eq!(drained_states(&mut daemon), newest);
    assert_eq!(drained_states(&mut daemon), []);
}

fn drained_states(daemon: &mut DaemonPorts) -> Vec<JointState> {
    let mut all = Vec::new();
    let n = daemon.drain_states(|s| all.push(s)).unwrap();
    assert_eq!(n, all.len());
    all
}

#[test]
fn a_drive_receives_every_setpoint_in_order_beside_a_controller() {
    let env = TestEnv::new("drive");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut drive = DrivePorts::open(&env.config("drive")).unwrap();
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    assert_eq!(daemon.setpoint_subscribers(), 2);

    for seq in 1..=5 {
        daemon.publish_setpoint(&setpoint(seq)).unwrap();
    }
    let mut at_drive = Vec::new();
    assert_eq!(drive.receive_setpoints(|s| at_drive.push(*s)).unwrap(), 5);
    assert_eq!(at_drive, (1..=5).map(setpoint).collect::<Vec<_>>(), "every field, in order");
    assert_eq!(drive.receive_setpoints(|_| {}).unwrap(), 0, "drained");
    let mut at_client = Vec::new();
    client.receive_setpoints(|s| at_client.push(s.seq)).unwrap();
    assert_eq!(at_client, [1, 2, 3, 4, 5], "the controller gets its own copy");
    assert_eq!(drive.setpoint_publisher_pid(), Some(std::process::id() as i32));
}

#[test]
fn a_drive_started_before_the_daemon_hands_it_the_last_state() {
    let env = TestEnv::new("drive_early");
    let mut drive = DrivePorts::open(&env.config("drive")).unwrap();
    assert_eq!(drive.publish_state(&state(1)).unwrap(), 0, "no daemon yet: it reached nobody");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    // History 1, delivered when the publisher next updates its connections.
    drive.update_connections();
    assert_eq!(drained_states(&mut daemon), [state(1)]);
    assert_eq!(daemon.publish_setpoint(&setpoint(1)).unwrap(), 1, "the drive's subscriber");
    assert_eq!(drive.receive_setpoints(|_| {}).unwrap(), 1);
    assert_eq!(drive.publish_state(&state(2)).unwrap(), 1, "the daemon's subscriber");
}

/// `err`, a publisher slot already taken, names `service` and this process as the holder, and its
/// message names the service and says `who` holds it.
fn assert_taken_by_this_process(err: &OpenError, service: &str, who: &str) {
    let (named, holder_pid) = match err {
        OpenError::StateTopicBusy { service, holder_pid }
        | OpenError::CommandTopicBusy { service, holder_pid }
        | OpenError::AlreadyRunning { service, holder_pid } => (service, holder_pid),
        other => panic!("expected a publisher slot taken, got {other:?}"),
    };
    assert_eq!(named, service);
    assert_eq!(*holder_pid, Some(std::process::id() as i32));
    let msg = err.to_string();
    assert!(msg.contains(service), "{msg}");
    assert!(msg.contains(who), "{msg}");
}

#[test]
fn a_second_drive_gets_state_topic_busy_naming_the_service() {
    let env = TestEnv::new("drive_busy");
    let _first = DrivePorts::open(&env.config("drive")).unwrap();
    let err = DrivePorts::open(&env.config("drive2")).unwrap_err();
    assert!(matches!(err, OpenError::StateTopicBusy { .. }), "{err:?}");
    assert_taken_by_this_process(&err, &env.names.state, "another robot driver");
    // The daemon and a controller are not drives: they open beside it.
    let _daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let _client = ControllerPorts::open(&env.config("ctl")).unwrap();
}

/// A foreign peer's service `name`: every value of `q` but two publishers, which iceoryx2 itself
/// would let every dujd peer open.
fn created_with_two_publishers<T: core::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &str,
    q: Qos,
) -> iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()> {
    topic_builder::<T>(node, name)
        .max_publishers(2)
        .max_subscribers(q.max_subscribers)
        .max_nodes(q.max_nodes)
        .history_size(q.history_size)
        .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(q.subscriber_max_borrowed_samples)
        .enable_safe_overflow(q.enable_safe_overflow)
        .create()
        .unwrap()
}

/// `err` refuses `service` for admitting two publishers where the protocol's exclusivity rests
/// on one.
fn assert_two_publishers_refused(err: OpenError, service: &str) {
    match err {
        OpenError::IncompatibleQos { service: named, setting, required, found } => {
            assert_eq!(named, service);
            assert_eq!((setting, required, found), ("max_publishers", 1, 2))
        }
        other => panic!("expected IncompatibleQos, got {other:?}"),
    }
}

#[test]
fn a_state_service_admitting_two_publishers_is_refused() {
    let env = TestEnv::new("state_twopub");
    let node = env.node();
    let _foreign = created_with_two_publishers::<JointState>(&node, &env.names.state, Qos::STATE);
    assert_two_publishers_refused(DrivePorts::open(&env.config("drive")).unwrap_err(), &env.names.state);
}

#[test]
fn a_second_controller_gets_command_topic_busy_naming_the_service() {
    let env = TestEnv::new("busy");
    let _first = ControllerPorts::open(&env.config("ctl")).unwrap();
    let err = ControllerPorts::open(&env.config("ctl2")).unwrap_err();
    assert!(matches!(err, OpenError::CommandTopicBusy { .. }), "{err:?}");
    assert_taken_by_this_process(&err, &env.names.command, "another controller");
}

#[test]
fn a_second_daemon_gets_already_running_naming_the_service() {
    let env = TestEnv::new("twice");
    let _first = DaemonPorts::open(&env.config("dujd")).unwrap();
    let err = DaemonPorts::open(&env.config("dujd")).unwrap_err();
    assert!(matches!(err, OpenError::AlreadyRunning { .. }), "{err:?}");
    assert_taken_by_this_process(&err, &env.names.setpoint, "already running");
}

#[test]
fn a_controller_started_before_the_daemon_connects_once_it_runs() {
    let env = TestEnv::new("early");
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    assert_eq!(client.publish_command(&command(1)).unwrap(), 0, "no daemon yet: it reached nobody");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    // History 1: the daemon connected after the command was sent and still gets it (iceoryx2
    // delivers history when the publisher next updates its connections).
    client.update_connections();
    assert_eq!(daemon.latest_command().unwrap(), Some(command(1)));
    assert_eq!(client.publish_command(&command(2)).unwrap(), 1, "the daemon's subscriber");
    assert_eq!(daemon.latest_command().unwrap(), Some(command(2)));
    daemon.publish_setpoint(&setpoint(1)).unwrap();
    assert_eq!(client.receive_setpoints(|_| {}).unwrap(), 1);
}

#[test]
fn a_daemon_restarted_under_a_running_controller_reconnects() {
    let env = TestEnv::new("restart");
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    {
        let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
        client.publish_command(&command(1)).unwrap();
        assert_eq!(daemon.latest_command().unwrap(), Some(command(1)));
    }
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    client.publish_command(&command(2)).unwrap();
    assert_eq!(daemon.latest_command().unwrap(), Some(command(2)));
}

#[test]
fn services_carry_the_protocol_type_names() {
    let env = TestEnv::new("names");
    let _daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let node = env.node();
    let n = &env.names;
    assert_eq!(payload_details::<PoseCommand>(&node, &n.command), (PoseCommand::TYPE_NAME.into(), 80, 8));
    assert_eq!(
        payload_details::<JointSetpoint>(&node, &n.setpoint),
        (JointSetpoint::TYPE_NAME.into(), 280, 8)
    );
    assert_eq!(payload_details::<LoopStatus>(&node, &n.status), (LoopStatus::TYPE_NAME.into(), 360, 8));
    assert_eq!(payload_details::<JointState>(&node, &n.state), (JointState::TYPE_NAME.into(), 120, 8));
    assert_eq!(payload_details::<TwistCommand>(&node, &n.twist), (TwistCommand::TYPE_NAME.into(), 72, 8));
    assert_eq!(payload_details::<JointJogCommand>(&node, &n.jog), (JointJogCommand::TYPE_NAME.into(), 72, 8));
}

fn twist(seq: u64) -> TwistCommand {
    TwistCommand {
        seq,
        stamp_ns: 2_000 + seq,
        linear_m_s: [0.01 * seq as f64, 0.0, -0.02],
        angular_rad_s: [0.0, 0.1, 0.0],
        frame: TwistCommand::FRAME_TOOL,
        flags: 0,
    }
}

fn jog(seq: u64) -> JointJogCommand {
    JointJogCommand {
        seq,
        stamp_ns: 3_000 + seq,
        velocities: [0.1, 0.0, 0.0, 0.0, -0.2, 0.0],
        mask: 0b1_0001,
        flags: 0,
    }
}

#[test]
fn a_pose_a_twist_and_a_jog_controller_run_side_by_side_and_the_daemon_drains_each_kind() {
    let env = TestEnv::new("kinds");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut pose = ControllerPorts::open(&env.config("pose")).unwrap();
    let mut teleop = ControllerPorts::open_kind(&env.config("teleop"), CommandKind::Twist).unwrap();
    let mut pendant = ControllerPorts::open_kind(&env.config("pendant"), CommandKind::Jog).unwrap();
    pose.publish_command(&command(1)).unwrap();
    for seq in 1..=3 {
        teleop.publish_twist(&twist(seq)).unwrap();
    }
    pendant.publish_jog(&jog(9)).unwrap();
    let mut twists = Vec::new();
    assert_eq!(daemon.drain_twists(|t| twists.push(t)).unwrap(), 3);
    assert_eq!(twists, [twist(1), twist(2), twist(3)], "every twist, oldest first");
    let mut jogs = Vec::new();
    assert_eq!(daemon.drain_jogs(|j| jogs.push(j)).unwrap(), 1);
    assert_eq!(jogs, [jog(9)]);
    assert_eq!(daemon.latest_command().unwrap(), Some(command(1)));
    assert_eq!((daemon.command_publishers(), daemon.velocity_publishers()), (1, (1, 1)));
    // Each holds its own kind only.
    assert_eq!(teleop.publish_command(&command(2)), Err(PortError::NoPublisher));
    assert_eq!(pose.publish_twist(&twist(4)), Err(PortError::NoPublisher));
    assert_eq!(pendant.publish_twist(&twist(5)), Err(PortError::NoPublisher));
    // A second teleop controller is refused, naming the twist service.
    match ControllerPorts::open_kind(&env.config("teleop2"), CommandKind::Twist).unwrap_err() {
        OpenError::CommandTopicBusy { service, .. } => assert_eq!(service, env.names.twist),
        other => panic!("expected CommandTopicBusy, got {other:?}"),
    }
    // And every one of them reads the setpoints.
    daemon.publish_setpoint(&setpoint(1)).unwrap();
    for c in [&mut pose, &mut teleop, &mut pendant] {
        assert_eq!(c.receive_setpoints(|_| {}).unwrap(), 1);
    }
}

#[test]
fn one_controller_of_every_kind_publishes_each_and_reads_the_setpoints_once() {
    // A bridge forwarding poses, twists and jogs: three publishers, one setpoint subscriber.
    let env = TestEnv::new("allkinds");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let kinds = [CommandKind::Pose, CommandKind::Twist, CommandKind::Jog];
    let mut bridge = ControllerPorts::open_kinds(&env.config("bridge"), &kinds).unwrap();
    bridge.publish_command(&command(1)).unwrap();
    bridge.publish_twist(&twist(2)).unwrap();
    bridge.publish_jog(&jog(3)).unwrap();
    assert_eq!(daemon.latest_command().unwrap(), Some(command(1)));
    assert_eq!(daemon.drain_twists(|_| {}).unwrap(), 1);
    assert_eq!(daemon.drain_jogs(|_| {}).unwrap(), 1);
    assert_eq!((daemon.command_publishers(), daemon.velocity_publishers()), (1, (1, 1)));
    assert_eq!(daemon.setpoint_subscribers(), 1, "one subscriber for the three kinds");
    daemon.publish_setpoint(&setpoint(1)).unwrap();
    assert_eq!(bridge.receive_setpoints(|_| {}).unwrap(), 1);
    // Each kind is still one controller's: a second twist controller is refused.
    match ControllerPorts::open_kind(&env.config("teleop"), CommandKind::Twist).unwrap_err() {
        OpenError::CommandTopicBusy { service, .. } => assert_eq!(service, env.names.twist),
        other => panic!("expected CommandTopicBusy, got {other:?}"),
    }
}

#[test]
fn a_velocity_command_sent_before_the_daemon_connects_is_never_delivered() {
    // No history on the velocity services: a daemon that starts (or restarts) under a teleop
    // controller does not take the twist the controller sent before; the next one it takes.
    let env = TestEnv::new("nohistory");
    let mut teleop = ControllerPorts::open_kind(&env.config("teleop"), CommandKind::Twist).unwrap();
    let mut pendant = ControllerPorts::open_kind(&env.config("pendant"), CommandKind::Jog).unwrap();
    teleop.publish_twist(&twist(1)).unwrap();
    pendant.publish_jog(&jog(1)).unwrap();
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    teleop.update_connections();
    pendant.update_connections();
    assert_eq!(daemon.drain_twists(|_| {}).unwrap(), 0);
    assert_eq!(daemon.drain_jogs(|_| {}).unwrap(), 0);
    teleop.publish_twist(&twist(2)).unwrap();
    let mut got = Vec::new();
    daemon.drain_twists(|t| got.push(t.seq)).unwrap();
    assert_eq!(got, [2]);
}

/// Type name, size and alignment of the payload of an existing service, as iceoryx2 records them.
fn payload_details<T: core::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &str,
) -> (String, usize, usize) {
    let service = topic_builder::<T>(node, name).open().unwrap();
    let payload = &service.static_config().message_type_details().payload;
    (payload.type_name().to_string(), payload.size(), payload.alignment())
}

#[test]
fn services_a_controller_creates_carry_every_value_of_the_protocol_qos() {
    let env = TestEnv::new("qos");
    let _controller = ControllerPorts::open(&env.config("ctl")).unwrap();
    let node = env.node();
    let setpoint = topic_builder::<JointSetpoint>(&node, &env.names.setpoint).open().unwrap();
    let c = setpoint.static_config();
    let got = Qos {
        max_publishers: c.max_publishers(),
        max_subscribers: c.max_subscribers(),
        max_nodes: c.max_nodes(),
        history_size: c.history_size(),
        subscriber_max_buffer_size: c.subscriber_max_buffer_size(),
        subscriber_max_borrowed_samples: c.subscriber_max_borrowed_samples(),
        enable_safe_overflow: c.has_safe_overflow(),
    };
    assert_eq!(got, Qos::SETPOINT);
    // And the daemon, starting second, accepts what the controller created.
    let _daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
}

#[test]
fn a_service_created_by_a_peer_with_iceoryx2_defaults_is_refused_with_the_unmet_requirement() {
    let env = TestEnv::new("defaults");
    let node = env.node();
    // A naive peer creates the setpoint service with default QoS (history 0, 2 publishers).
    let _foreign = topic_builder::<JointSetpoint>(&node, &env.names.setpoint).create().unwrap();
    let err = DaemonPorts::open(&env.config("dujd")).unwrap_err();
    assert!(
        matches!(&err, OpenError::OpenService { service, .. } if service == &env.names.setpoint),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(msg.contains("smaller QoS"), "{msg}");
    assert!(msg.contains("messages::qos"), "the error says where the protocol QoS is: {msg}");
}

#[test]
fn a_service_admitting_two_publishers_is_refused_because_exclusivity_rests_on_one() {
    let env = TestEnv::new("twopub");
    let node = env.node();
    let _foreign = created_with_two_publishers::<PoseCommand>(&node, &env.names.command, Qos::COMMAND);
    assert_two_publishers_refused(ControllerPorts::open(&env.config("ctl")).unwrap_err(), &env.names.command);
}

#[test]
fn a_payload_type_mismatch_is_reported_as_incompatible_types() {
    let env = TestEnv::new("types");
    let node = env.node();
    let _foreign = topic_builder::<u64>(&node, &env.names.setpoint).create().unwrap();
    let msg = DaemonPorts::open(&env.config("dujd")).unwrap_err().to_string();
    assert!(msg.contains("another payload type"), "{msg}");
}

#[test]
fn invalid_node_names_and_prefixes_are_refused() {
    let env = TestEnv::new("invalid");
    let mut cfg = env.config("dujd");
    cfg.iceoryx_prefix = Some("a/b".into());
    assert!(matches!(DaemonPorts::open(&cfg), Err(OpenError::InvalidPrefix { .. })));
}

#[test]
fn teardown_leaves_no_files_of_the_prefix() {
    let prefix;
    {
        let env = TestEnv::new("clean");
        prefix = env.iox_prefix.clone();
        let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
        let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
        let mut drive = DrivePorts::open(&env.config("drive")).unwrap();
        client.publish_command(&command(1)).unwrap();
        daemon.latest_command().unwrap();
        drive.publish_state(&state(1)).unwrap();
        drained_states(&mut daemon);
        drop((daemon, client, drive));
    }
    assert_eq!(leftover_iceoryx_files(&prefix), Vec::<String>::new());
}

/// Run by `a_crashed_daemon_frees_its_slot_for_the_next_one` in a child process.
#[test]
#[ignore = "helper: runs only as the child of a_crashed_daemon_frees_its_slot_for_the_next_one"]
fn child_daemon_holding_the_ports() {
    let (Ok(iox), Ok(svc)) =
        (std::env::var("DUJD_TEST_IOX_PREFIX"), std::env::var("DUJD_TEST_SERVICE_PREFIX"))
    else {
        return;
    };
    let env = TestEnv::with_prefix(iox, &svc);
    let _daemon = DaemonPorts::open(&env.config("dujd-child")).unwrap();
    println!("DUJD_CHILD_READY");
    std::thread::sleep(std::time::Duration::from_secs(60));
    std::mem::forget(env); // never reached in practice: the parent kills us
}

#[test]
fn a_crashed_daemon_frees_its_slot_for_the_next_one() {
    let env = TestEnv::new("crash");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "child_daemon_holding_the_ports", "--nocapture", "--test-threads=1"])
        .env("DUJD_TEST_IOX_PREFIX", &env.iox_prefix)
        .env("DUJD_TEST_SERVICE_PREFIX", &env.service_prefix)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    loop {
        line.clear();
        assert!(stdout.read_line(&mut line).unwrap() > 0, "child exited early");
        if line.contains("DUJD_CHILD_READY") {
            break;
        }
    }

    match DaemonPorts::open(&env.config("dujd")) {
        Err(OpenError::AlreadyRunning { holder_pid, .. }) => {
            assert_eq!(holder_pid, Some(child.id() as i32))
        }
        other => panic!("expected AlreadyRunning while the child lives, got {other:?}"),
    }

    child.kill().unwrap(); // SIGKILL: no clean-up in the child
    child.wait().unwrap();

    let mut daemon = DaemonPorts::open(&env.config("dujd")).expect("slot freed by dead-node clean-up");
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    client.publish_command(&command(5)).unwrap();
    assert_eq!(daemon.latest_command().unwrap(), Some(command(5)));
}

#[test]
fn list_arms_finds_every_daemon_under_the_prefix_local_or_remote() {
    use messages::ports::{list_arms, MonitorPorts};
    use messages::ServiceNames;
    let env = TestEnv::new("arms");
    let prefix = Some(env.iox_prefix.as_str());
    assert_eq!(list_arms(prefix, &env.service_prefix, false).unwrap(), Vec::<String>::new());
    let open = |arm: &str, remote: bool| {
        let mut cfg = env.config(&format!("mon_{arm}"));
        cfg.service_names = ServiceNames::new(&env.service_prefix, arm).unwrap();
        cfg.remote = remote;
        MonitorPorts::open(&cfg).unwrap()
    };
    let _ports = [open("left", false), open("right", false), open("far", true)];
    // A status service one level deeper is not an arm, nor one under another prefix.
    let deeper = ServiceNames::new(&format!("{}/left", env.service_prefix), "x").unwrap();
    let mut cfg = env.config("mon_deeper");
    cfg.service_names = deeper;
    let _deeper = MonitorPorts::open(&cfg).unwrap();
    let mut other = env.config("mon_other");
    other.service_names = ServiceNames::new("elsewhere", "stranger").unwrap();
    let _other = MonitorPorts::open(&other).unwrap();

    assert_eq!(list_arms(prefix, &env.service_prefix, false).unwrap(), ["left", "right"]);
    assert_eq!(list_arms(prefix, &env.service_prefix, true).unwrap(), ["far"]);
    assert!(matches!(
        list_arms(Some("not/a/file name"), &env.service_prefix, false),
        Err(OpenError::InvalidPrefix { .. })
    ));
}
