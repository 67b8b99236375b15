//! Twists, jogs and the guards, tick by tick on the controller alone (no processes, no clock):
//! the acceptance figures of issue 20 measured where nothing but the code can move them, on
//! `config/articulated-fts-cell.toml` (a 10 cm tool, a wall and a box as the fence, the
//! self-collision guard). Everything is judged on what is published: the forward kinematics of
//! every setpoint at the tool point, its clearances ([`kinematics::clearance`], the same
//! definition check-config uses), and the stream against the limits as a drive measures it
//! ([`dujd_otg::StreamCheck`]). Random twists come from a printed seed (`TELEOP_SEED`).
//!
//! `cargo test -p dujd --test teleop -- --nocapture` prints the figures.

use dujd::control::{Controller, Decision, TickEvent, TickInput};
use dujd::counters::Counters;
use dujd_log_schema::schema::{DeadlineRecord, EventCounts, LogLine, Percentiles, Summary};
use dujd_log_schema::Timestamp;
use dujd_settings::Config;
use dujd_test_support::Rng;
use kinematics::{jacobian_and_pose, Joints, Pose};
use messages::{
    CommandKind, JointJogCommand, JointSetpoint, LoopStatus, PoseCommand, SetpointStatus, TwistCommand,
};
use nalgebra::{UnitQuaternion, Vector3};

const MS: u64 = 1_000_000;

fn cell_config() -> Config {
    Config::load(&dujd_test_support::config_path("articulated-fts-cell.toml")).unwrap()
}

/// The cell with `[loop]` lines added (`loop.command-delay-ms` and `-max-ms`).
fn cell_config_with(lines: &str) -> Config {
    let path = dujd_test_support::config_path("articulated-fts-cell.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\ncommand-delay-ms = 2 "));
    Config::parse(&text.replace("\ncommand-delay-ms = 2 ", &format!("\n{lines}\n#")), &path).unwrap()
}

/// The cell with `loop.command-delay-ms = 4`: a delay that covers up to 1.9 ms of arrival jitter
/// of a 1 kHz controller (its gaps stay below 2.9 ms, the estimate below 3.9 ms), so it stays.
fn cell_config_with_4_ms_delay() -> Config {
    cell_config_with("command-delay-ms = 4")
}

/// A controller on a config, ticked at 1 kHz, with the stream checked as a drive sees it.
struct Cell {
    c: Controller,
    config: Config,
    now: u64,
    seq: u64,
    check: dujd_otg::StreamCheck,
    ticks: u64,
    statuses: [u64; SetpointStatus::ALL.len()],
    events: Vec<TickEvent>,
    /// Every decision folded as the run loop folds it (`dujd::counters`).
    counters: Counters,
}

impl Cell {
    fn new(config: Config) -> Self {
        Self {
            c: Controller::new(&config),
            check: dujd_otg::StreamCheck::new(&config.generator_limits()),
            config,
            now: 0,
            seq: 0,
            ticks: 0,
            statuses: [0; SetpointStatus::ALL.len()],
            events: Vec::new(),
            counters: Counters::default(),
        }
    }

    fn tick(&mut self, poses: &[PoseCommand], twists: &[TwistCommand], jogs: &[JointJogCommand]) -> Decision {
        self.tick_after(1, poses, twists, jogs)
    }

    /// A tick `periods` periods after the last (more than 1: the loop lost the CPU, a stall).
    fn tick_after(
        &mut self,
        periods: u64,
        poses: &[PoseCommand],
        twists: &[TwistCommand],
        jogs: &[JointJogCommand],
    ) -> Decision {
        self.now += periods * MS;
        let input = TickInput { commands: poses, twists, jogs, periods, ..TickInput::at(self.now) };
        let d = self.c.tick(&input, &mut || true);
        self.ticks += 1;
        self.check.push(self.ticks * MS, d.setpoint.positions);
        self.statuses[d.status as usize] += 1;
        self.events.extend(d.events.iter().copied());
        self.counters.count(&d);
        d
    }

    fn twist(&mut self, linear: [f64; 3], angular: [f64; 3], frame: u32) -> Decision {
        self.seq += 1;
        let t = TwistCommand {
            seq: self.seq,
            stamp_ns: self.now + MS,
            linear_m_s: linear,
            angular_rad_s: angular,
            frame,
            flags: 0,
        };
        self.tick(&[], &[t], &[])
    }

    fn jog(&mut self, velocities: [f64; 6], mask: u32) -> Decision {
        self.seq += 1;
        let j = JointJogCommand { seq: self.seq, stamp_ns: self.now + MS, velocities, mask, flags: 0 };
        self.tick(&[], &[], &[j])
    }

    fn idle(&mut self) -> Decision {
        self.tick(&[], &[], &[])
    }

    /// The tool in the world at a setpoint.
    fn tool(&self, d: &Decision) -> Pose {
        let m = self.config.manipulator();
        self.config.frames().tool_in_world(&m.forward(&Joints::from(d.setpoint.positions)))
    }

    /// The smallest clearance of a setpoint less its margin (fence and self-collision).
    fn clearance(&self, d: &Decision) -> (f64, bool) {
        let m = self.config.manipulator();
        let chain = m.chain_points(&Joints::from(d.setpoint.positions), &self.config.frames().tool_point());
        let mut worst = (f64::INFINITY, false);
        m.clearances(&chain, &self.config.obstacles(), |b, dist| {
            let margin = if b.is_fence() {
                self.config.fence().unwrap().margin
            } else {
                self.config.collision().margin
            };
            if dist - margin < worst.0 {
                worst = (dist - margin, b.is_fence());
            }
        });
        worst
    }

    fn count(&self, s: SetpointStatus) -> u64 {
        self.statuses[s as usize]
    }

    /// The stream stayed within the limits, as a drive sees it.
    fn assert_within_limits(&self) {
        let r = self.check.report();
        assert!(r.worst.is_none_or(|w| w.ratio <= 1.0 + 1e-6), "beyond the limits: {:?}", r.worst);
        assert_eq!(r.position_violations, 0);
    }
}

/// Ticks from a twist's stamp to the tick whose period of stream time it starts covering
/// (`loop.command-delay-ms` plus a period: twists are placed by their stamps, `daemon/src/placed.rs`).
fn placement_lag(config: &Config) -> u64 {
    let l = config.control_loop();
    l.command_delay_ns.max(l.period_ns) / l.period_ns + 1
}

/// Angle between two rotations, rad.
fn angle(a: &Pose, b: &Pose) -> f64 {
    let r = a.rotation.transpose() * b.rotation;
    ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

#[test]
fn a_pure_rotation_keeps_the_tool_point_within_a_micrometre_over_10_s() {
    for (axis, name) in
        [([0.0, 0.0, 1.0], "tool z"), ([1.0, 0.0, 0.0], "tool x"), ([0.6, 0.0, 0.8], "tool x-z")]
    {
        let mut cell = Cell::new(cell_config());
        let start = cell.idle();
        let p0 = cell.tool(&start).position;
        let mut worst = 0.0f64;
        let mut turned = 0.0f64;
        // 0.3 rad/s, the direction reversed every 2 s: ±0.6 rad, within the wrist's range.
        for k in 0..10_000u64 {
            let sign = if (k / 2000) % 2 == 0 { 1.0 } else { -1.0 };
            let w = axis.map(|a| a * 0.3 * sign);
            let d = cell.twist([0.0; 3], w, TwistCommand::FRAME_TOOL);
            assert_eq!(
                (d.status, d.setpoint.flags),
                (SetpointStatus::Tracking, 0),
                "tick {k}: in step, nothing guarded"
            );
            let tool = cell.tool(&d);
            worst = worst.max((tool.position - p0).norm());
            turned = turned.max(angle(&cell.tool(&start), &tool));
        }
        cell.assert_within_limits();
        eprintln!("pure rotation about the {name} axis, 10 s at 0.3 rad/s (±0.6 rad): tool point moved at most {worst:.2e} m; turned up to {turned:.3} rad");
        assert!(turned > 0.5, "it turned: {turned}");
        assert!(worst < 1e-6, "the tool point moved {worst:e} m");
    }
}

#[test]
fn a_square_in_the_tool_frame_keeps_the_orientation_and_the_uncommanded_axis_and_closes() {
    let mut cell = Cell::new(cell_config());
    let start = cell.idle();
    let t0 = cell.tool(&start);
    // 5 cm sides at 5 cm/s along tool x, tool z, -x, -z (tool y points along the approach).
    let sides = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];
    let (mut rot, mut off_plane) = (0.0f64, 0.0f64);
    let mut corners = Vec::new();
    for side in sides {
        for _ in 0..1000 {
            let d = cell.twist(side.map(|x| 0.05 * x), [0.0; 3], TwistCommand::FRAME_TOOL);
            assert_eq!((d.status, d.setpoint.flags), (SetpointStatus::Tracking, 0), "{:?}", cell.statuses);
            let tool = cell.tool(&d);
            rot = rot.max(angle(&t0, &tool));
            // The tool's y (not commanded) in the start's tool frame.
            let y = (t0.rotation.transpose() * (tool.position - t0.position)).y.abs();
            off_plane = off_plane.max(y);
        }
        // A zero twist: the filter comes to rest at the corner.
        let mut d = cell.twist([0.0; 3], [0.0; 3], TwistCommand::FRAME_TOOL);
        for _ in 0..600 {
            d = cell.twist([0.0; 3], [0.0; 3], TwistCommand::FRAME_TOOL);
        }
        corners.push(t0.rotation.transpose() * (cell.tool(&d).position - t0.position));
    }
    cell.assert_within_limits();
    let closure = corners.last().unwrap().norm();
    eprintln!(
        "square, 4 x 5 cm at 5 cm/s in the tool frame: orientation moved at most {rot:.2e} rad, tool y off the plane at most {off_plane:.2e} m, closes within {closure:.2e} m; corners (tool frame, m) {:?}",
        corners.iter().map(|c| [c.x, c.y, c.z].map(|v| (v * 1e4).round() / 1e4)).collect::<Vec<_>>()
    );
    assert!(rot < 1e-6, "orientation drift {rot:e} rad");
    assert!(off_plane < 1e-6, "drift on the uncommanded axis {off_plane:e} m");
    assert!((corners[0] - Vector3::new(0.05, 0.0, 0.0)).norm() < 1e-6, "{:?}", corners[0]);
    assert!((corners[1] - Vector3::new(0.05, 0.0, 0.05)).norm() < 1e-6, "{:?}", corners[1]);
    assert!(closure < 1e-6, "the square does not close: {closure:e} m");
}

#[test]
fn a_stale_twist_stops_the_arm_along_its_path_and_is_never_taken_again() {
    // The cell's adaptive delay: the silence before the stale timeout is a growing gap, which
    // the delay follows (up to `command-delay-max-ms`), so the path time slows down through the
    // hold; the held twist is still followed at its own speed, and the distance is exact.
    let mut cell = Cell::new(cell_config());
    let first = cell.idle();
    let t0 = cell.tool(&first);
    for _ in 0..800 {
        cell.twist([0.0, 0.0, 0.08], [0.0; 3], TwistCommand::FRAME_WORLD);
    }
    // Silence: 100 ms later the twist is stale; the arm stops along the line, within the
    // Cartesian limits, and stays.
    let mut statuses = Vec::new();
    let mut last = cell.idle();
    let mut off_line = 0.0f64;
    for _ in 0..2000 {
        last = cell.idle();
        statuses.push(last.status);
        // A stop's fields (README "Controlled stops", "Messages"): no error, no iterations, no
        // branch, no path time; a twist follows no solution or path even while tracking.
        let sp = &last.setpoint;
        assert_eq!((sp.branch, sp.path_time_ns), (0, 0), "{:?}", last.status);
        if last.status == SetpointStatus::HoldingStale {
            assert!(
                sp.cpe_m.is_nan() && sp.iterations == 0,
                "a stop with cpe {} after {} iterations",
                sp.cpe_m,
                sp.iterations
            );
        }
        let p = cell.tool(&last).position - t0.position;
        off_line = off_line.max(p.x.abs().max(p.y.abs()));
    }
    cell.assert_within_limits();
    let stale_from = statuses.iter().position(|s| *s == SetpointStatus::HoldingStale).unwrap();
    assert!((99..=101).contains(&stale_from), "stale after {stale_from} ms");
    let rest = statuses.len() - statuses.iter().rev().position(|_| true).unwrap();
    assert!(last.setpoint.flags & JointSetpoint::FLAG_STOPPING == 0 && cell.c.at_rest(), "at rest {rest}");
    let moved = (cell.tool(&last).position - t0.position).z;
    // 0.08 m/s for 0.9 s (the twist holds until it is stale, by its arrival, which the stream
    // reaches the placement lag later): 7.18 cm; the filter's stop gains back exactly what its
    // start lost.
    let expected = 0.08 * (0.9 - placement_lag(&cell.config) as f64 * 1e-3);
    assert!((moved - expected).abs() < 1e-6, "stopped {moved} m along, not {expected}");
    eprintln!("stale twist: holding-stale after {stale_from} ms, stopped {moved:.4} m along the line, {off_line:.1e} m off it");
    assert!(off_line < 1e-9, "the stop left the line by {off_line:e} m");
    // Nothing moves afterwards.
    let q = last.setpoint.positions;
    for _ in 0..500 {
        assert_eq!(cell.idle().setpoint.positions, q);
    }
}

#[test]
fn a_jog_moves_the_masked_joints_only_at_their_speed_and_stops_when_released() {
    let mut cell = Cell::new(cell_config());
    let q0 = cell.idle().setpoint.positions;
    let mut d = cell.idle();
    for _ in 0..1500 {
        // Joint 1 turns the arm away from the wall, joint 6 tilts the tool.
        d = cell.jog([0.3, 0.0, 0.0, 0.0, 0.0, -0.2], 0b10_0001);
    }
    assert_eq!(d.status, SetpointStatus::Tracking, "{:?}", cell.statuses);
    assert_eq!(cell.c.command_kind(), CommandKind::Jog);
    for i in [1, 2, 3, 4] {
        assert_eq!(d.setpoint.positions[i], q0[i], "joint {} moved", i + 1);
    }
    assert!((d.setpoint.velocities[0] - 0.3).abs() < 1e-12, "{:?}", d.setpoint.velocities);
    assert!((d.setpoint.velocities[5] + 0.2).abs() < 1e-12);
    // A jog of nothing: the joints come to rest within the jog's deceleration (0.3 rad/s at
    // 0.98 × 4 rad/s²: about 12 mrad), no run-on.
    let at_release = d.setpoint.positions;
    for _ in 0..1000 {
        d = cell.jog([0.0; 6], 0);
    }
    assert!(cell.c.at_rest());
    let run_on = (d.setpoint.positions[0] - at_release[0]).abs();
    eprintln!("jog: joint 1 at 0.3 rad/s, joint 6 at -0.2 rad/s; the others exactly still; {run_on:.4} rad after release");
    // v²/2a + v a/2j at 0.98 of 4 rad/s² and 100 rad/s³: 17.5 mrad.
    assert!(run_on < 0.02, "{run_on}");
    cell.assert_within_limits();
}

#[test]
fn a_twist_into_the_fence_halts_outside_its_margin_and_leaves_it_at_the_commanded_speed() {
    let mut cell = Cell::new(cell_config());
    let fence = cell.config.fence().unwrap().margin;
    let (mut closest, mut d) = (f64::INFINITY, cell.idle());
    // Toward the wall at x = 0.85 m, 0.1 m/s in the world frame, for 4 s.
    for _ in 0..4000 {
        d = cell.twist([0.1, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD);
        closest = closest.min(cell.clearance(&d).0);
    }
    let halted = d.status;
    assert_eq!(halted, SetpointStatus::HaltFence, "{:?}", cell.statuses);
    assert!(cell.count(SetpointStatus::DecelerateFence) > 100);
    assert!(closest >= 0.0, "a setpoint came {closest:e} m inside the fence's margin");
    let stopped_at = cell.clearance(&d).0;
    // And back, away from the wall: never slowed.
    let x = |cell: &Cell, d: &Decision| cell.tool(d).position.x;
    let mut speeds = Vec::new();
    let mut previous = x(&cell, &d);
    for k in 0..1500 {
        d = cell.twist([-0.1, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD);
        let now = x(&cell, &d);
        // After the filter's ramp (0.1 m/s at 1 m/s² and 10 m/s³: 0.2 s).
        if k > 400 {
            speeds.push((previous - now) / 1e-3);
        }
        previous = now;
        assert!(
            k < placement_lag(&cell.config)
                || !matches!(d.status, SetpointStatus::DecelerateFence | SetpointStatus::HaltFence),
            "slowed leaving: {:?}",
            d.status
        );
    }
    cell.assert_within_limits();
    let slowest = speeds.iter().copied().fold(f64::INFINITY, f64::min);
    let fastest = speeds.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "fence: halted {:.3} mm outside the {:.0} mm margin (closest {:.3} mm); leaving at {slowest:.9}..{fastest:.9} m/s for a 0.1 m/s twist",
        stopped_at * 1e3,
        fence * 1e3,
        closest * 1e3
    );
    assert!(stopped_at < 1e-3, "halted {stopped_at} m early");
    assert!((slowest - 0.1).abs() < 1e-9 && (fastest - 0.1).abs() < 1e-9, "{slowest} {fastest}");
}

#[test]
fn a_teleop_sessions_counters_reach_the_status_and_the_deadline_logs_totals() {
    let mut cell = Cell::new(cell_config());
    let first = cell.idle();
    let home = cell.tool(&first);
    // A pose stream with a twist beside it every tick: the twists are refused.
    for _ in 0..300 {
        cell.seq += 2;
        let pose = PoseCommand {
            seq: cell.seq - 1,
            stamp_ns: cell.now + MS,
            position_m: home.position.into(),
            orientation_xyzw: home.quaternion_xyzw(),
            ..PoseCommand::default()
        };
        let twist = TwistCommand {
            seq: cell.seq,
            stamp_ns: cell.now + MS,
            linear_m_s: [0.1, 0.0, 0.0],
            ..TwistCommand::default()
        };
        cell.tick(&[pose], &[twist], &[]);
    }
    // The poses stop: the twist takes over once they are stale and the arm at rest, and drives
    // into the fence (decelerating, then halting); then away from it far too fast (limited).
    for _ in 0..4000 {
        cell.twist([0.1, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD);
    }
    let mut limited = 0;
    for _ in 0..300 {
        let d = cell.twist([-5.0, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD);
        limited += u64::from(d.setpoint.flags & JointSetpoint::FLAG_SPEED_LIMITED != 0);
    }
    cell.assert_within_limits();
    let events = |f: fn(&TickEvent) -> bool| cell.events.iter().filter(|e| f(e)).count() as u64;
    let statuses = |f: fn(SetpointStatus) -> bool| {
        SetpointStatus::ALL.iter().filter(|s| f(**s)).map(|s| cell.count(*s)).sum::<u64>()
    };
    // What the session did, counted from the decisions themselves.
    let want = [
        events(|e| matches!(e, TickEvent::KindRefused { .. })),
        events(|e| matches!(e, TickEvent::KindTakenOver { .. })),
        statuses(|s| matches!(s.guard(), Some((_, false)))),
        statuses(|s| matches!(s.guard(), Some((_, true)))),
        events(|e| matches!(e, TickEvent::GuardStop(_))),
        limited,
        0,
    ];
    eprintln!("teleop session: refused, switches, decelerating, halted, guard stops, speed-limited, receive errors = {want:?}");
    assert!(want[0] >= 290 && want[1] == 1 && want[2] > 100 && want[3] > 100 && want[5] > 100, "{want:?}");

    let s = cell.counters.status(LoopStatus::default());
    let in_status = s.teleop.values();
    assert_eq!(in_status, want, "LoopStatus");

    // The log's totals, through a `final` line as the logger writes it and the review reads it.
    let totals = cell.counters.totals(0, EventCounts::default());
    let line = LogLine {
        timestamp: Timestamp::parse_rfc3339("2026-12-24T10:00:00Z").unwrap(),
        record: DeadlineRecord::Final(Summary {
            t_ns: cell.now,
            totals,
            window_ticks: cell.ticks,
            window_misses: 0,
            wake_lateness_ns: Percentiles::default(),
            tick_ns: Percentiles::default(),
            wake_hist: String::new(),
            tick_hist: String::new(),
        }),
    };
    let json = line.to_json();
    assert!(json.contains(&format!("\"teleop\":{{\"kind_refused_commands\":{},", want[0])), "{json}");
    let DeadlineRecord::Final(back) = LogLine::parse(json.as_bytes()).unwrap().record else { unreachable!() };
    let in_log = back.totals.teleop.values();
    assert_eq!(in_log, want, "the deadline log's totals.teleop");
    assert!(back.totals.had_teleop());
}

#[test]
fn a_twist_into_a_singularity_halts_before_it() {
    let mut cell = Cell::new(cell_config());
    let g = *cell.config.singularity_guard();
    let m = *cell.config.manipulator();
    let mut min_det = f64::INFINITY;
    let mut d = cell.idle();
    // Up and out: the elbow straightens.
    for _ in 0..8000 {
        d = cell.twist([0.0, 0.0, 0.1], [0.0; 3], TwistCommand::FRAME_WORLD);
        let det = jacobian_and_pose(&m, &Joints::from(d.setpoint.positions)).0.determinant().abs();
        min_det = min_det.min(det);
    }
    cell.assert_within_limits();
    eprintln!(
        "singularity: |det J| down to {min_det:.5} (slowdown {}, halt {}); {} ticks decelerating, {} halted; last status {:?}",
        g.slowdown,
        g.halt,
        cell.count(SetpointStatus::DecelerateSingularity),
        cell.count(SetpointStatus::HaltSingularity),
        d.status
    );
    assert_eq!(d.status, SetpointStatus::HaltSingularity);
    assert_eq!(cell.count(SetpointStatus::Damped), 0, "never damped");
    assert!(min_det >= 0.9 * g.halt, "|det J| {min_det} below the halt threshold {}", g.halt);
    // Away from it: it moves at once (the joints' speed may hold it back while J⁻¹ asks more
    // than they have, `decelerate-singularity`), |det J| grows, and it is free once clear.
    let z = |cell: &Cell, d: &Decision| cell.tool(d).position.z;
    let det = |d: &Decision| jacobian_and_pose(&m, &Joints::from(d.setpoint.positions)).0.determinant().abs();
    let (z0, det0) = (z(&cell, &d), det(&d));
    let p0 = cell.tool(&d).position;
    let mut off_line = 0.0f64;
    let mut moved_at = None;
    let mut free_at = None;
    for k in 0..2000 {
        d = cell.twist([0.0, 0.0, -0.1], [0.0; 3], TwistCommand::FRAME_WORLD);
        let p = cell.tool(&d).position;
        off_line = off_line.max(((p.x - p0.x).powi(2) + (p.y - p0.y).powi(2)).sqrt());
        if moved_at.is_none() && z(&cell, &d) < z0 - 1e-9 {
            moved_at = Some(k);
        }
        assert!(
            k < placement_lag(&cell.config) || !matches!(d.status, SetpointStatus::HaltSingularity),
            "tick {k}: halted leaving"
        );
        if free_at.is_none() && d.status == SetpointStatus::Tracking {
            free_at = Some(k);
        }
    }
    cell.assert_within_limits();
    let (moved_at, free_at) = (moved_at.expect("never moved away"), free_at.expect("never free"));
    eprintln!(
        "leaving the singularity: moving after {moved_at} ms, unguarded after {free_at} ms; |det J| {det0:.4} -> {:.4}; the published tool up to {:.3} mm off the commanded line",
        det(&d),
        off_line * 1e3
    );
    assert!(moved_at <= placement_lag(&cell.config) + 3, "{moved_at}");
    assert!(det(&d) > det0);
    assert_eq!(d.status, SetpointStatus::Tracking);
}

#[test]
fn a_unitless_jog_is_a_fraction_of_the_jog_speed_and_one_is_the_fastest_jog_not_speed_limited() {
    // (Before: a fraction of the velocity limit, so 1 asked more than the jog speed, 98 % of
    // it, and every setpoint was flagged speed-limited; an outsider's case.)
    let mut cell = Cell::new(open_cell_config());
    cell.idle();
    let speed = cell.config.jog_filter_limits().map(|l| l.max);
    for fraction in [1.0, -0.5] {
        let mut d = cell.idle();
        for k in 0..3000 {
            cell.seq += 1;
            let jog = JointJogCommand {
                seq: cell.seq,
                stamp_ns: cell.now + MS,
                velocities: [fraction, 0.0, 0.0, fraction, 0.0, 0.0],
                mask: 0b00_1001,
                flags: JointJogCommand::FLAG_UNITLESS,
            };
            d = cell.tick(&[], &[], &[jog]);
            assert_eq!(
                d.setpoint.flags & JointSetpoint::FLAG_SPEED_LIMITED,
                0,
                "jog {fraction}, tick {k}: speed-limited"
            );
        }
        let v = d.setpoint.velocities;
        for i in [0, 3] {
            assert!(
                (v[i] - fraction * speed[i]).abs() < 1e-6 * speed[i],
                "joint {i} at {} for {fraction} of {}",
                v[i],
                speed[i]
            );
        }
        for _ in 0..2000 {
            cell.jog([0.0; 6], 0);
        }
        assert!(cell.c.at_rest());
    }
    cell.assert_within_limits();
}

#[test]
fn a_jog_faster_than_the_joint_speeds_is_scaled_down_as_a_whole_its_direction_kept() {
    // Joints 1 and 4 have no position limits, and the cell without its fence and collision
    // guards nothing in their way; their speeds are pi and 2 pi rad/s. A jog of [1000, -1000]
    // asks 318 and 159 times too much: scaled by 1/318, both turn at joint 1's speed, in the ratio asked
    // (each clamped on its own, joint 4 turned at 2 pi: the ratio -2).
    let mut cell = Cell::new(open_cell_config());
    let mut d = cell.idle();
    let (fast, huge) = ([1000.0, 0.0, 0.0, -1000.0, 0.0, 0.0], [1e300, 0.0, 0.0, -1e300, 0.0, 0.0]);
    for velocities in [fast, huge] {
        for k in 0..1500 {
            d = cell.jog(velocities, 0b00_1001);
            assert!(
                k < 10 || d.setpoint.flags & JointSetpoint::FLAG_SPEED_LIMITED != 0,
                "jog tick {k}: not flagged speed-limited: {:?} flags {:#x}",
                d.status,
                d.setpoint.flags
            );
        }
        let v = d.setpoint.velocities;
        eprintln!("jog {velocities:?}: joint velocities {v:?}");
        // The jog speed: `JOG_SHARE` (98 %) of the velocity limit.
        let pi = std::f64::consts::PI;
        assert!((0.97 * pi..=pi).contains(&v[0]), "joint 1 at {} rad/s, not at its speed", v[0]);
        assert!((v[3] / v[0] + 1.0).abs() < 1e-6, "the ratio {} asked -1", v[3] / v[0]);
        for _ in 0..2000 {
            d = cell.jog([0.0; 6], 0);
        }
        assert!(cell.c.at_rest());
    }
    cell.assert_within_limits();
}

#[test]
fn hostile_twists_are_rejected_or_limited_and_frame_garbage_is_refused() {
    let mut cell = Cell::new(cell_config());
    for _ in 0..300 {
        cell.twist([0.05, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD);
    }
    // NaN, infinity, garbage frames and flags: rejected, each; the arm stops along its path.
    let bad: [fn(&mut TwistCommand); 5] = [
        |t| t.linear_m_s[1] = f64::NAN,
        |t| t.angular_rad_s[2] = f64::INFINITY,
        |t| t.frame = 7,
        |t| t.flags = 0x8000_0000,
        |t| t.stamp_ns = 0,
    ];
    for spoil in bad {
        cell.seq += 1;
        let mut t = TwistCommand {
            seq: cell.seq,
            stamp_ns: cell.now + MS,
            linear_m_s: [0.05, 0.0, 0.0],
            ..TwistCommand::default()
        };
        spoil(&mut t);
        let d = cell.tick(&[], &[t], &[]);
        assert_eq!(d.status, SetpointStatus::Rejected);
        assert!(d
            .events
            .iter()
            .any(|e| matches!(e, TickEvent::CommandRejected { seq, .. } if *seq == cell.seq)));
    }
    for _ in 0..1500 {
        cell.idle();
    }
    assert!(cell.c.at_rest());
    // 1e6 m/s: not malformed, limited to the configured 0.4 m/s, its direction kept. So is
    // 1e300 m/s, whose norm overflows (it once gave a factor of 0: no motion, flagged limited).
    let limit = cell.config.twist_limits().linear_speed;
    for fast in [-1e6, -1e300] {
        let mut d = cell.idle();
        let mut p = cell.tool(&d).position;
        let mut speed = 0.0f64;
        for k in 0..400 {
            d = cell.twist([fast, 0.0, 0.0], [0.0; 3], TwistCommand::FRAME_WORLD);
            // Every setpoint that moves answers the twist, scaled down.
            let moving = d.setpoint.velocities.iter().any(|v| *v != 0.0);
            assert!(
                !moving || d.setpoint.flags & JointSetpoint::FLAG_SPEED_LIMITED != 0,
                "{fast:e} m/s, twist {k}: {:?}, flags {:#x}",
                d.status,
                d.setpoint.flags
            );
            let q = cell.tool(&d).position;
            speed = speed.max((q - p).norm() / 1e-3);
            assert!((q - p).y.abs() < 1e-12 && (q - p).z.abs() < 1e-12, "direction kept");
            p = q;
        }
        eprintln!("{fast:e} m/s twist: limited to {speed:.6} m/s (max-linear-speed {limit})");
        assert!(speed <= limit * (1.0 + 1e-9));
        assert!(speed > 0.5 * limit, "{fast:e} m/s: the tool moved at {speed} m/s, not towards the limit");
        for _ in 0..1500 {
            cell.idle();
        }
        assert!(cell.c.at_rest());
    }
    cell.assert_within_limits();
}

#[test]
fn kinds_alternating_every_tick_leave_the_first_followed_and_the_other_refused() {
    let mut cell = Cell::new(cell_config());
    let first = cell.idle();
    let home = cell.tool(&first);
    let pose = |seq: u64, stamp: u64| PoseCommand {
        seq,
        stamp_ns: stamp,
        position_m: (home.position + Vector3::new(0.0, 0.0, 0.01)).into(),
        orientation_xyzw: home.quaternion_xyzw(),
        ..PoseCommand::default()
    };
    for k in 0..3000u64 {
        cell.seq += 1;
        if k % 2 == 0 {
            let c = pose(cell.seq, cell.now + MS);
            cell.tick(&[c], &[], &[]);
        } else {
            let t = TwistCommand {
                seq: cell.seq,
                stamp_ns: cell.now + MS,
                linear_m_s: [0.0, 0.1, 0.0],
                ..TwistCommand::default()
            };
            cell.tick(&[], &[t], &[]);
        }
        assert_eq!(cell.c.command_kind(), CommandKind::Pose, "tick {k}");
    }
    cell.assert_within_limits();
    let refused = cell
        .events
        .iter()
        .filter(|e| matches!(e, TickEvent::KindRefused { kind: CommandKind::Twist, .. }))
        .count();
    assert_eq!(refused, 1500);
    let last = cell.idle();
    assert!(
        (cell.tool(&last).position - home.position - Vector3::new(0.0, 0.0, 0.01)).norm() < 1e-5,
        "the pose stream was followed"
    );
    eprintln!("kinds alternating every tick: pose followed throughout, {refused} twists refused");
}

#[test]
fn a_twist_takes_over_from_a_stale_pose_stream_once_the_arm_is_at_rest_and_a_jog_after_it() {
    let mut cell = Cell::new(cell_config());
    let first = cell.idle();
    let home = cell.tool(&first);
    let c = PoseCommand {
        seq: 1,
        stamp_ns: MS,
        position_m: home.position.into(),
        orientation_xyzw: home.quaternion_xyzw(),
        ..PoseCommand::default()
    };
    cell.tick(&[c], &[], &[]);
    let mut taken_at = None;
    for k in 0..500 {
        let d = cell.twist([0.0, 0.0, 0.02], [0.0; 3], TwistCommand::FRAME_WORLD);
        if taken_at.is_none() && cell.c.command_kind() == CommandKind::Twist {
            taken_at = Some(k);
        }
        let _ = d;
    }
    let taken_at = taken_at.expect("the twist never took over");
    assert!((99..=105).contains(&taken_at), "took over after {taken_at} ticks");
    // The twist is fresh now: a jog is refused until it is stale and the arm at rest.
    let d = cell.jog([0.1; 6], JointJogCommand::MASK_ALL);
    assert_eq!(cell.c.command_kind(), CommandKind::Twist);
    assert!(d.events.iter().any(|e| matches!(e, TickEvent::KindRefused { kind: CommandKind::Jog, .. })));
    cell.assert_within_limits();
}

#[test]
fn a_random_twist_soak_never_publishes_a_setpoint_inside_a_margin() {
    twist_soak(Rng::from_env_or_clock("TELEOP_SEED", "random twist soak"));
}

#[test]
fn the_soaks_that_once_braked_into_the_fence_margin_keep_it() {
    // Near a singularity the joints ran fast while the fence's clearance grew a little: the
    // published-state guard admitted those states as moving away, though their brake curved
    // back toward the fence, and the brake from them ended up to 4.76 mm inside its margin
    // (about 1 seed in 10). A state moving away is now admitted only if its brake ends outside.
    for seed in [1798150985544558984, 1798150980391431794, 1798150989711533803, 1798150991769717430] {
        eprintln!("seed {seed}");
        twist_soak(Rng::new(seed));
    }
}

/// 60 s of twists, a new one every 0.4 s: half of them random (direction and speed, world or
/// tool frame), half aimed at the nearest clearance (the twist that shrinks it fastest of
/// twelve tried), so that the guards are met, not avoided; no setpoint inside a margin.
fn twist_soak(mut rng: Rng) {
    let mut cell = Cell::new(cell_config());
    let mut d = cell.idle();
    // The closest setpoint to the fence's margin and to the self-collision margin, m.
    let mut closest = [f64::INFINITY; 2];
    let mut step = |cell: &mut Cell, twist: &([f64; 3], [f64; 3], u32)| {
        let d = cell.twist(twist.0, twist.1, twist.2);
        let (clear, fence) = cell.clearance(&d);
        let c = &mut closest[usize::from(!fence)];
        *c = c.min(clear);
        d
    };
    let mut twist = ([0.0; 3], [0.0; 3], TwistCommand::FRAME_WORLD);
    for k in 0..60_000u64 {
        if k % 400 == 0 {
            twist = if (k / 400) % 2 == 0 {
                let v: [f64; 3] = std::array::from_fn(|_| rng.next_f64() * 2.0 - 1.0);
                let w: [f64; 3] = std::array::from_fn(|_| rng.next_f64() * 2.0 - 1.0);
                let speed = rng.next_f64();
                (v.map(|x| x * 0.3 * speed), w.map(|x| x * 0.6 * speed), (rng.next_u64() % 2) as u32)
            } else {
                adversary(&cell, &d)
            };
        }
        d = step(&mut cell, &twist);
    }
    let guard = |cell: &Cell, g: &str| {
        SetpointStatus::ALL.iter().filter(|s| s.as_str().ends_with(g)).map(|s| cell.count(*s)).sum::<u64>()
    };
    // Some seeds leave the arm where the fence blocks every twist aimed at self-collision (the
    // fence's guard held it, not the collision's; from the cell's start the aimed twists run
    // into the fence too): then, from a fresh start on the cell without its fence, only aimed
    // twists until the collision guard meets them (at most 20 s), so that it is met on every seed.
    let mut aimed_again = 0u64;
    if guard(&cell, "collision") == 0 {
        let first = std::mem::replace(&mut cell, Cell::new(cell_without_fence_config()));
        first.assert_within_limits();
        d = cell.idle();
        while guard(&cell, "collision") == 0 && aimed_again < 20_000 {
            if aimed_again % 400 == 0 {
                twist = adversary(&cell, &d);
            }
            d = step(&mut cell, &twist);
            aimed_again += 1;
        }
        // Past the guard's first tick: the motion into the margin is braked and held.
        for _ in 0..2000 {
            step(&mut cell, &twist);
        }
        eprintln!("the soak's seed never met the collision guard: {aimed_again} ticks of aimed twists from a fresh start did");
    }
    cell.assert_within_limits();
    let [closest_fence, closest_collision] = closest;
    let guard = |g: &str| guard(&cell, g);
    eprintln!(
        "60 s random-twist soak: closest to the fence margin {:.3} mm, to the self-collision margin {:.3} mm; guard ticks: singularity {}, collision {}, fence {}, joint-limit {}; {} brakes of the published-state guard",
        closest_fence * 1e3,
        closest_collision * 1e3,
        guard("singularity"),
        guard("collision"),
        guard("fence"),
        guard("joint-limit"),
        cell.events.iter().filter(|e| matches!(e, TickEvent::GuardStop(_))).count()
    );
    assert!(closest_fence >= 0.0 && closest_collision >= 0.0);
    assert!(guard("collision") > 0, "the soak never approached self-collision");
}

/// Of twelve twists (±x, ±y, ±z, linear and angular, world frame), the one that shrinks the
/// arm's nearest self-collision clearance fastest, at 0.2 m/s or 0.5 rad/s.
fn adversary(cell: &Cell, d: &Decision) -> ([f64; 3], [f64; 3], u32) {
    let config = &cell.config;
    let m = config.manipulator();
    let q = Joints::from(d.setpoint.positions);
    let tool = config.frames().tool_point();
    let collision_clearance = |q: &Joints| {
        let chain = m.chain_points(q, &tool);
        let mut c = f64::INFINITY;
        m.clearances(&chain, &config.obstacles(), |b, dist| {
            if !b.is_fence() {
                c = c.min(dist);
            }
        });
        c
    };
    let here = collision_clearance(&q);
    let (j, hand) = jacobian_and_pose(m, &q);
    let tool_point = hand.transform_point(&tool);
    let mut best = (f64::INFINITY, ([0.0; 3], [0.0; 3], TwistCommand::FRAME_WORLD));
    for axis in 0..6 {
        for sign in [1.0, -1.0] {
            let mut v = [0.0; 3];
            let mut w = [0.0; 3];
            if axis < 3 {
                v[axis] = 0.2 * sign;
            } else {
                w[axis - 3] = 0.5 * sign;
            }
            let (vv, ww) = (Vector3::from(v), Vector3::from(w));
            let vh = vv + ww.cross(&(hand.position - tool_point));
            let Some(qdot) = j.lu().solve(&nalgebra::Vector6::new(vh.x, vh.y, vh.z, ww.x, ww.y, ww.z)) else {
                continue;
            };
            let ahead = collision_clearance(&(q + qdot * 1e-3));
            if ahead - here < best.0 {
                best = (ahead - here, (v, w, TwistCommand::FRAME_WORLD));
            }
        }
    }
    let _ = UnitQuaternion::<f64>::identity();
    best.1
}

/// The cell without its fence and self-collision guard: the singularity guard alone.
fn open_cell_config() -> Config {
    open_cell_config_with("command-delay-ms = 2")
}

/// The cell without its fence: the self-collision and singularity guards.
fn cell_without_fence_config() -> Config {
    let path = dujd_test_support::config_path("articulated-fts-cell.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let (before, fence) = text.split_once("\n[fence]").unwrap();
    let (_, after) = fence.split_once("\n[collision]").unwrap();
    let config = Config::parse(&format!("{before}\n[collision]{after}"), &path).unwrap();
    assert!(config.fence().is_none() && config.has_geometric_guards());
    config
}

/// [`open_cell_config`] with `[loop]` lines in place of `command-delay-ms = 2`.
fn open_cell_config_with(lines: &str) -> Config {
    let path = dujd_test_support::config_path("articulated-fts-cell.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let open = text.split("\n[fence]").next().unwrap();
    assert!(open.contains("\ncommand-delay-ms = 2 "));
    let open = open.replace("\ncommand-delay-ms = 2 ", &format!("\n{lines}\n#"));
    let config = Config::parse(&open, &path).unwrap();
    assert!(config.fence().is_none() && !config.has_geometric_guards());
    config
}

/// |det J| of a setpoint.
fn det_j(cell: &Cell, d: &Decision) -> f64 {
    jacobian_and_pose(cell.config.manipulator(), &Joints::from(d.setpoint.positions)).0.determinant().abs()
}

#[test]
fn a_twist_straight_into_a_singularity_slows_down_smoothly_and_halts_before_the_halt_threshold() {
    let mut cell = Cell::new(open_cell_config());
    let g = *cell.config.singularity_guard();
    let speed = 0.1;
    let mut d = cell.idle();
    let mut p = cell.tool(&d).position;
    // (tick, status, tool speed, |det J|) of every published setpoint.
    let mut trace = Vec::new();
    for k in 0..8000u64 {
        d = cell.twist([0.0, 0.0, speed], [0.0; 3], TwistCommand::FRAME_WORLD);
        let q = cell.tool(&d).position;
        trace.push((k, d.status, (q - p).norm() / 1e-3, det_j(&cell, &d)));
        p = q;
    }
    cell.assert_within_limits();
    assert!(
        !cell.events.iter().any(|e| matches!(e, TickEvent::GuardStop(_))),
        "no brake of the published-state guard"
    );
    assert_eq!(cell.count(SetpointStatus::Damped), 0, "never damped");
    let closest = trace.iter().map(|t| t.3).fold(f64::INFINITY, f64::min);
    let first =
        trace.iter().position(|t| t.1 == SetpointStatus::DecelerateSingularity).expect("never decelerated");
    let halted = trace.iter().position(|t| t.1 == SetpointStatus::HaltSingularity).expect("never halted");
    let decelerating = cell.count(SetpointStatus::DecelerateSingularity);
    // The slowdown: from the first decelerating tick to the halt the speed only falls, and the
    // deceleration stays within the twist's (no hard brake).
    let slowdown = &trace[first..=halted];
    let a_max = cell.config.twist_limits().linear_acceleration;
    let mut rise = 0.0f64;
    let mut brake = 0.0f64;
    for w in slowdown.windows(2) {
        rise = rise.max(w[1].2 - w[0].2);
        brake = brake.max((w[0].2 - w[1].2) / 1e-3);
    }
    let speed_at_halt = trace[halted].2;
    eprintln!(
        "into a singularity (0.1 m/s up, no fence): {decelerating} ticks decelerate-singularity (from tick {first} at |det J| {:.4}), halt-singularity from tick {halted} at |det J| {:.5}; closest |det J| {closest:.5} (slowdown {}, halt {}); the speed never rose by more than {rise:.1e} m/s a tick, deceleration at most {brake:.3} m/s² (twist limit {a_max}), {speed_at_halt:.1e} m/s at the halt",
        trace[first].3, trace[halted].3, g.slowdown, g.halt
    );
    let samples: Vec<String> = slowdown
        .iter()
        .step_by((slowdown.len() / 12).max(1))
        .map(|t| format!("{:.4}: {:.4}", t.3, t.2))
        .collect();
    eprintln!("  |det J|: speed m/s, through the slowdown: {}", samples.join(", "));
    assert!(decelerating > 200, "a slowdown of {decelerating} ticks");
    assert!(trace[first].3 >= g.slowdown, "slowed only at |det J| {}", trace[first].3);
    assert!(closest >= g.halt, "|det J| {closest} below the halt threshold {}", g.halt);
    assert!(rise <= 1e-9, "the speed rose by {rise} m/s in a tick while slowing down");
    assert!(brake <= a_max * (1.0 + 1e-6), "a hard brake: {brake} m/s²");
    assert!(speed_at_halt < 2e-3, "halted from {speed_at_halt} m/s");
    // Halted for good: from 1 % of the speed, to rest.
    let moving =
        trace[halted..].iter().find(|t| t.1 != SetpointStatus::HaltSingularity || t.2 > speed_at_halt + 1e-8);
    assert!(moving.is_none(), "after the halt: {moving:?}");
    assert!(trace[trace.len() - 100..].iter().all(|t| t.2 == 0.0), "not at rest");
}

#[test]
fn leaving_a_near_singular_pose_along_the_singular_direction_keeps_the_tool_on_the_commanded_line() {
    leave_the_singularity();
}

/// Departures from the halt at random speeds after random pauses (a teleoperator letting go,
/// then pulling back): an outsider's case, which ran at up to 3.4 times the commanded speed and
/// 20 mm off the line. Over 126 departures (6 speeds, pauses 0-200 ms) the follow share
/// reckoned from the target's own last joints gave off the line p50 0.79 mm, p90 6.5 mm, max
/// 47 mm, peak speed p50 1.17, max 10.5 times the commanded; reckoned from the published joints
/// (`TwistFollower::follow_share`), p50 0.073 mm, p90 0.32 mm, max 3.0 mm, peak p50 1.016, max
/// 2.56 times. The stream is within the drive's limits in every run, before and after.
#[test]
fn leaving_a_near_singular_pose_from_rest_stays_within_the_limits_and_mostly_on_the_line() {
    let mut rng = Rng::from_env_or_clock("TELEOP_LEAVE_SEED", "departures from the singularity");
    let (mut offs, mut peaks) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let speed = rng.range(0.02, 0.3);
        let pause = rng.below(300) as u64;
        let mut cell = Cell::new(open_cell_config());
        let mut d = cell.idle();
        for _ in 0..8000 {
            d = cell.twist([0.0, 0.0, 0.1], [0.0; 3], TwistCommand::FRAME_WORLD);
        }
        assert_eq!(d.status, SetpointStatus::HaltSingularity);
        for _ in 0..pause {
            d = cell.idle();
        }
        let (off, peak, _) = depart(&mut cell, &d, speed, |_, _| {});
        // What a drive feels: never beyond a limit, whatever the departure.
        cell.assert_within_limits();
        eprintln!(
            "  leaving at {speed:.3} m/s after {pause} ms: {:.4} mm off the line, peak {:.3} times the speed",
            off * 1e3,
            peak / speed
        );
        offs.push(off * 1e3);
        peaks.push(peak / speed);
    }
    let at = |v: &mut Vec<f64>, f: f64| {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * f).round() as usize]
    };
    let (off50, off90, off_max) = (at(&mut offs, 0.5), at(&mut offs, 0.9), at(&mut offs, 1.0));
    let (peak50, peak90, peak_max) = (at(&mut peaks, 0.5), at(&mut peaks, 0.9), at(&mut peaks, 1.0));
    eprintln!(
        "leaving the singularity, 40 departures: off the line p50 {off50:.4} p90 {off90:.4} max {off_max:.4} mm; peak speed p50 {peak50:.4} p90 {peak90:.4} max {peak_max:.4} times the commanded"
    );
    // The bulk on the line and at speed (before: p50 0.79 mm, p90 6.5 mm, 1.17 times); the tail
    // is the known limit the README names.
    assert!(off50 <= 0.5 && off90 <= 2.0, "off the line: p50 {off50} mm, p90 {off90} mm");
    assert!(peak50 <= 1.05, "peak speed p50 {peak50} times the commanded");
}

/// From the setpoint `start`, down (world −z) at `speed` for 3 s, `each` called on every tick's
/// decision: the tool's largest distance off the vertical line through its start, m, its peak
/// speed between two setpoints, m/s, and the last decision.
fn depart(
    cell: &mut Cell,
    start: &Decision,
    speed: f64,
    mut each: impl FnMut(u64, &Decision),
) -> (f64, f64, Decision) {
    let p0 = cell.tool(start).position;
    let (mut p, mut d) = (p0, *start);
    let (mut off, mut peak) = (0.0f64, 0.0f64);
    for k in 0..3000 {
        d = cell.twist([0.0, 0.0, -speed], [0.0; 3], TwistCommand::FRAME_WORLD);
        let q = cell.tool(&d).position;
        off = off.max(((q.x - p0.x).powi(2) + (q.y - p0.y).powi(2)).sqrt());
        peak = peak.max((q - p).norm() / 1e-3);
        p = q;
        each(k, &d);
    }
    (off, peak, d)
}

/// Up into the elbow singularity at 0.1 m/s until halted, then at once down along the same
/// line at 0.1 m/s for 3 s: on the line, at the commanded speed.
fn leave_the_singularity() {
    let mut cell = Cell::new(open_cell_config());
    let speed = 0.1;
    let mut d = cell.idle();
    for _ in 0..8000 {
        d = cell.twist([0.0, 0.0, speed], [0.0; 3], TwistCommand::FRAME_WORLD);
    }
    assert_eq!(d.status, SetpointStatus::HaltSingularity);
    let det0 = det_j(&cell, &d);
    let lag = placement_lag(&cell.config);
    let mut free_at = None;
    let (off_line, peak, d) = depart(&mut cell, &d, speed, |k, d| {
        assert!(k < lag || d.status != SetpointStatus::HaltSingularity, "tick {k}: halted leaving");
        if free_at.is_none() && d.status == SetpointStatus::Tracking {
            free_at = Some(k);
        }
    });
    cell.assert_within_limits();
    eprintln!(
        "leaving the singularity at once (0.1 m/s down from |det J| {det0:.5}): the published tool at most {:.3} mm off the commanded line, peak tool speed {peak:.4} m/s for a {speed} m/s twist; unguarded after {:?} ms, |det J| {:.4} at the end",
        off_line * 1e3,
        free_at,
        det_j(&cell, &d)
    );
    assert!(off_line <= 1e-3, "{off_line} m off the line");
    assert!(peak <= speed * 1.01, "peak {peak} m/s");
    assert_eq!(d.status, SetpointStatus::Tracking);
}

/// The square of `a_square_in_the_tool_frame_...` as stamped twists: stamps on a 1 ms grid
/// 0.37 ms off the daemon's ticks, each delivered `jitter` after its stamp at most (FIFO, as
/// one publisher's samples arrive), random from `rng`. Returns the corners in the start's tool
/// frame.
fn square_by_stamps(config: Config, rng: Option<&mut Rng>, jitter_ns: u64) -> Vec<Vector3<f64>> {
    let mut cell = Cell::new(config);
    // Past the longest delay, so that the first path time is the tick's less the delay.
    for _ in 0..10 {
        cell.idle();
    }
    let start = cell.idle();
    let t0 = cell.tool(&start);
    let sides = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];
    let mut twists = Vec::new();
    let first = cell.now + 370_000;
    for side in sides {
        for k in 0..1600 {
            let v = if k < 1000 { side.map(|x| 0.05 * x) } else { [0.0; 3] };
            twists.push(TwistCommand {
                seq: twists.len() as u64 + 1,
                stamp_ns: first + twists.len() as u64 * MS,
                linear_m_s: v,
                angular_rad_s: [0.0; 3],
                frame: TwistCommand::FRAME_TOOL,
                flags: 0,
            });
        }
    }
    let mut rng = rng;
    let mut arrival = 0u64;
    let arrivals: Vec<u64> = twists
        .iter()
        .map(|t| {
            let late = rng.as_mut().map_or(0, |r| r.next_u64() % jitter_ns.max(1));
            arrival = arrival.max(t.stamp_ns + late);
            arrival
        })
        .collect();
    // A corner: where the arm rests at the last (zero) twist of a side, the same tick in every run.
    let corner_at: Vec<u64> = (1..=4u64).map(|k| first + (1600 * k - 1) * MS).collect();
    let mut corners = Vec::new();
    let mut next = 0;
    let mut d = start;
    while next < twists.len() {
        let now = cell.now + MS;
        let from = next;
        while next < twists.len() && arrivals[next] <= now && next - from < 4 {
            next += 1;
        }
        d = cell.tick(&[], &twists[from..next], &[]);
        if corners.len() < 4 && cell.now >= corner_at[corners.len()] {
            corners.push(t0.rotation.transpose() * (cell.tool(&d).position - t0.position));
        }
    }
    assert!(d.status == SetpointStatus::Tracking, "{:?}", d.status);
    cell.assert_within_limits();
    corners
}

#[test]
fn a_square_of_stamped_twists_closes_whatever_their_arrival_jitter() {
    let seed = dujd_test_support::seed_from_env_or_clock("TELEOP_SEED", "twist arrival jitter");
    let on_time = square_by_stamps(cell_config(), None, 0);
    // Up to 1.9 ms late, within a delay that covers it: some ticks get none, others two.
    let jittered = square_by_stamps(cell_config_with_4_ms_delay(), Some(&mut Rng::new(seed)), 1_900_000);
    // The same on the cell's 2 ms: the delay grows to cover the jitter while the first side is
    // followed.
    let delay_moved = square_by_stamps(cell_config(), Some(&mut Rng::new(seed)), 1_900_000);
    let closure = |c: &[Vector3<f64>]| c.last().unwrap().norm();
    let apart = on_time.iter().zip(&jittered).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    eprintln!(
        "square of stamped twists (4 x 5 cm at 5 cm/s, stamps 0.37 ms off the ticks): closes within {:.2e} m on time, {:.2e} m with up to 1.9 ms arrival jitter; corners apart at most {apart:.2e} m; with the delay moving {:.2e} m",
        closure(&on_time),
        closure(&jittered),
        closure(&delay_moved)
    );
    assert!((on_time[0] - Vector3::new(0.05, 0.0, 0.0)).norm() < 1e-6, "{:?}", on_time[0]);
    assert!(closure(&on_time) < 1e-6 && closure(&jittered) < 1e-6);
    assert!(apart < 1e-9, "arrival jitter moved a corner by {apart:e} m");
    // The twists integrated once each; the filter ramps through the catch-up (module `placed`).
    assert!(closure(&delay_moved) < 1e-3, "{:e} m", closure(&delay_moved));
}

/// What a jog sequence did: each joint's motion from the start (rad), the delays the ticks
/// followed (the largest, and the last one's, ns) and the ticks not `tracking`.
struct JogRun {
    moved: [f64; 6],
    delays: (u64, u64),
    untracked: u64,
}

/// A random jog sequence from `seed` (stream 0): every joint jogged in pulses of random speed
/// (up to 0.15 rad/s either way) and length, one jog a millisecond for 4 s stamped on a grid
/// 0.37 ms off the daemon's ticks, then zero. Delivered on time, or, with `jitter_ns`, each jog
/// stamped between 0.8 and 1.8 s up to that much late (random from stream 1; FIFO, as one
/// publisher's samples arrive): the delay the ticks follow grows while the jogs are followed
/// and shrinks again about a second later. Returns the run and the jogs' own integral per joint.
fn jogs_by_stamps(config: Config, seed: u64, jitter_ns: u64) -> (JogRun, [f64; 6]) {
    let mut cell = Cell::new(config);
    // Past the longest delay, so that the first path time is the tick's less the delay.
    for _ in 0..10 {
        cell.idle();
    }
    let q0 = cell.idle().setpoint.positions;
    let mut shape = Rng::stream(seed, 0);
    let count = 4000usize;
    let mut velocities = vec![[0.0f64; 6]; count];
    for joint in 0..6 {
        let mut k = 50 + shape.below(100);
        while k < 3200 {
            let (length, speed) = (150 + shape.below(150), shape.range(-0.15, 0.15));
            if k + length > 3200 {
                break;
            }
            for v in velocities.iter_mut().skip(k).take(length) {
                v[joint] = speed;
            }
            k += length + 200 + shape.below(200);
        }
    }
    let first = cell.now + 370_000;
    let jogs: Vec<JointJogCommand> = (0..count + 800)
        .map(|k| JointJogCommand {
            seq: k as u64 + 1,
            stamp_ns: first + k as u64 * MS,
            velocities: velocities.get(k).copied().unwrap_or([0.0; 6]),
            mask: 0b11_1111,
            flags: 0,
        })
        .collect();
    // Each jog holds from its stamp to the next one's: a millisecond each, the last zero.
    let integral: [f64; 6] = std::array::from_fn(|i| velocities.iter().map(|v| v[i] * 1e-3).sum());
    let mut jitter = Rng::stream(seed, 1);
    let mut arrival = 0u64;
    let arrivals: Vec<u64> = jogs
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let late =
                if jitter_ns > 0 && (800..1800).contains(&k) { jitter.next_u64() % jitter_ns } else { 0 };
            arrival = arrival.max(j.stamp_ns + late);
            arrival
        })
        .collect();
    let (mut next, mut d) = (0, cell.idle());
    let mut delays = (0, 0);
    let mut untracked = 0;
    while next < jogs.len() {
        let now = cell.now + MS;
        let from = next;
        while next < jogs.len() && arrivals[next] <= now && next - from < 4 {
            next += 1;
        }
        d = cell.tick(&[], &[], &jogs[from..next]);
        let delay = cell.c.stream_state(cell.now).delay_ns;
        delays = (delays.0.max(delay), delay);
        untracked += u64::from(d.status != SetpointStatus::Tracking);
    }
    // At rest under the last (zero) jog.
    for _ in 0..50 {
        let j = JointJogCommand {
            seq: jogs.len() as u64 + 1,
            stamp_ns: cell.now + MS,
            velocities: [0.0; 6],
            mask: 0,
            flags: 0,
        };
        d = cell.tick(&[], &[], &[j]);
    }
    assert!(cell.c.at_rest());
    cell.assert_within_limits();
    let moved = std::array::from_fn(|i| d.setpoint.positions[i] - q0[i]);
    (JogRun { moved, delays, untracked }, integral)
}

#[test]
fn stamped_jogs_turn_each_joint_by_their_integral_whatever_their_arrival_jitter() {
    let seed = dujd_test_support::seed_from_env_or_clock("TELEOP_SEED", "jog arrival jitter");
    // The cell without its fence and self-collision guard: a random sequence may jog the arm
    // into the fence, which slows it (by design: not what this test is about).
    let (on_time, integral) = jogs_by_stamps(open_cell_config(), seed, 0);
    // Up to 1.9 ms late, within a delay that covers it: some ticks get none, others two.
    let (jittered, _) = jogs_by_stamps(open_cell_config_with("command-delay-ms = 4"), seed, 1_900_000);
    // The same on the cell's 2 ms: the delay grows while the jogs are followed, and shrinks
    // again a second after the jitter ends.
    let (delay_moved, _) = jogs_by_stamps(open_cell_config(), seed, 1_900_000);
    let off = |r: &JogRun| (0..6).map(|i| (r.moved[i] - integral[i]).abs()).fold(0.0, f64::max);
    let apart = (0..6).map(|i| (on_time.moved[i] - jittered.moved[i]).abs()).fold(0.0, f64::max);
    let largest = integral.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let ms = |ns: u64| ns as f64 * 1e-6;
    eprintln!(
        "stamped jogs (6 joints, pulses up to 0.15 rad/s, 4 s, stamps 0.37 ms off the ticks; integrals up to {largest:.4} rad): off the integral by {:.2e} rad on time (delay {:.2} ms), {:.2e} rad with up to 1.9 ms arrival jitter (delay {:.2} ms throughout), apart {apart:.2e} rad; with the delay moving ({:.2} ms at most, {:.2} ms at the end) {:.2e} rad; ticks not tracking {} / {} / {}",
        off(&on_time),
        ms(on_time.delays.0),
        off(&jittered),
        ms(jittered.delays.0),
        ms(delay_moved.delays.0),
        ms(delay_moved.delays.1),
        off(&delay_moved),
        on_time.untracked,
        jittered.untracked,
        delay_moved.untracked,
    );
    assert!(largest > 0.01, "a sequence that moves: {integral:?}");
    assert_eq!((on_time.delays, jittered.delays), ((2 * MS, 2 * MS), (4 * MS, 4 * MS)), "the delays stayed");
    assert!(off(&on_time) < 1e-9 && off(&jittered) < 1e-9);
    assert!(apart < 1e-9, "arrival jitter moved a joint by {apart:e} rad");
    // A delay that moves while a joint is jogged: the jogs are integrated once each over the
    // stream time, and the jog filter ramps through the 1 % catch-up (module `placed`).
    assert!(delay_moved.delays.0 > 3 * MS && delay_moved.delays.1 == 2 * MS, "{:?}", delay_moved.delays);
    assert!(off(&delay_moved) < 1e-3, "{:e} rad", off(&delay_moved));
    assert_eq!(
        (on_time.untracked, jittered.untracked, delay_moved.untracked),
        (0, 0, 0),
        "a guard or a stop acted"
    );
}

/// Twists from a controller on its own 1 kHz grid (stamps 0.37 ms off the daemon's ticks, each
/// arriving up to 0.3 ms after its stamp), with the daemon's loop losing 1 to 5 periods every
/// 300 to 1300 ticks, at random from `seed` (a host stall: the twists sent meanwhile arrive
/// together, the generator goes on one period per setpoint and the path time catches up):
/// `twist(k)` is the k-th one's `(linear, angular)` in the tool frame. Returns the setpoints'
/// tool poses, one per tick, and the cell.
fn twists_through_stalls(
    seed: u64,
    ticks: u64,
    twist: impl Fn(u64) -> ([f64; 3], [f64; 3]),
) -> (Vec<Pose>, Cell) {
    let mut cell = Cell::new(cell_config());
    for _ in 0..10 {
        cell.idle();
    }
    let mut rng = Rng::new(seed);
    let first = cell.now + 370_000;
    let mut sent = 0u64;
    let mut poses = Vec::new();
    let mut next_stall = 300 + rng.next_u64() % 1000;
    for k in 0..ticks {
        let periods = if k == next_stall {
            next_stall += 300 + rng.next_u64() % 1000;
            2 + rng.next_u64() % 5
        } else {
            1
        };
        let now = cell.now + periods * MS;
        let mut arrived = Vec::new();
        while first + sent * MS + rng.next_u64() % 300_000 <= now {
            let (linear, angular) = twist(sent);
            arrived.push(TwistCommand {
                seq: sent + 1,
                stamp_ns: first + sent * MS,
                linear_m_s: linear,
                angular_rad_s: angular,
                frame: TwistCommand::FRAME_TOOL,
                flags: 0,
            });
            sent += 1;
        }
        cell.seq = sent;
        let d = cell.tick_after(periods, &[], &arrived, &[]);
        poses.push(cell.tool(&d));
    }
    (poses, cell)
}

#[test]
fn host_stalls_under_a_twist_neither_speed_it_up_nor_move_the_tool_point_of_a_pure_rotation() {
    // Before: a tick followed its window's twists by their shares of a period, so the command
    // changed with every window's length (a nanosecond's rounding, a catch-up's 10 %), the twist
    // filter chased it, and after 3 ms stalls a spin reached the joints' jerk limit and moved the
    // tool point by up to 1.7 mm end to end (`tests/tests/teleop.rs`).
    let seed = dujd_test_support::seed_from_env_or_clock("TELEOP_SEED", "twist arrival and stalls");
    let spin = 17f64.to_radians();
    let (poses, cell) = twists_through_stalls(seed, 10_000, |k| {
        ([0.0; 3], [0.0, 0.0, if (k / 2000) % 2 == 0 { spin } else { -spin }])
    });
    let p0 = poses[0].position;
    let moved = poses.iter().map(|p| (p.position - p0).norm()).fold(0.0, f64::max);
    let worst = cell.check.report().worst;
    eprintln!(
        "spin through 1-5 ms stalls: tool point moved at most {moved:.2e} m; the stream's worst {worst:?}"
    );
    cell.assert_within_limits();
    assert!(moved < 1e-6, "the tool point moved {moved:e} m");
    assert!(worst.is_none_or(|w| w.ratio < 0.5), "a pure rotation near the limits: {worst:?}");
    assert_eq!(cell.count(SetpointStatus::Tracking), 10_000, "{:?}", cell.statuses);
    // A line at 0.1 m/s: through each catch-up the tool moves at the commanded speed.
    let (poses, cell) = twists_through_stalls(seed, 4_000, |_| ([0.1, 0.0, 0.0], [0.0; 3]));
    let speeds: Vec<f64> = poses.windows(2).map(|w| (w[1].position - w[0].position).norm() / 1e-3).collect();
    let peak = speeds.iter().copied().fold(0.0, f64::max);
    let steady = &speeds[1000..];
    let slowest = steady.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!("line at 0.1 m/s through 1-5 ms stalls: {peak:.9} m/s at most, {slowest:.9} m/s at least once at speed");
    cell.assert_within_limits();
    assert!(peak <= 0.1 * (1.0 + 1e-9), "faster than commanded: {peak} m/s");
    assert!(slowest >= 0.1 * (1.0 - 1e-9), "slower than commanded at speed: {slowest} m/s");
}

/// A controller at 32 velocity commands a tick (32 kHz), every one it sent since the last tick
/// arriving at each, with the loop losing `stall(k) - 1` periods before tick `k`: `command(stamp,
/// seq)` adds the twist or jog stamped `stamp` to the tick's. Returns the cell.
fn fast_velocity_stream(
    ticks: u64,
    stall: impl Fn(u64) -> u64,
    mut command: impl FnMut(u64, u64, &mut Vec<TwistCommand>, &mut Vec<JointJogCommand>),
) -> Cell {
    const EVERY_NS: u64 = MS / 32;
    let mut cell = Cell::new(cell_config());
    for _ in 0..10 {
        cell.idle();
    }
    let (mut twists, mut jogs) = (Vec::new(), Vec::new());
    let mut stamp = cell.now;
    for k in 1..=ticks {
        let periods = stall(k);
        let now = cell.now + periods * MS;
        twists.clear();
        jogs.clear();
        while stamp + EVERY_NS <= now {
            stamp += EVERY_NS;
            cell.seq += 1;
            command(stamp, cell.seq, &mut twists, &mut jogs);
        }
        cell.tick_after(periods, &[], &twists, &jogs);
    }
    cell
}

#[test]
fn a_stall_under_the_timeout_is_ridden_through_under_twists_and_jogs_at_any_command_rate() {
    // Before: the twists and jogs kept were 1024 commands, 32 ms at 32 a tick, and a 40 ms stall
    // (the timeout is 50 ms) left the path time lagging beyond them: a `stalled` fault.
    let line = |stamp, seq, twists: &mut Vec<TwistCommand>, _: &mut Vec<JointJogCommand>| {
        let (linear_m_s, angular_rad_s) = ([0.05, 0.0, 0.0], [0.0; 3]);
        twists.push(TwistCommand {
            seq,
            stamp_ns: stamp,
            linear_m_s,
            angular_rad_s,
            frame: TwistCommand::FRAME_TOOL,
            flags: 0,
        });
    };
    let turn = |stamp, seq, _: &mut Vec<TwistCommand>, jogs: &mut Vec<JointJogCommand>| {
        let velocities = [0.2, 0.0, 0.0, 0.0, -0.3, 0.0];
        jogs.push(JointJogCommand { seq, stamp_ns: stamp, velocities, mask: 0b1_0001, flags: 0 });
    };
    let once = |k| if k == 1000 { 41 } else { 1 };
    for (what, cell) in
        [("twists", fast_velocity_stream(2500, once, line)), ("jogs", fast_velocity_stream(2500, once, turn))]
    {
        let c = &cell.counters;
        eprintln!(
            "{what} at 32 kHz through one 40 ms stall: {} stall faults, longest stall {} ms, statuses {:?}, worst {:?}",
            c.stall_faults,
            c.longest_stall_ns / MS,
            cell.statuses,
            cell.check.report().worst
        );
        assert_eq!((c.stall_faults, c.longest_stall_ns), (0, 40 * MS), "{what}");
        assert_eq!(cell.count(SetpointStatus::Stalled), 0, "{what}: {:?}", cell.statuses);
        cell.assert_within_limits();
    }
    // 40 ms stalls 50 ticks apart: the lag grows by 35 ms or more each time, beyond what is
    // kept, though no stall alone is a fault.
    let often = |k| if k >= 1000 && k % 50 == 0 { 41 } else { 1 };
    let cell = fast_velocity_stream(1500, often, line);
    assert!(cell.counters.stall_faults >= 1, "{:?}", cell.counters);
}
