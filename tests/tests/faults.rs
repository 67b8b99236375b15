//! Faults: stale commands, malformed commands and unreachable poses make the daemon hold with
//! the right status, and it tracks again as soon as good commands return.

use std::time::Duration;

use dujd_tests::{assert_daemon_answered_throughout, num, status_count, timeline, Scenario};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(60);

/// Index of the last timeline run with status `name`.
fn last_run(runs: &[(String, u64)], name: &str) -> Option<usize> {
    runs.iter().rposition(|(s, _)| s == name)
}

/// Whether a tracking run follows index `i` in the timeline.
fn tracking_after(runs: &[(String, u64)], i: usize) -> bool {
    runs[i + 1..].iter().any(|(s, n)| s == "tracking" && *n > 0)
}

/// The statuses of the setpoints answering the injected `kind`.
fn answered<'a>(r: &'a Value, kind: &str) -> &'a serde_json::Map<String, Value> {
    r["faults"]
        .as_array()
        .and_then(|f| f.iter().find(|f| f["kind"] == kind))
        .and_then(|f| f["answered"].as_object())
        .unwrap_or_else(|| panic!("no fault report for {kind}: {r:#}"))
}

#[test]
fn a_stale_command_leads_to_holding_stale_and_tracking_resumes_after_it() {
    let mut s = Scenario::new("stale");
    s.start_daemon(30.0);
    // The default stale timeout is 100 ms; the pause is 500 ms.
    let r =
        s.client_report(&["hold", "--duration", "3", "--pause-after", "1", "--pause-for", "0.5"], TIMEOUT);

    assert!(num(&r, "paused_commands") > 0.0, "{r:#}");
    assert!(status_count(&r, "holding-stale") > 0, "never holding-stale: {r:#}");
    let runs = timeline(&r);
    let stale = last_run(&runs, "holding-stale").unwrap_or_else(|| panic!("{runs:?}"));
    assert!(tracking_after(&runs, stale), "no tracking after holding-stale: {runs:?}");
    assert_eq!(r["last_status"], "tracking", "{r:#}");
    assert_daemon_answered_throughout(&r);
}

#[test]
fn bad_commands_are_rejected_and_the_next_good_command_is_tracked() {
    let mut s = Scenario::new("rejected");
    s.start_daemon(30.0);
    // Runs of 50 bad commands (50 ms at 1 kHz: shorter than the stale timeout), 0.5 s apart,
    // the last 1.3 s before the end (a client starved by a loaded host sends fewer commands
    // than 1 kHz × 3 s: 1944 once at load 10).
    let injections = [("nan", 700), ("infinity", 1200), ("zero-quaternion", 1700)];
    let mut args = vec!["hold".to_owned(), "--duration".to_owned(), "3".to_owned()];
    for (kind, at) in injections {
        args.extend(["--inject".to_owned(), format!("{kind}-at={at}..{}", at + 50)]);
    }
    let r = s.client_report(&args.iter().map(String::as_str).collect::<Vec<_>>(), TIMEOUT);

    assert!(status_count(&r, "rejected") > 0, "never rejected: {r:#}");
    let mut answered_kinds = 0;
    for (kind, at) in injections {
        // An injection the client never reached cannot be judged: `seq` counts periods, sent or
        // skipped (a client starved by a loaded host skips deadlines).
        if num(&r, "commands_sent") + num(&r, "publish_deadlines_skipped") < f64::from(at + 50) {
            eprintln!("{kind}: not sent in full ({} commands sent), not judged", num(&r, "commands_sent"));
            continue;
        }
        let answered = answered(&r, kind);
        assert!(
            answered.keys().all(|status| status == "rejected"),
            "setpoints answering {kind} commands: {answered:?}"
        );
        answered_kinds += usize::from(!answered.is_empty());
    }
    // A rejected run for every injection the daemon answered. A daemon at normal priority that
    // is not scheduled for the whole 50 ms of an injection (a loaded VM stalls that long now and
    // then) takes only the good command after it and answers none of the bad ones: that says
    // nothing about rejecting, so such an injection is not asked for.
    let runs = timeline(&r);
    let rejected_runs = runs.iter().filter(|(s, _)| s == "rejected").count();
    assert!(answered_kinds >= 1, "no injection answered at all: {r:#}");
    assert!(rejected_runs >= answered_kinds, "expected a rejected run per answered injection: {runs:?}");
    let last = last_run(&runs, "rejected").unwrap_or_else(|| panic!("{runs:?}"));
    assert!(tracking_after(&runs, last), "no tracking after the last rejected command: {runs:?}");
    assert_eq!(r["last_status"], "tracking", "{r:#}");
    assert_daemon_answered_throughout(&r);
    assert_eq!(num(&r, "joint_steps.violations"), 0.0, "{r:#}");
}

#[test]
fn far_out_of_reach_commands_are_unreachable_and_the_next_good_command_is_tracked() {
    let mut s = Scenario::new("unreachable");
    s.start_daemon(30.0);
    let r =
        s.client_report(&["hold", "--duration", "2.5", "--inject", "out-of-reach-at=1000..1050"], TIMEOUT);

    assert!(status_count(&r, "unreachable") > 0, "never unreachable: {r:#}");
    let answered = answered(&r, "out-of-reach");
    // A full solve that does not fit in a tick's budget answers `solving` first.
    assert!(
        answered.keys().all(|status| status == "unreachable" || status == "solving"),
        "answers to out-of-reach commands: {answered:?}"
    );
    assert!(answered.contains_key("unreachable"), "answers to out-of-reach commands: {answered:?}");
    let runs = timeline(&r);
    let last = last_run(&runs, "unreachable").unwrap_or_else(|| panic!("{runs:?}"));
    assert!(tracking_after(&runs, last), "no tracking after the unreachable commands: {runs:?}");
    assert_eq!(r["last_status"], "tracking", "{r:#}");
    assert_daemon_answered_throughout(&r);
}
