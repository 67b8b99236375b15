//! `dujd review` output: the text report, `--json`, `--svg`, and the CLI entry point.

mod review_support;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use dujd_review::schema::{DeadlineRecord, LogLine, TeleopCounters};
use dujd_review::{run, ReviewArgs, ReviewOptions};
use review_support::*;

/// A busy two-minute run: scattered misses of every cause, two bursts, skips.
fn busy_run() -> Generated {
    let mut misses = Vec::new();
    for k in 0..12_u64 {
        let t = 3_000 + k * 9_137;
        misses.push(match k % 3 {
            0 => MissSpec::new(t, 600_000 + k * 40_000, 250_000, 10_000),
            1 => MissSpec::new(t, 20_000, 900_000 + k * 30_000, 12_000),
            _ => MissSpec::new(t, 30_000, 300_000, 600_000 + k * 10_000),
        });
    }
    for t in [41_000, 41_030, 41_070, 41_150] {
        misses.push(MissSpec::new(t, 1_900_000, 200_000, 10_000).skipping(1));
    }
    for t in [88_500, 88_520] {
        misses.push(MissSpec::new(t, 10_000, 2_400_000, 10_000).skipping(2));
    }
    misses.sort_by_key(|m| m.tick);
    generate(&RunSpec { seconds: 120, tail_ticks: 700, misses, ..RunSpec::default() })
}

fn write_log(name: &str, g: &Generated) -> PathBuf {
    let path = temp_dir(name).join("deadline.log");
    std::fs::write(&path, g.text()).unwrap();
    path
}

/// Options reviewing `log` and writing the SVG to `file` beside it, and the SVG's path.
fn svg_options(log: PathBuf, file: &str) -> (ReviewOptions, PathBuf) {
    let svg_path = log.with_file_name(file);
    let mut opts = ReviewOptions::new(vec![log]);
    opts.svg = Some(svg_path.clone());
    (opts, svg_path)
}

#[test]
fn the_text_report_names_every_section_and_humanises_durations() {
    let g = busy_run();
    let path = write_log("text", &g);
    let (s, text) = review_files(ReviewOptions::new(vec![path.clone()]));
    println!("{text}");
    for section in [
        "dujd deadline review: 1 file, 1 run",
        "Files",
        "Runs",
        "puma560 · 1000 Hz (period 1.00 ms, deadline 800 µs) · cpu 3 · FIFO 80 · pid 4242",
        "stopped cleanly",
        "Counts",
        "Full solves over their tick budget",
        "Events",
        "Misses by cause",
        "late wake-up",
        "long receive",
        "long compute",
        "long publish",
        "Latency over the selection",
        "exact, merged hdr histograms",
        "wake lateness",
        "tick time",
        "Worst 10 misses",
        "Bursts (misses ≤ 100 ms apart): 2 bursts, 6 misses in bursts",
        "Line problems",
    ] {
        assert!(text.contains(section), "missing {section:?} in\n{text}");
    }
    assert_eq!(s.counts.miss_records, 18);
    assert!(text.contains(&format!("{}", path.display())));
    assert!(text.contains(" µs"), "durations in µs");
    assert!(text.contains("(2m 01s)"), "run length humanised");
    // Tables are aligned: every row of the worst-misses table is as long as its header.
    let table: Vec<&str> =
        text.lines().skip_while(|l| !l.starts_with("Worst")).skip(1).take_while(|l| !l.is_empty()).collect();
    // Columns counted in characters: `µ` is two bytes.
    let col = |l: &str, word: &str| l.find(word).map(|b| l[..b].chars().count());
    let status_col = col(table[0], "status").unwrap();
    for row in &table[1..] {
        assert_eq!(col(row, "tracking"), Some(status_col), "{table:#?}");
    }
}

#[test]
fn json_output_is_one_object_with_the_same_report() {
    let g = busy_run();
    let path = write_log("json", &g);
    let mut opts = ReviewOptions::new(vec![path]);
    opts.json = true;
    let (s, out) = review_files(opts);
    let v: serde_json::Value = serde_json::from_str(&out).expect("one JSON document");
    assert!(v.is_object());
    assert_eq!(v["counts"]["ticks"], serde_json::json!(g.total_ticks));
    assert_eq!(v["counts"]["misses"], serde_json::json!(18));
    assert_eq!(v["causes"]["late_wake_up"]["misses"], serde_json::json!(s.causes.late_wake_up.misses));
    assert_eq!(v["latency"]["wake_lateness"]["p99"], serde_json::json!(s.latency.wake_lateness.unwrap().p99));
    assert_eq!(v["latency"]["exact"], serde_json::json!(true));
    assert_eq!(v["worst"].as_array().unwrap().len(), 10);
    assert_eq!(v["worst"][0]["cause"], serde_json::json!("long-compute"));
    assert_eq!(v["bursts"]["count"], serde_json::json!(2));
    assert_eq!(v["first"], serde_json::json!("2026-12-13T10:00:00.000000Z"));
    assert_eq!(v["runs"][0]["start"]["manipulator"], serde_json::json!("puma560"));
    assert!(v["problems"]["corrupt"].as_array().unwrap().is_empty());
}

/// `g`'s log with teleop and drive counters in every summary's running totals, growing by `k`
/// (the second the summary closes) times a per-counter step.
fn with_teleop(g: &Generated) -> String {
    let mut out = String::new();
    for l in &g.lines {
        let mut line = LogLine::parse(l.as_bytes()).unwrap();
        if let DeadlineRecord::Summary(s) | DeadlineRecord::Final(s) = &mut line.record {
            let k = s.totals.ticks / 1000;
            // In `TeleopCounters::NAMES` order: refused, switches, decelerating, halted, guard
            // stops, speed-limited, receive errors.
            s.totals.teleop = TeleopCounters::from_values([k, 2 * k, 100 * k, 30 * k, 3 * k, 50 * k, 4 * k]);
            s.totals.drive.stall_faults = k;
            s.totals.drive.longest_stall_ns = 1_000_000 * k;
        }
        out.push_str(&line.to_json());
        out.push('\n');
    }
    out
}

#[test]
fn a_run_with_twists_and_jogs_states_its_teleop_counts_and_a_run_of_poses_does_not() {
    let g = generate(&RunSpec { seconds: 5, ..RunSpec::default() });
    let (s, text) = review_files(ReviewOptions::new(vec![write_log("poses", &g)]));
    assert!(!text.contains("Twists and jogs"), "{text}");
    assert!(!text.contains("stall faults"), "{text}");
    assert!(!s.counts.totals.had_teleop());

    let path = temp_dir("teleop").join("deadline.log");
    std::fs::write(&path, with_teleop(&g)).unwrap();
    let (s, text) = review_files(ReviewOptions::new(vec![path.clone()]));
    println!("{text}");
    // Five summaries at k = 1..5 and a final at 5, after the run's `start` (the baseline: zero).
    assert_eq!(s.counts.totals.teleop.values(), [5, 10, 500, 150, 15, 250, 20]);
    let section: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("Twists and jogs"))
        .take_while(|l| !l.is_empty())
        .collect();
    let row = |name: &str| {
        let line = section
            .iter()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap_or_else(|| panic!("no {name:?} in {section:#?}"));
        line.trim_start()[name.len()..].split_whitespace().next().unwrap().to_owned()
    };
    assert_eq!(row("kind switches"), "10");
    assert_eq!(row("refused by kind"), "5");
    assert_eq!(row("guard decelerating"), "500");
    assert_eq!(row("guard halting"), "150");
    assert_eq!(row("guard stops"), "15");
    assert_eq!(row("speed limited"), "250");
    assert_eq!(row("receive errors"), "20");
    assert!(text.contains("stall faults"), "{text}");
    assert!(text.contains("(longest time lost between ticks 5.00 ms)"), "{text}");

    let mut opts = ReviewOptions::new(vec![path]);
    opts.json = true;
    let (_, out) = review_files(opts);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["counts"]["totals"]["teleop"]["guard_decelerate_ticks"], serde_json::json!(500));
    assert_eq!(v["counts"]["totals"]["drive"]["longest_stall_ns"], serde_json::json!(5_000_000));
}

/// A very small XML well-formedness check: balanced tags, quoted attributes, escaped text.
fn assert_well_formed(svg: &str) {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = svg;
    while let Some(lt) = rest.find('<') {
        let text = &rest[..lt];
        assert!(!text.contains('>'), "stray > in text {text:?}");
        for (i, _) in text.match_indices('&') {
            let ent = &text[i..];
            assert!(
                ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"].iter().any(|e| ent.starts_with(e)),
                "unescaped & in {text:?}"
            );
        }
        let gt = rest[lt..].find('>').expect("unterminated tag") + lt;
        let tag = &rest[lt + 1..gt];
        assert_eq!(tag.matches('"').count() % 2, 0, "unbalanced quotes in <{tag}>");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop().as_deref(), Some(name.trim()), "mismatched </{name}>");
        } else if !tag.ends_with('/') {
            let name = tag.split_whitespace().next().unwrap().to_string();
            stack.push(name);
        }
        rest = &rest[gt + 1..];
    }
    assert!(rest.trim().is_empty());
    assert!(stack.is_empty(), "unclosed {stack:?}");
}

#[test]
fn the_svg_is_well_formed_and_marks_every_miss() {
    let g = busy_run();
    let path = write_log("svg", &g);
    let (opts, svg_path) = svg_options(path, "review.svg");
    let (_, text) = review_files(opts);
    assert!(text.contains("SVG written to"));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..80]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert_well_formed(&svg);
    assert_eq!(svg.matches(r#"class="miss""#).count(), 18);
    assert_eq!(svg.matches(r#"<polyline class="p99""#).count(), 1);
    assert!(svg.contains("class=\"hist-wake\"") && svg.contains("class=\"hist-tick\""));
    assert!(svg.contains("puma560") && svg.contains("2026-12-13"));
    println!("svg: {}", svg_path.display());
}

#[test]
fn the_svg_of_a_windowed_selection_marks_only_the_selected_misses() {
    let g = busy_run();
    let path = write_log("svg-window", &g);
    let (mut opts, svg_path) = svg_options(path, "window.svg");
    opts.since = Some(dujd_review::parse_time_bound("40s").unwrap());
    opts.until = Some(dujd_review::parse_time_bound("42s").unwrap());
    let (s, _) = review_files(opts);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert_well_formed(&svg);
    assert_eq!(s.counts.miss_records, 4);
    assert_eq!(svg.matches(r#"class="miss""#).count(), 4);
}

#[test]
fn events_are_listed_in_the_text_and_json_and_marked_in_the_svg() {
    let (_, lines) = run_with_events();
    let dir = temp_dir("events-out");
    let path = dir.join("deadline.log");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let (mut opts, svg_path) = svg_options(path, "events.svg");
    let (_, text) = review_files(opts.clone());
    println!("{text}");
    let events: Vec<&str> = text.lines().skip_while(|l| *l != "Events").take(13).collect();
    for expected in [
        "restarts",
        "removed the stale resources of 1 dead iceoryx2 node(s)",
        "rejected commands          1  (7 more not written: rate limit)",
        "command 1190: non-finite position",
        "unreachable commands",
        "command 2290: closest solution 4.4000 m away",
        "damped episodes",
        "1 201 ticks over 1.20 s, min |det J| 2.500e-4",
        "stale episodes",
        "701 ticks over 700 ms",
        "port errors",
        "setpoint port: send failed (error 1 of the run)",
    ] {
        assert!(events.iter().any(|l| l.contains(expected)), "no {expected:?} in\n{}", events.join("\n"));
    }
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert_well_formed(&svg);
    for class in ["restart", "port-error", "rejected", "unreachable", "stale", "damped"] {
        assert_eq!(svg.matches(&format!(r#" class="{class}""#)).count(), 1, "{class}");
    }
    assert_eq!(svg.matches(r#"class="band-damped""#).count(), 1);
    assert!(svg.contains("<title>damped: 1 201 ticks over 1.20 s"), "the mark says what it was");

    opts.json = true;
    let (_, json) = review_files(opts);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let damped = &v["events"]["damped"]["listed"][0];
    assert_eq!(damped["record"]["event"], "damped");
    assert_eq!(damped["record"]["min_abs_det_j"], 2.5e-4);
    assert_eq!(v["events"]["rejected"]["suppressed"], 7);
}

#[derive(Debug, Parser)]
struct Cli {
    #[command(flatten)]
    review: ReviewArgs,
}

#[test]
fn the_cli_flags_parse_and_run_exits_0_with_a_report_and_2_without_data() {
    // The small hand-made log: `run` prints to the real stdout.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/review/corrupt.log");
    let dir = temp_dir("cli");
    let svg = dir.join("cli.svg");
    let cli = Cli::try_parse_from([
        "review".as_ref(),
        path.as_os_str(),
        "--since".as_ref(),
        "1s".as_ref(),
        "--until".as_ref(),
        "2026-12-13T10:00:02.5Z".as_ref(),
        "--worst".as_ref(),
        "3".as_ref(),
        "--burst-gap".as_ref(),
        "250ms".as_ref(),
        "--json".as_ref(),
        "--svg".as_ref(),
        svg.as_os_str(),
    ])
    .unwrap();
    let a = &cli.review;
    assert_eq!(a.worst, 3);
    assert_eq!(a.burst_gap, 250_000_000);
    assert!(a.json);
    assert_eq!(run(a).unwrap(), ExitCode::SUCCESS);
    assert!(svg.exists());

    let defaults = Cli::try_parse_from(["review", "x.log"]).unwrap().review;
    assert_eq!((defaults.worst, defaults.burst_gap, defaults.json), (10, 100_000_000, false));
    assert!(Cli::try_parse_from(["review"]).is_err(), "LOG is required");
    assert!(Cli::try_parse_from(["review", "x.log", "--since", "soon"]).is_err());
    assert!(Cli::try_parse_from(["review", "x.log", "--burst-gap", "100"]).is_err());

    let missing = Cli::try_parse_from(["review".as_ref(), dir.join("nope.log").as_os_str()]).unwrap();
    assert_eq!(run(&missing.review).unwrap(), ExitCode::from(2));
    let empty = dir.join("empty.log");
    std::fs::write(&empty, "not a log\n").unwrap();
    let empty = Cli::try_parse_from(["review".as_ref(), empty.as_os_str()]).unwrap();
    assert_eq!(run(&empty.review).unwrap(), ExitCode::from(2));
}
