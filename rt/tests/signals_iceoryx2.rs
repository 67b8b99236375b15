//! What iceoryx2 0.10 itself does to `SIGINT`/`SIGTERM` (it replaces the handler it finds on its
//! first wait), and that `install_stop_flag` after it chains to iceoryx2's handler. No dujd
//! ports here: this pins down the library behaviour that `dujd_rt::signal` is built around.
//!
//! iceoryx2 installs its handlers once per process, so the story is one sequential test (each
//! test binary is its own process).

mod common;

use std::time::Duration;

use dujd_rt::{
    install_stop_flag, raise_stop_signal, stop_handlers_installed, stop_signal_disposition,
    SignalDisposition, StopSignal,
};
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use messages::testing::TestEnv;

use common::every_stop_signal_reaches_our_flag_and_iceoryx2;

fn disposition() -> SignalDisposition {
    stop_signal_disposition(StopSignal::Interrupt).unwrap()
}

#[test]
fn iceoryx2_replaces_a_handler_on_its_first_wait_and_install_after_it_chains() {
    let env = TestEnv::new("sigiox");
    assert_eq!(disposition(), SignalDisposition::Default);

    // Nodes, services and ports leave signals alone, and so does a wait under `Disabled`.
    let quiet = NodeBuilder::new()
        .config(&env.iceoryx_config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let service = quiet
        .service_builder(&"probe/signals".try_into().unwrap())
        .publish_subscribe::<u64>()
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let subscriber = service.subscriber_builder().create().unwrap();
    publisher.send_copy(1).unwrap();
    assert!(subscriber.receive().unwrap().is_some());
    quiet.wait(Duration::ZERO).unwrap();
    assert_eq!(disposition(), SignalDisposition::Default);

    // The first wait of a node with the default mode installs iceoryx2's handlers over
    // whatever was there (here the default action).
    let node = env.node();
    assert_eq!(disposition(), SignalDisposition::Default, "creation is quiet");
    node.wait(Duration::ZERO).unwrap();
    assert_eq!(disposition(), SignalDisposition::Other);
    assert_eq!(stop_signal_disposition(StopSignal::Terminate).unwrap(), SignalDisposition::Other);
    assert!(!stop_handlers_installed().unwrap());

    // Now SIGINT does not terminate the process: iceoryx2 only records it.
    raise_stop_signal(StopSignal::Interrupt).unwrap();
    assert_eq!(node.wait(Duration::ZERO).unwrap_err(), NodeWaitFailure::TerminationRequest);

    // Installing the stop flag now chains to iceoryx2's handler: both see every stop signal,
    // and later waits leave it in place.
    let flag = install_stop_flag().unwrap();
    assert!(core::ptr::eq(install_stop_flag().unwrap(), flag), "idempotent");
    assert!(stop_handlers_installed().unwrap());
    every_stop_signal_reaches_our_flag_and_iceoryx2(flag, &node, || {
        node.wait(Duration::ZERO).unwrap();
        assert!(stop_handlers_installed().unwrap());
    });
}
