//! `with_signals_blocked`: the threads started inside block the process's asynchronous
//! signals (a library's worker never takes a Ctrl-C in its `epoll_wait`), the faults a thread
//! causes itself stay unblocked, and the caller's own mask is back afterwards.

use dujd_rt::{signal_blocked, with_signals_blocked};

/// What a thread sees of its mask: `SIGINT`, `SIGTERM`, `SIGUSR1`, `SIGRTMIN` blocked, and
/// `SIGSEGV` not.
fn mask_in_a_new_thread() -> [bool; 5] {
    std::thread::spawn(|| {
        [libc::SIGINT, libc::SIGTERM, libc::SIGUSR1, libc::SIGRTMIN(), libc::SIGSEGV].map(signal_blocked)
    })
    .join()
    .unwrap()
}

#[test]
fn threads_started_inside_block_the_signals_and_the_caller_gets_its_mask_back() {
    assert!(!signal_blocked(libc::SIGINT), "the test thread starts unblocked");
    let inside = with_signals_blocked(mask_in_a_new_thread).unwrap();
    assert_eq!(inside, [true, true, true, true, false], "SIGINT, SIGTERM, SIGUSR1, SIGRTMIN, SIGSEGV");
    assert!(!signal_blocked(libc::SIGINT) && !signal_blocked(libc::SIGTERM), "the caller's mask restored");
    assert_eq!(mask_in_a_new_thread(), [false; 5], "a thread started after: the caller's mask");
}

#[test]
fn the_mask_is_restored_when_the_closure_panics() {
    let caught = std::panic::catch_unwind(|| with_signals_blocked(|| panic!("inside")));
    assert!(caught.is_err());
    assert!(!signal_blocked(libc::SIGINT));
}
