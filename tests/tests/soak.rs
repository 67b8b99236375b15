//! Soak: `duj-client soak` replays the 60 s tour of the articulated arm's workspace into the
//! daemon and checks every setpoint; it follows a daemon that is killed and started again.
//!
//! The 60 s soak is the one long test of the suite. Its criteria are absolute: FK error of every
//! tracking setpoint under 1e-4 m, no joint step beyond velocity limit × period, and no setpoint
//! lost that the client drained in time for. The setpoint buffer is 256 ticks deep and the client
//! drains every 150 µs at SCHED_FIFO when granted; a client stalled for longer than 256 ticks
//! anyway (on this loaded VM a FIFO client lost 94 of 457,000 setpoints in 8 minutes with the
//! 16-deep buffer dujd had before) loses the
//! oldest setpoints, and those, told apart by the checker (`setpoints.lost_late_drain`), are
//! printed, not failed on: they measure the machine, not the daemon. Memory is not judged here: a minute is too short
//! for that (`scripts/soak-hour` is the memory check). Only the setpoint count has a wide margin
//! (half of what the rate promises): a liveness check, not a timing one.

use std::time::Duration;

use dujd_tests::{
    assert_lost_only_while_the_client_drained_late, num, status_count, timeline, trajectory_path, Finished,
    Scenario,
};
use serde_json::Value;

const TOUR: &str = "tour-articulated-fts.csv";
/// The soaks run the client at this SCHED_FIFO priority (granted as root; a warning otherwise):
/// a busy two-core machine must not delay its drains past the setpoint buffer's 256 ticks.
const CLIENT_FIFO_PRIORITY: &str = "10";
/// The line the client writes once the daemon answers.
const RUNNING: &str = "dujd answers on";

/// The absolute criteria: FK error of every tracking setpoint under 1e-4 m, no joint step
/// beyond velocity limit × period.
const TRACKING: [&str; 4] = ["--max-fk-error", "1e-4", "--max-step-violations", "0"];
/// The soaks that must pass run at SCHED_FIFO and report JSON.
const FIFO_JSON: [&str; 3] = ["--fifo-priority", CLIENT_FIFO_PRIORITY, "--json"];

fn tour() -> String {
    trajectory_path(TOUR).display().to_string()
}

/// `duj-client soak` replaying `tour` for `duration`, then the groups of `options` in order.
fn soak_args<'a>(tour: &'a str, duration: &'a str, options: &[&[&'a str]]) -> Vec<&'a str> {
    let mut args = vec!["soak", "--trajectory", tour, "--duration", duration];
    args.extend(options.concat());
    args
}

/// The report of a soak that must pass (exit code 0), with both sides' output on failure.
fn passed_report(s: &Scenario, run: &Finished) -> Value {
    assert_eq!(
        run.code(),
        Some(0),
        "duj-client soak failed (5 = a criterion failed):\n{}\n{}\n--- dujd stderr:\n{}",
        run.stdout,
        run.stderr,
        s.daemon_output()
    );
    let r = run.report();
    assert_eq!(r["pattern"], "soak", "{r:#}");
    assert_eq!(r["passed"], true, "{r:#}");
    r
}

/// The names of the criteria, each of which passed.
fn passed_criteria(r: &Value) -> Vec<String> {
    let criteria = r["criteria"].as_array().unwrap_or_else(|| panic!("no criteria: {r:#}"));
    for c in criteria {
        assert_eq!(c["pass"], true, "criterion failed: {c}");
    }
    criteria.iter().map(|c| c["name"].as_str().unwrap_or("?").to_owned()).collect()
}

/// A summary for the test log (`cargo test -- --nocapture`).
fn summary(r: &Value) -> String {
    let rss = &r["soak"]["rss"];
    format!(
        "{} s: setpoints={} lost={} (late drain {}) restarts={} (gap {} ticks) fk max={} m (checked {}) latency p50={} µs \
         p99={} µs daemon misses={} skipped={} rss start={} baseline={} end={} kB max receive gap={} ms restarts={}",
        r["duration_s"],
        r["setpoints"]["received"],
        r["setpoints"]["lost"],
        r["setpoints"]["lost_late_drain"],
        r["setpoints"]["daemon_restarts"],
        r["setpoints"]["restart_gap_ticks"],
        r["fk"]["max_m"],
        r["fk"]["checked"],
        r["latency"]["p50_us"],
        r["latency"]["p99_us"],
        r["loop_status"]["deadline_misses"],
        r["loop_status"]["skipped_periods"],
        rss["start_kb"],
        rss["processes"][0]["baseline_kb"],
        rss["end_kb"],
        r["setpoints"]["max_receive_gap_ms"],
        r["setpoints"]["restarts"],
    )
}

#[test]
fn a_60_s_soak_of_the_tour_loses_no_setpoint_and_tracks_every_pose_within_1e_4_m() {
    let mut s = Scenario::new("soak");
    s.start_daemon(120.0);
    let tour = tour();
    let run = s.run_client(&soak_args(&tour, "60", &[&TRACKING, &FIFO_JSON]), Duration::from_secs(150));
    let r = passed_report(&s, &run);
    eprintln!("soak: {}", summary(&r));

    assert_eq!(passed_criteria(&r), ["max-fk-error", "max-step-violations"]);
    assert_lost_only_while_the_client_drained_late(&r);
    assert!(num(&r, "fk.max_m") < 1e-4, "FK error above 1e-4 m: {r:#}");
    assert_eq!(num(&r, "fk.unmatched_tracking"), 0.0, "{r:#}");
    assert_eq!(num(&r, "joint_steps.violations"), 0.0, "{r:#}");
    assert_eq!(num(&r, "setpoints.non_finite_joints"), 0.0, "{r:#}");
    assert_eq!(num(&r, "setpoints.daemon_restarts"), 0.0, "{r:#}");
    // Liveness, not timing: at least half the setpoints 60 s at 1 kHz promise.
    let expected = num(&r, "soak.expected_setpoints");
    assert!(expected >= 0.99 * 60_000.0, "{r:#}");
    let received = num(&r, "setpoints.received");
    assert!(received >= 0.5 * expected, "{received} setpoints of {expected} expected: {r:#}");
    assert!(status_count(&r, "tracking") as f64 >= 0.5 * expected, "{r:#}");
    // Tracking, not chasing: after the start transient the setpoints are the solutions of the
    // commands (with poses stamped late by the client's jitter, the generator had chased the
    // noise at its acceleration limit and the client judged 1 in 5).
    assert!(num(&r, "fk.checked") >= 0.5 * received, "{received} received: {r:#}");
    assert!(num(&r, "fk.arrived_s") < 10.0, "{r:#}");
    assert!(num(&r, "soak.loops") > 0.99, "the 60 s tour was not replayed to its end: {r:#}");
    // The daemon was found through iceoryx2, and its memory read.
    assert_eq!(r["soak"]["pid_source"], "iceoryx2", "{r:#}");
    assert_eq!(r["soak"]["daemon_pids"], serde_json::json!([s.daemon_pid()]), "{r:#}");
    assert!(num(&r, "soak.rss.start_kb") > 0.0 && num(&r, "soak.rss.end_kb") > 0.0, "{r:#}");
    assert!(num(&r, "loop_status.ticks") > 0.0, "no LoopStatus received: {r:#}");
}

#[test]
fn a_soak_survives_a_daemon_killed_with_sigkill_and_started_again_on_the_same_prefixes() {
    let mut s = Scenario::new("soak-restart");
    s.start_daemon(60.0);
    let first = s.daemon_pid();
    let tour = tour();
    let restarts = ["--max-restarts", "1", "--min-setpoints", "1000"];
    // The restarted daemon starts again from `loop.home` and lands on the moving tour within
    // about a second; from then on its setpoints solve the commands like the first daemon's.
    let mut client = s.spawn_client(&soak_args(&tour, "12", &[&TRACKING, &restarts, &FIFO_JSON]));
    client.wait_for_stderr(RUNNING, Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(3));
    s.kill_daemon();
    std::thread::sleep(Duration::from_millis(500));
    s.start_daemon(60.0);
    let second = s.daemon_pid();
    client.wait_for_stderr("another daemon process took the setpoint publisher", Duration::from_secs(30));
    let run = client.finish(Duration::from_secs(60));
    let r = passed_report(&s, &run);
    eprintln!("soak across a restart: {}", summary(&r));

    assert_eq!(passed_criteria(&r), ["max-fk-error", "max-step-violations", "min-setpoints", "max-restarts"]);
    assert_eq!(num(&r, "setpoints.daemon_restarts"), 1.0, "{r:#}");
    assert_eq!(r["soak"]["daemon_pids"], serde_json::json!([first, second]), "{r:#}");
    // The gap spans the 0.5 s between kill and start plus the new daemon's start-up; it is
    // reported on its own and not counted as lost.
    let gap = num(&r, "setpoints.restart_gap_ticks");
    assert!(gap >= 400.0, "restart gap of {gap} ticks: {r:#}");
    let restart = &r["setpoints"]["restarts"][0];
    assert_eq!(num(restart, "gap_ticks"), gap, "{r:#}");
    assert_lost_only_while_the_client_drained_late(&r);
    // Both daemons answered, and the new one tracks the soak's commands.
    let expected = num(&r, "soak.expected_setpoints");
    let received = num(&r, "setpoints.received");
    assert!(received + gap >= 0.5 * expected, "{received} setpoints + {gap} gap of {expected}: {r:#}");
    assert_eq!(r["last_status"], "tracking", "{r:#}");
    let runs = timeline(&r);
    assert_eq!(runs.last().map(|(status, _)| status.as_str()), Some("tracking"), "{runs:?}");
    // Every setpoint the client judged solves its command, and most were judged: after each
    // daemon's landing on the tour, its setpoints are the solutions, not motion-limited.
    assert!(num(&r, "fk.max_m") < 1e-4, "{r:#}");
    assert!(num(&r, "fk.checked") >= 0.5 * received, "{received} received: {r:#}");
    assert_eq!(num(&r, "joint_steps.violations"), 0.0, "{r:#}");
    assert_eq!(num(&r, "motion.position_violations"), 0.0, "{r:#}");
    // LoopStatus from both processes, summed.
    assert_eq!(num(&r, "soak.loop_status.daemons"), 2.0, "{r:#}");
    let rss = r["soak"]["rss"]["processes"].as_array().unwrap_or_else(|| panic!("{r:#}"));
    assert_eq!(rss.len(), 2, "RSS of both daemon processes: {r:#}");
}

#[test]
fn a_soak_with_a_failed_criterion_exits_with_5_and_reports_which_one_failed() {
    let mut s = Scenario::new("soak-fail");
    s.start_daemon(30.0);
    let tour = tour();
    // 2 s at 1 kHz cannot bring ten million setpoints.
    let criteria = ["--max-lost", "1000", "--min-setpoints", "10000000"];
    let run = s.run_client(&soak_args(&tour, "2s", &[&criteria]), Duration::from_secs(60));
    assert_eq!(
        run.code(),
        Some(5),
        "{}\n{}\n--- dujd stderr:\n{}",
        run.stdout,
        run.stderr,
        s.daemon_output()
    );
    assert!(run.stdout.contains("PASS  max-lost <= 1000: measured "), "{}", run.stdout);
    assert!(run.stdout.contains("FAIL  min-setpoints >= 10000000: measured "), "{}", run.stdout);
    assert!(run.stdout.contains("result      FAIL"), "{}", run.stdout);
}
