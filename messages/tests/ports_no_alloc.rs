//! Do the per-tick port calls allocate? A counting global allocator, armed per call and per
//! thread, measures each call of a daemon/client round trip after a warm-up.
//!
//! What was found (iceoryx2 0.10, `ipc::Service`), and is asserted exactly so that a change in
//! either direction is noticed:
//! - `Subscriber::receive` (so `latest_command`, `drain_states`, `receive_setpoints` of the
//!   controller and the drive, `latest_status`): zero.
//! - Every loan (`loan_uninit`, and `send_copy`, which loans): exactly one heap block, freed
//!   again by the `send` of the same call. It is the `Rc<ChunkMutInnerSharedState>` that
//!   `SampleMutUninit::new` creates through `ChunkMutSharedState::new`
//!   (`Service::ArcThreadSafetyPolicy::new`, `SingleThreaded` = `Rc::new`), about 48 bytes.
//!   No iceoryx2 0.10 publish API avoids it. The same-size block is freed and taken again every
//!   tick, so glibc serves it from the thread's tcache: no lock, no system call, no new page.
//! - The first send or receive that meets a new peer connects to it lazily (opens its shared
//!   memory): tens of allocations on that tick, unless `update_connections` ran before.
//!
//! Run with `--nocapture` to see the per-call table.

use std::sync::{Mutex, MutexGuard, PoisonError};

use dujd_alloc_counter::{reset, Counting};
use messages::ports::{ControllerPorts, DaemonPorts, DrivePorts};
use messages::testing::{topic_builder, TestEnv};
use messages::{
    CommandKind, JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, TwistCommand,
};

/// What is being measured on the current thread: an `alloc_counter` section (0, nothing armed,
/// is "off").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
enum Section {
    LatestCommand = 1,
    PublishSetpoint,
    PublishStatus,
    PublishCommand,
    ReceiveSetpoints,
    LatestStatus,
    DrainStates,
    PublishState,
    DriveReceiveSetpoints,
    Other,
    DrainVelocityCommands,
}

const SECTIONS: usize = 12;
const NAMES: [&str; SECTIONS] = [
    "off",
    "daemon latest_command",
    "daemon publish_setpoint",
    "daemon publish_status",
    "client publish_command",
    "client receive_setpoints",
    "client latest_status",
    "daemon drain_states",
    "drive publish_state",
    "drive receive_setpoints",
    "other",
    "daemon drain_twists/jogs",
];

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` with `s` armed on this thread.
fn measured<R>(s: Section, f: impl FnOnce() -> R) -> R {
    dujd_alloc_counter::measured(s as usize, f)
}

fn allocs(s: Section) -> u64 {
    dujd_alloc_counter::allocs(s as usize)
}

fn frees(s: Section) -> u64 {
    dujd_alloc_counter::frees(s as usize)
}

fn report(title: &str, iterations: u64) {
    eprintln!("{title} ({iterations} iterations):");
    for (i, name) in NAMES.iter().enumerate().skip(1) {
        eprintln!(
            "  {:<26} allocs {:>6}  frees {:>6}",
            name,
            dujd_alloc_counter::allocs(i),
            dujd_alloc_counter::frees(i)
        );
    }
}

/// The counters are process-wide: the tests of this file take turns.
static SERIAL: Mutex<()> = Mutex::new(());

/// This test's turn with the counters, until the guard drops (a test that failed before still
/// hands the turn on).
fn take_turn() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(PoisonError::into_inner)
}

fn command(seq: u64) -> PoseCommand {
    PoseCommand { seq, stamp_ns: seq, ..PoseCommand::default() }
}

/// Cycles run before anything is measured: the first sends and receives connect to their peers.
const WARM_UP: u64 = 100;
/// Cycles measured in the steady state.
const N: u64 = 10_000;

/// Runs `cycle` for seqs `1..=WARM_UP`, resets the counters, then runs it for the next `N` seqs:
/// what the counters hold afterwards is the steady state, printed under `title`.
fn warm_up_then_measure(title: &str, mut cycle: impl FnMut(u64)) {
    for seq in 1..=WARM_UP {
        cycle(seq);
    }
    reset();
    for seq in WARM_UP + 1..=WARM_UP + N {
        cycle(seq);
    }
    report(title, N);
}

/// One round trip with every call measured in its own section.
fn round_trip(daemon: &mut DaemonPorts, client: &mut ControllerPorts, seq: u64) {
    measured(Section::PublishCommand, || client.publish_command(&command(seq))).unwrap();
    let got = measured(Section::LatestCommand, || daemon.latest_command()).unwrap();
    assert_eq!(got.map(|c| c.seq), Some(seq));
    let sp = JointSetpoint { seq, command_seq: seq, ..JointSetpoint::default() };
    measured(Section::PublishSetpoint, || daemon.publish_setpoint(&sp)).unwrap();
    let status = LoopStatus { seq, ..LoopStatus::default() };
    measured(Section::PublishStatus, || daemon.publish_status(&status)).unwrap();
    let mut last = 0;
    let n = measured(Section::ReceiveSetpoints, || client.receive_setpoints(|s| last = s.seq)).unwrap();
    assert_eq!((n, last), (1, seq));
    let st = measured(Section::LatestStatus, || client.latest_status()).unwrap();
    assert_eq!(st.map(|s| s.seq), Some(seq));
}

#[test]
fn after_warm_up_receives_never_allocate_and_each_send_takes_one_transient_block() {
    let _turn = take_turn();
    let env = TestEnv::new("noalloc");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    warm_up_then_measure("steady state", |seq| round_trip(&mut daemon, &mut client, seq));

    // Polling for new peers when there are none is free too.
    for _ in 0..1_000 {
        measured(Section::Other, || daemon.update_connections());
    }
    eprintln!("1000 update_connections with no new peer: {} allocations", allocs(Section::Other));
    assert_eq!(allocs(Section::Other), 0, "update_connections allocated");

    assert_eq!(allocs(Section::LatestCommand), 0, "latest_command allocated");
    assert_eq!(allocs(Section::ReceiveSetpoints), 0, "receive_setpoints allocated");
    assert_eq!(allocs(Section::LatestStatus), 0, "latest_status allocated");
    // One transient block per send, freed within the same call (see the module docs).
    for s in [Section::PublishSetpoint, Section::PublishStatus, Section::PublishCommand] {
        assert_eq!(allocs(s), N, "{}: allocations", NAMES[s as usize]);
        assert_eq!(frees(s), N, "{}: frees", NAMES[s as usize]);
    }
}

#[test]
fn after_warm_up_the_state_receive_and_the_drive_receive_never_allocate_and_publish_state_takes_one_block() {
    let _turn = take_turn();
    let env = TestEnv::new("noalloc_drive");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut drive = DrivePorts::open(&env.config("drive")).unwrap();
    warm_up_then_measure("drive steady state", |seq| {
        let state = JointState { seq, valid: JointState::VALID_POSITIONS, ..JointState::default() };
        measured(Section::PublishState, || drive.publish_state(&state)).unwrap();
        let mut got = None;
        let n = measured(Section::DrainStates, || daemon.drain_states(|s| got = Some(s.seq))).unwrap();
        assert_eq!((n, got), (1, Some(seq)));
        let sp = JointSetpoint { seq, ..JointSetpoint::default() };
        measured(Section::Other, || daemon.publish_setpoint(&sp)).unwrap();
        let mut last = 0;
        let n =
            measured(Section::DriveReceiveSetpoints, || drive.receive_setpoints(|s| last = s.seq)).unwrap();
        assert_eq!((n, last), (1, seq));
    });
    assert_eq!(allocs(Section::DrainStates), 0, "drain_states allocated");
    assert_eq!(allocs(Section::DriveReceiveSetpoints), 0, "the drive's receive_setpoints allocated");
    assert_eq!(allocs(Section::PublishState), N, "publish_state: allocations");
    assert_eq!(frees(Section::PublishState), N, "publish_state: frees");
}

#[test]
fn after_warm_up_draining_twists_and_jogs_never_allocates() {
    let _turn = take_turn();
    let env = TestEnv::new("noalloc_velocity");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut teleop = ControllerPorts::open_kind(&env.config("teleop"), CommandKind::Twist).unwrap();
    let mut pendant = ControllerPorts::open_kind(&env.config("pendant"), CommandKind::Jog).unwrap();
    warm_up_then_measure("velocity commands steady state", |seq| {
        teleop.publish_twist(&TwistCommand { seq, ..TwistCommand::default() }).unwrap();
        pendant.publish_jog(&JointJogCommand { seq, ..JointJogCommand::default() }).unwrap();
        let (mut twist, mut jog) = (0, 0);
        let n = measured(Section::DrainVelocityCommands, || {
            daemon.drain_twists(|t| twist = t.seq).unwrap() + daemon.drain_jogs(|j| jog = j.seq).unwrap()
        });
        assert_eq!((n, twist, jog), (2, seq, seq));
    });
    assert_eq!(allocs(Section::DrainVelocityCommands), 0, "drain_twists/drain_jogs allocated");
}

#[test]
fn meeting_a_new_peer_allocates_on_that_call_unless_connections_are_updated_first() {
    let _turn = take_turn();
    let env = TestEnv::new("newsub");
    let mut daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    for seq in 1..=WARM_UP {
        round_trip(&mut daemon, &mut client, seq);
    }

    // A monitor subscribes mid-run (outside any measured section).
    let node = env.node();
    let service = topic_builder::<JointSetpoint>(&node, &env.names.setpoint).open().unwrap();
    let monitor = service.subscriber_builder().create().unwrap();

    reset();
    let sp = JointSetpoint::default();
    measured(Section::PublishSetpoint, || daemon.publish_setpoint(&sp)).unwrap();
    let lazily = allocs(Section::PublishSetpoint);
    measured(Section::PublishSetpoint, || daemon.publish_setpoint(&sp)).unwrap();
    let after = allocs(Section::PublishSetpoint) - lazily;
    eprintln!("publish_setpoint meeting a new subscriber: {lazily} allocations; next call: {after}");
    assert!(monitor.receive().unwrap().is_some(), "the monitor is connected");
    assert!(lazily > 1, "connecting lazily allocates");
    assert_eq!(after, 1, "steady again: one transient block per send");

    // A subscriber that never reads: its buffer overflows (safe overflow), still one per send.
    reset();
    for _ in 0..1_000 {
        measured(Section::PublishSetpoint, || daemon.publish_setpoint(&sp)).unwrap();
    }
    eprintln!("1000 publish_setpoint into a full buffer: {} allocations", allocs(Section::PublishSetpoint));
    assert_eq!(allocs(Section::PublishSetpoint), 1_000);

    // Another subscriber, this time connected by update_connections outside the tick.
    let monitor2 = service.subscriber_builder().create().unwrap();
    measured(Section::Other, || daemon.update_connections());
    reset();
    measured(Section::PublishSetpoint, || daemon.publish_setpoint(&sp)).unwrap();
    let prepared = allocs(Section::PublishSetpoint);
    eprintln!("publish_setpoint after update_connections: {prepared} allocations");
    assert!(monitor2.receive().unwrap().is_some(), "the second monitor is connected");
    assert_eq!(prepared, 1, "connected beforehand: only the transient block");

    // A subscriber leaving: the daemon's next send notices the closed connection.
    drop(monitor);
    drop(monitor2);
    reset();
    measured(Section::PublishSetpoint, || daemon.publish_setpoint(&sp)).unwrap();
    eprintln!(
        "publish_setpoint after two subscribers left: {} allocations, {} frees",
        allocs(Section::PublishSetpoint),
        frees(Section::PublishSetpoint)
    );

    // A controller restarting: the daemon's subscriber meets a new publisher.
    drop(client);
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    measured(Section::Other, || client.publish_command(&command(1))).unwrap();
    reset();
    let got = measured(Section::LatestCommand, || daemon.latest_command()).unwrap();
    eprintln!(
        "latest_command meeting a new controller: {} allocations (got {:?})",
        allocs(Section::LatestCommand),
        got.map(|c| c.seq)
    );
    // The same with update_connections first.
    drop(client);
    let mut client = ControllerPorts::open(&env.config("ctl")).unwrap();
    measured(Section::Other, || client.publish_command(&command(1))).unwrap();
    measured(Section::Other, || daemon.update_connections());
    reset();
    let got = measured(Section::LatestCommand, || daemon.latest_command()).unwrap();
    eprintln!(
        "latest_command after update_connections: {} allocations (got {:?})",
        allocs(Section::LatestCommand),
        got.map(|c| c.seq)
    );
    assert_eq!(allocs(Section::LatestCommand), 0);
    measured(Section::Other, || client.publish_command(&command(2))).unwrap();
    reset();
    let got = measured(Section::LatestCommand, || daemon.latest_command()).unwrap();
    assert_eq!(got.map(|c| c.seq), Some(2));
    assert_eq!(allocs(Section::LatestCommand), 0, "steady again");
}
