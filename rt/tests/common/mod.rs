//! What both signal tests check once their stop flag is chained to iceoryx2's handler (each
//! test binary is its own process: signal dispositions are process-wide).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use dujd_rt::{raise_stop_signal, stop_requested, StopSignal};
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;

/// Raises each stop signal in turn, after clearing `flag` and running `before`: each must reach
/// our flag, and `SIGINT` and `SIGTERM` iceoryx2's handler too (`node`'s wait reports a
/// termination request; iceoryx2 takes only those two as one). Leaves the flag cleared.
pub fn every_stop_signal_reaches_our_flag_and_iceoryx2(
    flag: &AtomicBool,
    node: &Node<ipc::Service>,
    mut before: impl FnMut(),
) {
    for sig in StopSignal::ALL {
        flag.store(false, Ordering::SeqCst);
        before();
        raise_stop_signal(sig).unwrap();
        assert!(stop_requested(), "{sig:?} reached our flag");
        if matches!(sig, StopSignal::Interrupt | StopSignal::Terminate) {
            assert_eq!(
                node.wait(Duration::ZERO).unwrap_err(),
                NodeWaitFailure::TerminationRequest,
                "{sig:?} reached iceoryx2 through the chain"
            );
        }
    }
    for sig in dujd_rt::signal::realtime_signals() {
        flag.store(false, Ordering::SeqCst);
        assert_eq!(raise(sig), 0, "raising signal {sig}");
        assert!(stop_requested(), "real-time signal {sig} reached our flag");
    }
    flag.store(false, Ordering::SeqCst);
}

/// `raise(sig)` through signal-hook's safe wrapper: 0, or -1 on failure.
fn raise(sig: i32) -> i32 {
    signal_hook::low_level::raise(sig).map_or(-1, |()| 0)
}
