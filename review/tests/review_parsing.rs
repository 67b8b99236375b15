//! `dujd review` input handling: gzip, rotation, truncation, corrupt lines, unreadable files.

mod review_support;

use std::path::PathBuf;

use dujd_review::{review, Corruption, ReviewError, ReviewOptions};
use review_support::*;

fn spec_with_misses() -> RunSpec {
    RunSpec {
        misses: vec![
            MissSpec::new(1_500, 900_000, 200_000, 10_000),
            MissSpec::new(4_200, 10_000, 950_000, 10_000),
            MissSpec::new(7_700, 20_000, 300_000, 700_000),
        ],
        ..RunSpec::default()
    }
}

#[test]
fn gzip_and_plain_rotated_files_given_in_any_order_merge_into_one_run() {
    let g = generate(&spec_with_misses());
    let dir = temp_dir("rotated");
    let mid = g.lines.len() / 2;
    let older = dir.join("deadline.log.1.gz");
    let newer = dir.join("deadline.log");
    std::fs::write(&older, gzip((g.lines[..mid].join("\n") + "\n").as_bytes())).unwrap();
    std::fs::write(&newer, g.lines[mid..].join("\n") + "\n").unwrap();
    let whole = dir.join("whole.log");
    std::fs::write(&whole, g.text()).unwrap();

    let (rotated, _) = review_files(ReviewOptions::new(vec![newer.clone(), older.clone()]));
    let (single, _) = review_files(ReviewOptions::new(vec![whole]));

    assert_eq!(rotated.files.len(), 2);
    assert_eq!(rotated.files[0].path, older, "ordered by first timestamp");
    assert!(rotated.files[0].gzip);
    assert!(!rotated.files[1].gzip);
    assert_eq!(rotated.files[0].records + rotated.files[1].records, g.lines.len() as u64);
    assert_eq!(rotated.runs.len(), 1);
    assert!(rotated.runs[0].clean_stop);
    assert_eq!(rotated.counts.ticks, Some(g.total_ticks));
    assert_eq!(rotated.counts.misses, 3);
    assert_eq!(rotated.latency.wake_lateness, single.latency.wake_lateness);
    assert_eq!(rotated.latency.tick_time, single.latency.tick_time);
    assert_eq!(rotated.counts.ticks, single.counts.ticks);
}

#[test]
fn a_gzip_file_is_detected_by_its_magic_bytes_not_its_name() {
    let g = generate(&spec_with_misses());
    let dir = temp_dir("magic");
    let sneaky = dir.join("deadline.log");
    std::fs::write(&sneaky, gzip(g.text().as_bytes())).unwrap();
    let (s, _) = review_files(ReviewOptions::new(vec![sneaky]));
    assert!(s.files[0].gzip);
    assert_eq!(s.files[0].records, g.lines.len() as u64);
    assert_eq!(s.problems.corrupt_lines, 0);
}

#[test]
fn a_truncated_last_line_is_counted_as_truncated_not_corrupt() {
    let spec = RunSpec { final_record: false, ..spec_with_misses() };
    let g = generate(&spec);
    let dir = temp_dir("truncated");
    let path = dir.join("deadline.log");
    let mut text = g.lines.join("\n");
    let last_len = g.lines.last().unwrap().len();
    text.truncate(text.len() - last_len / 2);
    std::fs::write(&path, &text).unwrap();

    let (s, _) = review_files(ReviewOptions::new(vec![path]));
    assert_eq!(s.problems.truncated_lines, 1);
    assert_eq!(s.problems.truncated[0].line, g.lines.len() as u64);
    assert_eq!(s.problems.corrupt_lines, 0);
    assert_eq!(s.files[0].records, g.lines.len() as u64 - 1);
    assert!(!s.runs[0].clean_stop);
}

#[test]
fn a_complete_last_line_without_newline_is_a_record() {
    let g = generate(&spec_with_misses());
    let dir = temp_dir("no-newline");
    let path = dir.join("deadline.log");
    std::fs::write(&path, g.lines.join("\n")).unwrap();
    let (s, _) = review_files(ReviewOptions::new(vec![path]));
    assert_eq!(s.problems.truncated_lines, 0);
    assert_eq!(s.files[0].records, g.lines.len() as u64);
}

#[test]
fn a_gzip_stream_cut_short_keeps_what_was_read() {
    let g = generate(&RunSpec { seconds: 30, ..spec_with_misses() });
    let dir = temp_dir("gz-cut");
    let path = dir.join("deadline.log.gz");
    let gz = gzip(g.text().as_bytes());
    std::fs::write(&path, &gz[..gz.len() * 2 / 3]).unwrap();
    let (s, _) = review_files(ReviewOptions::new(vec![path]));
    let f = &s.files[0];
    assert!(f.gzip);
    assert!(f.error.as_deref().unwrap_or("").contains("stopped reading"), "{:?}", f.error);
    assert!(f.records > 10 && f.records < g.lines.len() as u64, "{} records", f.records);
    assert!(s.problems.truncated_lines <= 1);
    assert_eq!(s.problems.corrupt_lines, 0);
}

#[test]
fn corrupt_lines_are_counted_with_file_and_line_number_and_skipped() {
    let g = generate(&spec_with_misses());
    let mut lines = g.lines.clone();
    let good_summary = lines.iter().find(|l| l.contains(r#""event":"summary""#)).unwrap().clone();
    let good_miss = lines.iter().find(|l| l.contains(r#""event":"miss""#)).unwrap().clone();
    // Inserted in front of the (1-based) line numbers 3, 6, 9, 12: extra lines, so the real
    // data stays complete.
    let bad = [
        (2, "{\"timestamp\": \"2026-12-13T10:00:00Z\", \"kind\": \"miss\", \"tick\": 12".to_string()),
        (5, good_miss.replace("\"compute_ns\"", "\"compute_ms\"")),
        (8, good_summary.replace("\"window_ticks\":1000", "\"window_ticks\":\"1000\"")),
        (11, "\u{0}\u{1}binary junk\u{7f}".to_string()),
    ];
    for (at, line) in bad.iter().cloned() {
        lines.insert(at, line);
    }
    let dir = temp_dir("corrupt");
    let plain = dir.join("a.log");
    std::fs::write(&plain, lines.join("\n") + "\n").unwrap();

    let (s, text) = review_files(ReviewOptions::new(vec![plain.clone()]));
    assert_eq!(s.problems.corrupt_lines, 4);
    let numbers: Vec<u64> = s.problems.corrupt.iter().map(|l| l.line).collect();
    assert_eq!(numbers, vec![3, 6, 9, 12]);
    assert!(s.problems.corrupt.iter().all(|l| l.file == 0));
    assert!(matches!(s.problems.corrupt[0].reason, Corruption::BadJson(_)));
    assert_eq!(s.problems.corrupt[1].reason, Corruption::MissingField("compute_ns".into()));
    assert!(
        matches!(&s.problems.corrupt[2].reason, Corruption::Invalid { field, .. } if field == "window_ticks")
    );
    assert!(matches!(s.problems.corrupt[3].reason, Corruption::BadJson(_)));
    // Nothing real was lost.
    assert_eq!(s.counts.ticks, Some(g.total_ticks));
    assert_eq!(s.counts.miss_records, 3);
    assert!(text.contains(&format!("{}:6", plain.display())), "{text}");
    assert!(text.contains("missing `compute_ns`"), "{text}");
}

#[test]
fn the_hand_made_corrupt_log_reports_every_problem_and_still_reviews() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/review/corrupt.log");
    let (s, text) = review_files(ReviewOptions::new(vec![path]));

    let corrupt: Vec<(u64, String)> =
        s.problems.corrupt.iter().map(|l| (l.line, l.reason.to_string())).collect();
    assert_eq!(corrupt.len(), 7, "{corrupt:?}");
    assert_eq!(corrupt.iter().map(|c| c.0).collect::<Vec<_>>(), vec![3, 4, 6, 7, 8, 9, 12]);
    assert!(corrupt[0].1.starts_with("bad JSON"));
    assert_eq!(corrupt[1].1, "missing `scheduled_ns`");
    assert_eq!(corrupt[2].1, "`tick`: invalid type: string \"1500\", expected u64");
    assert_eq!(corrupt[3].1, "not a JSON object");
    assert!(corrupt[4].1.starts_with("bad timestamp"));
    assert_eq!(corrupt[5].1, "unknown event \"reboot\"");
    assert!(corrupt[6].1.starts_with("a schema-1 record"), "{}", corrupt[6].1);
    assert_eq!(s.problems.truncated_lines, 1);
    assert_eq!(s.problems.truncated[0].line, 13);
    assert_eq!(s.problems.bad_histograms, 1);
    assert_eq!(s.problems.bad_histogram_lines[0].line, 11);

    assert_eq!(s.runs.len(), 1);
    assert_eq!(s.runs[0].start.as_ref().unwrap().manipulator, "kr6");
    assert!(!s.runs[0].clean_stop);
    assert_eq!(s.counts.ticks, Some(1999));
    assert_eq!(s.counts.misses, 2);
    assert_eq!(s.counts.totals.rejected, 1);
    assert_eq!(s.causes.late_wake_up.misses, 1);
    assert_eq!(s.causes.long_compute.misses, 1);
    assert_eq!((s.causes.misses_with_skips, s.causes.periods_skipped), (1, 1));
    assert!(!s.latency.exact);
    assert_eq!(s.latency.approximate_windows, 2);
    // The approximation reproduces the published maximum.
    assert_eq!(s.latency.wake_lateness.unwrap().max, 900_000);
    assert!(text.contains("APPROXIMATE"), "{text}");
    assert_eq!(s.worst[0].miss.tick, 250);
    assert_eq!(s.worst[0].at.to_string(), "2026-12-13T10:00:00.250000Z");
}

#[test]
fn unreadable_files_are_reported_and_the_rest_is_reviewed() {
    let g = generate(&spec_with_misses());
    let dir = temp_dir("unreadable");
    let good = dir.join("deadline.log");
    std::fs::write(&good, g.text()).unwrap();
    let missing = dir.join("does-not-exist.log");
    let (s, text) = review_files(ReviewOptions::new(vec![missing.clone(), good]));
    let bad = s.files.iter().find(|f| f.path == missing).unwrap();
    assert!(bad.error.as_deref().unwrap().starts_with("cannot open"));
    assert_eq!(s.counts.miss_records, 3);
    assert!(text.contains("cannot open"), "{text}");
}

#[test]
fn no_readable_file_is_a_no_data_error() {
    let dir = temp_dir("none");
    let opts = ReviewOptions::new(vec![dir.join("a.log"), dir.join("b.log")]);
    let err = review(&opts, &mut Vec::new()).unwrap_err();
    assert!(matches!(err, ReviewError::NoReadableFiles { ref errors } if errors.len() == 2));
    assert!(err.is_no_data());
}

#[test]
fn a_file_without_records_is_a_no_data_error() {
    let dir = temp_dir("empty");
    let empty = dir.join("empty.log");
    std::fs::write(&empty, "").unwrap();
    let junk = dir.join("junk.log");
    std::fs::write(&junk, "hello\nworld\n").unwrap();
    let err = review(&ReviewOptions::new(vec![empty, junk]), &mut Vec::new()).unwrap_err();
    assert!(matches!(err, ReviewError::NoRecords { files: 2, corrupt: 2, old_schema: 0, .. }), "{err}");
    assert!(err.is_no_data());
    assert!(err.to_string().contains("no deadline-log records"));
}

#[test]
fn damaged_bytes_and_histograms_never_panic() {
    let g = generate(&spec_with_misses());
    let dir = temp_dir("fuzz");
    let mut rng = dujd_test_support::Rng::from_env_or_clock("DUJD_SEED", "damaged bytes");
    let mut rnd = move || rng.next_u64();
    for round in 0..40 {
        let mut bytes = g.text().into_bytes();
        let flips = 1 + rnd() as usize % 200;
        for _ in 0..flips {
            let i = rnd() as usize % bytes.len();
            bytes[i] = match rnd() % 4 {
                0 => b'\n',
                1 => b'"',
                2 => (rnd() % 256) as u8,
                // Inside base64: still base64, but the deflate stream or V2 payload breaks.
                _ => b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/"[rnd() as usize % 64],
            };
        }
        if round % 3 == 0 {
            bytes = gzip(&bytes);
            let cut = bytes.len() - rnd() as usize % (bytes.len() / 2);
            bytes.truncate(cut);
        }
        let path = dir.join(format!("fuzz-{round}.log"));
        std::fs::write(&path, &bytes).unwrap();
        let mut opts = ReviewOptions::new(vec![path]);
        opts.svg = Some(dir.join(format!("fuzz-{round}.svg")));
        match review(&opts, &mut Vec::new()) {
            Ok(_) => {}
            Err(e) => assert!(e.is_no_data(), "round {round}: {e}"),
        }
        opts.json = true;
        let _ = review(&opts, &mut Vec::new());
    }
}

#[test]
fn a_log_in_the_old_schema_is_named_as_such_not_called_corrupt() {
    let dir = temp_dir("old-schema");
    let path = dir.join("deadline.log");
    std::fs::write(
        &path,
        concat!(
            r#"{"timestamp":"2026-12-13T10:00:00Z","level":"INFO","target":"dujd::log","kind":"start","manipulator":"m","config":"c","rate_hz":1000,"period_ns":1000000,"deadline_ns":800000,"cpu":-1,"priority":0,"pid":7,"t_ns":5}"#,
            "\n",
            r#"{"timestamp":"2026-12-13T10:00:01Z","level":"WARN","target":"dujd::log","kind":"miss","tick":1}"#,
            "\n"
        ),
    )
    .unwrap();
    let err = review(&ReviewOptions::new(vec![path]), &mut Vec::new()).unwrap_err();
    assert!(matches!(err, ReviewError::NoRecords { old_schema: 2, corrupt: 2, .. }), "{err}");
    assert!(err.is_no_data());
    let text = err.to_string();
    assert!(text.contains("schema-1") && text.contains("format changed"), "{text}");
}
