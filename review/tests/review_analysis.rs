//! `dujd review` numbers: percentiles, counts, causes, skipped periods, bursts, windowing, runs.

mod review_support;

use dujd_review::schema::{DeadlineRecord, LogLine};
use dujd_review::{parse_time_bound, Cause, ReviewOptions, ReviewSummary};
use review_support::*;

fn review_generated(name: &str, lines: &[String], tweak: impl FnOnce(&mut ReviewOptions)) -> ReviewSummary {
    let dir = temp_dir(name);
    let path = dir.join("deadline.log");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let mut opts = ReviewOptions::new(vec![path]);
    tweak(&mut opts);
    review_files(opts).0
}

fn three_causes() -> Vec<MissSpec> {
    vec![
        MissSpec::new(1_500, 900_000, 200_000, 10_000), // wake: lateness 310 µs
        MissSpec::new(3_100, 700_000, 150_000, 5_000),  // wake: 55 µs
        MissSpec::new(4_200, 10_000, 950_000, 10_000),  // compute: 170 µs
        MissSpec::new(7_700, 20_000, 300_000, 700_000), // publish: 220 µs
    ]
}

#[test]
fn percentiles_of_a_whole_run_equal_those_of_a_histogram_of_all_generated_samples() {
    let g = generate(&RunSpec { misses: three_causes(), ..RunSpec::default() });
    let s = review_generated("pct-whole", &g.lines, |_| {});
    assert!(s.latency.exact);
    assert_eq!(s.latency.samples, g.total_ticks);
    assert_eq!(s.latency.wake_lateness, Some(expected_percentiles(&g.all_wake())));
    assert_eq!(s.latency.tick_time, Some(expected_percentiles(&g.all_tick())));
}

#[test]
fn percentiles_without_a_final_record_merge_the_summary_windows() {
    let g = generate(&RunSpec { misses: three_causes(), final_record: false, ..RunSpec::default() });
    let s = review_generated("pct-windows", &g.lines, |_| {});
    let wake: Vec<u64> = g.windows.iter().flat_map(|w| w.wake.clone()).collect();
    let tick: Vec<u64> = g.windows.iter().flat_map(|w| w.tick.clone()).collect();
    assert!(s.latency.exact);
    assert_eq!(s.latency.samples, wake.len() as u64);
    assert_eq!(s.latency.wake_lateness, Some(expected_percentiles(&wake)));
    assert_eq!(s.latency.tick_time, Some(expected_percentiles(&tick)));
}

#[test]
fn ticks_misses_and_the_miss_rate_match_the_generated_run() {
    let g = generate(&RunSpec { misses: three_causes(), ..RunSpec::default() });
    let s = review_generated("counts", &g.lines, |_| {});
    assert_eq!(s.counts.ticks, Some(g.total_ticks));
    assert_eq!(s.counts.windows, 11, "10 summaries and the tail closed by final");
    assert_eq!(s.counts.misses, 4);
    assert_eq!(s.counts.miss_records, 4);
    let rate = 4.0 / g.total_ticks as f64;
    assert!((s.counts.miss_rate_percent.unwrap() - rate * 100.0).abs() < 1e-12);
    assert!((s.counts.misses_per_million.unwrap() - rate * 1e6).abs() < 1e-9);
    assert_eq!(s.counts.totals.rejected, 10);
    assert_eq!(s.runs.len(), 1);
    assert_eq!(s.first.unix_ns(), T0_WALL);
    assert_eq!(s.span_ns, 10_400_200_000, "start to final t_ns");
}

#[test]
fn misses_are_classified_by_their_dominant_phase() {
    let g = generate(&RunSpec { misses: three_causes(), ..RunSpec::default() });
    let s = review_generated("causes", &g.lines, |_| {});
    assert_eq!(s.causes.late_wake_up.misses, 2);
    assert_eq!(s.causes.late_wake_up.worst_lateness_ns, Some(310_000));
    assert_eq!(s.causes.long_compute.misses, 1);
    assert_eq!(s.causes.long_compute.worst_lateness_ns, Some(170_000));
    assert_eq!(s.causes.long_publish.misses, 1);
    assert_eq!(s.causes.long_publish.worst_lateness_ns, Some(220_000));
    // By the tick's status (the generator marks every miss `tracking`).
    let tracking = |n: u64| std::collections::BTreeMap::from([("tracking".to_string(), n)]);
    assert_eq!(s.causes.late_wake_up.by_status, tracking(2));
    assert_eq!(s.causes.long_compute.by_status, tracking(1));
    assert!(s.causes.long_receive.by_status.is_empty());
}

#[test]
fn skipped_periods_are_counted_per_miss_and_in_total() {
    let misses = vec![
        MissSpec::new(2_000, 10_000, 2_900_000, 10_000).skipping(3),
        MissSpec::new(6_000, 1_500_000, 200_000, 10_000).skipping(1),
        MissSpec::new(8_000, 10_000, 900_000, 10_000),
    ];
    let g = generate(&RunSpec { misses, ..RunSpec::default() });
    let s = review_generated("skips", &g.lines, |_| {});
    assert_eq!(s.causes.misses_with_skips, 2);
    assert_eq!(s.causes.periods_skipped, 4);
    assert_eq!(s.counts.totals.skipped_periods, 4);
    assert_eq!(s.counts.ticks, Some(g.total_ticks));
    assert_eq!(g.total_ticks, 10_400 - 4);
}

#[test]
fn records_lost_come_from_the_summary_counters() {
    let misses = vec![
        MissSpec::new(2_000, 900_000, 200_000, 10_000),
        MissSpec::new(2_001, 900_000, 200_000, 10_000).lost(),
        MissSpec::new(9_000, 900_000, 200_000, 10_000),
    ];
    let g = generate(&RunSpec { misses, ..RunSpec::default() });
    let s = review_generated("lost", &g.lines, |_| {});
    assert_eq!(s.counts.misses, 3);
    assert_eq!(s.counts.miss_records, 2);
    assert_eq!(s.counts.totals.records_lost, 1);
}

fn burst_misses() -> Vec<MissSpec> {
    let m = |t| MissSpec::new(t, 850_000, 100_000, 10_000); // lateness 160 µs
    vec![
        m(2_000),
        m(2_050),
        MissSpec::new(2_120, 10_000, 1_200_000, 10_000), // lateness 420 µs
        m(5_000),
        m(8_000),
        m(8_090),
        m(8_300),
    ]
}

#[test]
fn consecutive_misses_within_the_burst_gap_form_a_burst() {
    let g = generate(&RunSpec { misses: burst_misses(), ..RunSpec::default() });
    let s = review_generated("bursts", &g.lines, |_| {});
    let b = &s.bursts;
    assert_eq!(b.gap_ns, 100_000_000);
    assert_eq!((b.count, b.misses), (2, 5));
    assert_eq!(b.listed.len(), 2);
    let first = &b.listed[0];
    assert_eq!(first.misses, 3);
    assert_eq!(first.start.unix_ns(), T0_WALL + 2_000 * 1_000_000);
    assert_eq!(first.since_origin_ns, 2_000_000_000);
    assert_eq!(first.duration_ns, 120_000_000 + 10_000 + 1_200_000 + 10_000);
    assert_eq!(first.worst_lateness_ns, 420_000);
    assert_eq!(b.listed[1].misses, 2);
    assert_eq!(b.listed[1].since_origin_ns, 8_000_000_000);
}

#[test]
fn the_burst_gap_option_changes_the_clustering() {
    let g = generate(&RunSpec { misses: burst_misses(), ..RunSpec::default() });
    let wide = review_generated("bursts-wide", &g.lines, |o| o.burst_gap_ns = 300_000_000);
    assert_eq!((wide.bursts.count, wide.bursts.misses), (2, 6));
    let narrow = review_generated("bursts-narrow", &g.lines, |o| o.burst_gap_ns = 10_000_000);
    assert_eq!((narrow.bursts.count, narrow.bursts.misses), (0, 0));
    let one = review_generated("bursts-listed", &g.lines, |o| o.worst = 1);
    assert_eq!(one.bursts.count, 2);
    assert_eq!(one.bursts.listed.len(), 1);
    assert_eq!(one.bursts.listed[0].misses, 3, "the largest is listed");
}

#[test]
fn since_and_until_select_windows_by_their_end_and_misses_by_time() {
    let misses = vec![
        MissSpec::new(1_500, 900_000, 200_000, 10_000),
        MissSpec::new(3_500, 900_000, 200_000, 10_000),
        MissSpec::new(4_200, 10_000, 950_000, 10_000),
        MissSpec::new(5_900, 20_000, 300_000, 700_000),
        MissSpec::new(6_500, 900_000, 200_000, 10_000),
    ];
    let g = generate(&RunSpec { misses, ..RunSpec::default() });
    let by_offset = review_generated("window-offset", &g.lines, |o| {
        o.since = Some(parse_time_bound("3s").unwrap());
        o.until = Some(parse_time_bound("6s").unwrap());
    });
    let by_stamp = review_generated("window-stamp", &g.lines, |o| {
        o.since = Some(parse_time_bound("2026-12-13T10:00:03Z").unwrap());
        o.until = Some(parse_time_bound("2026-12-13T11:00:06+01:00").unwrap());
    });
    // Windows 2, 3, 4 end at 3.0001 s, 4.0001 s, 5.0001 s; window 5 ends after 6 s.
    let selected = &g.windows[2..5];
    let wake: Vec<u64> = selected.iter().flat_map(|w| w.wake.clone()).collect();
    let tick: Vec<u64> = selected.iter().flat_map(|w| w.tick.clone()).collect();
    for s in [&by_offset, &by_stamp] {
        assert_eq!(s.counts.windows, 3);
        assert_eq!(s.counts.ticks, Some(3_000));
        // The daemon's counter covers whole windows: the 5.9 s miss is in the window ending
        // at 6.0001 s, outside; the miss record itself is inside.
        assert_eq!(s.counts.misses, 2, "window misses");
        assert_eq!(s.counts.miss_records, 3, "misses at 3.5 s, 4.2 s and 5.9 s");
        assert_eq!(s.latency.wake_lateness, Some(expected_percentiles(&wake)));
        assert_eq!(s.latency.tick_time, Some(expected_percentiles(&tick)));
        assert_eq!(s.since.unwrap().unix_ns(), T0_WALL + 3_000_000_000);
        assert_eq!(s.until.unwrap().unix_ns(), T0_WALL + 6_000_000_000);
    }
    // Open-ended: the last three summaries and the tail closed by `final`; the tail's
    // samples are only in the whole-run histogram, so the percentiles cover the summaries.
    let tail = review_generated("window-since", &g.lines, |o| {
        o.since = Some(parse_time_bound("8s").unwrap());
    });
    assert_eq!(tail.counts.windows, 4);
    assert_eq!(tail.counts.ticks, Some(3_400));
    assert_eq!(tail.counts.miss_records, 0);
    let wake: Vec<u64> = g.windows[7..].iter().flat_map(|w| w.wake.clone()).collect();
    assert_eq!(tail.latency.wake_lateness, Some(expected_percentiles(&wake)));
    assert!(tail.latency.exact);
}

#[test]
fn a_selection_outside_the_log_is_a_no_data_error() {
    let g = generate(&RunSpec::default());
    let dir = temp_dir("outside");
    let path = dir.join("deadline.log");
    std::fs::write(&path, g.text()).unwrap();
    let mut opts = ReviewOptions::new(vec![path]);
    opts.since = Some(parse_time_bound("1h30m").unwrap());
    let err = dujd_review::review(&opts, &mut Vec::new()).unwrap_err();
    assert!(err.is_no_data());
    assert!(err.to_string().contains("no records between"), "{err}");
}

#[test]
fn the_worst_misses_are_sorted_by_lateness_with_their_context() {
    let misses = vec![
        MissSpec::new(1_500, 900_000, 200_000, 10_000).skipping(2),
        MissSpec::new(4_201, 10_000, 950_000, 10_000),
        MissSpec::new(7_702, 20_000, 300_000, 700_000),
    ];
    let g = generate(&RunSpec { misses, ..RunSpec::default() });
    let s = review_generated("worst", &g.lines, |o| o.worst = 2);
    assert_eq!(s.worst.len(), 2);
    let (r, w) = (&s.worst[0], &s.worst[0].miss);
    assert_eq!((w.tick, w.lateness_ns), (1_500, 310_000));
    assert_eq!((w.wake_lateness_ns, w.compute_ns, w.publish_ns), (900_000, 200_000, 10_000));
    assert_eq!(w.skipped_periods, 2);
    assert_eq!(w.status, "tracking");
    assert_eq!((w.iterations, w.branch), (3, 1_500 % 8), "iterations are 3 + tick % 4");
    assert_eq!(r.cause, Cause::LateWakeUp);
    assert_eq!(r.at.unix_ns(), T0_WALL + 1_500_000_000);
    assert_eq!(r.since_origin_ns, 1_500_000_000);
    assert_eq!((s.worst[1].miss.tick, s.worst[1].cause), (7_702, Cause::LongPublish));
}

#[test]
fn windows_without_histograms_give_approximate_percentiles() {
    let g = generate(&RunSpec { misses: three_causes(), histograms: false, ..RunSpec::default() });
    let s = review_generated("approx", &g.lines, |_| {});
    assert!(!s.latency.exact);
    assert_eq!(s.latency.approximate_windows, 10);
    let wake: Vec<u64> = g.windows.iter().flat_map(|w| w.wake.clone()).collect();
    let exact = expected_percentiles(&wake);
    let approx = s.latency.wake_lateness.unwrap();
    assert_eq!(approx.max, exact.max, "the maximum is the published one");
    for (a, e) in [(approx.p50, exact.p50), (approx.p90, exact.p90), (approx.p99, exact.p99)] {
        assert!((a as f64 - e as f64).abs() <= 0.15 * e as f64, "approx {a} vs exact {e}");
    }
}

#[test]
fn a_restart_opens_a_second_run_with_or_without_its_start_record() {
    let first = generate(&RunSpec { misses: three_causes(), ..RunSpec::default() });
    let second_spec = RunSpec {
        t0_wall: T0_WALL + 60_000_000_000,
        t0_mono: T0_MONO + 70_000_000_000,
        misses: vec![MissSpec::new(500, 900_000, 200_000, 10_000)],
        seconds: 5,
        seed: 7,
        ..RunSpec::default()
    };
    let second = generate(&second_spec);
    let mut lines = first.lines.clone();
    lines.extend(second.lines.iter().cloned());
    let s = review_generated("restart", &lines, |_| {});
    assert_eq!(s.runs.len(), 2);
    assert!(s.runs.iter().all(|r| r.start.is_some() && r.clean_stop));
    assert_eq!(s.counts.ticks, Some(first.total_ticks + second.total_ticks));
    assert_eq!(s.counts.miss_records, 5);
    let mut all = first.all_wake();
    all.extend(second.all_wake());
    assert_eq!(s.latency.wake_lateness, Some(expected_percentiles(&all)));
    // The second miss instant counts from the first run's start.
    let late = s.worst.iter().find(|m| m.miss.tick == 500).unwrap();
    assert_eq!(late.since_origin_ns, 60_500_000_000);

    // Without the first run's final and the second run's start: the counters going backwards
    // still split the runs.
    let mut lines = first.lines[..first.lines.len() - 1].to_vec();
    lines.extend(second.lines[1..].iter().cloned());
    let s = review_generated("restart-nostart", &lines, |_| {});
    assert_eq!(s.runs.len(), 2);
    assert!(s.runs[1].start.is_none());
    assert_eq!(s.counts.ticks, Some(10_000 + second.total_ticks));
}

#[test]
fn a_log_that_begins_mid_run_uses_the_window_counts() {
    let g = generate(&RunSpec { misses: three_causes(), ..RunSpec::default() });
    // Drop the start and the first 3 summaries (and the misses among them).
    let third_summary =
        g.lines.iter().enumerate().filter(|(_, l)| l.contains(r#""event":"summary""#)).nth(2).unwrap().0;
    let lines = &g.lines[third_summary + 1..];
    let s = review_generated("mid-run", lines, |_| {});
    assert!(s.runs[0].start.is_none());
    let expected: u64 =
        g.windows[3..].iter().map(|w| w.wake.len() as u64).sum::<u64>() + g.tail.wake.len() as u64;
    assert_eq!(s.counts.ticks, Some(expected));
    assert_eq!(s.counts.miss_records, 3);
    assert_eq!(s.origin, s.first);
}

#[test]
fn full_solves_over_budget_come_from_the_summaries_and_the_slowest_from_slow_solve_records() {
    use dujd_review::schema::{SlowSolve, SolveOutcome};
    let spec = RunSpec::default();
    let g = generate(&spec);
    let quiet = review_generated("solver-none", &g.lines, |_| {});
    assert_eq!((quiet.solver.full_solves, quiet.solver.records, quiet.solver.longest_ticks), (0, 0, None));

    let mut lines = Vec::new();
    let mut k = 0_u64;
    for l in &g.lines {
        let mut line = LogLine::parse(l.as_bytes()).unwrap();
        if let DeadlineRecord::Summary(s) | DeadlineRecord::Final(s) = &mut line.record {
            k += 1;
            let v = &mut s.totals.solver;
            v.full_solves = 10 * k;
            v.overrun_ticks = 3 * k;
            v.multi_tick_solves = k;
            v.superseded_solves = k / 4;
            v.longest_ticks = if k >= 5 { 4 } else { 2 };
        }
        lines.push(line.to_json());
    }
    assert_eq!(k, 11, "10 summaries and the final");
    for (tick, ticks, outcome) in [
        (2_500_u64, 2, SolveOutcome::Done),
        (6_500, 4, SolveOutcome::Done),
        (7_000, 5, SolveOutcome::Superseded),
    ] {
        let t_ns = T0_MONO + tick * PERIOD_NS;
        let r = SlowSolve { tick, t_ns, command_seq: tick - 1, ticks, outcome };
        lines.push(spec.event_line(DeadlineRecord::SlowSolve(r)));
    }
    let s = review_generated("solver-new", &lines, |_| {});
    let v = &s.solver;
    assert_eq!((v.full_solves, v.overrun_ticks, v.multi_tick_solves, v.superseded_solves), (110, 33, 11, 2));
    assert_eq!(v.records, 3);
    assert_eq!(v.longest_ticks, Some(4), "superseded solves did not complete");
    assert_eq!(v.slowest.iter().map(|x| x.ticks).collect::<Vec<_>>(), vec![5, 4, 2]);
    assert_eq!(v.slowest[1].command_seq, 6_499);
    assert_eq!(s.counts.ticks, Some(g.total_ticks), "the other counts are unchanged");

    // A selection counts only its windows and records.
    let later = review_generated("solver-since", &lines, |o| o.since = Some(parse_time_bound("5s").unwrap()));
    assert_eq!(later.solver.records, 2);
    assert!(later.solver.overrun_ticks < 33);
}

#[test]
fn every_event_kind_is_reported_with_its_details_and_the_suppressed_counts() {
    let (_, lines) = run_with_events();
    let s = review_generated("events", &lines, |_| {});
    let e = &s.events;
    for (name, list) in e.lists() {
        assert_eq!(list.records, 1, "{name}: {list:?}");
        assert_eq!(list.listed.len(), 1, "{name}");
    }
    assert_eq!(e.rejected.suppressed, 7);
    assert_eq!(
        (s.counts.totals.unreachable, s.counts.totals.damped_ticks, s.counts.totals.stale_ticks),
        (1, 1_201, 701)
    );
    assert_eq!(s.counts.totals.port_errors, 1);
    let damped = &e.damped.listed[0];
    assert_eq!(damped.since_origin_ns, 3_000_000_000);
    assert_eq!(damped.until.unwrap().ns_since(damped.at), 1_200_000_000);
    assert!(matches!(&damped.record, DeadlineRecord::Damped(ep) if ep.min_abs_det_j == Some(2.5e-4)));

    // A selection keeps the events inside it.
    let early = review_generated("events-until", &lines, |o| o.until = Some(parse_time_bound("5s").unwrap()));
    let kept: Vec<u64> = early.events.lists().iter().map(|(_, l)| l.records).collect();
    assert_eq!(
        kept,
        vec![1, 1, 1, 1, 0, 0, 0],
        "restart, unreachable, rejected, damped in; stale, port error, drive out"
    );
}
