//! Hostile input to the real `dujd` binary: numbers that overflow, bytes that are not UTF-8,
//! lines too long, absurd configuration values. For each: a clear answer (an `{"error"}` line
//! naming what was wrong, or a failed check-config naming the key), no hang, no panic, and the
//! good line that follows is still answered.
//!
//! Every child runs under a watchdog: a hang fails the test (after `watchdog::HANG`) instead of
//! blocking the suite. That bound only catches a hang; it asserts no run time.

use serde_json::Value;
use std::io::{Read, Write};
use std::process::{Command, Stdio};

mod watchdog;
use watchdog::wait_or_kill;

fn config(name: &str) -> String {
    dujd_test_support::config_path(name).display().to_string()
}

/// What a run of `dujd` gave.
#[derive(Debug)]
struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Outcome {
    fn lines(&self) -> Vec<Value> {
        self.stdout
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l:?}: {e}")))
            .collect()
    }
}

/// Runs `dujd ARGS` with `input` on stdin; panics if it is still running after `watchdog::HANG`.
fn dujd(args: &[&str], input: &[u8]) -> Outcome {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dujd"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn dujd");
    let mut stdin = child.stdin.take().expect("stdin");
    let input = input.to_vec();
    let writer = std::thread::spawn(move || {
        // The tool may refuse to read (bad config): a broken pipe is fine.
        let _ = stdin.write_all(&input);
    });
    let mut stdout = child.stdout.take().expect("stdout");
    let mut stderr = child.stderr.take().expect("stderr");
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stdout.read_to_string(&mut s);
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let status = wait_or_kill(&mut child, &format!("dujd {args:?}"));
    let _ = writer.join();
    let outcome = Outcome {
        code: status.code(),
        stdout: out.join().expect("stdout reader"),
        stderr: err.join().expect("stderr reader"),
    };
    assert!(!outcome.stderr.contains("panicked"), "dujd {args:?} panicked: {}", outcome.stderr);
    outcome
}

fn error_of(v: &Value) -> &str {
    v.get("error").and_then(Value::as_str).unwrap_or_else(|| panic!("expected an error, got {v}"))
}

const GOOD_FK: &str = r#"{"joints":[0.4,1.2,-1.0,0.3,0.2,-0.1]}"#;
const GOOD_SOLVE: &str = r#"{"position":[0.6,0.3,0.6],"quaternion":[0.0,0.0,0.0,1.0]}"#;

fn assert_good_fk(v: &Value) {
    let q = v["quaternion"].as_array().unwrap_or_else(|| panic!("no quaternion in {v}"));
    let norm: f64 = q.iter().map(|x| x.as_f64().unwrap_or(f64::NAN).powi(2)).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-9, "{v}");
}

fn assert_good_solve(v: &Value) {
    assert!(v.get("reachable").and_then(Value::as_bool).is_some(), "{v}");
}

#[test]
fn fk_of_joints_whose_sums_overflow_is_an_error_naming_the_field_and_the_next_line_is_answered() {
    let input = format!("{{\"joints\":[1e308,1e308,1e308,1e308,1e308,1e308]}}\n{GOOD_FK}\n");
    // (The Cartesian arm's position is its joints: 1e308 m is finite there, and answered.)
    for cfg in ["articulated-fts.toml", "spherical.toml", "cylindrical-1.toml"] {
        let out = dujd(&["fk", "--config", &config(cfg)], input.as_bytes());
        assert_eq!(out.code, Some(0), "{cfg}: {out:?}");
        let lines = out.lines();
        assert_eq!(lines.len(), 2, "{cfg}: {out:?}");
        let e = error_of(&lines[0]);
        assert!(e.starts_with("line 1: "), "{e}");
        assert!(
            ["position", "rotation", "quaternion", "det"]
                .iter()
                .any(|f| e.contains(&format!("{f} is not finite"))),
            "{cfg}: {e}"
        );
        assert_good_fk(&lines[1]);
    }
}

#[test]
fn a_line_that_is_not_utf8_gets_an_error_and_the_next_line_is_answered() {
    for (tool, good) in [("fk", GOOD_FK), ("solve", GOOD_SOLVE)] {
        let mut input = b"{\"joints\":[0,0,0,0,0,0]} \xff\xfe trailing\n".to_vec();
        input.extend_from_slice(format!("{good}\n").as_bytes());
        let out = dujd(&[tool, "--config", &config("articulated-fts.toml")], &input);
        assert_eq!(out.code, Some(0), "{tool}: {out:?}");
        let lines = out.lines();
        assert_eq!(lines.len(), 2, "{tool}: {out:?}");
        let e = error_of(&lines[0]);
        assert!(e.starts_with("line 1: not UTF-8"), "{tool}: {e}");
        if tool == "fk" {
            assert_good_fk(&lines[1]);
        } else {
            assert_good_solve(&lines[1]);
        }
    }
}

#[test]
fn a_line_longer_than_the_limit_is_skipped_with_an_error() {
    let mut input = vec![b' '; dujd::tools::solve::MAX_LINE_BYTES + 10];
    input.push(b'\n');
    input.extend_from_slice(format!("{GOOD_FK}\n").as_bytes());
    let out = dujd(&["fk", "--config", &config("articulated-fts.toml")], &input);
    let lines = out.lines();
    assert_eq!(lines.len(), 2, "{out:?}");
    assert!(error_of(&lines[0]).starts_with("line 1: longer than"), "{}", lines[0]);
    assert_good_fk(&lines[1]);
}

#[test]
fn solve_of_huge_or_non_finite_numbers_is_answered_and_the_next_line_too() {
    let input = [
        r#"{"position":[1e308,1e308,1e308],"quaternion":[0,0,0,1]}"#,
        r#"{"position":[0.6,0.3,0.6],"rotation":[[1e308,0,0],[0,1e308,0],[0,0,1e308]]}"#,
        r#"{"position":[0.6,0.3,0.6],"quaternion":[1e308,1e308,0,0]}"#,
        r#"{"position":[0.6,0.3,0.6],"quaternion":[0,0,0,1],"eps":1e-300}"#,
        r#"{"position":[0.6,0.3,1e400],"quaternion":[0,0,0,1]}"#,
        GOOD_SOLVE,
    ]
    .join("\n");
    let out = dujd(&["solve", "--config", &config("articulated-fts.toml")], input.as_bytes());
    assert_eq!(out.code, Some(0), "{out:?}");
    let lines = out.lines();
    assert_eq!(lines.len(), 6, "{out:?}");
    for (i, v) in lines[..5].iter().enumerate() {
        // Either a clear error or an answer (an unreachable pose is an answer).
        if let Some(e) = v.get("error") {
            assert!(e.as_str().is_some_and(|e| e.starts_with(&format!("line {}: ", i + 1))), "{v}");
        } else {
            assert_good_solve(v);
        }
    }
    assert!(error_of(&lines[0]).contains("position[0] = 1e308 m is beyond"), "{}", lines[0]);
    assert!(error_of(&lines[1]).contains("rotation"), "{}", lines[1]);
    assert!(error_of(&lines[2]).contains("quaternion"), "{}", lines[2]);
    assert_good_solve(&lines[5]);
}

#[test]
fn absurd_configurations_fail_check_config_naming_the_key() {
    for (file, key) in [
        ("huge-link.toml", "arm.l2 = 1e308"),
        ("huge-wrist-offset.toml", "wrist.offset = 1000000"),
        ("tiny-deadline.toml", "loop.deadline-us = 1e-6"),
        ("tiny-summary-interval.toml", "loop.summary-interval-s = 1e-12"),
        ("tiny-velocity-limit.toml", "velocity-limits.q1 = 1e-300"),
        ("long-name.toml", "name = \"aaaa"),
        ("two-unknown-keys.toml", "wrist.ofset"),
        // A rule on several keys together: no value after the key (it was `jerk-limits =  the…`).
        (
            "stop-too-slow.toml",
            "velocity/acceleration/jerk-limits: the trajectory generator refuses the motion limits: joint 0",
        ),
    ] {
        let out = dujd(&["check-config", &config(&format!("bad/{file}"))], b"");
        assert_eq!(out.code, Some(2), "{file}: {out:?}");
        assert!(out.stderr.contains(key), "{file}: {}", out.stderr);
        assert!(out.stderr.contains(file), "{file}: the message names the file: {}", out.stderr);
    }
    let out = dujd(&["check-config", &config("bad/two-unknown-keys.toml")], b"");
    assert!(out.stderr.contains("wrist.ofset") && out.stderr.contains("loop.rate"), "{}", out.stderr);
    assert!(!dujd(&["check-config", &config("bad/long-name.toml")], b"").stderr.contains("service-prefix"));
}

#[test]
fn a_config_path_to_an_endless_device_fails_at_the_size_limit_instead_of_reading_forever() {
    // (Before: `check-config /dev/zero` read on until the memory ran out.)
    for args in [&["check-config", "/dev/zero"][..], &["fk", "--config", "/dev/zero"]] {
        let out = dujd(args, b"");
        assert_eq!(out.code, Some(2), "{args:?}: {out:?}");
        assert!(
            out.stderr.contains("/dev/zero") && out.stderr.contains("larger than 1048576 bytes"),
            "{}",
            out.stderr
        );
    }
}

#[test]
fn the_tools_refuse_an_absurd_configuration_instead_of_computing_with_it() {
    let huge = config("bad/huge-link.toml");
    let out = dujd(&["fk", "--config", &huge], format!("{GOOD_FK}\n").as_bytes());
    assert_ne!(out.code, Some(0), "{out:?}");
    assert!(out.stderr.contains("arm.l2"), "{}", out.stderr);
    let out = dujd(&["make-trajectory", "--config", &huge, "--kind", "tour"], b"");
    assert_ne!(out.code, Some(0), "{out:?}");
}

#[test]
fn make_trajectory_refuses_a_row_count_no_machine_holds() {
    let good = config("articulated-fts.toml");
    for (duration, step) in [("1e308", "1e-300"), ("1e9", "0.001")] {
        let out = dujd(
            &["make-trajectory", "--config", &good, "--kind", "eq17", "--duration", duration, "--step", step],
            b"",
        );
        assert_ne!(out.code, Some(0), "{out:?}");
        assert!(out.stderr.contains("rows"), "{}", out.stderr);
    }
}

#[test]
fn stall_probe_refuses_bad_arguments_naming_them_and_runs_on_good_ones() {
    for (args, word) in [
        (&["--duration", "nan"][..], "--duration"),
        (&["--duration=-1"][..], "--duration"),
        (&["--period-us", "100", "--busy-us", "100"][..], "--busy-us"),
        (&["--threshold-us", "0"][..], "--threshold-us"),
        (&["--cpu", "100000", "--duration", "0.01"][..], "--cpu"),
    ] {
        let out = dujd(&[&["stall-probe"][..], args].concat(), b"");
        assert_ne!(out.code, Some(0), "{args:?}: {out:?}");
        assert!(out.stderr.contains(word), "{args:?}: {}", out.stderr);
    }
    let out = dujd(&["stall-probe", "--duration", "0.05", "--json"], b"");
    assert_eq!(out.code, Some(0), "{out:?}");
    let v: Value = serde_json::from_str(out.stdout.trim()).expect("one JSON object");
    assert!(v["reads"].as_u64().is_some_and(|n| n > 0), "{v}");
    assert!(v["max_us"].as_f64().is_some(), "{v}");
}

#[test]
fn dujd_run_with_a_bad_config_or_prefix_exits_2_naming_it() {
    // The README's exit codes: 2 for a bad command line or config (these once exited 1, as a
    // daemon that cannot start does).
    let good = config("articulated-fts.toml");
    let bad = config("bad/zero-eps.toml");
    let log = std::env::temp_dir().join(format!("dujd-exit-codes-{}.log", std::process::id()));
    let log = log.display().to_string();
    for (args, word) in [
        (vec!["--config", bad.as_str()], "solver.eps"),
        (vec!["--config", "/nonexistent/dujd.toml"], "cannot read"),
        (vec!["--config", good.as_str(), "--service-prefix", "bad name!"], "prefix \"bad name!\""),
        (vec!["--config", good.as_str(), "--service-prefix", ""], "prefix is empty"),
        (vec!["--config", good.as_str(), "--iceoryx-prefix", "bad/pfx"], "invalid iceoryx2 prefix"),
    ] {
        let out = dujd(&[&["run", "--duration", "0.5", "--deadline-log", &log][..], &args].concat(), b"");
        assert_eq!(out.code, Some(2), "{args:?}: {out:?}");
        assert!(out.stderr.contains(word), "{args:?}: {}", out.stderr);
    }
    let _ = std::fs::remove_file(&log);
}
