//! The shipped files: every `config/*.toml` validates, and every `config/bad/*.toml` fails for
//! the rule it is named for and nothing else (so each one tests its own rule: a file that
//! also broke another would pass CI's "must fail" whether or not its own rule is checked).

use std::path::{Path, PathBuf};

use crate::diagnostics::parse_collecting;
use crate::Config;

/// Each `config/bad` file and what it must report: one entry per error, each a text the
/// error contains (its key, or its key and rule).
const BAD_FILES: &[(&str, &[&str])] = &[
    (
        "bad-loop.toml",
        &[
            "loop.rate-hz = 0 must be a whole number of Hz between 1 and 20000",
            "loop.priority = 200 must be a SCHED_FIFO priority between 1 and 99",
        ],
    ),
    (
        "complete-search-twice.toml",
        &["solver.newton-iterations = 0 is the old name of solver.complete-search"],
    ),
    (
        "fence-zero-normal.toml",
        &["fence.plane[0].normal = [0.0, 0.0, 0.0] must be a finite, non-zero vector"],
    ),
    (
        "home-outside-fence.toml",
        &["loop.home = [0.5, 0.0, 0.5, 0.0, 0.0, 0.0] puts the tool and fence face 0"],
    ),
    (
        "home-outside-limits.toml",
        &["loop.home = [0.5, 0.5, 0.5, 0.0, 60.0, 0.0] must lie within the joint limits"],
    ),
    ("huge-link.toml", &["arm.l2 = 1e308 must be between 0.0001 and 10 m"]),
    ("huge-wrist-offset.toml", &["wrist.offset = 1000000 must be between 0 and 1 m"]),
    ("long-name.toml", &["is 300 bytes long; at most 64 are allowed"]),
    ("nan-length.toml", &["arm.l1 = NaN must be finite and > 0"]),
    ("negative-length.toml", &["arm.l2 = -0.56 must be finite and > 0"]),
    ("not-toml.toml", &["line 2, column 5: unclosed table"]),
    ("remote-commands-without-remote.toml", &["remote.accept-commands = true needs remote.enabled = true"]),
    (
        "singularity-halt-below-damping.toml",
        &["singularity.halt = 0.005 must be at least singularity.det-threshold"],
    ),
    (
        "stop-too-slow.toml",
        &["the trajectory generator refuses the motion limits: joint 0: a stop from full speed"],
    ),
    (
        "tick-budget-over-period.toml",
        &["solver.tick-budget-us = 150 must be finite, > 0 and <= the period (100 µs)"],
    ),
    ("tiny-deadline.toml", &["loop.deadline-us = 1e-6 must be between 1 and 10000 µs"]),
    ("tiny-summary-interval.toml", &["loop.summary-interval-s = 1e-12 must be between 0.1 and 86400 s"]),
    ("tiny-velocity-limit.toml", &["velocity-limits.q1 = 1e-300 must be between"]),
    ("tool-rpy-nan.toml", &["tool.rpy[1] = NaN must be finite"]),
    ("twist-negative-speed.toml", &["twist.max-linear-speed = -0.2 must be finite and > 0"]),
    // A misspelt required key is also a missing one: both are said.
    (
        "two-unknown-keys.toml",
        &[
            "loop.rate: unknown field `rate`",
            "wrist.ofset: unknown field `ofset`",
            "wrist: missing field `offset`",
        ],
    ),
    ("unknown-arm.toml", &["arm.type = \"scara\" must be one of"]),
    ("unknown-key.toml", &["wrist.ofset: unknown field `ofset`", "wrist: missing field `offset`"]),
    ("unordered-limits.toml", &["limits.q5 = [90, -90] must be two finite numbers with min < max"]),
    ("zero-eps.toml", &["solver.eps = 0 must be finite and > 0"]),
];

/// The files of `config/` or one of its subdirectories ending in `.toml`, sorted.
fn toml_files(dir: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config").join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("a directory entry").path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
        .collect();
    files.sort();
    files
}

/// Every error `text` has, one entry each: the parse problems, then the broken rules.
fn errors_of(text: &str, path: &Path) -> Vec<String> {
    let (raw, mut errors) = parse_collecting(text);
    if let Some(raw) = raw {
        match raw.validate(path) {
            Ok(_) => {}
            Err(crate::ConfigError::Invalid { problems, .. }) => {
                errors.extend(problems.iter().map(ToString::to_string));
            }
            Err(other) => errors.push(other.to_string()),
        }
    }
    errors
}

#[test]
fn every_shipped_config_validates() {
    let files = toml_files("");
    assert!(files.len() >= 7, "{files:?}");
    for path in files {
        if let Err(e) = Config::load(&path) {
            panic!("{e}");
        }
    }
}

#[test]
fn every_bad_config_fails_for_its_own_rule_only() {
    let files = toml_files("bad");
    let names: Vec<String> =
        files.iter().map(|p| p.file_name().unwrap_or_default().to_string_lossy().into_owned()).collect();
    for (name, _) in BAD_FILES {
        assert!(names.iter().any(|n| n == name), "{name}: in the table but not in config/bad");
    }
    for (path, name) in files.iter().zip(&names) {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let errors = errors_of(&text, path);
        let Some((_, expected)) = BAD_FILES.iter().find(|(file, _)| file == name) else {
            panic!("{name}: not in BAD_FILES; it reports:\n{}", errors.join("\n"));
        };
        let mut unmatched: Vec<&str> = expected.to_vec();
        for error in &errors {
            let Some(i) = unmatched.iter().position(|e| error.contains(e)) else {
                panic!("{name}: an error it is not named for: {error}\nall:\n{}", errors.join("\n"));
            };
            unmatched.remove(i);
        }
        assert!(unmatched.is_empty(), "{name}: not reported: {unmatched:?}\nall:\n{}", errors.join("\n"));
        assert!(Config::load(path).is_err(), "{name}: accepted");
    }
}
