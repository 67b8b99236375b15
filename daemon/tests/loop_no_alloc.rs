//! The loop tick allocates nothing: 10,000 real ticks (controller, iceoryx2 ports, logger
//! rings) in-process, with a controller thread publishing poses, under dujd's own global
//! allocator. After warm-up no request from the loop thread reaches the system allocator.
//!
//! iceoryx2 0.10 still asks for one small block per send (an `Rc`, upstream issue #101); on the
//! loop thread those requests are served from its preallocated block pool (`dujd::rt::alloc`),
//! and the test checks they stay bounded: at most one per published message.

mod io_support;

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use dujd::config::Config;
use dujd::io::ClientPorts;
use dujd::log::StartInfo;
use dujd::rt::{alloc, Clock, MonotonicClock, RtPoolAllocator, Wake};
use dujd::run::Daemon;
use io_support::TestEnv;
use kinematics::Joints;
use messages::{PoseCommand, SetpointStatus};

#[global_allocator]
static ALLOCATOR: RtPoolAllocator = RtPoolAllocator;

#[test]
fn loop_tick_allocates_nothing_after_warm_up() {
    let env = TestEnv::new("loopalloc");
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/articulated-fts.toml"));
    let config = Config::load(path).unwrap();
    let info = StartInfo {
        manipulator: config.name.clone(),
        config: path.display().to_string(),
        rate_hz: 1000.0,
        period_ns: 1_000_000,
        deadline_ns: 1_000_000,
        cpu: -1,
        priority: 0,
        summary_interval_ns: 1_000_000_000,
    };
    let (sender, logger) = dujd::log::start(info, 65_536).unwrap();
    let shared = Arc::clone(&sender.shared);
    shared.started.store(true, Ordering::Release);
    let mut daemon = Daemon::new(&config, &env.config("loop_daemon"), sender).unwrap();

    // A controller on its own thread: a slow circle around a reachable pose.
    let running = Arc::new(AtomicBool::new(true));
    let client_cfg = env.config("loop_client");
    let center = config.manipulator.forward(&Joints::new(0.4, 1.6, -1.5, 2.0, 0.3, 0.6));
    let run_flag = Arc::clone(&running);
    let client = std::thread::spawn(move || {
        let mut ports = ClientPorts::open(&client_cfg).unwrap();
        let q = center.quaternion_xyzw();
        let mut seq = 0u64;
        while run_flag.load(Ordering::Relaxed) {
            seq += 1;
            let a = seq as f64 * 1e-3;
            let p = center.position + nalgebra::Vector3::new(0.02 * a.cos(), 0.02 * a.sin(), 0.0);
            let cmd = PoseCommand {
                seq,
                stamp_ns: dujd::rt::monotonic_now_ns(),
                position_m: p.into(),
                orientation_xyzw: q,
                ..PoseCommand::default()
            };
            let _ = ports.publish_command(&cmd);
            let _ = ports.receive_setpoints(|_| {});
            std::thread::sleep(std::time::Duration::from_micros(500));
        }
    });

    RtPoolAllocator::enter_pool_mode();
    let clock = MonotonicClock::new();
    let mut tick = |k: u64| {
        let now = clock.now_ns();
        let wake = Wake { tick: k, scheduled_ns: now, woke_ns: now, wake_lateness_ns: 0, skipped_periods: 0 };
        let report = daemon.tick(&wake, &clock);
        std::thread::sleep(std::time::Duration::from_micros(200));
        report
    };
    // Warm-up: connections, the first commands, the pool's steady state.
    let mut tracking = 0;
    for k in 0..2000 {
        tick(k);
    }
    let system_before = alloc::system_allocations_in_pool_mode();
    let pool_before = alloc::pool_hits();
    for k in 2000..12_000 {
        let r = tick(k);
        if r.setpoint.setpoint_status() == Some(SetpointStatus::Tracking) {
            tracking += 1;
        }
    }
    let system = alloc::system_allocations_in_pool_mode() - system_before;
    let pooled = alloc::pool_hits() - pool_before;
    RtPoolAllocator::leave_pool_mode();
    running.store(false, Ordering::Relaxed);
    client.join().unwrap();
    shared.stop.store(true, Ordering::Release);
    logger.join().unwrap();
    eprintln!("10,000 ticks: {system} system allocations, {pooled} pool-served blocks, {tracking} tracking");
    assert!(tracking > 5_000, "the controller was tracking: {tracking}");
    assert_eq!(system, 0, "requests from the loop thread reached the system allocator");
    // One setpoint per tick and a status every 100 ticks: at most one block per send.
    assert!(pooled <= 10_100, "{pooled} pool-served blocks for 10,100 sends");
}
