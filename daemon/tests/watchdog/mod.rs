//! Waiting for a spawned `dujd` with a bound: a hang fails the test instead of blocking the
//! suite (shared by the tests that spawn the binary and must never wait forever on it).

use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

/// How long a spawned `dujd` may run before the test calls it hung.
pub const HANG: Duration = Duration::from_secs(120);

/// Waits for `child`; past [`HANG`] kills it and panics naming `what`.
pub fn wait_or_kill(child: &mut Child, what: &str) -> ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status;
        }
        if start.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} hung: still running after {HANG:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
