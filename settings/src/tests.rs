//! The configuration's rules, one test per table or rule family.

use std::path::Path;

use crate::{Config, LoopConfig, RemoteConfig, StartFrom};

const GOOD: &str = r#"
name = "t"
[arm]
type = "articulated"
l1 = 0.23
l2 = 0.56
l3 = 0.555
l4 = 0.075
[wrist]
offset = 0.041
[limits]
q5 = [-90.0, 90.0]
q6 = [-90.0, 90.0]
[velocity-limits]
q1 = 180.0
q2 = 180.0
q3 = 180.0
q4 = 360.0
q5 = 360.0
q6 = 360.0
[acceleration-limits]
q1 = 229.0
q2 = 229.0
q3 = 229.0
q4 = 229.0
q5 = 229.0
q6 = 229.0
[jerk-limits]
q1 = 5730.0
q2 = 5730.0
q3 = 5730.0
q4 = 5730.0
q5 = 5730.0
q6 = 5730.0
"#;

/// What parsing `text` reports (it must fail), as a user reads it.
fn errors_of(text: &str) -> String {
    Config::parse(text, Path::new("b.toml")).unwrap_err().to_string()
}

/// Asserts that parsing `text` fails naming every one of `expected`; returns what it reported,
/// for what else a test looks for in it.
fn assert_refused_naming(text: &str, expected: &[&str]) -> String {
    let err = errors_of(text);
    for expected in expected {
        assert!(err.contains(expected), "missing {expected:?} in {err}");
    }
    err
}

#[test]
fn a_good_file_validates_with_defaults() {
    let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
    assert_eq!(c.control_loop().period_ns, 1_000_000);
    assert_eq!(c.control_loop().deadline_ns, 1_000_000);
    assert!((c.manipulator().limits().0[4].max - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn every_bad_value_is_named_with_key_value_and_rule() {
    let bad = GOOD.replace("l2 = 0.56", "l2 = -0.56").replace("q5 = [-90.0, 90.0]", "q5 = [90.0, -90.0]");
    let bad = format!("{bad}\n[solver]\neps = 0.0\n\n[loop]\nrate-hz = 0.0\n");
    let err = assert_refused_naming(
        &bad,
        &[
            "arm.l2 = -0.56 must be finite and > 0",
            "limits.q5 = [90, -90]",
            "solver.eps = 0 must be finite and > 0",
        ],
    );
    // A bad rate is blamed once, not again through the rules that depend on it.
    assert!(!err.contains("status-rate-hz"), "{err}");
}

#[test]
fn an_unknown_key_is_an_error_naming_it() {
    let bad = GOOD.replace("offset = 0.041", "ofset = 0.041");
    assert_refused_naming(&bad, &["ofset"]);
}

#[test]
fn the_tick_budget_defaults_to_a_fifth_of_the_period_and_must_fit_in_it() {
    let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
    assert_eq!(c.control_loop().tick_budget_ns, 200_000);
    let ok =
        Config::parse(&format!("{GOOD}\n[solver]\ntick-budget-us = 50.5\n"), Path::new("t.toml")).unwrap();
    assert_eq!(ok.control_loop().tick_budget_ns, 50_500);
    for (value, shown) in [("0.0", "0"), ("-3.0", "-3"), ("nan", "NaN"), ("inf", "inf"), ("1000.5", "1000.5")]
    {
        let bad = format!("{GOOD}\n[solver]\ntick-budget-us = {value}\n");
        let rule = format!("solver.tick-budget-us = {shown} must be finite, > 0 and <= the period (1000 µs)");
        assert_refused_naming(&bad, &[&rule]);
    }
}

#[test]
fn nan_fails_positive_checks() {
    let bad = GOOD.replace("l3 = 0.555", "l3 = nan");
    assert_refused_naming(&bad, &["arm.l3 = NaN"]);
}

#[test]
fn the_command_path_settings_are_checked_against_the_period_and_the_stale_timeout() {
    let ok = Config::parse(GOOD, Path::new("g.toml")).unwrap();
    assert_eq!(ok.control_loop().command_delay_ns, 2_000_000, "default");
    assert_eq!(ok.control_loop().command_extrapolation_ns, 30_000_000, "default");
    assert_eq!(ok.control_loop().command_delay_max_ns, 20_000_000, "default");
    for (loop_table, expected) in [
        ("command-delay-ms = -1", "loop.command-delay-ms = -1 must be finite and >= 0"),
        (
            "rate-hz = 10000\ncommand-delay-ms = 52",
            "loop.command-delay-ms = 52 must be at most 512 periods, 51.2 ms",
        ),
        ("command-delay-max-ms = 1", "loop.command-delay-max-ms = 1 must be at least loop.command-delay-ms"),
        (
            "command-delay-max-ms = 100",
            "loop.command-delay-max-ms = 100 must be shorter than loop.stale-timeout-ms",
        ),
        ("stall-timeout-ms = 0.01", "loop.stall-timeout-ms = 0.01 must be between 1 and 1000 ms"),
        (
            "stale-timeout-ms = 20\ncommand-delay-ms = 20\ncommand-extrapolation-ms = 5",
            "loop.command-delay-ms = 20 must be shorter than loop.stale-timeout-ms",
        ),
        ("command-extrapolation-ms = 100", "loop.command-extrapolation-ms = 100 must be shorter than"),
        ("command-extrapolation-ms = inf", "loop.command-extrapolation-ms = inf must be finite and >= 0"),
    ] {
        assert_refused_naming(&format!("{GOOD}\n[loop]\n{loop_table}\n"), &[expected]);
    }
    let zero = format!("{GOOD}\n[loop]\ncommand-delay-ms = 0\ncommand-extrapolation-ms = 0\n");
    assert_eq!(Config::parse(&zero, Path::new("z.toml")).unwrap().control_loop().command_delay_ns, 0);
    let fixed = format!("{GOOD}\n[loop]\ncommand-delay-ms = 5\ncommand-delay-max-ms = 5\n");
    let fixed = Config::parse(&fixed, Path::new("f.toml")).unwrap().control_loop().clone();
    assert_eq!((fixed.command_delay_ns, fixed.command_delay_max_ns), (5_000_000, 5_000_000));
}

#[test]
fn absurd_but_finite_values_fail_with_key_value_and_range() {
    let bad = GOOD
        .replace("l1 = 0.23", "l1 = 1e308")
        .replace("l3 = 0.555", "l3 = 1e-9")
        .replace("offset = 0.041", "offset = 1e6");
    let bad = bad
        .replace("[velocity-limits]\nq1 = 180.0\nq2 = 180.0", "[velocity-limits]\nq1 = 1e-300\nq2 = 1e300");
    let bad =
        format!("{bad}\n[loop]\ndeadline-us = 1e-6\nsummary-interval-s = 1e-12\nstale-timeout-ms = 1e9\n");
    assert_refused_naming(
        &bad,
        &[
            "arm.l1 = 1e308 must be between 0.0001 and 10 m (a plausible link length)",
            "arm.l3 = 1e-9 must be between 0.0001 and 10 m",
            "wrist.offset = 1000000 must be between 0 and 1 m",
            "velocity-limits.q1 = 1e-300 must be between 5.72958e-5 and 572958 deg/s (1e-6 to 10000 rad/s",
            "velocity-limits.q2 = 1e300 must be between",
            "loop.deadline-us = 1e-6 must be between 1 and 10000 µs",
            "loop.summary-interval-s = 1e-12 must be between 0.1 and 86400 s",
            "loop.stale-timeout-ms = 1000000000 must be between 1 and 60000 ms",
        ],
    );
}

#[test]
fn plausible_edges_pass() {
    let ok = GOOD.replace("offset = 0.041", "offset = 1.0").replace("l1 = 0.23", "l1 = 10.0");
    let ok = ok.replace("[velocity-limits]\nq1 = 180.0", "[velocity-limits]\nq1 = 0.001");
    let ok = format!("{ok}\n[loop]\ndeadline-us = 1.0\nsummary-interval-s = 0.1\n");
    Config::parse(&ok, Path::new("t.toml")).unwrap();
}

#[test]
fn every_unknown_key_is_reported_with_its_line_and_dotted_key() {
    let bad = GOOD.replace("offset = 0.041", "ofset = 0.041").replace("l4 = 0.075", "l4 = 0.075\nl5 = 1.0");
    let bad = format!("{bad}\n[loop]\nrate-hz = \"fast\"\n");
    let err = assert_refused_naming(
        &bad,
        &[
            "line 9, column 1: arm.l5: unknown field `l5`",
            "line 11, column 1: wrist.ofset: unknown field `ofset`",
            "line 38, column 11: loop.rate-hz: invalid type: string \"fast\"",
            // `offset` is required: it is missing now, and said so after the unknown keys.
            "missing field `offset`",
        ],
    );
    assert!(err.starts_with("b.toml: "), "{err}");
}

#[test]
fn unknown_keys_and_bad_values_are_reported_together() {
    let bad = GOOD.replace("l2 = 0.56", "l2 = -0.56\ncolour = \"red\"");
    assert_refused_naming(
        &bad,
        &["arm.colour: unknown field `colour`", "arm.l2 = -0.56 must be finite and > 0"],
    );
}

#[test]
fn every_syntax_error_names_its_line() {
    let err = errors_of("name = \"x\"\n[arm\ntype = 1\n");
    assert!(err.starts_with("b.toml: line 2, column"), "{err}");
}

#[test]
fn motion_limits_are_read_in_file_units_and_required_for_every_joint() {
    let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
    let m = *c.motion_limits();
    assert!((m.velocity[0] - std::f64::consts::PI).abs() < 1e-12);
    assert!((m.acceleration[3] - 229f64.to_radians()).abs() < 1e-12);
    assert!((m.jerk[5] - 5730f64.to_radians()).abs() < 1e-12);
    assert!((c.following_error()[0] - 5f64.to_radians()).abs() < 1e-12);
    assert_eq!(c.control_loop().start_from, StartFrom::State);
    assert_eq!(c.control_loop().state_timeout_ns, 50_000_000);
    let bad =
        GOOD.replace("q3 = 229.0\n", "").replace("[jerk-limits]\nq1 = 5730.0", "[jerk-limits]\nq1 = -1.0");
    assert_refused_naming(
        &bad,
        &[
            "acceleration-limits.q3 = (missing) is required (deg/s²)",
            "jerk-limits.q1 = -1 must be finite and > 0",
        ],
    );
    let absurd = GOOD.replace("[jerk-limits]\nq1 = 5730.0", "[jerk-limits]\nq1 = 1e300");
    assert_refused_naming(&absurd, &["jerk-limits.q1 = 1e300 must be between"]);
}

#[test]
fn start_from_and_the_state_timeout_are_checked() {
    let home = format!("{GOOD}\n[loop]\nstart-from = \"home\"\nstate-timeout-ms = 5\n");
    let c = Config::parse(&home, Path::new("t.toml")).unwrap();
    assert_eq!(c.control_loop().start_from, StartFrom::Home);
    assert_eq!(c.control_loop().state_timeout_ns, 5_000_000);
    let bad = format!("{GOOD}\n[loop]\nstart-from = \"robot\"\nstate-timeout-ms = 0.0001\n");
    assert_refused_naming(
        &bad,
        &[
            "loop.start-from = \"robot\" must be \"state\" or \"home\"",
            "loop.state-timeout-ms = 0.0001 must be between 1 and 1000 ms",
        ],
    );
    let fe = format!("{GOOD}\n[following-error]\nq2 = 200.0\n");
    assert_refused_naming(&fe, &["following-error.q2 = 200 must be between"]);
}

#[test]
fn a_long_name_is_blamed_on_name_not_the_prefix() {
    let bad = GOOD.replace("name = \"t\"", &format!("name = \"{}\"", "a".repeat(300)));
    let err = assert_refused_naming(&bad, &["name = \"aaaa", "is 300 bytes long; at most 64 are allowed"]);
    assert!(!err.contains("io.service-prefix"), "{err}");
    let long_prefix = format!("{GOOD}\n[io]\nservice-prefix = \"{}\"\n", "p".repeat(300));
    assert_refused_naming(&long_prefix, &["io.service-prefix = \"pppp", "iceoryx2 accepts at most"]);
}

#[test]
fn the_remote_section_is_off_by_default_and_checked() {
    let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
    assert_eq!(*c.remote(), RemoteConfig { enabled: false, accept_commands: false, setpoint_every: 1 });
    let on = format!("{GOOD}\n[remote]\nenabled = true\naccept-commands = true\nsetpoint-every = 10\n");
    let c = Config::parse(&on, Path::new("t.toml")).unwrap();
    assert_eq!(*c.remote(), RemoteConfig { enabled: true, accept_commands: true, setpoint_every: 10 });
    let bad = format!("{GOOD}\n[remote]\naccept-commands = true\nsetpoint-every = 0\n");
    assert_refused_naming(
        &bad,
        &[
            "remote.accept-commands = true needs remote.enabled = true",
            "remote.setpoint-every = 0 must be between 1 and 10000",
        ],
    );
    let typo = format!("{GOOD}\n[remote]\nenable = true\n");
    assert_refused_naming(&typo, &["remote.enable"]);
}

#[test]
fn remote_copies_whose_names_would_be_too_long_are_refused() {
    // A prefix that fits the local names (longest: ".../joint_jog_command") but not the
    // remote copies (".../remote/joint_jog_command").
    let max = match messages::ServiceNames::new(&"p".repeat(1000), "t") {
        Err(messages::ServiceNameError::TooLong { max, .. }) => max,
        other => panic!("{other:?}"),
    };
    let prefix = "p".repeat(max - "/t/joint_jog_command".len());
    let fits = format!("{GOOD}\n[io]\nservice-prefix = \"{prefix}\"\n");
    assert!(Config::parse(&fits, Path::new("t.toml")).is_ok());
    assert_refused_naming(
        &format!("{fits}\n[remote]\nenabled = true\n"),
        &["remote.enabled = true", "iceoryx2 accepts at most"],
    );
}

#[test]
fn complete_search_is_a_switch_and_newton_iterations_its_old_name() {
    let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
    assert!(c.solver_options().complete_search, "default");
    let off =
        Config::parse(&format!("{GOOD}\n[solver]\ncomplete-search = false\n"), Path::new("t.toml")).unwrap();
    assert!(!off.solver_options().complete_search);
    for (old, on) in [("0", false), ("1", true), ("20", true), ("100", true)] {
        let file = format!("{GOOD}\n[solver]\nnewton-iterations = {old}\n");
        assert_eq!(
            Config::parse(&file, Path::new("t.toml")).unwrap().solver_options().complete_search,
            on,
            "{old}"
        );
    }
    let both = format!("{GOOD}\n[solver]\ncomplete-search = true\nnewton-iterations = 20\n");
    assert_refused_naming(
        &both,
        &["solver.newton-iterations = 20 is the old name of solver.complete-search"],
    );
    let big = format!("{GOOD}\n[solver]\nnewton-iterations = 101\n");
    assert_refused_naming(&big, &["solver.newton-iterations = 101 must be <= 100"]);
}

#[test]
fn every_bad_solver_option_is_reported_by_its_key_with_the_solvers_rule() {
    let bad = format!(
        "{GOOD}\n[solver]\neps = nan\nmax-iterations = 0\norientation-tolerance = -1.0\nzero-offset-shift = inf\n"
    );
    assert_refused_naming(
        &bad,
        &[
            "solver.eps = NaN must be finite and > 0",
            "solver.max-iterations = 0 must be >= 1",
            "solver.orientation-tolerance = -1 must be finite and > 0",
            "solver.zero-offset-shift = inf must be finite",
        ],
    );
    assert_refused_naming(
        &format!("{GOOD}\n[solver]\nmax-iterations = 17\n"),
        &["solver.max-iterations = 17 must be <= 16"],
    );
}

#[test]
fn with_start_from_changes_only_the_start() {
    let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
    let home = c.clone().with_start_from(StartFrom::Home);
    assert_eq!(home.control_loop().start_from, StartFrom::Home);
    assert_eq!(LoopConfig { start_from: StartFrom::State, ..home.control_loop().clone() }, *c.control_loop());
}

#[test]
fn without_the_cell_tables_the_frames_are_the_identity_and_no_geometric_guard_runs() {
    let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
    assert!(c.frames().is_identity());
    assert!(c.fence().is_none() && !c.collision().enabled && !c.has_geometric_guards());
    let t = c.twist_limits();
    assert_eq!((t.linear_speed, t.linear_acceleration, t.linear_jerk), (0.4, 1.0, 10.0));
    assert!((t.angular_speed - 45f64.to_radians()).abs() < 1e-15);
    let g = c.singularity_guard();
    assert_eq!(g.measure, kinematics::SingularityMeasure::DetJ);
    assert!((g.slowdown - 10.0 * c.damping().det_threshold).abs() < 1e-15);
    assert!((g.halt - 2.0 * c.damping().det_threshold).abs() < 1e-15);
    assert!((c.joint_guard().margin[0] - 2f64.to_radians()).abs() < 1e-15);
    let o = c.obstacles();
    assert!(o.faces.is_empty() && o.fixed.is_empty() && !o.self_collision);
}

const CELL: &str = r#"
[tool]
position = [0.0, 0.0, 0.12]
rpy = [0.0, 90.0, 0.0]
[base]
position = [1.0, 2.0, 0.5]
rpy = [0.0, 0.0, 180.0]
[twist]
max-linear-speed = 0.25
max-angular-speed = 30.0
[joint-guard]
margin-deg = 3.0
[fence]
margin = 0.03
[[fence.plane]]
point = [0.0, 0.0, -0.4]
normal = [0.0, 0.0, 2.0]
[[fence.box]]
min = [-2.0, -2.0, -1.0]
max = [2.0, 2.0, 2.0]
[collision]
margin = 0.015
link-radius = 0.04
[[collision.fixed]]
from = [0.0, 0.0, -0.4]
to = [0.0, 0.0, -0.1]
radius = 0.1
"#;

#[test]
fn the_cell_tables_give_the_tool_the_mount_the_fence_and_the_collision_guard() {
    let c = Config::parse(&format!("{GOOD}{CELL}"), Path::new("t.toml")).unwrap();
    let f = c.frames();
    assert!((f.tool_point() - nalgebra::Vector3::new(0.0, 0.0, 0.12)).norm() < 1e-15);
    // Pitch 90°: the tool's z is the hand's x.
    assert!((f.tool().rotation * nalgebra::Vector3::z() - nalgebra::Vector3::x()).norm() < 1e-15);
    assert!((f.base().position - nalgebra::Vector3::new(1.0, 2.0, 0.5)).norm() < 1e-15);
    assert_eq!(c.twist_limits().linear_speed, 0.25);
    assert!((c.joint_guard().margin[3] - 3f64.to_radians()).abs() < 1e-15);
    let fence = c.fence().unwrap();
    assert_eq!((fence.margin, fence.half_spaces.len()), (0.03, 7), "a plane and a box's six faces");
    assert_eq!(fence.half_spaces[0].normal, nalgebra::Vector3::z(), "normalised");
    assert!((fence.half_spaces[0].offset + 0.4).abs() < 1e-15);
    let col = c.collision();
    assert!(col.enabled && c.has_geometric_guards());
    assert_eq!((col.margin, col.link_radius, col.tool_radius, col.fixed.len()), (0.015, 0.04, 0.03, 1));
    let o = c.obstacles();
    assert_eq!((o.faces.len(), o.fixed.len(), o.self_collision), (7, 1, true));
    // Both filters are generators the loop can run.
    assert!(dujd_otg::Generator::new(c.twist_filter_limits(), 1e-3).is_ok());
    assert!(dujd_otg::Generator::new(c.jog_filter_limits(), 1e-3).is_ok());
}

#[test]
fn every_bad_cell_value_is_named_with_key_value_and_rule() {
    let cases = [
        ("rpy = [0.0, 90.0, 0.0]", "rpy = [0.0, nan, 0.0]", "tool.rpy[1] = NaN must be finite"),
        (
            "position = [0.0, 0.0, 0.12]",
            "position = [0.0, 0.0, 12.0]",
            "tool.position[2] = 12 must be between -2 and 2",
        ),
        (
            "max-linear-speed = 0.25",
            "max-linear-speed = -1.0",
            "twist.max-linear-speed = -1 must be finite and > 0",
        ),
        (
            "max-angular-speed = 30.0",
            "max-angular-speed = 1e9",
            "twist.max-angular-speed = 1000000000 must be between 0 and 3600",
        ),
        ("margin-deg = 3.0", "margin-deg = 100.0", "joint-guard.margin-deg = 100 must be between 0 and 90"),
        ("margin-deg = 3.0", "margin-deg = 90.0", "joint-guard.margin-deg = 90 leaves no room in joint 5"),
        (
            "normal = [0.0, 0.0, 2.0]",
            "normal = [0.0, 0.0, 0.0]",
            "fence.plane[0].normal = [0.0, 0.0, 0.0] must be a finite, non-zero vector",
        ),
        ("min = [-2.0, -2.0, -1.0]", "min = [-2.0, 3.0, -1.0]", "must have min < max on every axis"),
        ("margin = 0.015", "margin = -0.01", "collision.margin = -0.01 must be finite and >= 0"),
        ("radius = 0.1", "radius = inf", "collision.fixed[0].radius = inf must be finite and >= 0"),
        // Home (all joints 0: the arm stretched out along x) outside a fence behind the base.
        (
            "point = [0.0, 0.0, -0.4]\nnormal = [0.0, 0.0, 2.0]",
            "point = [0.5, 0.0, 0.0]\nnormal = [-1.0, 0.0, 0.0]",
            "loop.home = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] puts the",
        ),
    ];
    for (from, to, expected) in cases {
        let text = format!("{GOOD}{}", CELL.replace(from, to));
        assert_ne!(text, format!("{GOOD}{CELL}"), "{from:?} not in the cell tables");
        let err = errors_of(&text);
        assert!(err.contains(expected), "{to:?}: expected {expected:?} in\n{err}");
    }
    // The singularity guard: halt above the damping threshold, slowdown beyond halt.
    let sing = |keys: &str| format!("{GOOD}\n[singularity]\ndet-threshold = 0.002\n{keys}\n");
    assert_refused_naming(
        &sing("halt = 0.001"),
        &["singularity.halt = 0.001 must be at least singularity.det-threshold"],
    );
    assert_refused_naming(
        &sing("slowdown = 0.003\nhalt = 0.004"),
        &["singularity.slowdown = 0.003 must be above singularity.halt"],
    );
    assert_refused_naming(
        &sing("measure = \"sigma\""),
        &["singularity.measure = \"sigma\" must be \"det\" or \"condition\""],
    );
    let c = Config::parse(&sing("measure = \"condition\""), Path::new("t.toml")).unwrap();
    let g = c.singularity_guard();
    assert_eq!(
        (g.measure, g.slowdown, g.halt),
        (kinematics::SingularityMeasure::ConditionNumber, 17.0, 30.0)
    );
    assert_refused_naming(
        &sing("measure = \"condition\"\nslowdown = 40.0"),
        &["singularity.slowdown = 40 must be above 1 and below singularity.halt"],
    );
}

#[test]
fn every_fixed_length_list_with_an_extra_element_is_refused_naming_its_key() {
    let home = "[loop]\nhome = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n";
    let file = format!("{GOOD}{CELL}{home}");
    Config::parse(&file, Path::new("t.toml")).unwrap();
    // Each key's array as the file writes it, the key as messages name it, and its length.
    let keys = [
        ("q5 = [-90.0, 90.0]", "limits.q5", 2),
        ("q6 = [-90.0, 90.0]", "limits.q6", 2),
        ("home = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]", "loop.home", 6),
        ("position = [0.0, 0.0, 0.12]", "tool.position", 3),
        ("rpy = [0.0, 90.0, 0.0]", "tool.rpy", 3),
        ("position = [1.0, 2.0, 0.5]", "base.position", 3),
        ("rpy = [0.0, 0.0, 180.0]", "base.rpy", 3),
        ("point = [0.0, 0.0, -0.4]", "fence.plane[0].point", 3),
        ("normal = [0.0, 0.0, 2.0]", "fence.plane[0].normal", 3),
        ("min = [-2.0, -2.0, -1.0]", "fence.box[0].min", 3),
        ("max = [2.0, 2.0, 2.0]", "fence.box[0].max", 3),
        ("from = [0.0, 0.0, -0.4]", "collision.fixed[0].from", 3),
        ("to = [0.0, 0.0, -0.1]", "collision.fixed[0].to", 3),
    ];
    for (written, key, len) in keys {
        assert_eq!(file.matches(written).count(), 1, "{written:?} once in the file");
        for extra in ["0.0", "nan", "\"junk\"", "[1.0]", "nan, \"wall\""] {
            let longer = written.replace(']', &format!(", {extra}]"));
            let err = errors_of(&file.replace(written, &longer));
            let n = len + 1 + extra.matches(", ").count();
            let expected = format!("{key}: invalid length {n}, expected an array of exactly {len} numbers");
            assert!(err.contains(&expected), "{longer:?}: expected {expected:?} in\n{err}");
            assert!(err.starts_with("b.toml: line "), "{longer:?}: the line is named: {err}");
            // A required list (a fence plane's normal) removed for its length is not missing too.
            assert!(!err.contains("missing field"), "{longer:?}: said twice: {err}");
        }
        // A number no f64 holds, even past the length: refused, naming the key.
        let overflow = written.replace(']', ", 1e999]");
        let err = errors_of(&file.replace(written, &overflow));
        assert!(err.contains(&format!("{key}: floating-point number overflowed")), "{overflow:?}: {err}");
        let shorter = written.replacen(", ", "], [", 1);
        let shorter = &shorter[..shorter.find("], [").map_or(shorter.len(), |i| i + 1)];
        let err = errors_of(&file.replace(written, shorter));
        assert!(err.contains(&format!("{key}: invalid length 1, expected")), "{shorter:?}: {err}");
    }
}

#[test]
fn every_rule_across_tables_is_reported_with_the_other_errors() {
    // A missing motion limit, a bad link: home within the position limits and the joint
    // guard's margins need neither, and are reported with them.
    let no_q3 = GOOD.replacen("q3 = 180.0\n", "", 1);
    let bad = no_q3.replace("l2 = 0.56", "l2 = -0.56");
    let bad =
        format!("{bad}\n[loop]\nhome = [0.0, 0.0, 0.0, 0.0, 95.0, 0.0]\n[joint-guard]\nmargin-deg = 90.0\n");
    let err = assert_refused_naming(
        &bad,
        &[
            "velocity-limits.q3 = (missing) is required",
            "arm.l2 = -0.56 must be finite and > 0",
            "loop.home = [0.0, 0.0, 0.0, 0.0, 95.0, 0.0] must lie within the joint limits",
            "joint-guard.margin-deg = 90 leaves no room in joint 5",
        ],
    );
    // The manipulator is not built from a bad link, so nothing is blamed on it.
    assert!(!err.contains("arm/wrist/limits"), "{err}");
    // Home inside a fence's margin needs the arm, home, the tool and the fence, not the
    // motion limits.
    let fence = CELL.replace(
        "point = [0.0, 0.0, -0.4]\nnormal = [0.0, 0.0, 2.0]",
        "point = [0.5, 0.0, 0.0]\nnormal = [-1.0, 0.0, 0.0]",
    );
    assert_refused_naming(
        &format!("{no_q3}{fence}"),
        &[
            "velocity-limits.q3 = (missing) is required",
            "loop.home = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] puts the",
        ],
    );
    // The generator's refusal of the motion limits needs them and the rate, not the rest of
    // [loop].
    let slow = GOOD.replace("[velocity-limits]\nq1 = 180.0", "[velocity-limits]\nq1 = 572957.0");
    let slow = slow.replace("[acceleration-limits]\nq1 = 229.0", "[acceleration-limits]\nq1 = 0.0573");
    assert_refused_naming(
        &format!("{slow}\n[loop]\nsummary-interval-s = 1e-12\n"),
        &[
            "loop.summary-interval-s = 1e-12 must be between",
            "the trajectory generator refuses the motion limits",
        ],
    );
}

#[test]
fn the_rate_is_a_whole_number_of_hz_from_1_to_20000_blamed_once() {
    for rate in ["100", "1000", "20000", "1000.0"] {
        let c = Config::parse(&format!("{GOOD}\n[loop]\nrate-hz = {rate}\n"), Path::new("t.toml")).unwrap();
        assert_eq!(c.control_loop().rate_hz, rate.parse::<f64>().unwrap());
    }
    for (rate, shown) in [
        ("1000.5", "1000.5"),
        ("0.5", "0.5"),
        ("0", "0"),
        ("-1000", "-1000"),
        ("20001", "20001"),
        ("nan", "NaN"),
        ("inf", "inf"),
        ("1e300", "1e300"),
    ] {
        let err = errors_of(&format!("{GOOD}\n[loop]\nrate-hz = {rate}\n"));
        let rule = format!("loop.rate-hz = {shown} must be a whole number of Hz between 1 and 20000");
        assert!(err.contains(&rule), "{rate}: expected {rule:?} in {err}");
        assert_eq!(err.matches("loop.rate-hz").count(), 1, "{rate}: blamed once: {err}");
        // The rules relative to the period are not blamed for a rate that has none.
        let with_timeouts =
            format!("{GOOD}\n[loop]\nrate-hz = {rate}\ndeadline-us = 3000\n[solver]\ntick-budget-us = 150\n");
        match Config::parse(&with_timeouts, Path::new("t.toml")) {
            Err(crate::ConfigError::Invalid { problems, .. }) => {
                assert_eq!(problems.len(), 1, "{rate}: only the rate: {problems:?}");
            }
            other => panic!("{rate}: {other:?}"),
        }
    }
    // ... but a value no rate makes right still is.
    assert_refused_naming(
        &format!("{GOOD}\n[loop]\nrate-hz = 0.5\nstale-timeout-ms = 0.01\n[solver]\ntick-budget-us = 2e6\n"),
        &[
            "loop.stale-timeout-ms = 0.01 must be between 0.05 and 60000 ms",
            "solver.tick-budget-us = 2000000",
        ],
    );
}

#[test]
fn a_bad_damping_threshold_is_not_blamed_again_on_the_twist_guard_derived_from_it() {
    for value in ["0.0", "-0.01", "nan"] {
        let file = format!("{GOOD}\n[singularity]\ndet-threshold = {value}\n");
        match Config::parse(&file, Path::new("t.toml")) {
            Err(crate::ConfigError::Invalid { problems, .. }) => {
                assert_eq!(problems.len(), 1, "{value}: {problems:?}");
                assert_eq!(problems[0].key, "singularity.det-threshold", "{value}: {problems:?}");
            }
            other => panic!("{value}: {other:?}"),
        }
    }
    // The guard's own keys, given, are still checked with it.
    assert_refused_naming(
        &format!("{GOOD}\n[singularity]\ndet-threshold = 0.0\nslowdown = 0.003\nhalt = 0.004\n"),
        &["singularity.det-threshold = 0", "singularity.slowdown = 0.003 must be above singularity.halt"],
    );
}
