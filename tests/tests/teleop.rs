//! Twists and jogs end to end: `duj-client twist|spin|jog` against a running `dujd` on the cell
//! (`config/articulated-fts-cell.toml`: a 10 cm tool, a mount, a fence, the self-collision
//! guard), judged on the setpoints that come back: the forward kinematics at the tool point, the
//! statuses, and the stream against the limits as a drive measures it. The controller-level
//! figures (drift over 10 s, the fence, the soak) are `daemon/tests/teleop.rs`; here the same
//! path runs through the ports, the daemon's loop and a separate process's clock.

use std::time::Duration;

use dujd_tests::{config_path, num, status_count, Scenario};

fn cell(tag: &str) -> Scenario {
    let mut s = Scenario::new(tag);
    s.config = config_path("articulated-fts-cell.toml");
    s
}

fn assert_clean_stream(r: &serde_json::Value) {
    assert!(num(r, "setpoints") > 1000.0, "{r:#}");
    assert_eq!(r["within_limits"], true, "beyond the limits: {r:#}");
    assert_eq!(num(r, "port_errors"), 0.0, "{r:#}");
}

/// The client's report on `args` (shown as `what`), run to its end within a minute; its stream
/// must be clean.
fn clean_report(s: &Scenario, what: &str, args: &[&str]) -> serde_json::Value {
    let r = s.client_report(args, Duration::from_secs(60));
    eprintln!("{what}: {r}");
    assert_clean_stream(&r);
    r
}

#[test]
fn spin_keeps_the_tool_point_still() {
    let mut s = cell("spin");
    s.start_daemon(40.0);
    // 17 deg/s about the tool z axis, reversed every 2 s: ±34°, for 10 s (the span).
    let r = clean_report(&s, "spin", &["spin", "--duration", "10"]);
    assert_eq!(num(&r, "command_kind"), 2.0, "the daemon followed twists: {r:#}");
    assert!(num(&r, "orientation_moved_rad") > 0.5, "it turned: {r:#}");
    assert!(num(&r, "tool_point_moved_m") < 1e-6, "the tool point moved: {r:#}");
    assert!(status_count(&r, "tracking") > 1000, "{r:#}");
    assert!(num(&r, "setpoints") > 9_000.0, "10 s of setpoints: {r:#}");
}

#[test]
fn a_twisted_square_in_the_tool_frame_keeps_the_orientation_and_closes() {
    let mut s = cell("square");
    s.start_daemon(40.0);
    // 4 x 5 cm at 5 cm/s, 0.5 s at each corner: 6 s, then zero twists.
    let r = clean_report(&s, "square", &["twist", "--duration", "6.5"]);
    assert!(num(&r, "tool_point_moved_m") > 0.05, "it moved: {r:#}");
    assert!(num(&r, "orientation_moved_rad") < 1e-6, "{r:#}");
    assert!(num(&r, "off_plane_m") < 1e-6, "{r:#}");
    // A side is as long as the daemon held its twist: from its arrival to the next one's, so
    // the client's lateness on a loaded machine shows (1 ms late is 50 µm here; measured 0.2 mm
    // and 2.7 mm in two runs at load 2-4): the bound is a fifth of a side. The controller alone
    // closes it exactly (daemon/tests/teleop.rs).
    assert!(num(&r, "end_from_start_m") < 0.01, "the square does not close: {r:#}");
}

#[test]
fn jog_moves_one_joint_only_and_stops_when_released() {
    let mut s = cell("jog");
    s.start_daemon(40.0);
    let r = clean_report(&s, "jog", &["jog", "--joint", "1", "--velocity", "10", "--duration", "4"]);
    assert_eq!(num(&r, "command_kind"), 3.0, "{r:#}");
    assert!(num(&r, "tool_point_moved_m") > 0.05, "the arm turned: {r:#}");
    assert_eq!(num(&r, "unjogged_moved"), 0.0, "a joint not jogged moved: {r:#}");
    assert!(status_count(&r, "holding-stale") > 0, "no stop after the last jog: {r:#}");
}

#[test]
fn hostile_twists_are_rejected_or_limited_and_the_stream_stays_within_the_limits() {
    let mut s = cell("hostile_twist");
    s.start_daemon(40.0);
    let r = clean_report(
        &s,
        "hostile",
        &[
            "spin",
            "--duration",
            "5",
            "--spoil",
            "nan-at=500..520",
            "--spoil",
            "infinity-at=1500",
            "--spoil",
            "frame-at=2000..2010",
            "--spoil",
            "huge-at=3000..3400",
        ],
    );
    assert!(status_count(&r, "rejected") > 0, "nothing rejected: {r:#}");
    assert!(num(&r, "speed_limited") > 0.0, "the 1e6 m/s twist was not limited: {r:#}");
    assert!(num(&r, "max_tool_speed_m_s") <= 0.4 * 1.01, "faster than max-linear-speed: {r:#}");
}

#[test]
fn a_twist_beside_a_fresh_pose_stream_is_refused_and_the_pose_followed() {
    let mut s = cell("kinds");
    s.start_daemon(40.0);
    let mut hold = s.spawn_client(&["hold", "--duration", "15"]);
    hold.wait_for_stderr("dujd answers on", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));
    let r = s.client_report(&["spin", "--duration", "3"], Duration::from_secs(60));
    eprintln!("kinds: {r}");
    let _ = hold.finish(Duration::from_secs(30));
    assert_eq!(num(&r, "command_kind"), 1.0, "the pose stream was not kept: {r:#}");
    assert!(num(&r, "orientation_moved_rad") < 1e-6, "the twist moved the arm: {r:#}");
}

#[test]
fn a_twist_into_the_fence_halts_outside_its_margin_and_leaves_at_the_commanded_speed() {
    let mut s = cell("fence");
    s.start_daemon(60.0);
    // Toward the wall at x = 0.85 m, 0.1 m/s in the world frame, for 4 s (it halts after ~3 s).
    let r = clean_report(&s, "into the fence", &["push", "--linear", "0.1,0,0", "--duration", "4"]);
    assert!(status_count(&r, "decelerate-fence") > 100, "{r:#}");
    assert!(status_count(&r, "halt-fence") > 100, "it never halted: {r:#}");
    let clearance = num(&r, "fence_clearance_m");
    assert!((0.0..1e-3).contains(&clearance), "halted {clearance} m outside the margin: {r:#}");
    // The daemon counted those ticks (its LoopStatus after the stop): at least the setpoints of
    // each status the client received.
    let status = &r["loop_status"];
    let (decelerating, halting) = (num(status, "guard_decelerate_ticks"), num(status, "guard_halt_ticks"));
    assert!(decelerating >= status_count(&r, "decelerate-fence") as f64, "{status:#}\n{r:#}");
    assert!(halting >= status_count(&r, "halt-fence") as f64, "{status:#}\n{r:#}");
    // And away: never slowed, at the commanded speed.
    let r = clean_report(&s, "leaving the fence", &["push", "--linear=-0.1,0,0", "--duration", "2"]);
    assert_eq!(
        status_count(&r, "decelerate-fence") + status_count(&r, "halt-fence"),
        0,
        "slowed leaving: {r:#}"
    );
    let speed = num(&r, "max_tool_speed_m_s");
    assert!((speed - 0.1).abs() < 1e-3, "left at {speed} m/s for 0.1 m/s: {r:#}");
    // Not slowed leaving: the status's guard counts are those of the push in.
    let left = &r["loop_status"];
    assert_eq!(
        (num(left, "guard_decelerate_ticks"), num(left, "guard_halt_ticks")),
        (decelerating, halting),
        "{left:#}"
    );
    // The deadline log's final totals say the same, in their `teleop` block.
    s.stop_daemon(Duration::from_secs(10));
    let log = std::fs::read_to_string(s.deadline_log()).unwrap();
    let last: serde_json::Value = log
        .lines()
        .filter(|l| l.contains("\"event\":\"final\""))
        .map(|l| serde_json::from_str(l).unwrap())
        .next_back()
        .unwrap_or_else(|| panic!("no final record in\n{log}"));
    let teleop = &last["totals"]["teleop"];
    eprintln!(
        "fence: {decelerating} ticks decelerating, {halting} halted (status); final totals.teleop {teleop}; load {}",
        dujd_tests::load_average()
    );
    assert_eq!(
        (num(teleop, "guard_decelerate_ticks"), num(teleop, "guard_halt_ticks")),
        (decelerating, halting),
        "{last:#}"
    );
    assert_eq!(num(teleop, "kind_refused_commands"), 0.0, "{last:#}");
}

#[test]
fn a_twist_into_a_singularity_halts_before_it_and_is_never_damped() {
    let mut s = cell("singular_twist");
    s.start_daemon(60.0);
    // Up, the elbow straightening: the fence slows it on the way, the singularity guard halts it.
    let r = clean_report(&s, "into a singularity", &["push", "--linear", "0,0,0.1", "--duration", "8"]);
    assert!(status_count(&r, "halt-singularity") > 100, "{r:#}");
    assert_eq!(status_count(&r, "damped"), 0, "damped: {r:#}");
    assert!(num(&r, "fence_clearance_m") >= 0.0 && num(&r, "collision_clearance_m") >= 0.0, "{r:#}");
}

#[test]
fn a_60_s_random_twist_soak_keeps_every_setpoint_outside_the_self_collision_margin_and_within_the_limits() {
    let seed = dujd_test_support::seed_from_env_or_clock("TELEOP_SOAK_SEED", "the random-twist soak");
    let mut s = cell("wander");
    s.start_daemon(120.0);
    let seed_arg = seed.to_string();
    let r = s.client_report(&["wander", "--seed", &seed_arg, "--duration", "60"], Duration::from_secs(150));
    assert_clean_stream(&r);
    assert_eq!(num(&r, "seed"), seed as f64, "{r:#}");
    assert_eq!(num(&r, "command_kind"), 2.0, "the daemon followed twists: {r:#}");
    assert_eq!(num(&r, "position_violations"), 0.0, "a setpoint outside the joint limits: {r:#}");
    let margin = num(&r, "collision_margin_m");
    let clearance = num(&r, "collision_clearance_m");
    let fence = num(&r, "fence_clearance_m");
    eprintln!(
        "wander (seed {seed}, TELEOP_SOAK_SEED={seed} replays it): {} setpoints; closest self-collision \
         distance {:.4} m, margin {margin:.4} m; fence clearance less margin {fence:.4} m; tool point \
         {:.3} m from its start at most, {:.3} m/s at most; statuses {}; load {}",
        num(&r, "setpoints"),
        clearance + margin,
        num(&r, "tool_point_moved_m"),
        num(&r, "max_tool_speed_m_s"),
        r["statuses"],
        dujd_tests::load_average()
    );
    assert!(num(&r, "setpoints") > 40_000.0, "{r:#}");
    assert!(num(&r, "tool_point_moved_m") > 0.05, "it hardly moved: {r:#}");
    assert!(clearance >= 0.0, "a setpoint {:.4} m inside the self-collision margin: {r:#}", -clearance);
    assert!(fence >= 0.0, "a setpoint {:.4} m inside the fence margin: {r:#}", -fence);
}

#[test]
fn kinds_alternating_every_tick_leave_one_followed_at_a_time_by_the_switch_rule() {
    let mut s = cell("alternate");
    s.start_daemon(60.0);
    // One command a millisecond, pose, twist, jog in turn; each kind silent for 1.5 s in turn.
    let r = s.client_report(&["alternate", "--phase", "1.5", "--duration", "7.5"], Duration::from_secs(90));
    eprintln!("alternate: {r}");
    let stream = &r["stream"];
    assert_clean_stream(stream);
    assert_eq!(num(stream, "position_violations"), 0.0, "{r:#}");
    assert!(num(stream, "collision_clearance_m") >= 0.0 && num(stream, "fence_clearance_m") >= 0.0, "{r:#}");
    let switches = r["switches"].as_array().unwrap();
    assert!(switches.len() >= 2, "the kind followed changed {} times: {r:#}", switches.len());
    assert_eq!(num(&r, "switch_violations"), 0.0, "a switch against the rule: {r:#}");
    // Refused: sent while another kind was followed and never answered, every kind in turn.
    let refused: f64 = ["pose", "twist", "jog"]
        .iter()
        .map(|k| num(&r, &format!("kinds.{k}.sent_while_other_followed")))
        .sum();
    let sent: f64 = ["pose", "twist", "jog"].iter().map(|k| num(&r, &format!("kinds.{k}.sent"))).sum();
    assert!(refused > 1000.0, "{refused} of {sent} commands refused: {r:#}");
    eprintln!(
        "alternate: {sent} commands, {refused} sent while another kind was followed, {} switches, all by \
         the rule; worst limit ratio {:.4}; load {}",
        switches.len(),
        num(stream, "worst_limit_ratio"),
        dujd_tests::load_average()
    );
    // No crash: the daemon stops cleanly, its last line says so.
    s.stop_daemon(Duration::from_secs(10));
    let out = s.daemon_output();
    assert!(!out.contains("panicked"), "{out}");
}
