//! The loop tick allocates nothing: 10,000 real ticks (controller, iceoryx2 ports, logger
//! rings) in-process, with a controller thread publishing poses, under dujd's own global
//! allocator. After warm-up no request from the loop thread reaches the system allocator.
//!
//! iceoryx2 0.10 still asks for one small block per send (an `Rc`, upstream issue #101); on the
//! loop thread those requests are served from its preallocated block pool (`dujd_rt::alloc`),
//! and the test checks they stay bounded: at most one per published message.
//!
//! The controller jumps between two far poses now and then, so the tracked branch fails and
//! full solves run (the resumable job path); a second phase drives the controller alone with a
//! budget that allows one unit of work a tick, so jobs spread over many ticks (`solving`), and
//! checks it allocates nothing at all, not even from the pool. A third phase starts a controller
//! from a drive's joint state and runs the trajectory generator through tracking, jumps, a stale
//! command, bad states and the shutdown stop: nothing allocated either. A second test runs the
//! tick with `[remote]` enabled: the remote copies published, remote commands followed, then
//! dropped for a local controller: no system allocation either.
//!
//! Both loop tests run with the flight recorder on (`dujd run --record`): the tick hands every
//! command, joint state, status, setpoint and its times to the recording's ring without
//! allocating; the recording holds every tick (none lost) and `dujd replay` finds every
//! setpoint bit for bit.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use dujd::control::{Controller, TickInput};
use dujd::counters::Counters;
use dujd::log::StartInfo;
use dujd::record::RecordSink;
use dujd::replay::ReplayOptions;
use dujd::run::{Daemon, Peers};
use dujd_rt::{alloc, Clock, MonotonicClock, RtPoolAllocator, Wake};
use dujd_settings::Config;
use kinematics::Joints;
use messages::ports::{ControllerPorts, PortConfig};
use messages::testing::TestEnv;
use messages::{JointSetpoint, JointState, PoseCommand, SetpointStatus};

#[global_allocator]
static ALLOCATOR: RtPoolAllocator = RtPoolAllocator;

use dujd_test_support::pose_command;
/// The daemon on `config` (loaded from `path`), with its logger thread writing the deadline log
/// to nothing and the flight recording to `record`.
fn start_daemon(
    config: &Config,
    path: &Path,
    env: &TestEnv,
    record: &Path,
) -> (Daemon, Arc<dujd::log::SharedStats>, std::thread::JoinHandle<dujd::log::RunTotals>) {
    let info = StartInfo {
        manipulator: config.name().to_owned(),
        config: path.display().to_string(),
        rate_hz: 1000.0,
        period_ns: 1_000_000,
        deadline_ns: 1_000_000,
        cpu: -1,
        priority: 0,
        summary_interval_ns: 1_000_000_000,
    };
    let recording_info = dujd::record::recording_info(config, dujd_rt::monotonic_now_ns());
    let sink = RecordSink::create(record.to_owned(), &recording_info, dujd::record::limits(config)).unwrap();
    let (sender, logger) = dujd::log::start(info, std::io::sink(), 65_536, Some(sink)).unwrap();
    let shared = Arc::clone(&sender.shared);
    shared.started.store(true, Ordering::Release);
    (Daemon::new(config, &env.config("loop_daemon"), sender).unwrap(), shared, logger)
}

/// The recording of a test's run, in the temporary directory.
fn record_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("dujd-loopalloc-{name}-{}.mcap", std::process::id()))
}

/// The recording holds every one of the `ticks` ticks, none lost, and replays bit for bit.
fn check_recording(totals: &dujd::log::RunTotals, path: &Path, ticks: u64) {
    let end = totals.recording.clone().expect("recording on").expect("the recording closed");
    assert_eq!((end.ticks, end.ticks_lost, end.write_errors), (ticks, 0, 0), "{end:?}");
    let report = dujd::replay::replay(&ReplayOptions { file: path.to_owned(), config: None }).unwrap();
    eprintln!("{}", dujd::replay::render(&report));
    assert!(report.identical && report.ticks_identical == ticks, "{report:?}");
    assert!(report.setpoints_identical > ticks / 2, "{report:?}");
    let _ = std::fs::remove_file(path);
}

/// The allocation counters are process-wide: the two tests must not run at the same time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn loop_tick_allocates_nothing_after_warm_up() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let env = TestEnv::new("loopalloc");
    let path = &dujd_test_support::default_config_path();
    let config = Config::load(path).unwrap();
    let record = record_path("local");
    let (mut daemon, shared, logger) = start_daemon(&config, path, &env, &record);

    // A controller on its own thread: a slow circle around a reachable pose, jumping to a far
    // one and back every 400 commands (the tracked branch fails there: full solves).
    let running = Arc::new(AtomicBool::new(true));
    let client_cfg = env.config("loop_client");
    let centers = [
        config.manipulator().forward(&Joints::new(0.4, 1.6, -1.5, 2.0, 0.3, 0.6)),
        config.manipulator().forward(&Joints::new(-0.4, 1.3, -1.2, 1.6, -0.2, 0.4)),
    ];
    let run_flag = Arc::clone(&running);
    let client = std::thread::spawn(move || {
        let mut ports = ControllerPorts::open(&client_cfg).unwrap();
        let mut seq = 0u64;
        while run_flag.load(Ordering::Relaxed) {
            seq += 1;
            let center = centers[(seq / 400 % 2) as usize];
            let a = seq as f64 * 1e-3;
            let p = center.position + nalgebra::Vector3::new(0.02 * a.cos(), 0.02 * a.sin(), 0.0);
            let cmd = PoseCommand {
                position_m: p.into(),
                ..pose_command(seq, dujd_rt::monotonic_now_ns(), &center)
            };
            let _ = ports.publish_command(&cmd);
            let _ = ports.receive_setpoints(|_| {});
            std::thread::sleep(std::time::Duration::from_micros(500));
        }
    });

    RtPoolAllocator::enter_pool_mode();
    let clock = MonotonicClock::new();
    let tick = |daemon: &mut Daemon, k: u64| {
        let now = clock.now_ns();
        let wake = Wake { tick: k, scheduled_ns: now, woke_ns: now, wake_lateness_ns: 0, skipped_periods: 0 };
        let report = daemon.tick(&wake, &clock, false);
        std::thread::sleep(std::time::Duration::from_micros(200));
        (report, daemon.counters().full_solves)
    };
    // Warm-up: connections, the first commands, the pool's steady state. Connecting a peer
    // allocates (iceoryx2 builds the connection's file names), and a loaded machine may start
    // the client's thread late: warm up until it is there, connect, and tick on a while.
    let mut tracking = 0;
    let mut k = 0;
    while k < 2000 || !(daemon.peers().command_publishers == 1 && daemon.peers().setpoint_subscribers >= 1) {
        assert!(k < 60_000, "the client never appeared: {:?}", daemon.peers());
        tick(&mut daemon, k);
        k += 1;
    }
    daemon.update_connections();
    for _ in 0..200 {
        tick(&mut daemon, k);
        k += 1;
    }
    let solves_before = daemon.counters().full_solves;
    let system_before = alloc::system_allocations_in_pool_mode();
    let pool_before = alloc::pool_hits();
    let mut solves_after = solves_before;
    for k in k..k + 10_000 {
        let (r, solves) = tick(&mut daemon, k);
        solves_after = solves;
        if r.setpoint.setpoint_status() == Some(SetpointStatus::Tracking) {
            tracking += 1;
        }
    }
    let system = alloc::system_allocations_in_pool_mode() - system_before;
    let pooled = alloc::pool_hits() - pool_before;
    let full_solves = solves_after - solves_before;

    // The controller alone, one unit of a full solve a tick: jobs spread over many ticks.
    let mut controller = Controller::new(&config);
    let mut budget = || false;
    let mut statuses = [0u64; SetpointStatus::ALL.len()];
    let mut now = 0;
    let mut counted = Counters::default();
    let mut drive = |k: u64, controller: &mut Controller, statuses: Option<&mut [u64]>| {
        now += 1_000_000;
        let center = centers[(k / 300 % 2) as usize];
        let cmd = pose_command(k, now, &center);
        let d = controller.tick(&TickInput { commands: &[cmd], ..TickInput::at(now) }, &mut budget);
        if let Some(s) = statuses {
            s[d.status as usize] += 1;
        }
        d
    };
    for k in 0..600 {
        counted.count(&drive(k, &mut controller, None));
    }
    let system_before = alloc::system_allocations_in_pool_mode();
    let pool_before = alloc::pool_hits();
    let multi_before = counted.multi_tick_solves;
    for k in 600..6_600 {
        let d = drive(k, &mut controller, Some(&mut statuses[..]));
        counted.count(&d);
    }
    let job_system = alloc::system_allocations_in_pool_mode() - system_before;
    let job_pooled = alloc::pool_hits() - pool_before;
    let multi = counted.multi_tick_solves - multi_before;

    // Started from a drive's joint state: the state echoes the setpoints (a bad one now and
    // then), commands jump, stop (stale) and go on, and the run ends with the shutdown stop.
    let from_state = config.clone().with_start_from(dujd_settings::StartFrom::State);
    let mut c = Controller::new(&from_state);
    let mut budget = || true;
    let mut state = JointState {
        positions: config.control_loop().home.into(),
        valid: JointState::VALID_POSITIONS | JointState::VALID_VELOCITIES,
        ..JointState::default()
    };
    let mut now = 0;
    let mut state_ticks = |k: u64, c: &mut Controller| {
        now += 1_000_000;
        state.seq = k;
        let mut s = state;
        if k % 97 == 0 {
            s.positions[2] = f64::NAN;
        }
        let center = centers[(k / 700 % 2) as usize];
        let cmd = pose_command(k, now, &center);
        // Silent from 2500 to 2700: the command goes stale.
        let cmd = (k % 2500 > 200 || k < 2500).then_some(cmd);
        let d = c.tick(
            &TickInput {
                commands: cmd.as_slice(),
                states: std::slice::from_ref(&s),
                shutting_down: k > 3_500,
                periods: 1 + k % 2,
                ..TickInput::at(now)
            },
            &mut budget,
        );
        if d.publish {
            state.positions = d.setpoint.positions;
            state.velocities = d.setpoint.velocities;
        }
        d
    };
    for k in 0..300 {
        state_ticks(k, &mut c);
    }
    let system_before = alloc::system_allocations_in_pool_mode();
    let pool_before = alloc::pool_hits();
    let mut seen = std::collections::HashSet::new();
    let mut seen_codes = [false; 16];
    for k in 300..4_000 {
        let d = state_ticks(k, &mut c);
        seen_codes[d.status as usize] = true;
    }
    let state_system = alloc::system_allocations_in_pool_mode() - system_before;
    let state_pooled = alloc::pool_hits() - pool_before;
    for (code, s) in seen_codes.iter().enumerate() {
        if *s {
            seen.insert(SetpointStatus::from_u32(code as u32));
        }
    }
    RtPoolAllocator::leave_pool_mode();
    running.store(false, Ordering::Relaxed);
    client.join().unwrap();
    shared.stop.store(true, Ordering::Release);
    let totals = logger.join().unwrap();
    check_recording(&totals, &record, daemon.counters().ticks);
    eprintln!(
        "10,000 ticks: {system} system allocations, {pooled} pool-served blocks, {tracking} tracking, {full_solves} full solves"
    );
    eprintln!(
        "6,000 controller ticks on no budget: {job_system} system allocations, {job_pooled} pool-served blocks, statuses {statuses:?}, {multi} solves over several ticks"
    );
    // Enough tracking ticks that the tracking path ran many times under the counting allocator.
    // How many of the 10,000 track depends on how the two threads were scheduled (holding-stale
    // while the controller thread is starved for 100 ms, solving while a full solve is preempted
    // past its budget), so the bar is a tenth, not a majority.
    assert!(tracking > 1_000, "the controller was tracking: {tracking}");
    assert!(full_solves > 0, "the jumps forced no full solve");
    assert_eq!(
        system,
        0,
        "requests from the loop thread reached the system allocator ({} of them small ones that found the pool empty; sizes of the last: {:?})",
        alloc::pool_empty_requests(),
        alloc::recent_system_request_sizes()
    );
    // One setpoint per tick and a status every 100 ticks: at most one block per send.
    assert!(pooled <= 10_100, "{pooled} pool-served blocks for 10,100 sends");
    assert!(statuses[SetpointStatus::Solving as usize] > 0, "no tick held as solving: {statuses:?}");
    assert!(statuses[SetpointStatus::Tracking as usize] > 0, "no tick tracked: {statuses:?}");
    assert!(multi > 0, "no full solve spread over several ticks");
    assert_eq!((job_system, job_pooled), (0, 0), "the job path allocated");
    eprintln!("3,700 ticks from a drive's state: {state_system} system allocations, statuses {seen:?}");
    for s in [SetpointStatus::Tracking, SetpointStatus::HoldingStale, SetpointStatus::ShuttingDown] {
        assert!(seen.contains(&Some(s)), "{s:?} never ran: {seen:?}");
    }
    assert!(c.at_rest(), "the shutdown stop did not finish");
    assert_eq!((state_system, state_pooled), (0, 0), "the generator and drive path allocated");
}

/// The tick with `[remote]` enabled: the remote copies published every tick (setpoint, joint
/// state, status), the remote command drained and arbitrated, remote commands followed while no
/// local controller runs and dropped once one does. Nothing reaches the system allocator after
/// warm-up, and the pool serves at most one block per send.
#[test]
fn loop_tick_with_the_remote_copies_allocates_nothing_after_warm_up() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let env = TestEnv::new("loopalloc_remote");
    let path = &dujd_test_support::default_config_path();
    // The shipped file with the remote copies on, following remote commands.
    let text = std::fs::read_to_string(path).unwrap();
    let text = format!("{text}\n[remote]\nenabled = true\naccept-commands = true\nsetpoint-every = 1\n");
    let config = Config::parse(&text, path).unwrap().with_start_from(dujd_settings::StartFrom::State);
    let record = record_path("remote");
    let (mut daemon, shared, logger) = start_daemon(&config, path, &env, &record);

    let center = config.manipulator().forward(&Joints::new(0.4, 1.6, -1.5, 2.0, 0.3, 0.6));
    let command = move |seq: u64| {
        let a = seq as f64 * 1e-3;
        PoseCommand {
            seq,
            stamp_ns: dujd_rt::monotonic_now_ns(),
            position_m: (center.position + nalgebra::Vector3::new(0.02 * a.cos(), 0.02 * a.sin(), 0.0))
                .into(),
            orientation_xyzw: center.quaternion_xyzw(),
            ..PoseCommand::default()
        }
    };
    let running = Arc::new(AtomicBool::new(true));
    let local_on = Arc::new(AtomicBool::new(false));
    // The remote controller (as a tunnel would deliver it), and a drive publishing the joint
    // state, so the state copy is published too.
    let (run_flag, remote_cfg) =
        (Arc::clone(&running), PortConfig { remote: true, ..env.config("loop_remote") });
    let home = config.control_loop().home;
    let remote = std::thread::spawn(move || {
        let mut ports = ControllerPorts::open(&remote_cfg).unwrap();
        let mut seq = 1_000_000u64;
        let mut flagged = 0u64;
        while run_flag.load(Ordering::Relaxed) {
            seq += 1;
            let _ = ports.publish_command(&command(seq));
            let _ = ports.receive_setpoints(|sp| {
                if sp.flags & JointSetpoint::FLAG_REMOTE_COMMAND != 0 {
                    flagged += 1;
                }
            });
            std::thread::sleep(std::time::Duration::from_micros(500));
        }
        flagged
    });
    let (run_flag, local_flag, local_cfg) =
        (Arc::clone(&running), Arc::clone(&local_on), env.config("loop_client"));
    let local = std::thread::spawn(move || {
        while !local_flag.load(Ordering::Relaxed) {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        let mut ports = ControllerPorts::open(&local_cfg).unwrap();
        let mut seq = 0u64;
        while run_flag.load(Ordering::Relaxed) {
            seq += 1;
            let _ = ports.publish_command(&command(seq));
            let _ = ports.receive_setpoints(|_| {});
            std::thread::sleep(std::time::Duration::from_micros(500));
        }
    });
    let (run_flag, drive_cfg) = (Arc::clone(&running), env.config("loop_drive"));
    let drive = std::thread::spawn(move || {
        let mut ports = messages::ports::DrivePorts::open(&drive_cfg).unwrap();
        let mut state = JointState {
            positions: home.into(),
            valid: JointState::VALID_POSITIONS,
            ..JointState::default()
        };
        while run_flag.load(Ordering::Relaxed) {
            state.seq += 1;
            let _ = ports.receive_setpoints(|sp| state.positions = sp.positions);
            let _ = ports.publish_state(&state);
            std::thread::sleep(std::time::Duration::from_micros(500));
        }
    });

    RtPoolAllocator::enter_pool_mode();
    let clock = MonotonicClock::new();
    let mut flagged_ticks = [0u64; 2];
    let counters_now = |d: &Daemon| *d.counters();
    let tick = |daemon: &mut Daemon, k: u64| {
        let now = clock.now_ns();
        let wake = Wake { tick: k, scheduled_ns: now, woke_ns: now, wake_lateness_ns: 0, skipped_periods: 0 };
        let report = daemon.tick(&wake, &clock, false);
        std::thread::sleep(std::time::Duration::from_micros(200));
        report
    };
    // Warm-up: connections, the first remote commands. A loaded machine may start the peers'
    // threads late, and connecting a peer allocates (iceoryx2 builds the connection's file
    // names): warm up until every peer is there, then connect them all and tick on a while.
    let until_connected = |daemon: &mut Daemon, mut k: u64, ready: &dyn Fn(&Peers) -> bool| {
        let start = k;
        while k < start + 2000 || !ready(&daemon.peers()) {
            assert!(k < start + 60_000, "the peers never all appeared: {:?}", daemon.peers());
            tick(daemon, k);
            k += 1;
        }
        daemon.update_connections();
        for _ in 0..200 {
            tick(daemon, k);
            k += 1;
        }
        k
    };
    let warm = until_connected(&mut daemon, 0, &|p| {
        p.state_publishers == 1
            && p.remote_command_publishers == 1
            && p.setpoint_subscribers >= 1
            && p.remote_setpoint_subscribers >= 1
    });
    let system_before = alloc::system_allocations_in_pool_mode();
    let pool_before = alloc::pool_hits();
    // Remote commands alone; then a local controller starts, and once its commands arrive
    // (remote ones dropped) the last 4,000 ticks must follow it only.
    // The ticks that connect the new local controller allocate (iceoryx2 connects a new peer
    // lazily, as with any controller that appears): they are not counted.
    let mut k = warm;
    while k < warm + 4000 {
        let r = tick(&mut daemon, k);
        if r.setpoint.flags & JointSetpoint::FLAG_REMOTE_COMMAND != 0 {
            flagged_ticks[0] += 1;
        }
        k += 1;
    }
    let mut system = alloc::system_allocations_in_pool_mode() - system_before;
    let mut pooled = alloc::pool_hits() - pool_before;
    local_on.store(true, Ordering::Relaxed);
    let connect_start = k;
    while counters_now(&daemon).remote_commands_ignored < 50 && k < connect_start + 40_000 {
        tick(&mut daemon, k);
        k += 1;
    }
    // The local controller's setpoint subscriber too (the drive's is the other).
    k = until_connected(&mut daemon, k, &|p| p.command_publishers == 1 && p.setpoint_subscribers >= 2);
    let connect_ticks = k - connect_start;
    let system_before = alloc::system_allocations_in_pool_mode();
    let pool_before = alloc::pool_hits();
    let last = k + 4000;
    while k < last {
        let r = tick(&mut daemon, k);
        if r.setpoint.flags & JointSetpoint::FLAG_REMOTE_COMMAND != 0 {
            flagged_ticks[1] += 1;
        }
        k += 1;
    }
    let ticks = k - warm - connect_ticks;
    system += alloc::system_allocations_in_pool_mode() - system_before;
    pooled += alloc::pool_hits() - pool_before;
    RtPoolAllocator::leave_pool_mode();
    let counters = *daemon.counters();
    running.store(false, Ordering::Relaxed);
    let flagged_seen = remote.join().unwrap();
    local.join().unwrap();
    drive.join().unwrap();
    shared.stop.store(true, Ordering::Release);
    let totals = logger.join().unwrap();
    check_recording(&totals, &record, counters.ticks);
    eprintln!(
        "{ticks} ticks with the remote copies ({connect_ticks} more while the local controller connected, not counted): {system} system allocations, {pooled} pool-served blocks, remote-flagged setpoints {flagged_ticks:?} (before / after the local controller took over), {counters:?}, {flagged_seen} flagged copies seen remotely"
    );
    assert_eq!(
        system,
        0,
        "requests from the loop thread reached the system allocator ({} of them small ones that found the pool empty; sizes of the last: {:?})",
        alloc::pool_empty_requests(),
        alloc::recent_system_request_sizes()
    );
    // Two setpoints (local + copy), one state copy per tick, two status messages every 100 ticks.
    let sends = 3 * ticks + 2 * ticks.div_ceil(100);
    assert!(pooled <= sends, "{pooled} pool-served blocks for at most {sends} sends");
    assert!(
        flagged_ticks[0] > 0 && counters.remote_commands_accepted > 0,
        "remote commands never followed: {counters:?}"
    );
    assert_eq!(flagged_ticks[1], 0, "a remote command was followed while the local controller ran");
    assert!(
        counters.remote_commands_ignored > 0,
        "remote commands were never dropped for the local controller"
    );
    assert!(flagged_seen > 0, "no flagged setpoint copy reached the remote controller");
}

/// Twists, jogs and the guards on the controller alone, on the cell with a tool, a mount, a
/// fence and the self-collision guard (`config/articulated-fts-cell.toml`): twists in both
/// frames into the fence (decelerate, halt, the published-state brake) and back, a pure
/// rotation, a 1e6 m/s twist (speed-limited), rejected twists (NaN, frame garbage), a stale
/// twist's stop, a jog taking over, a jog into a joint limit, kinds alternating, a pose stream
/// taking over at the end. Nothing allocated, not even from the pool.
#[test]
fn twist_and_jog_ticks_allocate_nothing() {
    use messages::{JointJogCommand, TwistCommand};
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let config = Config::load(&dujd_test_support::config_path("articulated-fts-cell.toml")).unwrap();
    let mut c = Controller::new(&config);
    let mut budget = || true;
    let ms = 1_000_000u64;
    let home = config.frames().tool_in_world(&config.manipulator().forward(&config.control_loop().home));
    let mut statuses = [0u64; SetpointStatus::ALL.len()];
    let mut counters = Counters::default();
    // The command of tick k (None: silence).
    let input = |k: u64, now: u64| -> (Option<TwistCommand>, Option<JointJogCommand>, Option<PoseCommand>) {
        let twist = |linear: [f64; 3], angular: [f64; 3], frame: u32| TwistCommand {
            seq: k,
            stamp_ns: now,
            linear_m_s: linear,
            angular_rad_s: angular,
            frame,
            flags: 0,
        };
        let jog =
            |v: [f64; 6], mask: u32| JointJogCommand { seq: k, stamp_ns: now, velocities: v, mask, flags: 0 };
        match k {
            0..3_000 => (Some(twist([0.15, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD)), None, None),
            3_000..4_500 => (Some(twist([-0.1, 0.0, 0.05], [0.0; 3], TwistCommand::FRAME_WORLD)), None, None),
            4_500..6_000 => (Some(twist([0.0; 3], [0.0, 0.0, 0.4], TwistCommand::FRAME_TOOL)), None, None),
            6_000..6_500 => (Some(twist([-1e6, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD)), None, None),
            6_500..6_510 => {
                let mut t = twist([0.0, f64::NAN, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD);
                if k % 2 == 0 {
                    t.frame = 9;
                }
                (Some(t), None, None)
            }
            6_510..8_000 => (None, None, None),
            8_000..10_500 => (None, Some(jog([0.0, 0.0, 0.0, 0.0, 0.6, 0.0], 0b1_0000)), None),
            10_500..11_000 => {
                // Kinds alternating: the jog stays followed.
                if k % 2 == 0 {
                    (Some(twist([0.0, 0.1, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD)), None, None)
                } else {
                    (None, Some(jog([0.0, 0.0, 0.0, 0.0, -0.3, 0.0], 0b1_0000)), None)
                }
            }
            11_000..12_500 => (None, None, None),
            _ => (None, None, Some(pose_command(k, now, &home))),
        }
    };
    let mut now = 0;
    let mut run = |range: std::ops::Range<u64>, statuses: &mut [u64], counters: &mut Counters| {
        for k in range {
            now += ms;
            let (t, j, p) = input(k, now);
            let d = c.tick(
                &TickInput {
                    twists: t.as_slice(),
                    jogs: j.as_slice(),
                    commands: p.as_slice(),
                    ..TickInput::at(now)
                },
                &mut budget,
            );
            statuses[d.status as usize] += 1;
            counters.count(&d);
        }
    };
    RtPoolAllocator::enter_pool_mode();
    run(0..200, &mut statuses, &mut counters);
    let system_before = alloc::system_allocations_in_pool_mode();
    let pool_before = alloc::pool_hits();
    run(200..14_000, &mut statuses, &mut counters);
    let system = alloc::system_allocations_in_pool_mode() - system_before;
    let pooled = alloc::pool_hits() - pool_before;
    RtPoolAllocator::leave_pool_mode();
    let ran: Vec<_> = SetpointStatus::ALL.iter().filter(|s| statuses[**s as usize] > 0).collect();
    eprintln!(
        "13,800 twist/jog ticks on the cell: {system} system allocations, {pooled} pool-served blocks; statuses {ran:?}; {} guard stops, {} kind switches, {} refused",
        counters.teleop.guard_stops, counters.teleop.kind_switches, counters.teleop.kind_refused_commands
    );
    for s in [
        SetpointStatus::Tracking,
        SetpointStatus::DecelerateFence,
        SetpointStatus::HaltFence,
        SetpointStatus::Rejected,
        SetpointStatus::HoldingStale,
        SetpointStatus::DecelerateJointLimit,
        SetpointStatus::HaltJointLimit,
    ] {
        assert!(statuses[s as usize] > 0, "{s:?} never ran: {ran:?}");
    }
    assert!(counters.teleop.kind_switches >= 2 && counters.teleop.kind_refused_commands > 0, "{counters:?}");
    assert!(counters.teleop.speed_limited_ticks > 0);
    assert_eq!((system, pooled), (0, 0), "the twist, jog and guard path allocated");
}
