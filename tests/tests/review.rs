//! The deadline log of a real run, reviewed: a daemon killed with SIGKILL and restarted (the
//! restart removes the dead node's resources), then a controller that sends malformed and
//! out-of-reach commands, drives the arm near its shoulder singularity (damped) and pauses
//! (stale). `dujd review` of that log lists every one of those events, in text, JSON and SVG.
//!
//! Nothing here is timed: the counts are at least one of each kind, whatever the machine granted.

use std::ffi::OsStr;
use std::time::Duration;

use dujd_tests::Scenario;
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(90);
/// The line the client writes once the daemon answers.
const RUNNING: &str = "dujd answers on";

fn records<'a>(review: &'a Value, kind: &str) -> &'a [Value] {
    review["events"][kind]["listed"].as_array().map_or(&[], Vec::as_slice)
}

#[test]
fn the_review_of_a_run_with_faults_lists_restarts_rejected_unreachable_stale_and_damped_events() {
    let mut s = Scenario::new("review");
    // A first daemon and client, killed as a crash would (the client is killed when dropped at
    // the end of the statement): their iceoryx2 resources stay behind.
    s.start_daemon(60.0);
    s.spawn_client(&["hold", "--duration", "30"]).wait_for_stderr(RUNNING, TIMEOUT);
    s.kill_daemon();

    s.start_daemon(90.0);
    // The restarted daemon's clean-up runs alone (a client starting with it could remove the dead
    // nodes first: correct, but then the restart record has nothing to show).
    s.wait_for_daemon(TIMEOUT);
    // Out to the near-singular end in 3 s, 1 s there, back; bad commands early, a pause (longer
    // than the 100 ms stale timeout) on the way back.
    let client = s.run_client(
        &[
            "line",
            "--duration",
            "6",
            "--inject",
            "nan-at=300..320",
            "--inject",
            "out-of-reach-at=800..830",
            "--pause-after",
            "4.5",
            "--pause-for",
            "0.5",
        ],
        TIMEOUT,
    );
    s.stop_daemon(Duration::from_secs(10));
    let context = || format!("--- client:\n{}\n--- dujd:\n{}", client.stderr, s.daemon_output());

    let log = s.deadline_log();
    let json = s.run_dujd(&[OsStr::new("review"), log.as_os_str(), OsStr::new("--json")], TIMEOUT);
    assert_eq!(json.code(), Some(0), "dujd review --json: {}\n{}", json.stderr, context());
    let r: Value = serde_json::from_str(&json.stdout).unwrap_or_else(|e| panic!("{e}: {}", json.stdout));

    let runs = r["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2, "the killed daemon's run and the restarted one: {:#}", r["runs"]);
    assert_eq!((&runs[0]["clean_stop"], &runs[1]["clean_stop"]), (&Value::Bool(false), &Value::Bool(true)));
    assert_eq!(r["problems"]["corrupt_lines"], 0, "{:#}", r["problems"]);

    let restart = records(&r, "restarts");
    assert!(!restart.is_empty(), "no restart record: {:#}\n{}", r["events"], context());
    assert!(restart[0]["record"]["dead_nodes_removed"].as_u64() >= Some(1), "{restart:#?}\n{}", context());

    let rejected = records(&r, "rejected");
    assert!(!rejected.is_empty(), "no rejected record: {:#}\n{}", r["events"], context());
    assert_eq!(rejected[0]["record"]["reason"], "non-finite position", "{rejected:#?}");
    assert!(
        (300..320).contains(&rejected[0]["record"]["command_seq"].as_u64().unwrap_or(0)),
        "{rejected:#?}"
    );

    let unreachable = records(&r, "unreachable");
    assert!(!unreachable.is_empty(), "no unreachable record: {:#}\n{}", r["events"], context());
    assert!((800..830).contains(&unreachable[0]["record"]["command_seq"].as_u64().unwrap_or(0)));

    let damped = records(&r, "damped");
    assert!(!damped.is_empty(), "no damped episode: {:#}\n{}", r["events"], context());
    assert!(damped[0]["record"]["min_abs_det_j"].as_f64().is_some(), "{damped:#?}");
    assert!(damped[0]["record"]["ticks"].as_u64() >= Some(1));

    let stale = records(&r, "stale");
    assert!(!stale.is_empty(), "no stale episode: {:#}\n{}", r["events"], context());
    assert!(stale[0]["until"].is_string(), "an episode has an end: {stale:#?}");

    let counts = &r["counts"]["totals"];
    for key in ["rejected", "unreachable", "stale_ticks", "damped_ticks"] {
        assert!(counts[key].as_u64() >= Some(1), "counts.{key}: {counts:#}");
    }

    // The text lists them under Events, and the SVG marks them.
    let svg = s.dir.join("review.svg");
    let text =
        s.run_dujd(&[OsStr::new("review"), log.as_os_str(), OsStr::new("--svg"), svg.as_os_str()], TIMEOUT);
    assert_eq!(text.code(), Some(0), "dujd review: {}", text.stderr);
    let events: Vec<&str> =
        text.stdout.lines().skip_while(|l| *l != "Events").take_while(|l| !l.is_empty()).collect();
    for heading in
        ["restarts", "unreachable commands", "rejected commands", "damped episodes", "stale episodes"]
    {
        let line = events.iter().find(|l| l.trim_start().starts_with(heading));
        let n: u64 = line
            .and_then(|l| l.trim_start()[heading.len()..].split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0);
        assert!(n >= 1, "{heading:?} not listed with a count in\n{}", text.stdout);
    }
    assert!(text.stdout.contains("command ") && text.stdout.contains("min |det J|"), "{}", text.stdout);
    let svg = std::fs::read_to_string(&svg).expect("the SVG was written");
    for class in ["restart", "rejected", "unreachable", "stale", "damped"] {
        assert!(svg.contains(&format!(r#" class="{class}""#)), "the SVG marks no {class} event");
    }
}
