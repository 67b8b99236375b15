//! What both signal tests check once their stop flag is chained to iceoryx2's handler (each
//! test binary is its own process: signal dispositions are process-wide).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use dujd_rt::{raise_stop_signal, stop_requested, StopSignal};
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;

/// Raises each stop signal in turn, after clearing `flag` and running `before`: each must reach
/// our flag and iceoryx2's handler (`node`'s wait reports a termination request). Leaves the flag
/// cleared.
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
        assert_eq!(
            node.wait(Duration::ZERO).unwrap_err(),
            NodeWaitFailure::TerminationRequest,
            "{sig:?} reached iceoryx2 through the chain"
        );
    }
    flag.store(false, Ordering::SeqCst);
}
