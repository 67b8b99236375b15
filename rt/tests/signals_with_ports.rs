//! The stop flag in a real process beside dujd's iceoryx2 ports (`messages::ports`): opening
//! them leaves it in place, iceoryx2 still sees the signals, and a signal ends the loop
//! thread's sleep at once.
//!
//! Signal dispositions are process-wide, so the story is one sequential test (each test binary
//! is its own process).

mod common;

use std::sync::atomic::Ordering;
use std::time::Duration;

use dujd_rt::{
    install_stop_flag, send_stop_signal_to, stop_handlers_installed, Clock, MonotonicClock, StopSignal,
};
use messages::ports::{ControllerPorts, DaemonPorts};
use messages::testing::TestEnv;

use common::every_stop_signal_reaches_our_flag_and_iceoryx2;

#[test]
fn the_stop_flag_installed_before_the_ports_survives_them_and_chains_to_iceoryx2() {
    let env = TestEnv::new("sig");
    let flag = install_stop_flag().unwrap();
    assert!(stop_handlers_installed().unwrap(), "installed at once, on top of iceoryx2's");

    let _client = ControllerPorts::open(&env.config("ctl")).unwrap();
    let _daemon = DaemonPorts::open(&env.config("dujd")).unwrap();
    assert!(stop_handlers_installed().unwrap(), "still ours after DaemonPorts::open");

    // A later WaitSet/Node::wait cannot replace ours any more: iceoryx2's handlers exist.
    let node = env.node();
    node.wait(Duration::ZERO).unwrap();
    assert!(stop_handlers_installed().unwrap());

    every_stop_signal_reaches_our_flag_and_iceoryx2(flag, &node, || {});

    // A signal sent to the loop thread ends its absolute sleep early.
    let sleeper = std::thread::spawn(move || {
        let mut clock = MonotonicClock::with_stop_flag(flag);
        let deadline = clock.now_ns() + 600_000_000_000; // 10 min: only a signal ends it
        clock.sleep_until_ns(deadline);
        clock.now_ns() < deadline
    });
    // The signal may land just before the thread enters its sleep; repeat until it returns.
    while !sleeper.is_finished() {
        send_stop_signal_to(&sleeper, StopSignal::Terminate).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(sleeper.join().unwrap(), "the sleep ended before its deadline");
    flag.store(false, Ordering::SeqCst);
}
