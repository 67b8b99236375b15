//! A host stall as the drive receives it: the daemon is stopped (`SIGSTOP`) for 10 ms, 100 ms
//! and 1 s in the middle of a jump stream, at 1 kHz and 10 kHz, starting from a simulated
//! drive's state. The drive checks every setpoint in both views: at the setpoints' stamps, and
//! one setpoint per cycle, as a drive in cyclic position mode takes them whatever the time
//! between their arrivals. Both must stay within the limits: after a stall the stream goes on
//! from the last setpoint, one period of motion per setpoint (`daemon/src/stream.rs`); a stall
//! beyond `loop.stall-timeout-ms` (50 ms) is a `stalled` fault with a controlled stop. The drive
//! state stays consistent: one daemon start, and no following-error or stale-state fault.

use std::time::Duration;

use dujd_tests::{config_path, num, worst_ratio, Scenario, DEFAULT_CONFIG};

const TIMEOUT: Duration = Duration::from_secs(60);

/// The shipped config at `rate_hz`, written into the scenario's directory.
fn config_at(s: &Scenario, rate_hz: u32) -> std::path::PathBuf {
    let text = std::fs::read_to_string(config_path(DEFAULT_CONFIG)).expect("shipped config");
    let text = text.replace("rate-hz = 1000", &format!("rate-hz = {rate_hz}"));
    let path = s.dir.join(format!("articulated-fts-{rate_hz}.toml"));
    std::fs::write(&path, text).expect("writing the config");
    path
}

#[test]
fn a_stopped_daemon_resumes_one_period_of_motion_per_setpoint_and_a_long_stall_is_a_controlled_stop() {
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for rate_hz in [1000, 10_000] {
        for stall_ms in [10u64, 100, 1000] {
            let mut s = Scenario::new("stall");
            s.config = config_at(&s, rate_hz);
            s.start_daemon_with(60.0, &["--start-from", "state"]);
            let drive = s.spawn_client(&["--duration", "60", "--json", "drive"]);
            let mut controller =
                s.spawn_client(&["--duration", "60", "jump", "--every-ms", "700", "--seed", "3"]);
            // In motion, then stopped for stall_ms, then on for a while.
            std::thread::sleep(Duration::from_millis(2600));
            s.signal_daemon(19);
            std::thread::sleep(Duration::from_millis(stall_ms));
            s.signal_daemon(18);
            std::thread::sleep(Duration::from_millis(3000));
            let done = s.signal_daemon_and_wait(15, TIMEOUT);
            controller.kill();
            let d = drive.stop_and_report();
            let stalled = d["stopping_by_status"]["stalled"].as_u64().unwrap_or(0);
            let faults: u64 = ["following-error", "state-stale"]
                .iter()
                .map(|f| d["stopping_by_status"][*f].as_u64().unwrap_or(0))
                .sum();
            let row = format!(
                "{rate_hz} Hz, SIGSTOP {stall_ms} ms: worst ratio at the stamps {:.4}, per cycle {:.4}; {stalled} `stalled` stopping setpoints; {faults} drive-fault setpoints; exit {:?}",
                worst_ratio(&d["motion"]),
                worst_ratio(&d["motion_per_cycle"]),
                done.code()
            );
            eprintln!("{row}");
            rows.push(row.clone());
            let want_fault = stall_ms > 50;
            let ok = worst_ratio(&d["motion"]) <= 1.0 + 1e-6
                && worst_ratio(&d["motion_per_cycle"]) <= 1.0 + 1e-6
                && num(&d["motion"], "position_violations") == 0.0
                && num(&d["motion_per_cycle"], "position_violations") == 0.0
                && (stalled > 0) == want_fault
                && faults == 0
                && num(&d, "daemon_starts") == 1.0
                && d["last_at_rest"] == true
                && done.code() == Some(0)
                // The operator is told on stderr (once a summary interval), naming the fault.
                && done.stderr.contains("fault(s) began in the last") == want_fault
                && done.stderr.contains("(last: stalled)") == want_fault;
            if !ok {
                failures.push(format!("{row}\n{d:#}\n{}", done.stderr));
            }
        }
    }
    eprintln!("{}", rows.join("\n"));
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
