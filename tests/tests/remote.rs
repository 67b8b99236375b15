//! The remote copies (`[remote]`): what a tunnel to another host may hold never takes anything
//! from the local side.
//!
//! This test process plays the tunnel. iceoryx2's Zenoh tunnel opens a publisher *and* a
//! subscriber on every service it bridges (`iceoryx2-link`'s `PublishSubscribePorts::open`);
//! here [`RemotePorts`] (publishers of the setpoint, status and state copies, the command
//! copy's subscriber) and a remote [`ControllerPorts`] (the command copy's publisher, the
//! setpoint and status copies' subscribers) take exactly those slots on the four remote
//! copies. Then: a local controller is served as if nothing ran, the local setpoint topic
//! admits no second publisher, the daemon publishes its copies, ignores remote commands while
//! the local controller is present, and follows them (flagged `FLAG_REMOTE_COMMAND`) once it
//! is gone.

use std::time::{Duration, Instant};

use dujd_tests::{config_path, num, status_count, Scenario, DEFAULT_CONFIG, DEFAULT_NAME};
use messages::ports::{ControllerPorts, DaemonPorts, OpenError, PortConfig, RemotePorts};
use messages::{JointSetpoint, PoseCommand, ServiceNames, SetpointStatus};

const TIMEOUT: Duration = Duration::from_secs(60);

/// The paper's Eq. 16 pose (the client's `hold`), its rotation as a unit quaternion.
fn eq16_command(seq: u64) -> PoseCommand {
    let r: [[f64; 3]; 3] = [[-0.211, -0.480, -0.852], [0.857, 0.328, -0.397], [0.470, -0.814, 0.342]];
    let w = (1.0 + r[0][0] + r[1][1] + r[2][2]).max(0.0).sqrt() / 2.0;
    let q = [
        (r[2][1] - r[1][2]) / (4.0 * w),
        (r[0][2] - r[2][0]) / (4.0 * w),
        (r[1][0] - r[0][1]) / (4.0 * w),
        w,
    ];
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    PoseCommand {
        seq,
        stamp_ns: messages::clock::monotonic_now_ns(),
        position_m: [0.6, 0.3, 0.6],
        orientation_xyzw: q.map(|v| v / n),
        ..PoseCommand::default()
    }
}

/// A config with `[remote]` added, written into the scenario's directory.
fn remote_config(s: &Scenario, extra: &str) -> std::path::PathBuf {
    let base = std::fs::read_to_string(config_path(DEFAULT_CONFIG)).expect("reading the shipped config");
    let path = s.dir.join("remote.toml");
    std::fs::write(&path, format!("{base}\n[remote]\nenabled = true\n{extra}")).expect("writing the config");
    path
}

fn port_config(s: &Scenario, node: &str, remote: bool) -> PortConfig {
    PortConfig {
        service_names: ServiceNames::new(&s.env.service_prefix, DEFAULT_NAME).expect("valid names"),
        iceoryx_prefix: Some(s.env.iox_prefix.clone()),
        node_name: node.to_owned(),
        remote,
    }
}

/// What the fake tunnel saw on the setpoint copy.
#[derive(Debug, Default)]
struct Seen {
    setpoints: u64,
    flagged_remote: u64,
    answering_ours: u64,
    tracking_ours: u64,
}

/// Publishes remote commands at about 1 kHz for `for_s` and reads the setpoint copy.
fn play_remote_controller(tunnel_cmd: &mut ControllerPorts, seq: &mut u64, for_s: f64) -> Seen {
    let mut seen = Seen::default();
    let until = Instant::now() + Duration::from_secs_f64(for_s);
    while Instant::now() < until {
        *seq += 1;
        tunnel_cmd.publish_command(&eq16_command(*seq)).expect("publishing a remote command");
        tunnel_cmd
            .receive_setpoints(|sp: &JointSetpoint| {
                seen.setpoints += 1;
                if sp.flags & JointSetpoint::FLAG_REMOTE_COMMAND != 0 {
                    seen.flagged_remote += 1;
                }
                if sp.command_seq > 1_000_000 {
                    seen.answering_ours += 1;
                    if sp.setpoint_status() == Some(SetpointStatus::Tracking) {
                        seen.tracking_ours += 1;
                    }
                }
            })
            .expect("receiving the setpoint copy");
        std::thread::sleep(Duration::from_millis(1));
    }
    seen
}

/// A remote controller's ports, once the daemon publishes setpoint copies.
/// A daemon with `[remote]` (plus the `extra` lines) for `seconds`.
fn remote_daemon(tag: &str, extra: &str, seconds: f64) -> Scenario {
    let mut s = Scenario::new(tag);
    s.config = remote_config(&s, extra);
    s.start_daemon(seconds);
    s
}

fn open_remote_controller(s: &Scenario) -> ControllerPorts {
    let deadline = Instant::now() + TIMEOUT;
    let mut ports = loop {
        match ControllerPorts::open(&port_config(s, "fake_tunnel_cmd", true)) {
            Ok(c) => break c,
            Err(e) if Instant::now() > deadline => panic!("{e}\n{}", s.daemon_output()),
            Err(_) => std::thread::sleep(Duration::from_millis(200)),
        }
    };
    let mut copies = 0;
    while copies == 0 {
        assert!(Instant::now() < deadline, "no setpoint copy arrived:\n{}", s.daemon_output());
        std::thread::sleep(Duration::from_millis(50));
        copies = ports.receive_setpoints(|_| {}).expect("receiving the setpoint copy");
    }
    ports
}

#[test]
fn a_local_controller_is_never_refused_while_a_tunnel_holds_the_remote_copies() {
    let s = remote_daemon("remote", "accept-commands = true\n", 60.0);

    // The fake tunnel's command side first; once setpoint copies arrive the daemon holds its
    // slots, and the fake tunnel takes the second publisher slot of the other copies.
    let mut tunnel_cmd = open_remote_controller(&s);
    let tunnel_pub = RemotePorts::open(&port_config(&s, "fake_tunnel", false)).expect("the tunnel's slots");
    // Both slots of the setpoint copy are now held (the daemon and the fake tunnel).
    let third = RemotePorts::open(&port_config(&s, "third", false));
    assert!(matches!(third, Err(OpenError::AlreadyRunning { .. })), "a third publisher on a copy: {third:?}");

    // Only the daemon publishes on the local setpoint topic, tunnel or not.
    let rogue = DaemonPorts::open(&port_config(&s, "rogue", false));
    assert!(
        matches!(&rogue, Err(OpenError::AlreadyRunning { service, .. }) if service.ends_with("/joint_setpoint")),
        "a second publisher on the local joint_setpoint: {rogue:?}"
    );
    drop(rogue);

    // The local controller starts while the "tunnel" holds every remote slot and publishes
    // remote commands: it is served, and the remote commands are ignored meanwhile.
    let mut client = s.spawn_client(&["hold", "--duration", "3", "--json"]);
    client.wait_for_stderr("dujd answers on", TIMEOUT);
    let mut seq = 1_000_000;
    let during = play_remote_controller(&mut tunnel_cmd, &mut seq, 2.0);
    let client = client.finish(TIMEOUT);
    s.assert_exited_ok(&client, "local controller refused or failed");
    let r = client.report();
    assert!(status_count(&r, "tracking") > 0, "the local controller's commands were not tracked: {r:#}");
    assert!(num(&r, "setpoints.received") > 0.0, "{r:#}");
    assert!(during.setpoints > 0, "no setpoint copies reached the fake tunnel: {during:?}");
    assert_eq!(
        during.answering_ours, 0,
        "a remote command was followed while the local controller ran: {during:?}"
    );
    assert_eq!(during.flagged_remote, 0, "{during:?}");

    // The local controller is gone: after the stale timeout, remote commands are followed.
    std::thread::sleep(Duration::from_millis(500));
    let after = play_remote_controller(&mut tunnel_cmd, &mut seq, 3.0);
    assert!(
        after.answering_ours > 0 && after.flagged_remote > 0,
        "remote commands not followed: {after:?}\n{}",
        s.daemon_output()
    );
    assert!(after.tracking_ours > 0, "remote commands followed but not tracked: {after:?}");
    drop(tunnel_pub);
}

#[test]
fn remote_commands_are_ignored_unless_accept_commands_is_set() {
    let s = remote_daemon("remote_off", "", 30.0);
    let mut tunnel_cmd = open_remote_controller(&s);
    let mut seq = 1_000_000;
    let seen = play_remote_controller(&mut tunnel_cmd, &mut seq, 3.0);
    assert!(seen.setpoints > 0, "no setpoint copies: {seen:?}\n{}", s.daemon_output());
    assert_eq!((seen.answering_ours, seen.flagged_remote), (0, 0), "{seen:?}");
}

#[test]
fn every_remote_command_of_a_burst_is_taken_and_recorded() {
    // A link delivers remote commands in bursts (a bridge puts on the copy what arrived, Zenoh
    // batches), and each is a point of the commanded path, as a local controller's are. The
    // daemon took only the newest of a tick's: the path was a chord of the controller's, and
    // an outsider's recording held 5,649 of the 7,761 commands the bridge imported.
    let mut s = Scenario::new("remote_burst");
    s.config = remote_config(&s, "accept-commands = true\n");
    let recording = s.dir.join("burst.mcap");
    s.start_daemon_with(60.0, &["--record", recording.to_str().unwrap()]);
    let mut ports = open_remote_controller(&s);
    let (mut seq, mut sent) = (1_000_000, 0u64);
    // Bursts of five commands stamped 1 ms apart up to now, one burst every 5 ms.
    for _ in 0..200 {
        let now = messages::clock::monotonic_now_ns();
        for back in (0..5u64).rev() {
            seq += 1;
            let command = PoseCommand { stamp_ns: now - back * 1_000_000, ..eq16_command(seq) };
            ports.publish_command(&command).expect("publishing a remote command");
            sent += 1;
        }
        ports.receive_setpoints(|_| {}).expect("receiving the setpoint copy");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(200));
    s.stop_daemon(Duration::from_secs(10));
    let (_, replay) = s.replay(&recording, &[], TIMEOUT);
    assert_eq!(replay["identical"], true, "{replay:#}");
    let recorded = num(&replay, "commands_replayed.poses");
    assert_eq!(
        recorded,
        sent as f64,
        "remote commands recorded of {sent} sent: {replay:#}\n{}",
        s.daemon_output()
    );

    // Replayed with the config without `[remote]`: that daemon would not have followed them (a
    // replay gave them all the same and said IDENTICAL).
    let without = config_path(DEFAULT_CONFIG);
    let (_, replay) = s.replay(&recording, &[std::ffi::OsStr::new("--config"), without.as_os_str()], TIMEOUT);
    assert_eq!(replay["identical"], false, "{replay:#}");
    assert_eq!(num(&replay, "commands_replayed.poses"), 0.0, "{replay:#}");
    let why = replay["first_difference"]["why"].to_string();
    assert!(why.contains("remote.enabled: true ->"), "{replay:#}");
}
