//! Signals to a daemon in motion: every signal whose default action would end `dujd run` either
//! brings the arm to rest under control (the `shutting-down` stop, the deadline log's `final`
//! record, exit 0 for `SIGINT`/`SIGTERM` and 128 + n for the others) or is ignored on purpose
//! (the daemon goes on as if nothing happened). The table and the reasons are in
//! `rt/src/signal.rs`. Signal numbers are Linux x86-64's.
//!
//! Each stop signal gets its own daemon (a stop ends it), started from a simulated drive's state
//! with a controller jumping between poses; the drive checks the whole stream, at its stamps and
//! one setpoint per cycle.

use std::time::Duration;

use dujd_tests::{num, Finished, Proc, Scenario};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(60);

/// Every stop signal: number, name, exit code.
const STOPS: [(i32, &str, i32); 13] = [
    (1, "SIGHUP", 129),
    (2, "SIGINT", 0),
    (3, "SIGQUIT", 131),
    (10, "SIGUSR1", 138),
    (12, "SIGUSR2", 140),
    (14, "SIGALRM", 142),
    (15, "SIGTERM", 0),
    (16, "SIGSTKFLT", 144),
    (24, "SIGXCPU", 152),
    (30, "SIGPWR", 158),
    (31, "SIGSYS", 159),
    (34, "SIGRTMIN", 162),
    (64, "SIGRTMAX", 192),
];

/// The signals ignored on purpose.
const IGNORED: [(i32, &str); 5] =
    [(13, "SIGPIPE"), (25, "SIGXFSZ"), (29, "SIGIO"), (26, "SIGVTALRM"), (27, "SIGPROF")];

fn within(motion: &Value) -> bool {
    motion["worst"]["ratio"].as_f64().is_none_or(|r| r <= 1.0 + 1e-6)
        && num(motion, "position_violations") == 0.0
}

/// A daemon from the drive's state, the drive, and a controller jumping every 400 ms; returns
/// once the arm has been moving for a while.
fn in_motion(s: &mut Scenario) -> (Proc, Proc) {
    s.start_daemon_with(60.0, &["--start-from", "state"]);
    let drive = s.spawn_client(&["--duration", "60", "--json", "drive"]);
    let controller = s.spawn_client(&["--duration", "60", "jump", "--every-ms", "400", "--seed", "5"]);
    std::thread::sleep(Duration::from_millis(2500));
    (drive, controller)
}

fn final_records(s: &Scenario) -> usize {
    let log = std::fs::read_to_string(s.deadline_log()).unwrap_or_default();
    log.lines().filter(|l| l.contains("\"event\":\"final\"")).count()
}

#[test]
fn every_stop_signal_brings_the_arm_to_rest_writes_the_final_record_and_names_itself_in_the_exit_code() {
    let mut failures = Vec::new();
    for (sig, name, code) in STOPS {
        let mut s = Scenario::new("signal");
        let (drive, mut controller) = in_motion(&mut s);
        let done: Finished = s.signal_daemon_and_wait(sig, TIMEOUT);
        controller.kill();
        let d = drive.stop_and_report();
        let stopping = d["stopping_by_status"]["shutting-down"].as_u64().unwrap_or(0);
        eprintln!(
            "{name}: exit {:?}, {stopping} stopping setpoints, last {} at rest {}, worst ratio at the stamps {:.4}, per cycle {:.4}",
            done.code(),
            d["last_status"],
            d["last_at_rest"],
            d["motion"]["worst"]["ratio"].as_f64().unwrap_or(0.0),
            d["motion_per_cycle"]["worst"]["ratio"].as_f64().unwrap_or(0.0),
        );
        let ok = done.code() == Some(code)
            && final_records(&s) == 1
            && d["last_status"] == "shutting-down"
            && d["last_at_rest"] == true
            && stopping > 0
            && within(&d["motion"])
            && within(&d["motion_per_cycle"]);
        if !ok {
            failures.push(format!(
                "{name}: exit {:?} (want {code}), final records {}, drive {d:#}\n{}",
                done.code(),
                final_records(&s),
                done.stderr
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn the_ignored_signals_change_nothing_and_the_daemon_still_stops_on_sigterm() {
    let mut s = Scenario::new("ignored");
    let (drive, mut controller) = in_motion(&mut s);
    for (sig, _) in IGNORED {
        s.signal_daemon(sig);
        std::thread::sleep(Duration::from_millis(200));
    }
    // Still running and still answering: the jump stream tracks on after all of them.
    std::thread::sleep(Duration::from_millis(1000));
    let done = s.signal_daemon_and_wait(15, TIMEOUT);
    controller.kill();
    let d = drive.stop_and_report();
    let names: Vec<&str> = IGNORED.iter().map(|(_, n)| *n).collect();
    assert_eq!(done.code(), Some(0), "after {names:?}, SIGTERM:\n{}", done.stderr);
    assert_eq!(final_records(&s), 1, "one run, one final record");
    assert_eq!(d["last_status"], "shutting-down", "{d:#}");
    assert_eq!(d["last_at_rest"], true, "{d:#}");
    assert!(within(&d["motion"]) && within(&d["motion_per_cycle"]), "{d:#}");
    assert_eq!(num(&d, "daemon_starts"), 1.0, "the daemon never restarted: {d:#}");
}
