//! Controllers: one at a time per daemon, a crashed one can be replaced, and a client without a
//! daemon says so.

use std::time::{Duration, Instant};

use dujd_tests::{num, status_count, Scenario};

const TIMEOUT: Duration = Duration::from_secs(60);
/// The line the client writes once the daemon answers.
const RUNNING: &str = "dujd answers on";

#[test]
fn a_second_controller_gets_a_clear_busy_error() {
    let mut s = Scenario::new("busy");
    s.start_daemon(30.0);
    let mut first = s.spawn_client(&["hold", "--duration", "4", "--json"]);
    first.wait_for_stderr(RUNNING, TIMEOUT);

    let second = s.run_client(&["hold", "--duration", "1"], TIMEOUT);
    assert_eq!(second.code(), Some(3), "second controller: {second:?}");
    let expected = format!("another controller already publishes on {}", s.command_service());
    assert!(second.stderr.contains(&expected), "stderr lacks {expected:?}:\n{}", second.stderr);
    assert!(
        second.stderr.contains(&format!("pid {}", first.pid())),
        "holder pid not named:\n{}",
        second.stderr
    );

    // The first controller was not disturbed.
    let first = first.finish(TIMEOUT);
    assert_eq!(first.code(), Some(0), "first controller: {}", first.stderr);
    let r = first.report();
    assert!(status_count(&r, "tracking") > 0, "{r:#}");
}

#[test]
fn a_client_killed_with_sigkill_and_restarted_is_served_again() {
    let mut s = Scenario::new("restart");
    s.start_daemon(40.0);
    let mut first = s.spawn_client(&["hold", "--duration", "30"]);
    first.wait_for_stderr(RUNNING, TIMEOUT);
    first.wait_for_stderr("tracked=", TIMEOUT); // a live line: it has been publishing for 1 s
    first.kill();

    // The dead client's publisher slot is freed by the next node's dead-node clean-up; should
    // that not have happened yet, the restarted client is refused as busy: retry for a while.
    let deadline = Instant::now() + Duration::from_secs(10);
    let second = loop {
        let run = s.run_client(&["hold", "--duration", "2", "--json"], TIMEOUT);
        if run.code() == Some(3) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(200));
            continue;
        }
        break run;
    };
    s.assert_exited_ok(&second, "restarted client");
    let r = second.report();
    assert!(num(&r, "setpoints.received") > 0.0, "{r:#}");
    assert!(status_count(&r, "tracking") > 0, "the restarted client's commands are not tracked: {r:#}");
    assert!(num(&r, "fk.checked") > 0.0, "{r:#}");
}

#[test]
fn a_client_without_a_daemon_says_that_no_setpoints_arrived() {
    let s = Scenario::new("nodaemon");
    let run = s.run_client(&["hold", "--duration", "1", "--wait", "1"], TIMEOUT);
    assert_eq!(run.code(), Some(4), "{run:?}");
    assert!(run.stderr.contains("no setpoints received"), "{}", run.stderr);
    assert!(run.stderr.contains("is dujd running"), "{}", run.stderr);
}
