//! Motion a drive accepts: the published setpoint stream stays within the configured velocity,
//! acceleration, jerk and position limits, by finite differences at the setpoints' stamps (the
//! checks of `duj-client`'s `motion_check`, run by the controller and by the simulated drive),
//! on every shipped trajectory and under an adversarial stream; a daemon starting from the
//! measured joint state publishes that state first, also after a crash far from home; a SIGTERM
//! brings a controlled stop before the process exits.
//!
//! The limits are asserted with a relative tolerance of 1e-6 (f64 rounding of positions of a
//! few rad, differenced three times at 1 kHz, is far below it). Timing is only checked where the
//! bound is the generator's own stop-time bound plus a wide margin.

use std::time::{Duration, Instant};

use dujd_tests::{config_path, num, status_count, trajectory_path, worst_ratio, Scenario};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(90);
/// Relative tolerance on the limits.
const TOLERANCE: f64 = 1e-6;

/// Every ratio of a `motion` report at most 1 + [`TOLERANCE`], no position violation.
fn assert_within_limits(motion: &Value, what: &str) {
    for quantity in ["velocity_ratio", "acceleration_ratio", "jerk_ratio"] {
        let ratios =
            motion[quantity].as_array().unwrap_or_else(|| panic!("{what}: no {quantity}: {motion:#}"));
        for (joint, r) in ratios.iter().enumerate() {
            let r = r.as_f64().unwrap();
            assert!(r <= 1.0 + TOLERANCE, "{what}: q{} {quantity} {r}: {:#}", joint + 1, motion["worst"]);
        }
    }
    assert_eq!(num(motion, "position_violations"), 0.0, "{what}: {motion:#}");
    assert_eq!(num(motion, "non_finite"), 0.0, "{what}: {motion:#}");
    assert!(num(motion, "setpoints") > 100.0, "{what}: hardly any setpoints: {motion:#}");
}

/// The largest ratio in a `motion` report.

#[test]
fn every_shipped_trajectory_is_streamed_within_the_limits_and_tracked_after_the_start() {
    let cases = [
        ("articulated-fts", "tour-articulated-fts", true),
        ("articulated-fts", "eq17-articulated-fts", true),
        ("articulated-fts", "singular-articulated-fts", false),
        ("articulated-l4-0", "eq17-articulated-l4-0", true),
        ("cartesian", "eq17-cartesian", true),
        ("cylindrical-1", "eq17-cylindrical-1", true),
        ("cylindrical-2", "eq17-cylindrical-2", true),
        ("spherical", "eq17-spherical", true),
    ];
    for (config, trajectory, tracked) in cases {
        let mut s = Scenario::new("traj");
        s.config = config_path(&format!("{config}.toml"));
        s.start_daemon(60.0);
        let file = trajectory_path(&format!("{trajectory}.csv"));
        let r = s.client_report(&["--duration", "10", "replay", file.to_str().unwrap()], TIMEOUT);
        let what = format!("{trajectory} on {config}");
        assert_within_limits(&r["motion"], &what);
        let (fk_max, limited_last) =
            (r["fk"]["max_m"].as_f64().unwrap_or(0.0), r["fk"]["motion_limited_last_s"].as_f64());
        eprintln!(
            "{what}: worst ratio {:.6} ({}), FK max {fk_max:.2e} m over {} checked, last motion-limited tracking setpoint at {limited_last:?} s",
            worst_ratio(&r["motion"]),
            r["motion"]["worst"]["quantity"],
            num(&r, "fk.checked"),
        );
        let after = r["fk"]["after_arrival_max_m"].as_f64();
        eprintln!(
            "{what}: arrived on the command at {:?} s; tracking error from then on, motion-limited setpoints included: {after:?} m",
            r["fk"]["arrived_s"].as_f64()
        );
        if tracked {
            // Every setpoint that claims to be the solution of the commanded path (not limited,
            // not extrapolated) solves it: to f64 precision (the daemon refines the IK target by
            // Newton steps) where the daemon had every command the client sent. Its command
            // buffer holds 32 (Qos::COMMAND); with 4, a CI host stall once dropped commands and
            // the path became a chord of the client's, 21 µm off on cylindrical-2. On a loaded
            // host the client skips deadlines, and their `seq` with them: numbered on, its exact
            // stamps gave the daemon's command clock a tilted grid it took for a while (43 µm off
            // on cylindrical-1 in a landing CI; `command_clock`'s third-difference floor).
            assert!(fk_max < 1e-7, "{what}: FK error {fk_max} m: {r:#}");
            let arrived = r["fk"]["arrived_s"].as_f64();
            assert!(arrived.is_some_and(|t| t < 5.0), "{what}: arrived at {arrived:?} s: {r:#}");
            // The daemon follows the commands' path by their stamps, 2 ms behind, so arrival
            // jitter no longer reaches the generator; the error left is printed above (µm here,
            // ≤ 1e-4 m in daemon/tests/command_jitter.rs under simulated jitter and stalls). A
            // host stall longer than the 30 ms extrapolation stops the path and costs a catch-up
            // (1.1 mm seen once with two test suites on this two-vCPU machine, the daemon
            // skipping 447 periods). This bound only catches a gross regression on a shared CI
            // machine; the 1e-4 m claim is asserted by daemon/tests/command_jitter.rs, where
            // the jitter is simulated and the result does not depend on the host's load.
            // A controller silent past the stale timeout (the client descheduled for 100 ms:
            // a 103 ms latency maximum, 3 ticks holding-stale, 11 mm once in a local CI run with
            // two builds beside it) has the arm stopped, as it must, and caught up afterwards:
            // that catch-up is the controller's absence, not tracking, and is not judged.
            let stale = num(&r, "loop_status.stale_ticks");
            if stale > 0.0 {
                eprintln!("{what}: {stale} ticks holding-stale (the client fell silent): the catch-up after it not judged");
            } else {
                assert!(after.is_some_and(|e| e < 5e-3), "{what}: tracking error {after:?} m: {r:#}");
            }
        }
    }
}

#[test]
fn an_adversarial_stream_with_a_killed_controller_and_a_sigterm_stays_within_the_limits() {
    let mut s = Scenario::new("adversary");
    s.start_daemon_with(120.0, &["--start-from", "state"]);
    // The drive plays the robot and checks every setpoint across everything that follows.
    let drive = s.spawn_client(&["--duration", "100", "--json", "--drive-lag-ms", "3", "drive"]);
    // Far jumps, bad values, unreachable poses and a silence (stale).
    let r = s.client_report(
        &[
            "--duration",
            "5",
            "--inject",
            "nan-at=600..800",
            "--inject",
            "unnormalised-quaternion-at=1400..1500",
            "--inject",
            "out-of-reach-at=2000..2400",
            "--pause-after",
            "3",
            "--pause-for",
            "0.6",
            "jump",
            "--every-ms",
            "350",
        ],
        TIMEOUT,
    );
    assert_within_limits(&r["motion"], "jumps, faults and a pause");
    for status in ["rejected", "unreachable", "holding-stale", "tracking"] {
        assert!(status_count(&r, status) > 0, "no {status} setpoint: {r:#}");
    }
    // Far alternation at 20 Hz, and the controller killed with SIGKILL in the middle of it.
    let mut controller = s.spawn_client(&["--duration", "30", "jump", "--every-ms", "50"]);
    std::thread::sleep(Duration::from_millis(2500));
    controller.kill();
    std::thread::sleep(Duration::from_millis(1500));
    // Moving again, then SIGTERM: the daemon stops the arm before it exits.
    let mut controller = s.spawn_client(&["--duration", "30", "jump", "--every-ms", "400"]);
    std::thread::sleep(Duration::from_millis(1200));
    let asked = Instant::now();
    s.stop_daemon(Duration::from_secs(10));
    let stop_s = asked.elapsed().as_secs_f64();
    controller.kill();
    let d = drive.stop_and_report();
    eprintln!(
        "drive: {} setpoints, worst ratio {:.6}, SIGTERM to exit {stop_s:.3} s, last status {}",
        num(&d, "setpoints_received"),
        worst_ratio(&d["motion"]),
        d["last_status"]
    );
    assert_within_limits(&d["motion"], "the whole run as the drive saw it");
    assert_eq!(num(&d, "daemon_starts"), 1.0, "{d:#}");
    assert_eq!(d["first_setpoint_errors"][0].as_f64(), Some(0.0), "{d:#}");
    assert_eq!(d["last_status"], "shutting-down", "{d:#}");
    assert_eq!(d["last_at_rest"], true, "the daemon exited before the arm was at rest: {d:#}");
    // The stop from at most π rad/s under 4 rad/s² and 100 rad/s³ takes under a second; the
    // loop allows the generator's bound plus 0.1 s. 5 s is a liveness bound on a busy machine.
    assert!(stop_s < 5.0, "SIGTERM to exit took {stop_s} s");
}

#[test]
fn a_daemon_killed_far_from_home_restarts_from_the_measured_state_without_a_jump() {
    let mut s = Scenario::new("restart");
    s.start_daemon_with(120.0, &["--start-from", "state"]);
    let drive = s.spawn_client(&["--duration", "100", "--json", "drive"]);
    // Far from home: a jump stream moves the arm for a while; the daemon is killed mid-motion.
    let mut controller = s.spawn_client(&["--duration", "30", "jump", "--every-ms", "1500", "--seed", "11"]);
    std::thread::sleep(Duration::from_millis(3000));
    s.kill_daemon();
    controller.kill();
    std::thread::sleep(Duration::from_millis(500));
    s.start_daemon_with(120.0, &["--start-from", "state"]);
    let r = s.client_report(&["--duration", "3", "circle"], TIMEOUT);
    assert_within_limits(&r["motion"], "after the restart");
    let d = drive.stop_and_report();
    assert_within_limits(&d["motion"], "the drive's view, reset at the restart");
    assert_eq!(num(&d, "daemon_starts"), 2.0, "{d:#}");
    let errors: Vec<f64> =
        d["first_setpoint_errors"].as_array().unwrap().iter().map(|e| e.as_f64().unwrap()).collect();
    assert_eq!(errors, [0.0, 0.0], "a first setpoint was not the measured state: {d:#}");
    // The second daemon started where the first had left the arm, far from home.
    let starts = d["start_positions"].as_array().unwrap();
    let moved = (0..6)
        .map(|i| (starts[1][i].as_f64().unwrap() - starts[0][i].as_f64().unwrap()).abs())
        .fold(0.0, f64::max);
    eprintln!("restart {moved:.3} rad from home, first setpoint errors {errors:?}");
    assert!(moved > 0.2, "the arm was still near home at the restart ({moved} rad): {d:#}");
}
